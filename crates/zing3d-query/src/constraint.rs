//! The query's constraints checked against the graph: which room an object is in, and how it stands
//! to the objects an anchor phrase names. A constraint filters the goal's candidates; when none
//! meets them all, the answer is the best partial match, with a warning (see [`crate::answer`]).
//!
//! - **In a room**: the object's room is the room whose region holds its centroid, else the room
//!   the graph places it in ([`RoomAreas::object_room`]); it must be a room of the named type (and
//!   instance, when named).
//! - **Next to / near / beside / by / at**: the closest distance between the object and an anchor is
//!   at most [`NEAR_M`]: the relation edge's closest-point distance when the graph has one for the pair,
//!   the gap between their boxes otherwise.
//! - **On**: a relation edge says so ("on top of", or the anchor "under" it; not contradicted by the
//!   geometry), or the geometry does: the object's middle is over the anchor's footprint and its
//!   bottom within [`ON_GAP_M`] of the anchor's top, above the anchor's middle.
//! - **Under**: an edge says so, or the anchor is on the object, or the object is beneath the anchor
//!   (its middle under the anchor's footprint, its top below the anchor's).
//! - **Inside**: an edge says so ("inside", or the anchor "contains" it), or the object's centroid is
//!   inside the anchor's box and the object is the smaller.
//! - A negated constraint is met when the constraint is not.

use serde::{Deserialize, Serialize};
use zing3d_geometry::nalgebra::{Point3, Rotation3};
use zing3d_graph::{CheckStatus, ObjectId, ObjectNode, RoomId, SceneGraph};
use zing3d_vocab::PredicateKind;

use crate::parse::{Constraint, ParsedQuery, RelationKind};
use crate::rank::{MATCH, kind_floor, label_similarity, names_a_kind_of};
use crate::region::RoomAreas;

/// "Next to" and "near": the closest distance between the two objects is at most this, metres.
pub const NEAR_M: f64 = 1.5;
/// "On": the object's bottom is at most this above the anchor's top, metres.
pub const ON_GAP_M: f64 = 0.2;
/// "On" and "under": the object's middle is over (under) the anchor's footprint grown by this, metres.
const FOOTPRINT_MARGIN_M: f64 = 0.1;
/// "Inside": the anchor's box grown by this holds the object's centroid, metres.
const INSIDE_MARGIN_M: f64 = 0.05;

/// One constraint of the query and whether the goal meets it.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct ConstraintCheck {
    /// The constraint in words ("in the kitchen", "not next to the sofa").
    pub constraint: String,
    /// Whether the goal meets it.
    pub met: bool,
    /// What was found ("in the living room", "4.20 m from the nearest \"sofa\" (#3)").
    pub detail: String,
}

/// A constraint's verdict for one object, and how far it is from meeting it (0 when met; metres
/// beyond [`NEAR_M`] for "near", 1 otherwise): the best partial match falls short the least.
#[derive(Debug, Clone, PartialEq)]
pub struct Verdict {
    /// The verdict.
    pub check: ConstraintCheck,
    /// How far from being met.
    pub shortfall: f64,
}

/// The graph as the constraints see it: room areas, the gravity frame, and each constraint's anchors
/// (the objects its anchor phrase names) or rooms, found once per query.
#[derive(Debug)]
pub struct Scene<'g> {
    /// The graph.
    pub graph: &'g SceneGraph,
    /// The rooms on the floor.
    pub areas: RoomAreas,
    gravity_from_world: Rotation3<f64>,
    /// Per constraint: the anchor objects (a relation) or the rooms of the type (a room).
    targets: Vec<(Constraint, Vec<ObjectId>, Vec<RoomId>)>,
}

impl<'g> Scene<'g> {
    /// The scene of a parsed query.
    pub fn new(graph: &'g SceneGraph, q: &ParsedQuery) -> Self {
        let targets = q
            .constraints
            .iter()
            .map(|c| match c {
                Constraint::InRoom { room, .. } => {
                    let rooms = graph
                        .rooms()
                        .filter(|(_, r)| room.matches(&r.room_type, r.instance))
                        .map(|(id, _)| id)
                        .collect();
                    (c.clone(), Vec::new(), rooms)
                }
                Constraint::Relation { anchor, .. } => {
                    // The anchors are of the kind named: the best match's tier and the kinds of it
                    // ("floor lamp" names no table lamp, though both are lamps; "lamp" names both).
                    let sims: Vec<(ObjectId, f64, bool)> = graph
                        .objects()
                        .map(|(id, o)| (id, label_similarity(anchor, o), names_a_kind_of(anchor, o)))
                        .collect();
                    let floor = kind_floor(sims.iter().map(|s| s.1));
                    let anchors = sims
                        .into_iter()
                        .filter(|s| s.1 >= floor || s.1 >= MATCH && s.2)
                        .map(|s| s.0)
                        .collect();
                    (c.clone(), anchors, Vec::new())
                }
            })
            .collect();
        Self {
            graph,
            areas: RoomAreas::new(graph),
            gravity_from_world: graph.config().world_up.gravity_from_world(),
            targets,
        }
    }

    /// The anchor objects of the relation constraints, each with its constraint's phrase.
    pub fn anchors(&self) -> impl Iterator<Item = (ObjectId, String)> + '_ {
        self.targets.iter().flat_map(|(c, a, _)| a.iter().map(move |id| (*id, c.phrase())))
    }

    /// An object's room name (by [`RoomAreas::object_room`]).
    pub fn room_name(&self, id: ObjectId) -> Option<String> {
        self.areas.object_room(self.graph, id).and_then(|r| self.graph.room(r)).map(|r| r.name())
    }

    /// Every constraint's verdict for an object, in the query's order.
    pub fn verdicts(&self, id: ObjectId) -> Vec<Verdict> {
        self.targets.iter().map(|(c, anchors, rooms)| self.verdict(id, c, anchors, rooms)).collect()
    }

    fn verdict(&self, id: ObjectId, c: &Constraint, anchors: &[ObjectId], rooms: &[RoomId]) -> Verdict {
        let negated = c.negated();
        let (inner, detail, shortfall) = match c {
            Constraint::InRoom { room, .. } => {
                let here = self.areas.object_room(self.graph, id);
                let here_name = here.and_then(|r| self.graph.room(r)).map(|r| format!("in the {}", r.name()));
                let here_name = here_name.unwrap_or_else(|| "in no room".into());
                if rooms.is_empty() {
                    (false, format!("the graph has no {}", room.name()), 1.0)
                } else {
                    (here.is_some_and(|h| rooms.contains(&h)), here_name, 1.0)
                }
            }
            Constraint::Relation { kind, anchor, .. } => {
                let others: Vec<ObjectId> = anchors.iter().copied().filter(|a| *a != id).collect();
                if others.is_empty() {
                    (false, format!("nothing in the graph is a {anchor:?}"), 1.0)
                } else {
                    self.relation(id, *kind, anchor, &others)
                }
            }
        };
        let met = inner != negated;
        let shortfall = if met {
            0.0
        } else if negated {
            1.0
        } else {
            shortfall
        };
        Verdict { check: ConstraintCheck { constraint: c.phrase(), met, detail }, shortfall }
    }

    /// Whether the object stands in the relation to one of the anchors, what was found, and how far
    /// it falls short.
    fn relation(
        &self,
        id: ObjectId,
        kind: RelationKind,
        anchor: &str,
        anchors: &[ObjectId],
    ) -> (bool, String, f64) {
        let g = self.graph;
        let Some(o) = g.object(id) else { return (false, "not in the graph".into(), 1.0) };
        let nearest = anchors
            .iter()
            .filter_map(|a| g.object(*a).map(|ao| (*a, self.closest_m(id, o, *a, ao))))
            .min_by(|a, b| a.1.total_cmp(&b.1));
        let Some((near_id, near_m)) = nearest else { return (false, "no anchor".into(), 1.0) };
        // "#3", with its label when the anchor phrase is not it ("#3 \"couch\"").
        let named = |a: ObjectId| {
            let label = g.object(a).map(ObjectNode::label).unwrap_or_default();
            if label == anchor { format!("#{}", a.0) } else { format!("#{} {label:?}", a.0) }
        };
        match kind {
            RelationKind::Near => {
                let met = near_m <= NEAR_M;
                (
                    met,
                    format!("{near_m:.2} m from the nearest {anchor:?} ({})", named(near_id)),
                    (near_m - NEAR_M).max(0.0),
                )
            }
            RelationKind::On | RelationKind::Under | RelationKind::Inside => {
                let holds = |a: ObjectId| -> bool {
                    let Some(ao) = g.object(a) else { return false };
                    match kind {
                        RelationKind::On => {
                            self.edge(id, a, PredicateKind::OnTopOf, PredicateKind::Under)
                                || self.rests_on(o, ao)
                        }
                        RelationKind::Under => {
                            self.edge(id, a, PredicateKind::Under, PredicateKind::OnTopOf)
                                || self.rests_on(ao, o)
                                || self.beneath(o, ao)
                        }
                        _ => {
                            self.edge(id, a, PredicateKind::Inside, PredicateKind::Contains) || inside(o, ao)
                        }
                    }
                };
                match anchors.iter().copied().find(|a| holds(*a)) {
                    Some(a) => (true, format!("{} {}", kind.words(), named(a)), 0.0),
                    None => (
                        false,
                        format!(
                            "{} no {anchor:?}; {near_m:.2} m from the nearest ({})",
                            kind.words(),
                            named(near_id)
                        ),
                        1.0 + near_m,
                    ),
                }
            }
        }
    }

    /// The closest distance between two objects: the relation edge's, else their boxes' gap.
    fn closest_m(&self, id: ObjectId, o: &ObjectNode, a: ObjectId, ao: &ObjectNode) -> f64 {
        let edge = [self.graph.relation(id, a), self.graph.relation(a, id)]
            .into_iter()
            .flatten()
            .map(|r| r.closest_distance_m)
            .filter(|d| d.is_finite())
            .fold(f64::INFINITY, f64::min);
        if edge.is_finite() { edge } else { o.bbox().distance_to_box(ao.bbox()) }
    }

    /// Whether an edge `id kind a` (or `a converse id`) is in the graph and not contradicted.
    fn edge(&self, id: ObjectId, a: ObjectId, kind: PredicateKind, converse: PredicateKind) -> bool {
        let has = |s: ObjectId, o: ObjectId, k: PredicateKind| {
            self.graph.relation(s, o).is_some_and(|r| {
                r.predicates()
                    .any(|(p, sup)| sup.status != CheckStatus::Contradicted && PredicateKind::of(p) == k)
            })
        };
        has(id, a, kind) || has(a, id, converse)
    }

    /// An object's footprint `[x0, y0, x1, y1]` and height span `[low, high]`, gravity frame.
    fn upright(&self, o: &ObjectNode) -> ([f64; 4], [f64; 2]) {
        let mut f = [f64::INFINITY, f64::INFINITY, f64::NEG_INFINITY, f64::NEG_INFINITY];
        let mut h = [f64::INFINITY, f64::NEG_INFINITY];
        for c in o.bbox().corners() {
            let g = self.gravity_from_world * c.coords;
            f = [f[0].min(g.x), f[1].min(g.y), f[2].max(g.x), f[3].max(g.y)];
            h = [h[0].min(g.z), h[1].max(g.z)];
        }
        (f, h)
    }

    fn middle(&self, o: &ObjectNode) -> [f64; 3] {
        let g = self.gravity_from_world * o.centroid().coords;
        [g.x, g.y, g.z]
    }

    /// `o` rests on `a`: its middle over `a`'s footprint, its bottom at `a`'s top, above `a`'s middle.
    fn rests_on(&self, o: &ObjectNode, a: &ObjectNode) -> bool {
        let ((_, oh), (af, ah)) = (self.upright(o), self.upright(a));
        let (m, am) = (self.middle(o), self.middle(a));
        over(&af, m) && oh[0] >= ah[0] && oh[0] <= ah[1] + ON_GAP_M && m[2] > am[2]
    }

    /// `o` is beneath `a`: its middle under `a`'s footprint, its top below `a`'s, its middle lower.
    fn beneath(&self, o: &ObjectNode, a: &ObjectNode) -> bool {
        let ((_, oh), (af, ah)) = (self.upright(o), self.upright(a));
        let (m, am) = (self.middle(o), self.middle(a));
        over(&af, m) && oh[1] <= ah[1] && m[2] < am[2]
    }
}

/// Whether a point's `x`, `y` lie over a footprint grown by [`FOOTPRINT_MARGIN_M`].
fn over(f: &[f64; 4], m: [f64; 3]) -> bool {
    let e = FOOTPRINT_MARGIN_M;
    m[0] >= f[0] - e && m[0] <= f[2] + e && m[1] >= f[1] - e && m[1] <= f[3] + e
}

/// `o`'s centroid is inside `a`'s box, and `o` is the smaller.
fn inside(o: &ObjectNode, a: &ObjectNode) -> bool {
    let c: Point3<f64> = o.centroid();
    a.bbox().inflated(INSIDE_MARGIN_M).contains(&c) && o.bbox().volume() < a.bbox().volume()
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::parse::parse;
    use zing3d_geometry::Aabb;
    use zing3d_graph::{GraphConfig, ObjectGeometry, RoomNode};

    fn object(g: &mut SceneGraph, label: &str, min: [f64; 3], max: [f64; 3]) -> ObjectId {
        let b = Aabb::new(Point3::from(min), Point3::from(max));
        g.insert_object(ObjectNode::new(label, ObjectGeometry::from_aabb(b)))
    }

    #[test]
    fn relations_are_read_from_the_geometry_and_the_edges() {
        let mut g = SceneGraph::new(GraphConfig::default()).expect("graph");
        let table = object(&mut g, "table", [0.0, 0.0, 0.0], [1.0, 1.0, 0.75]);
        let mug = object(&mut g, "mug", [0.4, 0.4, 0.75], [0.5, 0.5, 0.85]);
        let rug = object(&mut g, "rug", [-0.5, -0.5, 0.0], [1.5, 1.5, 0.01]);
        let far_mug = object(&mut g, "mug", [5.0, 0.0, 0.0], [5.1, 0.1, 0.1]);
        fn verdict_in(g: &SceneGraph, q: &str, id: ObjectId) -> Verdict {
            let p = parse(q, &[]);
            Scene::new(g, &p).verdicts(id).remove(0)
        }
        let verdict = |q: &str, id| verdict_in(&g, q, id);
        assert!(verdict("the mug on the table", mug).check.met);
        assert!(!verdict("the mug on the table", far_mug).check.met);
        assert!(verdict("the rug under the table", rug).check.met);
        assert!(verdict("the mug next to the table", mug).check.met);
        let far = verdict("the mug next to the table", far_mug);
        assert!(!far.check.met && (far.shortfall - 2.5).abs() < 1e-9, "{far:?}");
        assert!(far.check.detail.contains("4.00 m"), "{far:?}");
        assert!(verdict("the mug not next to the table", far_mug).check.met);
        // An edge counts where the boxes do not say so.
        g.add_relation(far_mug, "on top of", table, 1).expect("edge");
        let verdict = |q: &str, id| verdict_in(&g, q, id);
        assert!(verdict("the mug on the table", far_mug).check.met);
        // No anchor: nothing meets the constraint, its negation holds.
        let none = verdict("the mug next to the piano", mug);
        assert!(!none.check.met && none.check.detail.contains("piano"), "{none:?}");
        assert!(verdict("the mug away from the piano", mug).check.met);
    }

    #[test]
    fn rooms_are_read_from_regions_before_the_graph_s_placement() {
        let mut g = SceneGraph::new(GraphConfig::default()).expect("graph");
        let mut kitchen = RoomNode::new("kitchen");
        kitchen.region = Some(zing3d_graph::RoomRegion {
            polygon_in_world: vec![
                Point3::new(0.0, 0.0, 0.0),
                Point3::new(3.0, 0.0, 0.0),
                Point3::new(3.0, 3.0, 0.0),
                Point3::new(0.0, 3.0, 0.0),
            ],
            area_m2: 9.0,
        });
        let kitchen = g.insert_room(kitchen);
        let lounge = g.insert_room(RoomNode::new("living room"));
        let tv = object(&mut g, "tv", [1.0, 1.0, 0.5], [1.5, 1.2, 1.0]);
        let other = object(&mut g, "tv", [6.0, 1.0, 0.5], [6.5, 1.2, 1.0]);
        // The graph places both in the living room; the kitchen's region holds the first.
        g.set_object_room(tv, Some(lounge)).expect("room");
        g.set_object_room(other, Some(lounge)).expect("room");
        let p = parse("the tv in the kitchen", &["kitchen".into(), "living room".into()]);
        let s = Scene::new(&g, &p);
        assert!(s.verdicts(tv)[0].check.met);
        let v = s.verdicts(other).remove(0);
        assert!(!v.check.met && v.check.detail == "in the living room", "{v:?}");
        assert_eq!(s.areas.object_room(&g, tv), Some(kitchen));
        let p = parse("the tv in the garage", &[]);
        let v = Scene::new(&g, &p).verdicts(tv).remove(0);
        assert!(!v.check.met && v.check.detail == "the graph has no garage", "{v:?}");
        let p = parse("the tv, not the one in the kitchen", &[]);
        let s = Scene::new(&g, &p);
        assert!(!s.verdicts(tv)[0].check.met && s.verdicts(other)[0].check.met);
    }
}
