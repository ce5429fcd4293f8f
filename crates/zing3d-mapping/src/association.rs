//! Association: is a lifted chunk object (or, when healing, a graph object) the same physical object as
//! a graph object near it? Every candidate gets an [`Evidence`] record, and the rules below decide, in
//! order; the first that applies gives the verdict, which the record names (for `--explain`).
//!
//! 1. **Never merge what one chunk showed side by side**: objects boxed in one frame of one chunk stay
//!    apart. (Two ids of one chunk that never share a frame may be one object the VLM failed to
//!    associate across the chunk's views; the rules below judge them.)
//! 2. **Unrelated labels** (similarity below `min_label`) stay apart.
//! 3. **Overlap**: the clouds or boxes overlap enough for how similar the labels are (same kind: 0.3;
//!    related: 0.55; any: 0.75 of the points).
//! 4. **Adjacent part, seen so**: same kind of large object (`adjacent_min_size_m`), boxes within
//!    `relative_gap` of the smaller object's size, and the new object's views, where they see the
//!    candidate's points, see them inside the new object's boxes (a large object seen from one end,
//!    then the other). A part of any size stacked above or below a like object, within its footprint
//!    and touching it, seen so, is one too ([`Rule::StackedPart`]: a lamp's shade seen alone).
//! 5. **Within uncertainty**: same kind, centroids within a tolerance that grows with both objects'
//!    position uncertainty (few views, far views, border-cut views; [`ObjectUncertainty`]) and stays
//!    within one object size, unless the views see the candidate outside the new object's boxes.
//!
//! A new object that rule 1 keeps apart from a candidate of its kind, yet whose cloud touches the
//! candidate's with centroids within half a size (or the smaller one's centroid inside the larger one's
//! box), lies on the candidate's surface: the frame showed two
//! objects, so the new one was grounded on the other (an occluded chair whose box holds the back of the
//! chair in front). It is dropped with a warning rather than kept as a second node on one surface.
//!
//! Rules 4 and 5 are off where several objects of that kind stand close together (chairs around a
//! table): there only overlap can merge. Among accepted candidates the highest score wins (overlap plus
//! label similarity plus a little description similarity).

use std::collections::BTreeMap;

use serde::{Deserialize, Serialize};
use zing3d_geometry::nalgebra::Vector3;
use zing3d_geometry::{GravityBox, KdTree, PointCloud};
use zing3d_graph::{ObjectId, ObjectNode, SceneGraph};

use crate::config::AssociationConfig;
use crate::multiview::ObjectViews;
use zing3d_vocab::{LabelSimilarity, description_similarity};

/// Label similarity is multiplied by this when two objects' informative categories differ ("chair" as
/// furniture against "chair" as decor): a clash is evidence against, not a veto, since VLMs assign
/// categories less reliably than labels.
pub const CATEGORY_CLASH_FACTOR: f64 = 0.7;
/// The category the VLM gives when none fits (zing3d_scene2d::CATEGORIES' catch-all): it says
/// nothing about what an object is, so it never clashes.
pub(crate) const UNINFORMATIVE_CATEGORY: &str = "other";
/// Labels compared per object: the top voted ones (a node seen often carries the synonyms each chunk
/// gave it; beyond the third they are rare misnamings).
pub const TOP_LABELS: usize = 3;
/// Descriptions compared per object: the most recent ones (each chunk adds one).
pub const RECENT_DESCRIPTIONS: usize = 3;
/// Box overlap counts this much of point overlap: two boxes can intersect where the surfaces do not
/// (a chair tucked under a table), so the boxes alone are a little weaker evidence than the points.
pub const BOX_OVERLAP_WEIGHT: f64 = 0.9;
/// The larger object's box is grown by this many voxels before asking whether the smaller one's
/// centroid lies inside it (a sliver on its surface sits at the box's faces).
pub const WITHIN_BOX_MARGIN_VOXELS: f64 = 2.0;
/// Weight of description similarity in the ranking score: weak evidence, enough to break ties.
pub const DESCRIPTION_WEIGHT: f64 = 0.1;
/// The ranking score loses this much per object size of centroid distance ...
pub const DISTANCE_PENALTY: f64 = 0.1;
/// ... counted up to this many sizes (beyond that the overlap rules have already spoken).
pub const DISTANCE_PENALTY_MAX_SIZES: f64 = 3.0;
/// At most this many of a candidate's points are projected into the new object's views for the
/// seen-inside share: enough for a share to two decimals, cheap beside the overlap test.
pub const SEEN_INSIDE_SAMPLES: usize = 200;

/// How uncertain an object's position is, from the views that placed it.
#[derive(Debug, Clone, Copy, Default, PartialEq, Serialize, Deserialize)]
pub struct ObjectUncertainty {
    /// Sum over chunk observations of `1 / sigma^2`, 1/m^2 (inverse-variance combination).
    pub inv_var_sum: f64,
}

impl ObjectUncertainty {
    /// The uncertainty of one chunk's observation,
    /// `sigma = (base + k * depth^2) * (1 + border share) * (1 + 1 / views)`: depth noise of structured-light and stereo sensors grows with the square of
    /// depth; a border-cut box holds only part of the object; one view cannot average anything out.
    pub fn of_observation(
        cfg: &AssociationConfig,
        mean_depth_m: f64,
        views: usize,
        border_share: f64,
    ) -> Self {
        let sigma = (cfg.sigma_base_m + cfg.sigma_depth_sq * mean_depth_m * mean_depth_m)
            * (1.0 + border_share.clamp(0.0, 1.0))
            * (1.0 + 1.0 / views.max(1) as f64);
        Self { inv_var_sum: 1.0 / (sigma * sigma) }
    }

    /// Adds another observation's evidence.
    pub fn add(&mut self, other: &ObjectUncertainty) {
        self.inv_var_sum += other.inv_var_sum;
    }

    /// Position standard deviation, metres; `default_m` when there is no evidence.
    pub fn sigma_m(&self, default_m: f64) -> f64 {
        if self.inv_var_sum > 0.0 { 1.0 / self.inv_var_sum.sqrt() } else { default_m }
    }
}

/// The evidence about one candidate, and the verdict.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
#[serde(from = "compat::EvidenceRecord")]
pub struct Evidence {
    /// The graph object considered.
    pub candidate: u32,
    /// Its label.
    pub candidate_label: String,
    /// Label similarity (best over both objects' top labels, lowered for clashing categories).
    pub label: f64,
    /// Description similarity (content words).
    pub description: f64,
    /// Share of points near the other cloud (the larger of the two directions).
    pub point_overlap: f64,
    /// Box intersection over the smaller box.
    pub box_overlap: f64,
    /// Gap between the boxes, metres (0 when they touch or overlap).
    pub gap_m: f64,
    /// Distance between the centroids, metres.
    pub centroid_distance_m: f64,
    /// The smaller object's size (largest box side), metres.
    pub size_m: f64,
    /// The centroid tolerance from both objects' uncertainty, metres.
    pub tolerance_m: f64,
    /// Other objects of this kind close by.
    pub crowded: bool,
    /// Where the new object's views see the candidate's points: the share inside its boxes.
    pub seen_inside: Option<f64>,
    /// Same room, where both have one.
    pub same_room: Option<bool>,
    /// Geometric overlap as the rules read it: the point overlap, or the box overlap a little
    /// discounted ([`BOX_OVERLAP_WEIGHT`]), whichever is larger.
    pub overlap: f64,
    /// The rule that decided (the first of the ladder that applies).
    pub rule: Rule,
    /// Ranking score among accepted candidates.
    pub score: f64,
}

impl Evidence {
    /// Whether this candidate was accepted.
    pub fn accepted(&self) -> bool {
        self.rule.accepts()
    }

    /// The verdict in words, rendered from [`Evidence::rule`] and the evidence.
    pub fn verdict(&self) -> String {
        let seen = self.seen_inside.unwrap_or(0.0);
        match self.rule {
            Rule::SameSurface => {
                "one frame showed both, yet they lie on one surface: the new one is mis-grounded".into()
            }
            Rule::ShownTogether => "one frame showed both".into(),
            Rule::SecondId => format!(
                "its chunk listed this one too, seen inside the boxes ({seen:.2}), yet the points lie {:.2} m \
                 beyond it: a second id, mis-grounded",
                self.gap_m
            ),
            Rule::LabelsUnrelated => format!("labels unrelated ({:.2})", self.label),
            Rule::SameKindOverlap => format!("overlap {:.2} with the same kind of label", self.overlap),
            Rule::RelatedLabelOverlap => format!("overlap {:.2} with a related label", self.overlap),
            Rule::PointOverlapAlone => format!("point overlap {:.2} alone", self.point_overlap),
            Rule::OnItsSurface => format!(
                "point overlap {:.2}, yet seen outside the boxes ({seen:.2}): on its surface, not a view of it",
                self.point_overlap
            ),
            Rule::OutvotedLabel => format!(
                "outvoted label: one chunk named this surface otherwise, {} chunks agree (point overlap {:.2})",
                OUTVOTING_CHUNKS, self.point_overlap
            ),
            Rule::RelatedLabelTooLittleOverlap => {
                format!("related label ({:.2}) without enough overlap ({:.2})", self.label, self.overlap)
            }
            Rule::Crowded => "several of this kind close together: overlap needed".into(),
            Rule::AdjacentPart => {
                format!("adjacent part ({:.2} m gap), seen inside the boxes ({seen:.2})", self.gap_m)
            }
            Rule::StackedPart => {
                format!(
                    "a part above or below it ({:.2} m gap), seen inside the boxes ({seen:.2})",
                    self.gap_m
                )
            }
            Rule::WithinTolerance => format!(
                "centroids {:.2} m apart, within the tolerance {:.2} m",
                self.centroid_distance_m, self.tolerance_m
            ),
            Rule::HeldWhole => {
                format!("one box held both, touching ({:.2} m gap), never listed together", self.gap_m)
            }
            Rule::SeenOutside => format!("seen outside the boxes ({seen:.2})"),
            Rule::TooFar => format!(
                "too far: overlap {:.2}, gap {:.2} m, centroids {:.2} m (tolerance {:.2} m)",
                self.overlap, self.gap_m, self.centroid_distance_m, self.tolerance_m
            ),
        }
    }
}

/// Reading records written before the rule was a value (`accepted`, `verdict` in words and
/// `same_surface` instead of `rule`), as `--explain` checkpoints of earlier runs hold them.
mod compat;

/// The rung of the association ladder that decided a pair, in the order [`decide`] tries them (see
/// the module docs).
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Rule {
    /// Rule 1, and the pair lies on one surface: the new object is mis-grounded (refused; the chunk
    /// drops it when [`AssociationConfig::drop_same_surface`] is on).
    SameSurface,
    /// Rule 1: one frame of one chunk showed both (refused).
    ShownTogether,
    /// A second id of the candidate: the new object's chunk listed the candidate too (in other
    /// frames), the labels are of one kind and the new views see the candidate inside their boxes,
    /// yet the new object's points lie beyond it, apart: grounded on what stands behind it (refused;
    /// the chunk drops it when [`AssociationConfig::drop_same_surface`] is on).
    SecondId,
    /// Rule 2: labels unrelated (refused).
    LabelsUnrelated,
    /// Rule 3: enough overlap with the same kind of label (accepted).
    SameKindOverlap,
    /// Rule 3: more overlap with a related label (accepted).
    RelatedLabelOverlap,
    /// Rule 3: most points overlap, whatever the label (accepted; before rule 2 with
    /// [`AssociationConfig::overlap_over_labels`]).
    PointOverlapAlone,
    /// Rule 3's point overlap without a label of the same kind, but the new object's views see the
    /// candidate mostly outside its boxes: the new object lies on the candidate's surface (a remote
    /// or a mug on a table), it is not a view of it (refused).
    OnItsSurface,
    /// Rule 2's exception: labels unrelated, but an object one chunk saw, most of whose points lie on
    /// an object of its size, category and place that at least [`OUTVOTING_CHUNKS`] chunks saw: the
    /// one chunk's label is the VLM's confusion, outvoted (accepted; its label becomes a minority
    /// vote).
    OutvotedLabel,
    /// Rule 3 failed for a label that is only related: rules 4 and 5 need the same kind (refused).
    RelatedLabelTooLittleOverlap,
    /// Several objects of the kind stand close together: only overlap can merge (refused).
    Crowded,
    /// Rule 4: an adjacent part of a large object, seen inside the new object's boxes (accepted).
    AdjacentPart,
    /// Rule 4 for a part above or below a like object, within its footprint, that the new object's
    /// views see inside its boxes, whatever its size: a floor lamp's shade that one chunk saw alone
    /// (accepted; two like objects side by side are not stacked, and a box on a box is boxed apart).
    StackedPart,
    /// Rule 5: centroids within the uncertainty tolerance (accepted).
    WithinTolerance,
    /// Healing: one chunk object was accepted by both, two touching objects of a like label that no
    /// chunk listed together: one box held both parts of one object (accepted;
    /// [`AssociationConfig::join_held_whole`]).
    HeldWhole,
    /// The new object's views see the candidate outside its boxes (refused).
    SeenOutside,
    /// No rule joins them (refused).
    #[default]
    TooFar,
}

impl Rule {
    /// Whether the rule says the new object is mis-grounded (dropped, when the chunk drops those).
    pub fn mis_grounds(self) -> bool {
        self.mis_grounding().is_some()
    }

    /// How the new object is mis-grounded, in the words of a chunk's warning, if the rule says so.
    pub fn mis_grounding(self) -> Option<&'static str> {
        match self {
            Rule::SameSurface => {
                Some("grounded on the surface of an object the same frame showed apart (occluded behind it?)")
            }
            Rule::SecondId => Some("a second id of a like object its chunk listed, grounded beyond it"),
            _ => None,
        }
    }

    /// Whether the rule merges the pair.
    pub fn accepts(self) -> bool {
        matches!(
            self,
            Rule::SameKindOverlap
                | Rule::RelatedLabelOverlap
                | Rule::PointOverlapAlone
                | Rule::OutvotedLabel
                | Rule::AdjacentPart
                | Rule::StackedPart
                | Rule::WithinTolerance
                | Rule::HeldWhole
        )
    }
}

/// Everything [`decide`] needs besides the two objects.
pub(crate) struct Context<'a> {
    /// Thresholds.
    pub config: &'a AssociationConfig,
    /// Voxel size of the graph's clouds, metres.
    pub voxel_m: f32,
    /// Added to the overlap thresholds (the healing pass is stricter).
    pub extra_overlap: f64,
    /// Whether rule 4 may fire (the new object's views are at hand).
    pub adjacency: bool,
    /// [`AssociationConfig::overlap_over_labels`], resolved for the grounding.
    pub overlap_over_labels: bool,
}

/// The label similarity of two objects: the best over their [`TOP_LABELS`] voted labels, lowered by
/// [`CATEGORY_CLASH_FACTOR`] when their (informative) categories differ.
pub(crate) fn label_similarity(sim: &dyn LabelSimilarity, a: &ObjectNode, b: &ObjectNode) -> f64 {
    let top = |n: &ObjectNode| {
        let mut v: Vec<(&str, u32)> = n.label_votes().iter().collect();
        v.sort_by(|x, y| y.1.cmp(&x.1).then(x.0.cmp(y.0)));
        v.into_iter().take(TOP_LABELS).map(|(l, _)| l.to_string()).collect::<Vec<_>>()
    };
    let (la, lb) = (top(a), top(b));
    let mut best = sim.similarity(a.label(), b.label());
    for x in &la {
        for y in &lb {
            best = best.max(sim.similarity(x, y));
        }
    }
    if categories_clash(a, b) {
        best *= CATEGORY_CLASH_FACTOR;
    }
    best
}

/// Chunks that outvote one chunk's label for a surface ([`Rule::OutvotedLabel`]).
pub const OUTVOTING_CHUNKS: usize = 3;
/// Share of the one-chunk object's points on the other for [`Rule::OutvotedLabel`] (the healing
/// pass adds nothing to it: the chunks' agreement is the stricter evidence).
const OUTVOTED_OVERLAP: f64 = 0.6;

/// Whether the two are one surface named two ways, one name outvoted: one was seen by one chunk and
/// the other by at least [`OUTVOTING_CHUNKS`], their categories are one (both informative and equal),
/// their sizes (largest box sides) within [`OUTVOTED_SIZE_RATIO`] and their centroids within
/// [`OUTVOTED_CENTROID_SIZES`] of the larger size. A chair before a counter, or a box beside a bin,
/// is another object, not another name.
fn outvoted(a: &ObjectNode, b: &ObjectNode) -> bool {
    let (ca, cb) = (a.num_chunks(), b.num_chunks());
    let (sa, sb) = (object_size(a), object_size(b));
    let larger = sa.max(sb);
    informative_category(&a.category)
        && a.category == b.category
        && ((ca == 1 && cb >= OUTVOTING_CHUNKS) || (cb == 1 && ca >= OUTVOTING_CHUNKS))
        && larger <= OUTVOTED_SIZE_RATIO * sa.min(sb)
        && (a.centroid() - b.centroid()).norm() <= OUTVOTED_CENTROID_SIZES * larger
}

/// [`Rule::OutvotedLabel`]: the two sizes differ by at most this factor ...
const OUTVOTED_SIZE_RATIO: f64 = 1.5;
/// ... and the centroids by at most this share of the larger size.
const OUTVOTED_CENTROID_SIZES: f64 = 0.3;

/// Whether a category says something (not empty, not [`UNINFORMATIVE_CATEGORY`]).
pub(crate) fn informative_category(c: &str) -> bool {
    !c.is_empty() && c != UNINFORMATIVE_CATEGORY
}

/// Whether both categories say something and differ.
pub(crate) fn categories_clash(a: &ObjectNode, b: &ObjectNode) -> bool {
    informative_category(&a.category) && informative_category(&b.category) && a.category != b.category
}

/// A footprint share of [`stacked`]: at least this much of the smaller box's footprint lies in the
/// larger's ...
const STACKED_FOOTPRINT_SHARE: f64 = 0.8;
/// ... and it stands out of the larger box, up or down, by at least this share of its height.
const STACKED_OUT_SHARE: f64 = 0.5;

/// Whether upright box `small` sits on top of or under upright box `large` (a part above or below
/// it): most of its footprint within the larger's (grown by two voxels), and at least half its
/// height out of the larger's height range. Beside it is not stacked.
pub(crate) fn stacked(small: &GravityBox, large: &GravityBox, voxel_m: f64) -> bool {
    let grown = GravityBox {
        half_extents: large.half_extents + Vector3::new(2.0 * voxel_m, 2.0 * voxel_m, 0.0),
        ..*large
    };
    let (hx, hy) = (small.half_extents.x.max(voxel_m / 2.0), small.half_extents.y.max(voxel_m / 2.0));
    let footprint = small.footprint_overlap_area(&grown) / (4.0 * hx * hy);
    let ((s0, s1), (l0, l1)) = (small.vertical_interval(), large.vertical_interval());
    let height = (s1 - s0).max(voxel_m);
    let out = (l0 - s0).max(0.0) + (s1 - l1).max(0.0);
    footprint >= STACKED_FOOTPRINT_SHARE && out.min(height) >= STACKED_OUT_SHARE * height
}

/// Size of an object: its box's largest side, metres.
pub(crate) fn object_size(n: &ObjectNode) -> f64 {
    let e = n.bbox().extent();
    e.x.max(e.y).max(e.z)
}

/// What the caller measured of a pair before judging it (the cheap vetoes first: the expensive
/// evidence is only gathered for plausible candidates).
#[derive(Debug, Clone, Copy, PartialEq)]
pub(crate) struct Measured {
    /// [`label_similarity`] of the two.
    pub label: f64,
    /// [`shown_side_by_side`] of the two.
    pub shown_together: bool,
    /// The new object's chunk listed the candidate too (in other frames).
    pub same_chunk: bool,
    /// (point overlap, box overlap).
    pub overlap: (f64, f64),
    /// Where the new object's views see the candidate's points: the share inside its boxes.
    pub seen_inside: Option<f64>,
    /// Other objects of this kind stand close to the candidate.
    pub crowded: bool,
}

/// Judges one candidate on what was measured of the pair.
pub(crate) fn decide(
    ctx: &Context<'_>,
    node: &ObjectNode,
    node_sigma_m: f64,
    cand_id: ObjectId,
    cand: &ObjectNode,
    cand_sigma_m: f64,
    m: Measured,
) -> Evidence {
    let Measured { label, shown_together: shared_chunk, same_chunk, overlap, seen_inside, crowded } = m;
    let cfg = ctx.config;
    let size_m = object_size(node).min(object_size(cand)).max(f64::from(ctx.voxel_m));
    let centroid_distance_m = (node.centroid() - cand.centroid()).norm();
    let tolerance_m = (cfg.tolerance_sigmas * node_sigma_m.hypot(cand_sigma_m))
        .min(cfg.max_tolerance_m)
        .min(cfg.tolerance_max_sizes * size_m);
    let mut e = Evidence {
        candidate: cand_id.0,
        candidate_label: cand.label().to_string(),
        label,
        description: best_description_similarity(node, cand),
        point_overlap: overlap.0,
        box_overlap: overlap.1,
        gap_m: node.bbox().distance_to_box(cand.bbox()),
        centroid_distance_m,
        size_m,
        tolerance_m,
        crowded,
        seen_inside,
        same_room: match (node.room(), cand.room()) {
            (Some(a), Some(b)) => Some(a == b),
            _ => None,
        },
        ..Default::default()
    };
    let x = ctx.extra_overlap;
    e.overlap = e.point_overlap.max(BOX_OVERLAP_WEIGHT * e.box_overlap);
    let geom = e.overlap;
    let seen_apart = seen_inside.is_some_and(|s| s < cfg.seen_inside_min);
    let touching = e.gap_m <= f64::from(ctx.voxel_m) * f64::from(cfg.overlap_radius_voxels);
    // The smaller one's centroid inside the larger one's box: a sliver of its surface.
    let (small, large) = if object_size(node) <= object_size(cand) { (node, cand) } else { (cand, node) };
    let within =
        large.bbox().inflated(WITHIN_BOX_MARGIN_VOXELS * f64::from(ctx.voxel_m)).contains(&small.centroid());
    let same_surface = shared_chunk
        && e.label >= cfg.strong_label
        && touching
        && (within || centroid_distance_m <= cfg.same_surface_sizes * size_m);
    e.rule = if same_surface {
        Rule::SameSurface
    } else if shared_chunk {
        Rule::ShownTogether
    } else if ctx.overlap_over_labels
        && e.point_overlap >= cfg.point_overlap_alone + x
        && e.label < cfg.strong_label
        && seen_apart
    {
        Rule::OnItsSurface
    } else if ctx.overlap_over_labels && e.point_overlap >= cfg.point_overlap_alone + x {
        Rule::PointOverlapAlone
    } else if e.label < cfg.min_label {
        if ctx.overlap_over_labels && e.point_overlap >= OUTVOTED_OVERLAP && outvoted(node, cand) {
            Rule::OutvotedLabel
        } else {
            Rule::LabelsUnrelated
        }
    } else if e.label >= cfg.strong_label && geom >= cfg.strong_label_overlap + x {
        Rule::SameKindOverlap
    } else if e.label >= cfg.weak_label && geom >= cfg.weak_label_overlap + x {
        Rule::RelatedLabelOverlap
    } else if e.point_overlap >= cfg.point_overlap_alone + x {
        Rule::PointOverlapAlone
    } else if e.label < cfg.strong_label {
        Rule::RelatedLabelTooLittleOverlap
    } else if cfg.proximity
        && ctx.adjacency
        && touching
        && seen_inside.is_some_and(|s| s >= cfg.seen_inside_min)
        && small
            .gravity_box()
            .zip(large.gravity_box())
            .is_some_and(|(s, l)| stacked(s, l, f64::from(ctx.voxel_m)))
    {
        Rule::StackedPart
    } else if crowded && (cfg.proximity || cfg.uncertainty_tolerance) {
        Rule::Crowded
    } else if cfg.proximity
        && ctx.adjacency
        && size_m >= cfg.adjacent_min_size_m
        && e.gap_m <= cfg.relative_gap * size_m
        && seen_inside.is_some_and(|s| s >= cfg.seen_inside_min)
    {
        Rule::AdjacentPart
    } else if cfg.uncertainty_tolerance && centroid_distance_m <= tolerance_m && !seen_apart {
        Rule::WithinTolerance
    } else if same_chunk
        && e.label >= cfg.strong_label
        && !touching
        && seen_inside.is_some_and(|s| s >= cfg.seen_inside_min)
    {
        Rule::SecondId
    } else if seen_apart {
        Rule::SeenOutside
    } else {
        Rule::TooFar
    };
    e.score = geom + e.label + DESCRIPTION_WEIGHT * e.description
        - DISTANCE_PENALTY * (centroid_distance_m / size_m).min(DISTANCE_PENALTY_MAX_SIZES);
    e
}

/// Whether one frame of one chunk boxed both objects (the VLM told them apart there); with
/// `whole_chunk`, whether any chunk listed both.
pub(crate) fn shown_side_by_side(a: &ObjectNode, b: &ObjectNode, whole_chunk: bool) -> bool {
    let shared: Vec<u32> =
        a.sources.iter().filter(|s| b.sources.iter().any(|t| t.chunk == s.chunk)).map(|s| s.chunk).collect();
    if shared.is_empty() {
        return false;
    }
    if whole_chunk {
        return true;
    }
    a.observations.iter().any(|x| {
        shared.contains(&x.chunk)
            && b.observations.iter().any(|y| y.chunk == x.chunk && y.frame_index == x.frame_index)
    })
}

fn best_description_similarity(a: &ObjectNode, b: &ObjectNode) -> f64 {
    let mut best = 0.0f64;
    for x in a.descriptions.iter().rev().take(RECENT_DESCRIPTIONS) {
        for y in b.descriptions.iter().rev().take(RECENT_DESCRIPTIONS) {
            best = best.max(description_similarity(x, y));
        }
    }
    best
}

/// The association step over the graph: finds, for an object, the graph object it is (if any), with
/// the evidence on every candidate near it.
pub(crate) struct Associator<'a> {
    /// The graph searched.
    pub graph: &'a SceneGraph,
    /// Thresholds.
    pub config: &'a AssociationConfig,
    /// Label similarity.
    pub similarity: &'a dyn LabelSimilarity,
    /// Position uncertainty of the graph's objects.
    pub uncertainty: &'a BTreeMap<ObjectId, ObjectUncertainty>,
    /// [`AssociationConfig::overlap_over_labels`], resolved for the grounding.
    pub overlap_over_labels: bool,
}

impl Associator<'_> {
    /// Position standard deviation of a graph object, metres.
    pub(crate) fn sigma_of(&self, id: ObjectId) -> f64 {
        let d = self.config.sigma_default_m;
        self.uncertainty.get(&id).map_or(d, |u| u.sigma_m(d))
    }

    /// The best graph object that `node` is the same physical object as, if any, and the evidence on
    /// every candidate. `views` are the node's chunk views where it is new (not when healing); `extra`
    /// raises the overlap thresholds.
    pub(crate) fn find_match(
        &self,
        node: &ObjectNode,
        node_sigma_m: f64,
        views: Option<&ObjectViews<'_>>,
        extra: f64,
    ) -> (Option<ObjectId>, Vec<Evidence>) {
        let cfg = self.config;
        let voxel_m = self.graph.config().voxel_size_m;
        let ctx = Context {
            config: cfg,
            voxel_m,
            extra_overlap: extra,
            adjacency: views.is_some(),
            overlap_over_labels: self.overlap_over_labels,
        };
        let margin = if cfg.uncertainty_tolerance || cfg.proximity {
            cfg.search_margin_m.max(cfg.max_tolerance_m)
        } else {
            cfg.search_margin_m
        };
        let mut out = Vec::new();
        let mut best: Option<(f64, ObjectId)> = None;
        for cand in self.graph.objects_near(node.bbox(), margin) {
            let Some(other) = self.graph.object(cand) else { continue };
            if std::ptr::eq(other, node) {
                continue;
            }
            // Cheap vetoes first: the expensive evidence is only gathered for plausible candidates.
            let shared = shown_side_by_side(node, other, cfg.whole_chunk_veto);
            let label = label_similarity(self.similarity, node, other);
            let near = node.bbox().distance_to_box(other.bbox()) <= cfg.search_margin_m;
            let overlap = if !shared && (label >= cfg.min_label || self.overlap_over_labels) && near {
                overlap(node, other, cfg, voxel_m)
            } else {
                (0.0, 0.0)
            };
            let strong = !shared && label >= cfg.strong_label;
            // Where the points alone would merge, the boxes tell a view of it from a thing on it.
            let by_points =
                !shared && self.overlap_over_labels && overlap.0 >= cfg.point_overlap_alone + extra;
            let seen_inside = match views {
                Some(v) if strong || by_points => seen_inside_share(v, other, cfg.seen_inside_points),
                _ => None,
            };
            let crowded = strong && self.crowded(node, cand, other, node_sigma_m);
            let same_chunk = !shared && shown_side_by_side(node, other, true);
            let measured =
                Measured { label, shown_together: shared, same_chunk, overlap, seen_inside, crowded };
            let e = decide(&ctx, node, node_sigma_m, cand, other, self.sigma_of(cand), measured);
            if e.accepted() && best.is_none_or(|(s, _)| e.score > s) {
                best = Some((e.score, cand));
            }
            out.push(e);
        }
        (best.map(|(_, id)| id), out)
    }

    /// Whether other objects of `node`'s kind stand close to the candidate (besides it and `node`).
    fn crowded(&self, node: &ObjectNode, cand_id: ObjectId, cand: &ObjectNode, node_sigma_m: f64) -> bool {
        let cfg = self.config;
        let tol =
            (cfg.tolerance_sigmas * node_sigma_m.hypot(self.sigma_of(cand_id))).min(cfg.max_tolerance_m);
        let radius = cfg.crowd_radius_factor * object_size(cand).max(tol);
        self.graph.objects_near(cand.bbox(), radius).into_iter().any(|id| {
            id != cand_id
                && self.graph.object(id).is_some_and(|o| {
                    !std::ptr::eq(o, node)
                        && (o.centroid() - cand.centroid()).norm() <= radius + object_size(o) / 2.0
                        && label_similarity(self.similarity, node, o) >= cfg.strong_label
                })
        })
    }
}

/// Geometric overlap of two objects: (share of points near the other cloud, taking the larger of the two
/// directions; intersection volume of the boxes over the smaller box's volume).
fn overlap(a: &ObjectNode, b: &ObjectNode, cfg: &AssociationConfig, voxel_m: f32) -> (f64, f64) {
    let boxes = {
        // Each point stands for a voxel: grow the boxes by half a voxel so that a surface seen flat (the
        // back of a sofa) still has a volume.
        let half = f64::from(voxel_m) / 2.0; // half a voxel on each side
        let (ba, bb) = (a.bbox().inflated(half), b.bbox().inflated(half));
        let inter = ba.intersection_volume(&bb);
        let small = ba.volume().min(bb.volume());
        if small > 0.0 { (inter / small).clamp(0.0, 1.0) } else { 0.0 }
    };
    let radius = cfg.overlap_radius_voxels * voxel_m;
    let share = |from: &PointCloud, to: &PointCloud| -> f64 {
        if from.is_empty() || to.is_empty() {
            return 0.0;
        }
        let tree = KdTree::new(&to.points);
        let step = (from.len() / cfg.overlap_samples).max(1);
        let (mut hit, mut n) = (0usize, 0usize);
        for p in from.points.iter().step_by(step) {
            n += 1;
            if tree.nearest_one(p).is_some_and(|nb| nb.distance_sq <= radius * radius) {
                hit += 1;
            }
        }
        hit as f64 / n.max(1) as f64
    };
    let points = share(a.cloud(), b.cloud()).max(share(b.cloud(), a.cloud()));
    (points, boxes)
}

/// Where the new object's views see a candidate's points (a sample of them): the share seen inside
/// the new object's boxes, when at least `min_points` are seen at all.
fn seen_inside_share(views: &ObjectViews<'_>, cand: &ObjectNode, min_points: usize) -> Option<f64> {
    let pts = &cand.cloud().points;
    let step = (pts.len() / SEEN_INSIDE_SAMPLES).max(1);
    let (mut inside, mut outside) = (0usize, 0usize);
    for p in pts.iter().step_by(step) {
        let v = views.vote(&p.cast::<f64>(), None);
        if v.agree > v.disagree {
            inside += 1;
        } else if v.disagree > v.agree {
            outside += 1;
        }
    }
    let seen = inside + outside;
    (seen >= min_points.max(1)).then(|| inside as f64 / seen as f64)
}

#[cfg(test)]
mod tests;
