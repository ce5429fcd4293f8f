//! Changes between visits beyond absence: **moves** (a node of an earlier visit that vanished and a
//! new node like it are one object that moved) and **additions** (a new node standing where an
//! earlier visit saw free floor appeared between the visits). `docs/mapping.md` ("Moves",
//! "Additions") states the rules.

use zing3d_geometry::Frame;
use zing3d_geometry::nalgebra::{Point3, Rotation3};
use zing3d_graph::{ObjectId, ObjectNode};

use super::Mapper;
use super::evidence::sighting;
use crate::association::object_size;

/// Labels at least this similar name one kind of object (a hypernym pair still is:
/// `zing3d_vocab::HYPERNYM`).
pub(super) const SAME_KIND: f64 = 0.8;
/// Two nodes of one object differ in size by at most this factor (largest box side; partial views
/// shrink a box).
const SIZE_RATIO: f64 = 2.5;

/// A moved object's centroid rises or falls by at most this, metres (a mug carried from a table to
/// a shelf; not a chair lifted onto a wardrobe).
const MAX_RISE_M: f64 = 1.5;

/// A candidate move: the vanished node, the new one, their horizontal distance.
#[derive(Debug, Clone, Copy)]
struct Pair {
    from: ObjectId,
    to: ObjectId,
    distance_m: f64,
}

impl Mapper {
    /// Links the moves and marks the additions the graph now shows (see the module docs). Returns
    /// (moves linked, objects marked added, relations retired).
    pub(super) fn moves_and_additions(
        &mut self,
        ci: usize,
        frames: &[Frame],
        warnings: &mut Vec<String>,
    ) -> (usize, usize, usize) {
        let cfg = self.config.absence;
        let visit = self.state.visit;
        if !cfg.enabled || visit < 2 || frames.is_empty() {
            return (0, 0, 0);
        }
        let up = self.graph.config().world_up;
        let at = sighting(visit, &frames[frames.len() - 1]);
        // New this visit (a node linked as moved here takes part again: the matching is redone as
        // the visit goes on, so that a nearer like node seen later wins the vanished one).
        let new: Vec<ObjectId> = self
            .graph
            .objects()
            .filter(|(_, n)| {
                n.removed.is_none()
                    && n.first_seen.is_some_and(|f| f.visit == visit)
                    && n.num_chunks() >= cfg.change_min_chunks
            })
            .map(|(id, _)| id)
            .collect();
        let linked_now = |g: &zing3d_graph::SceneGraph, to: Option<ObjectId>| {
            to.and_then(|t| g.object(t)).is_some_and(|n| n.first_seen.is_some_and(|f| f.visit == visit))
        };
        let current: Vec<(ObjectId, ObjectId)> =
            self.graph.moves().filter(|(_, to)| linked_now(&self.graph, Some(*to))).collect();
        let (mut moved, mut retired) = (0usize, 0usize);
        if cfg.moves && (!new.is_empty() || !current.is_empty()) {
            let vanished: Vec<ObjectId> = self
                .graph
                .objects()
                .filter(|(id, n)| {
                    (n.moved_to.is_none() || linked_now(&self.graph, n.moved_to))
                        && n.last_seen.is_some_and(|l| l.visit < visit)
                        && (n.removed.is_some()
                            || self.state.absent_views.get(id).is_some_and(|&c| c >= cfg.move_views))
                })
                .map(|(id, _)| id)
                .collect();
            let matching = self.matching(&vanished, &new, up);
            for &(from, to) in &current {
                if !matching.iter().any(|p| p.from == from && p.to == to) {
                    // The vanished node stays removed: views saw through it.
                    self.graph.unlink_move(from);
                }
            }
            for p in matching {
                if current.contains(&(p.from, p.to)) {
                    continue;
                }
                let (Some(a), Some(b)) = (self.graph.object(p.from), self.graph.object(p.to)) else {
                    continue;
                };
                let (la, lb) = (a.label().to_string(), b.label().to_string());
                let Ok(r) = self.graph.link_move(p.from, p.to, at) else { continue };
                self.state.absent_views.remove(&p.from);
                retired += r;
                moved += 1;
                warnings.push(format!(
                    "chunk {ci}: graph object {} ({la}) vanished and {} ({lb}), new this visit, is like it \
                     {:.2} m away: linked as moved",
                    p.from.0, p.to.0, p.distance_m
                ));
            }
        }
        let added = self.mark_added(ci, &new, at, warnings);
        (moved, added, retired)
    }

    /// The moves: of the pairs of one kind and size within `move_near_m` (and beyond `move_min_m`),
    /// nearest first, each whose two nodes are still free; then the farther pairs whose two nodes are
    /// each other's only candidate.
    fn matching(&self, vanished: &[ObjectId], new: &[ObjectId], up: zing3d_geometry::WorldUp) -> Vec<Pair> {
        let cfg = self.config.absence;
        let mut all = Vec::new();
        for &from in vanished {
            let Some(a) = self.graph.object(from) else { continue };
            for &to in new {
                let Some(b) = self.graph.object(to) else { continue };
                let distance_m = horizontal(a, b, up);
                if distance_m >= cfg.move_min_m && self.alike(a, b) {
                    all.push(Pair { from, to, distance_m });
                }
            }
        }
        let mut near: Vec<Pair> = all.iter().copied().filter(|p| p.distance_m <= cfg.move_near_m).collect();
        near.sort_by(|x, y| {
            x.distance_m.total_cmp(&y.distance_m).then(x.from.cmp(&y.from)).then(x.to.cmp(&y.to))
        });
        let only = |p: &Pair| {
            all.iter().filter(|q| q.from == p.from).count() == 1
                && all.iter().filter(|q| q.to == p.to).count() == 1
        };
        near.extend(all.iter().copied().filter(|p| p.distance_m > cfg.move_near_m && only(p)));
        let (mut from_taken, mut to_taken) =
            (std::collections::BTreeSet::new(), std::collections::BTreeSet::new());
        near.retain(|p| {
            let free = !from_taken.contains(&p.from) && !to_taken.contains(&p.to);
            if free {
                from_taken.insert(p.from);
                to_taken.insert(p.to);
            }
            free
        });
        near
    }

    /// One kind (the two winning labels, categories that do not clash), one size (the largest side
    /// of the middle 80% of their points: bleed and strays do not count) and about one height.
    fn alike(&self, a: &ObjectNode, b: &ObjectNode) -> bool {
        if crate::association::categories_clash(a, b) {
            return false;
        }
        if self.similarity.similarity(a.label(), b.label()) < SAME_KIND {
            return false;
        }
        let up = self.graph.config().world_up.up().into_inner();
        if (b.centroid() - a.centroid()).dot(&up).abs() > MAX_RISE_M {
            return false;
        }
        let (sa, sb) = (robust_size(a), robust_size(b));
        sa.max(sb) <= SIZE_RATIO * sa.min(sb).max(1e-3)
    }

    /// Whether a node of an earlier visit like `n`, within `move_near_m`, went unseen this visit
    /// (neither associated nor seen in place by depth) and is not accounted for (not removed, not
    /// moved): `n` may be it, moved, rather than a new object.
    fn maybe_moved_here(&self, id: ObjectId, n: &ObjectNode) -> bool {
        let (cfg, visit, up) = (self.config.absence, self.state.visit, self.graph.config().world_up);
        let bbox = n.bbox();
        self.graph.objects_near(bbox, cfg.move_near_m).into_iter().filter(|&o| o != id).any(|o| {
            self.graph.object(o).is_some_and(|m| {
                m.removed.is_none()
                    && m.moved_to.is_none()
                    && m.last_seen.is_some_and(|l| l.visit < visit)
                    && self.state.in_place_visit.get(&o) != Some(&visit)
                    && horizontal(m, n, up) <= cfg.move_near_m
                    && self.alike(m, n)
            })
        })
    }

    /// Whether a node new this visit (not moved here) is like `id`'s node within `move_near_m`: a
    /// partner for a move.
    pub(super) fn like_new_nearby(&self, id: ObjectId) -> bool {
        let (cfg, visit, up) = (self.config.absence, self.state.visit, self.graph.config().world_up);
        let Some(n) = self.graph.object(id) else { return false };
        if !cfg.enabled || !cfg.moves || visit < 2 {
            return false;
        }
        self.graph.objects_near(n.bbox(), cfg.move_near_m).into_iter().filter(|&o| o != id).any(|o| {
            self.graph.object(o).is_some_and(|m| {
                m.removed.is_none()
                    && m.moved_from.is_none()
                    && m.first_seen.is_some_and(|f| f.visit == visit)
                    && (cfg.move_min_m..=cfg.move_near_m).contains(&horizontal(n, m, up))
                    && self.alike(n, m)
            })
        })
    }

    /// Marks new nodes (not moved here) whose footprint was free floor in the earlier visits.
    fn mark_added(
        &mut self,
        ci: usize,
        new: &[ObjectId],
        at: zing3d_graph::Sighting,
        warnings: &mut Vec<String>,
    ) -> usize {
        let cfg = self.config.absence;
        if cfg.added_free_share <= 0.0 || self.state.free_before.is_empty() {
            return 0;
        }
        let gravity_from_world = self.structure.world_from_gravity().inverse();
        let cell_m = self.config.structure.cell_m;
        let mut marked = 0usize;
        for &id in new {
            let Some(n) = self.graph.object(id) else { continue };
            if n.added.is_some() || n.moved_from.is_some() || self.maybe_moved_here(id, n) {
                continue;
            }
            if !standing(n, &gravity_from_world, self.structure.floor_m(), cfg.added_step_m) {
                continue;
            }
            let share = footprint_share(n, &gravity_from_world, cell_m, &self.state.free_before);
            if share >= cfg.added_free_share {
                let label = n.label().to_string();
                if self.graph.set_added(id, Some(at)).is_ok() {
                    marked += 1;
                    warnings.push(format!(
                        "chunk {ci}: graph object {} ({label}) stands where an earlier visit saw free floor \
                         ({:.0}% of its footprint): marked added",
                        id.0,
                        100.0 * share
                    ));
                }
            }
        }
        marked
    }

    /// At the start of a visit: the free floor the earlier visits saw (see `free_before`).
    pub(super) fn remember_free_floor(&mut self) {
        let cfg = self.config.absence;
        let Some(t) = self.structure.traversability(cfg.added_step_m, cfg.added_height_m) else { return };
        self.state.free_before = t.cells.iter().filter(|(_, free)| **free).map(|(k, _)| *k).collect();
    }
}

/// The largest side of the box of the middle 80% of the node's points (per axis), metres; its box's
/// largest side when it has no cloud.
fn robust_size(n: &ObjectNode) -> f64 {
    let pts = &n.cloud().points;
    if pts.len() < 10 {
        return object_size(n);
    }
    (0..3)
        .map(|k| {
            let mut v: Vec<f32> = pts.iter().map(|p| p[k]).filter(|x| x.is_finite()).collect();
            if v.is_empty() {
                return 0.0;
            }
            // Two order statistics, each found in linear time (no full sort per pair compared).
            let mut at = |q: f64| {
                let i = ((v.len() - 1) as f64 * q).round() as usize;
                f64::from(*v.select_nth_unstable_by(i, f32::total_cmp).1)
            };
            at(0.9) - at(0.1)
        })
        .fold(0.0, f64::max)
}

/// The horizontal distance between two nodes' centroids, metres.
fn horizontal(a: &ObjectNode, b: &ObjectNode, up: zing3d_geometry::WorldUp) -> f64 {
    let d = b.centroid() - a.centroid();
    let along = d.dot(&up.up().into_inner());
    (d.norm_squared() - along * along).max(0.0).sqrt()
}

/// Whether the node stands on the floor: its lowest point within [`STANDS_WITHIN_M`] of it, its
/// highest more than `step_m` above it (not a patch of floor, not a shelf's object).
fn standing(n: &ObjectNode, gravity_from_world: &Rotation3<f64>, floor_m: Option<f64>, step_m: f64) -> bool {
    let Some(floor_m) = floor_m else { return false };
    let (mut lo, mut hi) = (f64::INFINITY, f64::NEG_INFINITY);
    for p in n.cloud().points.iter().filter(|p| p.iter().all(|v| v.is_finite())) {
        let h = (gravity_from_world * Point3::new(f64::from(p.x), f64::from(p.y), f64::from(p.z))).z;
        (lo, hi) = (lo.min(h), hi.max(h));
    }
    lo - floor_m <= STANDS_WITHIN_M && hi - floor_m > step_m
}

/// A node stands on the floor when its lowest point lies this close to it, metres.
const STANDS_WITHIN_M: f64 = 0.15;

/// The share of the node's footprint cells (its points' cells in the gravity frame) in `free`.
fn footprint_share(
    n: &ObjectNode,
    gravity_from_world: &Rotation3<f64>,
    cell_m: f64,
    free: &std::collections::BTreeSet<(i32, i32)>,
) -> f64 {
    let cells: std::collections::BTreeSet<(i32, i32)> = n
        .cloud()
        .points
        .iter()
        .filter(|p| p.iter().all(|v| v.is_finite()))
        .map(|p| {
            let g = gravity_from_world * Point3::new(f64::from(p.x), f64::from(p.y), f64::from(p.z));
            ((g.x / cell_m).floor() as i32, (g.y / cell_m).floor() as i32)
        })
        .collect();
    if cells.is_empty() {
        return 0.0;
    }
    cells.iter().filter(|c| free.contains(c)).count() as f64 / cells.len() as f64
}
