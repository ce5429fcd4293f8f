//! Tests of the merge rule.

use super::*;
use zing3d_graph::GraphConfig;

use zing3d_vocab::HeadNounSimilarity;

use crate::test_frame::{node, seen_in, shell};

/// A graph of one object and what association reads beside it.
struct Fixture {
    graph: SceneGraph,
    config: AssociationConfig,
    uncertainty: BTreeMap<ObjectId, ObjectUncertainty>,
}

impl Fixture {
    /// The match for `node` (a new object, no views at hand) and the evidence.
    fn find_match(&self, node: &ObjectNode, sigma_m: f64) -> (Option<ObjectId>, Vec<Evidence>) {
        let a = Associator {
            graph: &self.graph,
            config: &self.config,
            similarity: &HeadNounSimilarity,
            uncertainty: &self.uncertainty,
            overlap_over_labels: self.config.overlap_over_labels.unwrap_or(false),
        };
        a.find_match(node, sigma_m, None, 0.0)
    }
}

/// A kind and its general kind ("office chair", "chair") must count as the same kind: the
/// vocabulary's hypernym similarity stays at or above the "same kind" threshold.
#[test]
fn hypernym_similarity_stays_above_the_same_kind_threshold() {
    let strong = AssociationConfig::default().strong_label;
    assert!(zing3d_vocab::labels::HYPERNYM >= strong);
    for &(kind, general) in zing3d_vocab::labels::HYPERNYMS {
        let s = HeadNounSimilarity.similarity(kind, general);
        assert!(s >= strong, "{kind} / {general}: {s} < {strong}");
    }
}

fn mapper_with(existing: ObjectNode) -> Fixture {
    let mut graph = SceneGraph::new(GraphConfig::default()).unwrap();
    graph.insert_object(existing);
    Fixture { graph, config: AssociationConfig::default(), uncertainty: BTreeMap::new() }
}

#[test]
fn two_chairs_side_by_side_stay_two() {
    // Two 0.5 m chairs, 5 cm apart: same label, touching neighbourhoods, no shared volume.
    let all = [true; 5];
    let m = mapper_with(node("wooden chair", shell([0.0, 0.0, 0.0], [0.5, 0.5, 0.9], all), 0));
    let other = node("wooden chair", shell([0.55, 0.0, 0.0], [1.05, 0.5, 0.9], all), 1);
    assert_eq!(m.find_match(&other, 0.04).0, None);
    // The same chair seen again (shifted 1 cm by pose noise) is found.
    let again = node("chair", shell([0.01, 0.0, 0.0], [0.51, 0.5, 0.9], all), 1);
    assert_eq!(m.find_match(&again, 0.04).0, Some(ObjectId(0)));
}

#[test]
fn one_surface_named_two_ways_is_one_object_when_overlap_outranks_labels() {
    let all = [true; 5];
    let mut m = mapper_with(node("remote control", shell([0.0, 0.0, 0.45], [0.18, 0.05, 0.47], all), 0));
    let renamed = node("phone", shell([0.0, 0.0, 0.45], [0.18, 0.05, 0.47], all), 1);
    // Unrelated labels refuse by default with box-and-depth clouds ...
    let (found, evidence) = m.find_match(&renamed, 0.04);
    assert_eq!((found, evidence[0].rule), (None, Rule::LabelsUnrelated));
    // ... and merge on full overlap once overlap outranks labels (segment grounding).
    m.config.overlap_over_labels = Some(true);
    let (found, evidence) = m.find_match(&renamed, 0.04);
    assert_eq!((found, evidence[0].rule), (Some(ObjectId(0)), Rule::PointOverlapAlone));
    // A different object beside it stays apart: no overlap.
    let beside = node("phone", shell([0.3, 0.0, 0.45], [0.45, 0.07, 0.46], all), 1);
    assert_eq!(m.find_match(&beside, 0.04).0, None);
}

#[test]
fn a_thing_lying_on_a_surface_is_not_a_view_of_it_whatever_the_overlap() {
    use crate::multiview::{MultiViewConfig, ObjectViews};
    use zing3d_geometry::PinholeIntrinsics;
    use zing3d_scene2d::{ChunkObject, ObjectView, PixelBox};
    // A table top 2 m before the camera (1 x 0.6 m, seen face on), a remote lying on it: every
    // point of the remote lies within a voxel of the table's.
    let k = PinholeIntrinsics::new(120, 90, 100.0, 100.0, 59.5, 44.5).unwrap();
    let depth = (0..90u32)
        .flat_map(|v| (0..120u32).map(move |u| (u, v)))
        .map(|(u, v)| {
            let (x, y) = ((f64::from(u) - 59.5) / 50.0, (f64::from(v) - 44.5) / 50.0);
            if x.abs() <= 0.5 && y.abs() <= 0.3 { 2.0 } else { 4.0 }
        })
        .collect();
    let frames = [crate::test_frame::test_frame(0, depth, k, zing3d_geometry::Pose::identity())];
    let all = [true; 5];
    let mut m = mapper_with(node("table", shell([-0.5, -0.3, 2.0], [0.5, 0.3, 2.0], all), 0));
    m.config.overlap_over_labels = Some(true);
    let (remote, view_of_table) = (
        node("remote control", shell([-0.08, -0.02, 1.99], [0.08, 0.02, 1.99], all), 3),
        node("cabinet", shell([-0.5, -0.3, 2.0], [0.5, 0.3, 2.0], all), 3),
    );
    // The box in the view (pixels), and what association reads of the new object's views.
    let boxed = |b: PixelBox| ChunkObject {
        id: 1,
        label: String::new(),
        description: String::new(),
        category: String::new(),
        room_type: String::new(),
        views: vec![ObjectView { frame: 0, box_2d: [0.0; 4], box_px: b, mask: None }],
    };
    let judge = |n: &ObjectNode, b: PixelBox| {
        let object = boxed(b);
        let views = ObjectViews::new(&object, &frames, MultiViewConfig::default());
        let a = Associator {
            graph: &m.graph,
            config: &m.config,
            similarity: &HeadNounSimilarity,
            uncertainty: &m.uncertainty,
            overlap_over_labels: true,
        };
        let (found, evidence) = a.find_match(n, 0.04, Some(&views), 0.0);
        (found, evidence[0].rule, evidence[0].point_overlap)
    };
    // The remote's box holds a sliver of the table: it lies on the table, it is not a view of it.
    let small = PixelBox { x_min: 54.0, y_min: 42.0, x_max: 65.0, y_max: 47.0 };
    let (found, rule, overlap) = judge(&remote, small);
    assert!(overlap > 0.9, "{overlap}");
    assert_eq!((found, rule), (None, Rule::OnItsSurface));
    // A box holding the whole table is a view of it, named otherwise: merged on the points.
    let whole = PixelBox { x_min: 32.0, y_min: 27.0, x_max: 87.0, y_max: 62.0 };
    assert_eq!(judge(&view_of_table, whole).0, Some(ObjectId(0)));
    assert_eq!(judge(&view_of_table, whole).1, Rule::PointOverlapAlone);
    // Without views (healing) the points alone decide, as before.
    assert_eq!(m.find_match(&remote, 0.04).1[0].rule, Rule::PointOverlapAlone);
}

#[test]
fn a_second_id_of_an_object_its_chunk_listed_grounded_beyond_it_is_mis_grounded() {
    // A TV, and a second id the VLM gave it in other frames of the same chunk, whose box holds
    // the TV but whose points landed on the corner of the room 1.1 m behind.
    let all = [true; 5];
    let tv = node("tv", shell([0.0, 0.0, 0.6], [1.0, 0.1, 1.2], all), 5);
    let corner = node("tv", shell([1.1, 1.0, 0.5], [1.3, 1.2, 1.4], all), 5);
    let cfg = AssociationConfig::default();
    let ctx = Context {
        config: &cfg,
        voxel_m: 0.02,
        extra_overlap: 0.0,
        adjacency: true,
        overlap_over_labels: true,
    };
    let beside = node("tv", shell([1.02, 0.0, 0.6], [1.3, 0.1, 1.2], all), 5);
    let judge_of = |new: &ObjectNode, same_chunk, label, seen_inside| {
        let m = Measured {
            label,
            shown_together: false,
            same_chunk,
            overlap: (0.0, 0.0),
            seen_inside,
            crowded: false,
        };
        decide(&ctx, new, 0.04, ObjectId(0), &tv, 0.04, m).rule
    };
    let judge = |same_chunk, label, seen_inside| judge_of(&corner, same_chunk, label, seen_inside);
    assert_eq!(judge(true, 1.0, Some(0.98)), Rule::SecondId);
    assert!(Rule::SecondId.mis_grounds() && !Rule::SecondId.accepts());
    // Another chunk's like object, another kind, or one the boxes do not hold: plainly too far.
    assert_eq!(judge(false, 1.0, Some(0.98)), Rule::TooFar);
    assert_eq!(judge(true, 0.5, Some(0.98)), Rule::RelatedLabelTooLittleOverlap);
    assert_eq!(judge(true, 1.0, Some(0.2)), Rule::SeenOutside);
    // Touching, it may be a part of it: not this rule.
    assert_ne!(judge_of(&beside, true, 1.0, Some(0.98)), Rule::SecondId);
}

#[test]
fn a_label_one_chunk_gave_a_surface_three_chunks_name_otherwise_is_outvoted() {
    // Three chunks saw a toilet; one chunk called most of it a sink (a confusion of the VLM).
    let all = [true; 5];
    let mut toilet = node("toilet", shell([0.0, 0.0, 0.0], [0.5, 0.7, 0.8], all), 0).with_category("fixture");
    toilet.sources.extend([
        zing3d_graph::ChunkSource { chunk: 3, chunk_object: 1 },
        zing3d_graph::ChunkSource { chunk: 5, chunk_object: 2 },
    ]);
    let mut m = mapper_with(toilet);
    m.config.overlap_over_labels = Some(true);
    let sink = || node("sink", shell([0.0, 0.05, 0.0], [0.5, 0.85, 0.8], all), 7).with_category("fixture");
    let (found, evidence) = m.find_match(&sink(), 0.04);
    assert!(evidence[0].point_overlap < 0.75, "below overlap-alone: {:?}", evidence[0]);
    assert_eq!((found, evidence[0].rule), (Some(ObjectId(0)), Rule::OutvotedLabel));
    // Another category, or a toilet seen by fewer chunks, is not outvoted.
    assert_eq!(m.find_match(&sink().with_category("appliance"), 0.04).0, None);
    let mut few =
        mapper_with(node("toilet", shell([0.0, 0.0, 0.0], [0.5, 0.7, 0.8], all), 0).with_category("fixture"));
    few.config.overlap_over_labels = Some(true);
    assert_eq!(few.find_match(&sink(), 0.04).0, None);
}

#[test]
fn a_lamp_shade_one_chunk_saw_alone_joins_the_lamp_the_next_chunk_boxes_whole() {
    use zing3d_geometry::WorldUp;
    use zing3d_geometry::nalgebra::{self, Point3};
    // A floor lamp's stem and base (0.4 x 0.4 x 1.5 m) and its shade above (0.3 x 0.3 x 0.3 m,
    // 0.4 m between the centroids of the two: beyond the tolerance), touching; the new chunk's
    // views see the shade inside the lamp's boxes.
    let all = [true; 5];
    let shade = node("floor lamp", shell([0.05, 0.05, 1.5], [0.35, 0.35, 1.8], all), 0);
    let lamp = node("lamp", shell([0.0, 0.0, 0.0], [0.4, 0.4, 1.5], all), 1);
    let cfg = AssociationConfig::default();
    let ctx = |adjacency| Context {
        config: &cfg,
        voxel_m: 0.02,
        extra_overlap: 0.0,
        adjacency,
        overlap_over_labels: true,
    };
    let measured = |seen_inside| Measured {
        label: 1.0,
        shown_together: false,
        same_chunk: false,
        overlap: (0.05, 0.0),
        seen_inside,
        crowded: false,
    };
    let judge = |node: &ObjectNode, cand: &ObjectNode, adjacency, seen| {
        decide(&ctx(adjacency), node, 0.02, ObjectId(0), cand, 0.02, measured(seen)).rule
    };
    assert_eq!(judge(&lamp, &shade, true, Some(0.9)), Rule::StackedPart);
    // Not seen inside the new boxes, or no views at hand (healing): no.
    assert_ne!(judge(&lamp, &shade, true, Some(0.3)), Rule::StackedPart);
    assert_ne!(judge(&lamp, &shade, false, Some(0.9)), Rule::StackedPart);
    // A like lamp beside it (touching, seen inside a loose box) is not stacked.
    let beside = node("floor lamp", shell([0.42, 0.0, 0.0], [0.82, 0.4, 1.5], all), 0);
    assert_ne!(judge(&lamp, &beside, true, Some(0.9)), Rule::StackedPart);
    // The geometry alone: above, below, beside, inside.
    let b = |lo: [f64; 3], hi: [f64; 3], up: WorldUp| {
        let (lo, hi) = (Point3::from(lo), Point3::from(hi));
        let g = up.gravity_from_world();
        let (a, c) = (g * lo, g * hi);
        let half = (c - a).abs() / 2.0;
        GravityBox { center: nalgebra::center(&lo, &hi), half_extents: half, yaw_rad: 0.0, up }
    };
    let z = WorldUp::z_up();
    let stem = b([0.0, 0.0, 0.0], [0.4, 0.4, 1.5], z);
    assert!(stacked(&b([0.05, 0.05, 1.5], [0.35, 0.35, 1.8], z), &stem, 0.02));
    assert!(stacked(&b([0.0, 0.0, -0.3], [0.4, 0.4, 0.0], z), &stem, 0.02));
    assert!(!stacked(&b([0.42, 0.0, 0.0], [0.82, 0.4, 1.5], z), &stem, 0.02));
    assert!(!stacked(&b([0.1, 0.1, 0.5], [0.3, 0.3, 0.9], z), &stem, 0.02));
    // y-up worlds: the same shade stands out along y.
    let y = WorldUp::y_up();
    assert!(stacked(
        &b([0.05, 1.5, 0.05], [0.35, 1.8, 0.35], y),
        &b([0.0, 0.0, 0.0], [0.4, 1.5, 0.4], y),
        0.02
    ));
}

#[test]
fn a_sofa_seen_from_two_sides_stays_one() {
    // Front view: the front face and the seat top; back view: the back face. The surfaces barely
    // share points, but the back view's box lies inside the front view's.
    let front =
        node("grey sofa", shell([0.0, 0.0, 0.0], [2.0, 0.9, 0.8], [false, false, true, false, true]), 0);
    let back =
        node("gray couch", shell([0.0, 0.0, 0.0], [2.0, 0.9, 0.8], [false, false, false, true, false]), 1);
    let m = mapper_with(front);
    assert_eq!(m.find_match(&back, 0.04).0, Some(ObjectId(0)));
    // A lamp standing in the sofa's box region is not merged into it.
    let lamp = node("floor lamp", shell([1.8, 0.7, 0.0], [1.95, 0.85, 0.8], [true; 5]), 1);
    assert_eq!(m.find_match(&lamp, 0.04).0, None);
}

#[test]
fn objects_one_frame_showed_side_by_side_are_never_merged() {
    let all = [true; 5];
    let m = mapper_with(seen_in(node("chair", shell([0.0, 0.0, 0.0], [0.5, 0.5, 0.9], all), 3), 30));
    let same_frame = seen_in(node("chair", shell([0.0, 0.0, 0.0], [0.5, 0.5, 0.9], all), 3), 30);
    assert_eq!(m.find_match(&same_frame, 0.04).0, None);
    // Two ids of one chunk that never share a frame: the VLM may have failed to associate its
    // views; the geometry decides.
    let other_frame = seen_in(node("chair", shell([0.0, 0.0, 0.0], [0.5, 0.5, 0.9], all), 3), 35);
    assert_eq!(m.find_match(&other_frame, 0.04).0, Some(ObjectId(0)));
    // The same frame's second chair grounded on the first one's back (a sliver touching it): kept
    // apart, and flagged as lying on its surface, so the chunk drops it.
    let sliver = seen_in(node("chair", shell([0.0, 0.5, 0.5], [0.5, 0.52, 0.9], all), 3), 30);
    let (found, evidence) = m.find_match(&sliver, 0.04);
    assert_eq!(found, None);
    assert_eq!(evidence[0].rule, Rule::SameSurface, "{:?}", evidence[0]);
    // A second chair standing beside the first in that frame is not.
    let beside = seen_in(node("chair", shell([0.55, 0.0, 0.0], [1.05, 0.5, 0.9], all), 3), 30);
    let (found, evidence) = m.find_match(&beside, 0.04);
    assert!(found.is_none() && evidence[0].rule == Rule::ShownTogether, "{:?}", evidence[0]);
}

#[test]
fn uncertainty_heals_a_far_offset_but_not_two_neighbours() {
    let all = [true; 5];
    let cfg = AssociationConfig::default();
    let far = ObjectUncertainty::of_observation(&cfg, 4.0, 2, 0.0);
    // A vase 4 m away, placed 18 cm apart by two chunks: the clouds do not touch.
    let mut m = mapper_with(node("vase", shell([0.0, 0.0, 0.0], [0.12, 0.12, 0.25], all), 0));
    m.uncertainty.insert(ObjectId(0), far);
    let sigma = far.sigma_m(cfg.sigma_default_m);
    let moved = node("white vase", shell([0.18, 0.0, 0.0], [0.3, 0.12, 0.25], all), 1);
    let (found, evidence) = m.find_match(&moved, sigma);
    assert_eq!(found, Some(ObjectId(0)), "{evidence:?}");
    assert_eq!(evidence[0].rule, Rule::WithinTolerance, "{}", evidence[0].verdict());
    // Switched off, the same pair stays apart.
    m.config.uncertainty_tolerance = false;
    assert_eq!(m.find_match(&moved, sigma).0, None);
    // Two mugs 20 cm apart, however uncertain, are two: their centroids are two sizes apart.
    let mut m = mapper_with(node("mug", shell([0.0, 0.0, 0.0], [0.08, 0.08, 0.1], all), 0));
    m.uncertainty.insert(ObjectId(0), far);
    let other = node("mug", shell([0.2, 0.0, 0.0], [0.28, 0.08, 0.1], all), 1);
    let (found, evidence) = m.find_match(&other, sigma);
    assert_eq!(found, None, "{evidence:?}");
}
