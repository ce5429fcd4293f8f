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
//!    then the other).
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

use serde::{Deserialize, Serialize};
use zing3d_graph::{ObjectId, ObjectNode};

use crate::config::AssociationConfig;
use crate::semantics::{LabelSimilarity, description_similarity};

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
    /// Whether this candidate was accepted.
    pub accepted: bool,
    /// The rule that decided, in words.
    pub verdict: String,
    /// Ranking score among accepted candidates.
    pub score: f64,
    /// One frame showed the two apart, yet they were grounded on one surface (same kind, clouds
    /// touching, centroids within half a size): the new one is mis-grounded (occluded behind the other,
    /// its box holding the other's surface).
    #[serde(default, skip_serializing_if = "std::ops::Not::not")]
    pub same_surface: bool,
}

/// Everything [`decide`] needs besides the two objects.
pub struct Context<'a> {
    /// Thresholds.
    pub config: &'a AssociationConfig,
    /// Voxel size of the graph's clouds, metres.
    pub voxel_m: f32,
    /// Added to the overlap thresholds (the healing pass is stricter).
    pub extra_overlap: f64,
    /// Whether rule 4 may fire (the new object's views are at hand).
    pub adjacency: bool,
}

/// The label similarity of two objects: the best over their top-3 voted labels, lowered by 0.7 when
/// their (informative) categories differ.
pub fn label_similarity(sim: &dyn LabelSimilarity, a: &ObjectNode, b: &ObjectNode) -> f64 {
    let top = |n: &ObjectNode| {
        let mut v: Vec<(&str, u32)> = n.label_votes().iter().collect();
        v.sort_by(|x, y| y.1.cmp(&x.1).then(x.0.cmp(y.0)));
        v.into_iter().take(3).map(|(l, _)| l.to_string()).collect::<Vec<_>>()
    };
    let (la, lb) = (top(a), top(b));
    let mut best = sim.similarity(a.label(), b.label());
    for x in &la {
        for y in &lb {
            best = best.max(sim.similarity(x, y));
        }
    }
    let informative = |c: &str| !c.is_empty() && c != "other";
    if informative(&a.category) && informative(&b.category) && a.category != b.category {
        best *= 0.7;
    }
    best
}

/// Size of an object: its box's largest side, metres.
pub fn object_size(n: &ObjectNode) -> f64 {
    let e = n.bbox().extent();
    e.x.max(e.y).max(e.z)
}

/// What the caller measured of a pair before judging it (the cheap vetoes first: the expensive
/// evidence is only gathered for plausible candidates).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Measured {
    /// [`label_similarity`] of the two.
    pub label: f64,
    /// [`shown_side_by_side`] of the two.
    pub shown_together: bool,
    /// (point overlap, box overlap).
    pub overlap: (f64, f64),
    /// Where the new object's views see the candidate's points: the share inside its boxes.
    pub seen_inside: Option<f64>,
    /// Other objects of this kind stand close to the candidate.
    pub crowded: bool,
}

/// Judges one candidate on what was measured of the pair.
pub fn decide(
    ctx: &Context<'_>,
    node: &ObjectNode,
    node_sigma_m: f64,
    cand_id: ObjectId,
    cand: &ObjectNode,
    cand_sigma_m: f64,
    m: Measured,
) -> Evidence {
    let Measured { label, shown_together: shared_chunk, overlap, seen_inside, crowded } = m;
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
    let geom = e.point_overlap.max(0.9 * e.box_overlap);
    let seen_apart = seen_inside.is_some_and(|s| s < cfg.seen_inside_min);
    let touching = e.gap_m <= f64::from(ctx.voxel_m) * f64::from(cfg.overlap_radius_voxels);
    // The smaller one's centroid inside the larger one's box: a sliver of its surface.
    let (small, large) = if object_size(node) <= object_size(cand) { (node, cand) } else { (cand, node) };
    let within = large.bbox().inflated(2.0 * f64::from(ctx.voxel_m)).contains(&small.centroid());
    e.same_surface = shared_chunk
        && e.label >= cfg.strong_label
        && touching
        && (within || centroid_distance_m <= cfg.same_surface_sizes * size_m);
    let verdict: (bool, String) = if e.same_surface {
        (false, "one frame showed both, yet they lie on one surface: the new one is mis-grounded".into())
    } else if shared_chunk {
        (false, "one frame showed both".into())
    } else if e.label < cfg.min_label {
        (false, format!("labels unrelated ({:.2} < {:.2})", e.label, cfg.min_label))
    } else if e.label >= cfg.strong_label && geom >= cfg.strong_label_overlap + x {
        (true, format!("overlap {geom:.2} with the same kind of label"))
    } else if e.label >= cfg.weak_label && geom >= cfg.weak_label_overlap + x {
        (true, format!("overlap {geom:.2} with a related label"))
    } else if e.point_overlap >= cfg.point_overlap_alone + x {
        (true, format!("point overlap {:.2} alone", e.point_overlap))
    } else if e.label < cfg.strong_label {
        (false, format!("related label ({:.2}) without enough overlap ({geom:.2})", e.label))
    } else if crowded && (cfg.proximity || cfg.uncertainty_tolerance) {
        (false, "several of this kind close together: overlap needed".into())
    } else if cfg.proximity
        && ctx.adjacency
        && size_m >= cfg.adjacent_min_size_m
        && e.gap_m <= cfg.relative_gap * size_m
        && seen_inside.is_some_and(|s| s >= cfg.seen_inside_min)
    {
        (
            true,
            format!(
                "adjacent part ({:.2} m gap), seen inside the boxes ({:.2})",
                e.gap_m,
                seen_inside.unwrap_or(0.0)
            ),
        )
    } else if cfg.uncertainty_tolerance && centroid_distance_m <= tolerance_m && !seen_apart {
        (true, format!("centroids {centroid_distance_m:.2} m apart, within the tolerance {tolerance_m:.2} m"))
    } else if seen_apart {
        (false, format!("seen outside the boxes ({:.2})", seen_inside.unwrap_or(0.0)))
    } else {
        (
            false,
            format!(
                "too far: overlap {geom:.2}, gap {:.2} m, centroids {centroid_distance_m:.2} m (tolerance {tolerance_m:.2} m)",
                e.gap_m
            ),
        )
    };
    (e.accepted, e.verdict) = verdict;
    e.score = geom + e.label + 0.1 * e.description - 0.1 * (centroid_distance_m / size_m).min(3.0);
    e
}

/// Whether one frame of one chunk boxed both objects (the VLM told them apart there); with
/// `whole_chunk`, whether any chunk listed both.
pub fn shown_side_by_side(a: &ObjectNode, b: &ObjectNode, whole_chunk: bool) -> bool {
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
    for x in a.descriptions.iter().rev().take(3) {
        for y in b.descriptions.iter().rev().take(3) {
            best = best.max(description_similarity(x, y));
        }
    }
    best
}
