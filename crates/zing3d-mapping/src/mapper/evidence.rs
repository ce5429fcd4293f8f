//! The engine's evidence across chunks and visits: confirmation of one-chunk objects, evidence of
//! absence, and the start of the next visit.

use std::collections::BTreeSet;

use zing3d_geometry::Frame;
use zing3d_graph::ObjectId;

use super::{ChunkWork, Mapper};

impl Mapper {
    /// Starts the next visit: a new sequence of the same scene, in the same world frame, continues the
    /// graph. Its chunks, numbered from 0 again by the caller, are told apart from the earlier visits'
    /// (they follow the last chunk done), and the objects' sightings record the new visit.
    pub fn next_visit(&mut self) {
        // A visit left unfinished (a build stopped early) ends before the next begins.
        let mut warnings = Vec::new();
        self.end_visit(&mut warnings);
        for w in warnings {
            tracing::warn!("{w}");
        }
        // A graph read without its engine state still tells its visits and chunks.
        let (mut visit, mut next_chunk) =
            (self.state.visit, self.state.chunks_done.iter().next_back().map_or(0, |c| c + 1));
        for (_, o) in self.graph.objects() {
            visit = visit.max(o.last_seen.map_or(0, |s| s.visit)).max(o.removed.map_or(0, |s| s.visit));
            next_chunk = next_chunk.max(o.sources.iter().map(|s| s.chunk as usize + 1).max().unwrap_or(0));
        }
        self.state.visit = visit + 1;
        self.state.chunk_offset = next_chunk;
        self.state.visit_agreement = crate::report::VisitAgreement::default();
        self.remember_free_floor();
    }

    /// Ends the visit now being mapped: the earlier visits' unconfirmed objects it marked vanished
    /// ([`crate::MapperState::vanished_unconfirmed`]), neither linked as moved nor named by a chunk
    /// of the visit since, are dropped as unconfirmed (with a warning each in `warnings`). Returns
    /// how many. A build calls it once its sequence is mapped, and [`Mapper::next_visit`] before the
    /// next visit begins (a `serve` session's visit ends so, when another session continues it);
    /// calling it again drops nothing more.
    pub fn end_visit(&mut self, warnings: &mut Vec<String>) -> usize {
        let pending = std::mem::take(&mut self.state.vanished_unconfirmed);
        let offset = u32::try_from(self.state.chunk_offset).unwrap_or(u32::MAX);
        let mut dropped = 0usize;
        for id in pending {
            let Some(node) = self.graph.object(id) else { continue };
            // Found moved, or named by a chunk of this visit since: confirmed. (Seen in place by
            // depth alone it is as unconfirmed as before.)
            if node.moved_to.is_some() || node.sources.iter().any(|s| s.chunk >= offset) {
                continue;
            }
            warnings.push(format!(
                "end of visit {}: graph object {} ({}) of an earlier visit, seen by one chunk there and \
                 unconfirmed by this visit, was not found moved: dropped as unconfirmed",
                self.state.visit,
                id.0,
                node.label()
            ));
            self.graph.remove_object(id);
            self.state.forget(id);
            dropped += 1;
        }
        dropped
    }

    /// Chunks of this visit applied (earlier visits' chunks not counted).
    pub fn chunks_done_this_visit(&self) -> usize {
        self.state.chunks_done.range(self.state.chunk_offset..).count()
    }

    /// The visit now being mapped (1 for a build's first sequence).
    pub fn visit(&self) -> u32 {
        self.state.visit
    }

    /// Negative evidence: objects one earlier chunk saw that this chunk shows in plain sight without
    /// any of its objects landing on them count a miss; at `confirm.misses` they are dropped. Returns
    /// how many were.
    pub(super) fn confirm(
        &mut self,
        ci: usize,
        frames: &[Frame],
        work: &ChunkWork,
        warnings: &mut Vec<String>,
    ) -> usize {
        let cfg = self.config.confirm;
        if !cfg.enabled {
            return 0;
        }
        let single: Vec<ObjectId> = self
            .graph
            .objects()
            .filter(|(id, n)| {
                // One marked removed keeps its history (it was confirmed before it went). An earlier
                // visit's object seen by one chunk only is still tried: a hallucination of that visit
                // is dropped as before (measured: node precision of seed 1's second visit 0.971 with,
                // 0.943 without).
                !work.touched.contains(id) && n.removed.is_none() && {
                    let chunks: BTreeSet<u32> = n.sources.iter().map(|s| s.chunk).collect();
                    chunks.len() == 1 && !chunks.contains(&(ci as u32))
                }
            })
            .map(|(id, _)| id)
            .collect();
        let mut dropped = 0usize;
        for id in single {
            let Some(node) = self.graph.object(id) else { continue };
            if crate::confirm::frames_seeing(node, frames, &cfg) < cfg.min_frames {
                continue;
            }
            let misses = self.state.unconfirmed.entry(id).or_insert(0);
            *misses += 1;
            if *misses >= cfg.misses {
                let label = node.label().to_string();
                // An earlier visit's object whose place is empty now (no view of this visit saw it in
                // place) vanished: it is marked removed, for the moves to link, not dropped as a
                // hallucination. With a like object new nearby it moved, most likely; otherwise its
                // like may turn up farther away, later in the visit, and it waits for the visit's end
                // (`end_visit`). A view that found its place occupied says less than a like object
                // new nearby that the chunks named instead: the depth there may be what stood behind
                // it (the wall behind a chair's back), so it moved all the same.
                let visit = self.state.visit;
                let moves = self.config.absence.enabled && self.config.absence.moves;
                let of_earlier_visit = node.first_seen.is_some_and(|f| f.visit < visit);
                let moved_nearby = of_earlier_visit && moves && self.like_new_nearby(id);
                let earlier =
                    of_earlier_visit && (self.state.in_place_visit.get(&id) != Some(&visit) || moved_nearby);
                if earlier && moves {
                    let at = frames.last().map(|f| super::evidence::sighting(visit, f));
                    self.graph.set_removed(id, at).unwrap_or_default();
                    self.state.unconfirmed.remove(&id);
                    self.state.vanished.insert(id);
                    let then = if moved_nearby {
                        "and a like object is new nearby: marked removed (vanished)"
                    } else {
                        self.state.vanished_unconfirmed.insert(id);
                        "marked removed (vanished) until the visit ends, dropped then unless found moved"
                    };
                    warnings.push(format!(
                        "chunk {ci}: graph object {} ({label}) of an earlier visit, seen by one chunk there, was \
                         in plain sight of {} later chunks without any object landing on it, {then}",
                        id.0, cfg.misses
                    ));
                    continue;
                }
                self.graph.remove_object(id);
                self.state.forget(id);
                warnings.push(format!(
                    "chunk {ci}: graph object {} ({label}), seen by one chunk only, was in plain sight of {} \
                     later chunks without any object landing on it: dropped as unconfirmed",
                    id.0, cfg.misses
                ));
                dropped += 1;
            }
        }
        dropped
    }

    /// Evidence of absence (`absence.rs`): each view of the chunk that sees through an object it did
    /// not associate counts for its removal, a view that sees it in place (or the chunk associating
    /// it) undoes that; at `absence.views` the object is marked removed, and seen in place again it is
    /// present again. Returns how many were marked removed.
    pub(super) fn absence(
        &mut self,
        ci: usize,
        frames: &[Frame],
        work: &ChunkWork,
        warnings: &mut Vec<String>,
        retired: &mut usize,
    ) -> usize {
        let cfg = self.config.absence;
        if !cfg.enabled {
            return 0;
        }
        let voxel_m = f64::from(self.config.lift.voxel_m);
        let views: Vec<crate::absence::View<'_>> = frames.iter().map(crate::absence::View::new).collect();
        let visit = self.state.visit;
        let ids: Vec<ObjectId> = self.graph.objects().map(|(id, _)| id).collect();
        let mut marked = 0usize;
        for id in ids {
            // Associated by this chunk: seen in place, whatever views saw through it before.
            let in_place_now = work.touched.contains(&id);
            let before =
                if in_place_now { 0 } else { self.state.absent_views.get(&id).copied().unwrap_or(0) };
            let (mut count, mut deciding, mut in_place) = (before, None, in_place_now);
            let earlier =
                self.graph.object(id).is_some_and(|n| n.first_seen.is_some_and(|f| f.visit < visit));
            if in_place_now && earlier {
                self.state.visit_agreement.in_place += 1;
            }
            if !in_place {
                let Some(node) = self.graph.object(id) else { continue };
                // What a view sees behind the object is explained by the structure model or by
                // another object of the map (its box grown by two voxels).
                let explained = |p: &zing3d_geometry::nalgebra::Point3<f64>| {
                    self.structure.is_structural_within(p, cfg.structure_band_m) || {
                        let probe = zing3d_geometry::Aabb::new(*p, *p);
                        self.graph.objects_near(&probe, 2.0 * voxel_m).into_iter().any(|o| o != id)
                    }
                };
                let surfaces = self.other_surfaces(id, node, voxel_m);
                let structure = &self.structure;
                let judged = crate::absence::Judged::new(node, cfg.min_points, &mut |p| {
                    structure.is_structural_within(&p.cast::<f64>(), cfg.structure_band_m)
                        || surfaces.holds(p)
                });
                for (f, view) in frames.iter().zip(&views) {
                    match crate::absence::sight(&judged, view, &cfg, voxel_m, &explained) {
                        crate::absence::Sight::Through => {
                            count += 1;
                            deciding = Some(f);
                            self.state.visit_agreement.through += u32::from(earlier);
                        }
                        crate::absence::Sight::InPlace => {
                            count = 0;
                            deciding = None;
                            in_place = true;
                            self.state.visit_agreement.in_place += u32::from(earlier);
                        }
                        crate::absence::Sight::Silent => {}
                    }
                }
            }
            if in_place {
                self.state.in_place_visit.insert(id, visit);
            }
            let Some(node) = self.graph.object(id) else { continue };
            let (label, was_removed) = (node.label().to_string(), node.removed.is_some());
            // Vanished by the chunks' word, it comes back only by a chunk's (`MapperState::vanished`).
            if in_place && count == 0 && was_removed && (in_place_now || !self.state.vanished.contains(&id)) {
                // The id exists: setting its state cannot fail.
                self.graph.set_removed(id, None).unwrap_or_default();
                self.state.vanished.remove(&id);
            }
            if count >= cfg.views && !was_removed {
                let at = deciding.or(frames.last()).map(|f| sighting(visit, f));
                *retired += self.graph.set_removed(id, at).unwrap_or_default();
                warnings.push(format!(
                    "chunk {ci}: graph object {} ({label}) seen through by {count} views since it was last seen in \
                     place: marked removed",
                    id.0
                ));
                marked += 1;
            }
            if count == 0 {
                self.state.absent_views.remove(&id);
            } else {
                self.state.absent_views.insert(id, count);
            }
        }
        self.check_visit_agreement(ci, warnings);
        marked
    }

    /// Once a later visit's views have judged enough objects of the earlier map, says whether they
    /// agree with it: a sequence in another world frame sees through most of the old objects and
    /// finds few in place. A warning, once per visit; the engine goes on (the scene may have changed
    /// that much).
    fn check_visit_agreement(&mut self, ci: usize, warnings: &mut Vec<String>) {
        let a = &mut self.state.visit_agreement;
        let total = a.in_place + a.through;
        if self.state.visit < 2 || a.checked || total < AGREEMENT_VIEWS {
            return;
        }
        a.checked = true;
        let share = f64::from(a.in_place) / f64::from(total);
        if share < AGREEMENT_SHARE {
            warnings.push(format!(
                "chunk {ci}: visit {}'s views disagree with the earlier map: of {total} judgements of its \
                 objects, {} see them in place and {} see through them ({:.0}% in place). Do both sequences \
                 share one world frame (the same origin and axes)? Objects seen through will be marked removed",
                self.state.visit,
                a.in_place,
                a.through,
                100.0 * share
            ));
        }
    }
}

/// Judgements (a view that sees an earlier visit's object in place or through it, a chunk that
/// associates one) before a visit's agreement with the earlier map is checked.
const AGREEMENT_VIEWS: u32 = 30;
/// Below this share of judgements in place, the visit disagrees with the earlier map.
const AGREEMENT_SHARE: f64 = 0.5;

/// The sighting of frame `f` in `visit`.
pub(super) fn sighting(visit: u32, f: &Frame) -> zing3d_graph::Sighting {
    zing3d_graph::Sighting {
        visit,
        frame_index: f.index as u32,
        timestamp_s: f.timestamp_s.filter(|t| t.is_finite()),
    }
}

/// The voxels of other objects' surfaces near an object.
struct Surfaces {
    voxel_m: f64,
    voxels: std::collections::HashSet<[i32; 3]>,
}

impl Surfaces {
    /// Whether `p` lies within a voxel of one of the surfaces.
    fn holds(&self, p: &zing3d_geometry::nalgebra::Point3<f32>) -> bool {
        let Some(k) = voxel_key(p, self.voxel_m) else { return false };
        !self.voxels.is_empty()
            && (-1..=1).any(|dx| {
                (-1..=1).any(|dy| (-1..=1).any(|dz| self.voxels.contains(&[k[0] + dx, k[1] + dy, k[2] + dz])))
            })
    }
}

impl Mapper {
    /// The surfaces (clouds) of the present objects of another kind than `node` (label similarity
    /// under one kind's) that touch its box, within it grown by two voxels.
    fn other_surfaces(&self, id: ObjectId, node: &zing3d_graph::ObjectNode, voxel_m: f64) -> Surfaces {
        let reach = node.bbox().inflated(2.0 * voxel_m);
        let mut voxels = std::collections::HashSet::new();
        for o in self.graph.objects_near(node.bbox(), 2.0 * voxel_m) {
            let Some(m) = self.graph.object(o).filter(|m| o != id && m.removed.is_none()) else { continue };
            if self.similarity.similarity(node.label(), m.label()) >= super::revisit::SAME_KIND {
                continue;
            }
            for p in m.cloud().points.iter().filter(|p| reach.contains(&p.cast::<f64>())) {
                if let Some(k) = voxel_key(p, voxel_m) {
                    voxels.insert(k);
                }
            }
        }
        Surfaces { voxel_m, voxels }
    }
}

/// The voxel holding `p`; `None` off the grid's range.
fn voxel_key(p: &zing3d_geometry::nalgebra::Point3<f32>, voxel_m: f64) -> Option<[i32; 3]> {
    let k = |v: f32| {
        let x = (f64::from(v) / voxel_m).floor();
        (x.is_finite() && x.abs() < f64::from(i32::MAX - 1)).then_some(x as i32)
    };
    Some([k(p.x)?, k(p.y)?, k(p.z)?])
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::{MapperState, MappingConfig};
    use zing3d_geometry::nalgebra::Point3;
    use zing3d_geometry::{PointCloud, WorldUp};
    use zing3d_graph::{ObjectNode, SceneGraph, Sighting};

    fn seen(visit: u32, frame_index: u32) -> Sighting {
        Sighting { visit, frame_index, timestamp_s: None }
    }

    /// An object of visit 1 seen by chunk `chunk` only, a 0.4 m cube's top at `x`.
    fn object(label: &str, x: f32, chunk: u32) -> ObjectNode {
        let points = (0..20)
            .flat_map(|i| (0..20).map(move |j| Point3::new(x + 0.02 * i as f32, 0.02 * j as f32, 0.4)))
            .collect();
        let mut n = ObjectNode::from_cloud(label, PointCloud::from_points(points), WorldUp::z_up()).unwrap();
        n.sources.insert((chunk, 1).into());
        n.first_seen = Some(seen(1, 3));
        n.last_seen = Some(seen(1, 3));
        n
    }

    /// Three frames looking straight down from 2 m above a cube top at height 0.4 (centred at
    /// `(x, y)`), the depth they measure `depth_m` everywhere.
    fn frames_above(x: f64, y: f64, depth_m: f32) -> Vec<Frame> {
        use zing3d_geometry::PinholeIntrinsics;
        use zing3d_geometry::nalgebra::{Translation3, UnitQuaternion, Vector3};
        let k = PinholeIntrinsics::new(80, 60, 60.0, 60.0, 39.5, 29.5).unwrap();
        (0..3)
            .map(|i| {
                let down = UnitQuaternion::from_axis_angle(&Vector3::x_axis(), std::f64::consts::PI);
                let pose = zing3d_geometry::Pose::from_parts(
                    Translation3::new(x + 0.01 * f64::from(i), y, 2.4),
                    down,
                );
                crate::test_frame::test_frame(i as usize, vec![depth_m; 80 * 60], k, pose)
            })
            .collect()
    }

    #[test]
    fn an_unconfirmed_object_with_a_like_one_new_nearby_vanished_whatever_depth_says_in_place() {
        let cfg = MappingConfig::default();
        let build = |like_nearby: bool| {
            let mut graph = SceneGraph::new(cfg.graph_config(WorldUp::z_up())).unwrap();
            // A chair of visit 1 that one chunk saw; visit 2's chunks do not name it, while its
            // views find its place occupied (the wall that stood behind its back, say).
            let chair = graph.insert_object(object("chair", 0.0, 2));
            if like_nearby {
                let mut new = object("chair", 0.9, 16);
                new.first_seen = Some(seen(2, 5));
                new.last_seen = Some(seen(2, 5));
                graph.insert_object(new);
            }
            let state = MapperState {
                visit: 2,
                chunk_offset: 15,
                unconfirmed: [(chair, 1)].into_iter().collect(),
                in_place_visit: [(chair, 2)].into_iter().collect(),
                ..MapperState::default()
            };
            (Mapper::resume(graph, state, cfg.clone()).unwrap(), chair)
        };
        let in_place = frames_above(0.19, 0.19, 2.0);
        let mut warnings = Vec::new();
        // No like object new nearby: the depth-only sighting leaves it a hallucination of visit 1.
        let (mut alone, chair) = build(false);
        assert_eq!(alone.confirm(17, &in_place, &ChunkWork::default(), &mut warnings), 1);
        assert!(alone.graph().object(chair).is_none(), "{warnings:?}");
        // A like chair new 0.9 m away, that the chunks named instead: it vanished (for the moves
        // to link), and stays so however many views find its place occupied by depth.
        let (mut mapper, chair) = build(true);
        warnings.clear();
        assert_eq!(mapper.confirm(17, &in_place, &ChunkWork::default(), &mut warnings), 0);
        assert!(mapper.graph().object(chair).is_some_and(|n| n.removed.is_some()), "{warnings:?}");
        assert!(warnings[0].contains("a like object is new nearby"), "{warnings:?}");
        assert!(mapper.state().vanished.contains(&chair));
        let mut retired = 0;
        mapper.absence(18, &in_place, &ChunkWork::default(), &mut warnings, &mut retired);
        assert!(mapper.graph().object(chair).is_some_and(|n| n.removed.is_some()));
        // A chunk naming it again brings it back.
        let work = ChunkWork { touched: [chair].into_iter().collect(), ..ChunkWork::default() };
        mapper.absence(19, &in_place, &work, &mut warnings, &mut retired);
        assert!(mapper.graph().object(chair).is_some_and(|n| n.removed.is_none()));
        assert!(!mapper.state().vanished.contains(&chair));
    }

    #[test]
    fn the_end_of_a_visit_drops_the_unconfirmed_earlier_objects_not_found_moved() {
        let cfg = MappingConfig::default();
        let mut graph = SceneGraph::new(cfg.graph_config(WorldUp::z_up())).unwrap();
        // Three objects of visit 1 that visit 2 showed without confirming: marked vanished.
        let (mug, lamp, vase) = (
            graph.insert_object(object("mug", 0.0, 0)),
            graph.insert_object(object("lamp", 2.0, 1)),
            graph.insert_object(object("vase", 4.0, 2)),
        );
        // A mug new in visit 2, 6 m away: the vanished mug moved there.
        let mut there = object("mug", 6.0, 20);
        there.first_seen = Some(seen(2, 50));
        let moved = graph.insert_object(there);
        for id in [mug, lamp, vase] {
            graph.set_removed(id, Some(seen(2, 10))).unwrap();
        }
        graph.link_move(mug, moved, seen(2, 50)).unwrap();
        // The vase was named by a chunk of visit 2 after all.
        graph.object_mut(vase).unwrap().sources.insert((16, 2).into());
        let state = MapperState {
            visit: 2,
            chunk_offset: 15,
            vanished_unconfirmed: [mug, lamp, vase].into_iter().collect(),
            ..MapperState::default()
        };
        let mut mapper = Mapper::resume(graph, state, cfg).unwrap();
        let mut warnings = Vec::new();
        assert_eq!(mapper.end_visit(&mut warnings), 1);
        // The lamp, neither found moved nor named again, is dropped as unconfirmed; the moved mug
        // keeps its history, the vase its place.
        assert!(mapper.graph().object(lamp).is_none());
        assert!(mapper.graph().object(mug).is_some_and(|n| n.moved_to == Some(moved)));
        assert!(mapper.graph().object(vase).is_some());
        assert!(warnings.len() == 1 && warnings[0].contains("lamp"), "{warnings:?}");
        // Once ended, a visit ends again without dropping anything.
        assert_eq!(mapper.end_visit(&mut warnings), 0);
        assert!(mapper.state().vanished_unconfirmed.is_empty());
    }
}
