//! The chunk objects' boxes vote on the chunk's segments, and each segment goes to one object.
//!
//! For an object and a segment, each of the object's views that sees the segment (at least
//! [`SegmentConfig::min_visible_samples`] samples on it) scores the share of the segment's samples
//! in that view that lie inside the object's box; the segment's score is the mean over those views.
//! A carpet seen through a chair's slats lies inside the chair's box for a fraction of its samples,
//! the slats for all of theirs. Candidates at or above [`SegmentConfig::min_score`]
//! ([`SegmentConfig::structural_min_score`] for structure) contest the segment: the best score wins,
//! except that candidates within [`SegmentConfig::nesting_margin`] of it go by nesting, the smaller
//! boxes winning (a mug on a table lies inside both boxes in every view; it is the mug's).

use rustc_hash::{FxHashMap, FxHashSet};
use zing3d_geometry::nalgebra::Vector3;
use zing3d_geometry::{Frame, Mask, PixelRect};
use zing3d_scene2d::{ChunkObject, PixelBox};

use super::support::{RISE_M, stood_on};
use super::{ChunkSegments, NO_VOXEL, SegmentConfig};
use crate::grounding::{DepthLayerConfig, Grounding};

/// What the vote made of one chunk object.
#[derive(Debug, Clone, PartialEq)]
pub(crate) enum Claim {
    /// It won these segments whole.
    Whole(Vec<u32>),
    /// It won no segment whole, and takes the part inside its boxes of these segments nobody won.
    Partial(Vec<u32>),
    /// Its boxes hold segments, but other objects won them, or all but crumbs of them
    /// ([`SegmentConfig::outvoted_share`]): mis-grounded, it is another object's surface.
    Outvoted,
    /// Its boxes hold no segment it scores on, or only structure (floor, wall, ceiling): a
    /// hallucination, or an object with no depth.
    Ungrounded,
}

/// One object's score on one segment.
#[derive(Debug, Clone, Copy, PartialEq)]
struct Candidate {
    segment: u32,
    score: f32,
    /// The segment's samples inside the object's boxes, over its views.
    inside: u32,
    /// The same score over the support surface the segment lies on ([`super::Support`]): `score`
    /// for a segment alone.
    support: f32,
}

/// The vote of a chunk: each object's claim.
#[derive(Debug, Clone)]
pub(crate) struct Claims {
    /// Per chunk object, in the chunk's order.
    pub claims: Vec<Claim>,
}

/// The sample cells `[c0, c1] x [r0, r1]` whose sample pixels lie in the box, if any.
fn cells_in_box(b: &PixelBox, stride: u32, cols: u32, rows: u32) -> Option<(u32, u32, u32, u32)> {
    if cols == 0
        || rows == 0
        || !(b.x_min.is_finite() && b.y_min.is_finite() && b.x_max.is_finite() && b.y_max.is_finite())
    {
        return None;
    }
    let s = f64::from(stride);
    let c0 = (b.x_min.max(0.0) / s).ceil();
    let r0 = (b.y_min.max(0.0) / s).ceil();
    let c1 = (b.x_max / s).floor().min(f64::from(cols - 1));
    let r1 = (b.y_max / s).floor().min(f64::from(rows - 1));
    (c0 <= c1 && r0 <= r1).then_some((c0 as u32, c1 as u32, r0 as u32, r1 as u32))
}

/// The object's views inside the chunk: (frame position, box).
fn views_of(object: &ChunkObject, frames: usize) -> impl Iterator<Item = (usize, PixelBox)> + '_ {
    object.views.iter().filter(move |v| v.frame < frames).map(|v| (v.frame, v.box_px))
}

/// The objects' scores on the segments their boxes hold, and the median share of the image their
/// boxes cover (for nesting).
fn scores(segments: &ChunkSegments, object: &ChunkObject, cfg: &SegmentConfig) -> (Vec<Candidate>, f32) {
    let stride = segments.stride;
    let mut inside: Vec<(usize, FxHashMap<u32, u32>)> = Vec::new();
    let mut areas = Vec::new();
    for (f, b) in views_of(object, segments.views.len()) {
        let view = &segments.views[f];
        let mut counts: FxHashMap<u32, u32> = FxHashMap::default();
        if let Some((c0, c1, r0, r1)) = cells_in_box(&b, stride, view.cols, view.rows) {
            areas.push(((c1 - c0 + 1) * (r1 - r0 + 1)) as f32 / (view.cols * view.rows) as f32);
            for row in r0..=r1 {
                for col in c0..=c1 {
                    let v = view.voxel[(row * view.cols + col) as usize];
                    if v != NO_VOXEL {
                        *counts.entry(segments.segment_of_voxel[v as usize]).or_insert(0) += 1;
                    }
                }
            }
        }
        inside.push((f, counts));
    }
    let touched: FxHashSet<u32> = inside.iter().flat_map(|(_, c)| c.keys().copied()).collect();
    let support = support_scores(segments, &inside, cfg);
    let mut out = Vec::with_capacity(touched.len());
    for segment in touched {
        let (mut sum, mut n, mut held) = (0.0f32, 0u32, 0u32);
        for (f, counts) in &inside {
            let visible = segments.views[*f].visible.get(&segment).copied().unwrap_or(0);
            if visible >= cfg.min_visible_samples {
                let c = counts.get(&segment).copied().unwrap_or(0);
                sum += c as f32 / visible as f32;
                n += 1;
                held += c;
            }
        }
        if n > 0 {
            let score = sum / n as f32;
            let group = segments.support.group_of[segment as usize];
            let support = if segments.support.is_shared(segment) {
                support.get(&group).copied().unwrap_or(0.0)
            } else {
                score
            };
            out.push(Candidate { segment, score, inside: held, support });
        }
    }
    out.sort_by_key(|c| c.segment);
    areas.sort_by(f32::total_cmp);
    let area = areas.get(areas.len() / 2).copied().unwrap_or(1.0);
    (out, area)
}

/// An object's scores on the support surfaces of more than one segment its boxes hold, by surface:
/// as a segment's score, the share of the surface's samples inside the boxes, averaged over the
/// views that see the surface.
fn support_scores(
    segments: &ChunkSegments,
    inside: &[(usize, FxHashMap<u32, u32>)],
    cfg: &SegmentConfig,
) -> FxHashMap<u32, f32> {
    let support = &segments.support;
    let mut per_view: Vec<(usize, FxHashMap<u32, u32>)> = Vec::with_capacity(inside.len());
    for (f, counts) in inside {
        let mut held: FxHashMap<u32, u32> = FxHashMap::default();
        for (&s, &c) in counts {
            if support.is_shared(s) {
                *held.entry(support.group_of[s as usize]).or_insert(0) += c;
            }
        }
        per_view.push((*f, held));
    }
    let groups: FxHashSet<u32> = per_view.iter().flat_map(|(_, h)| h.keys().copied()).collect();
    groups
        .into_iter()
        .filter_map(|g| {
            let (mut sum, mut n) = (0.0f32, 0u32);
            for (f, held) in &per_view {
                let visible = segments.views[*f].visible_support.get(&g).copied().unwrap_or(0);
                if visible >= cfg.min_visible_samples {
                    sum += held.get(&g).copied().unwrap_or(0) as f32 / visible as f32;
                    n += 1;
                }
            }
            (n > 0).then(|| (g, sum / n as f32))
        })
        .collect()
}

/// Share of a box's size by which an inner box may stick out of an outer one and still be nested
/// in it (box jitter of the VLM).
const NESTING_SLACK: f64 = 0.05;

/// Whether `inner`'s boxes lie inside `outer`'s in at least half the views where both have one
/// (each side may stick out by [`NESTING_SLACK`] of the outer box's size).
fn nested(inner: &FxHashMap<usize, PixelBox>, outer: &FxHashMap<usize, PixelBox>) -> bool {
    let (mut shared, mut inside) = (0usize, 0usize);
    for (f, a) in inner {
        let Some(b) = outer.get(f) else { continue };
        shared += 1;
        let (sx, sy) = (NESTING_SLACK * b.width_px(), NESTING_SLACK * b.height_px());
        if a.x_min >= b.x_min - sx
            && a.x_max <= b.x_max + sx
            && a.y_min >= b.y_min - sy
            && a.y_max <= b.y_max + sy
        {
            inside += 1;
        }
    }
    shared > 0 && 2 * inside >= shared
}

/// The depth of an object's front surface in a view from its won samples inside the box, sorted: the
/// nearest of the depth layers (runs of samples without a gap over the depth-edge threshold) that
/// holds at least [`SegmentConfig::front_min_share`] of them, so that a pole or a lamp crossing the
/// box in front of the object does not count as its front.
fn front_depth(sorted: &[f32], cfg: &SegmentConfig) -> f32 {
    let least = (cfg.front_min_share * sorted.len() as f32).ceil() as usize;
    let mut start = 0usize;
    for i in 1..=sorted.len() {
        let gap = i == sorted.len() || {
            let d = sorted[i - 1];
            sorted[i] - d > cfg.edge_limit_m(d)
        };
        if gap {
            if i - start >= least.max(1) {
                return sorted[start];
            }
            start = i;
        }
    }
    sorted[0]
}

/// The segments of `won` that lie behind the object's front surface by more than its depth extent
/// ([`SegmentConfig::depth_extent_factor`]) in most of the object's views that hold them inside the
/// box.
fn behind_the_object(
    segments: &ChunkSegments,
    object: &ChunkObject,
    won: &[u32],
    cfg: &SegmentConfig,
) -> Vec<u32> {
    if won.len() < 2 {
        return Vec::new();
    }
    let won_set: FxHashSet<u32> = won.iter().copied().collect();
    // Per segment: views holding it inside the box, and views where it lay beyond the extent.
    let mut tally: FxHashMap<u32, (u32, u32)> = FxHashMap::default();
    for (f, b) in views_of(object, segments.views.len()) {
        let view = &segments.views[f];
        let Some((c0, c1, r0, r1)) = cells_in_box(&b, segments.stride, view.cols, view.rows) else {
            continue;
        };
        let mut per_segment: FxHashMap<u32, Vec<f32>> = FxHashMap::default();
        let mut all = Vec::new();
        for row in r0..=r1 {
            for col in c0..=c1 {
                let i = (row * view.cols + col) as usize;
                let v = view.voxel[i];
                if v == NO_VOXEL {
                    continue;
                }
                let s = segments.segment_of_voxel[v as usize];
                if won_set.contains(&s) {
                    per_segment.entry(s).or_default().push(view.depth[i]);
                    all.push(view.depth[i]);
                }
            }
        }
        if all.is_empty() {
            continue;
        }
        all.sort_by(f32::total_cmp);
        let front = front_depth(&all, cfg);
        let size_m = (b.width_px().max(b.height_px()) as f32) * front / view.fx.max(1.0);
        let extent = (cfg.depth_extent_factor * size_m).max(cfg.min_depth_extent_m);
        for (s, mut d) in per_segment {
            d.sort_by(f32::total_cmp);
            let t = tally.entry(s).or_insert((0, 0));
            t.0 += 1;
            if d[d.len() / 2] > front + extent {
                t.1 += 1;
            }
        }
    }
    let mut out: Vec<u32> =
        tally.into_iter().filter(|(_, (n, beyond))| 2 * beyond > *n).map(|(s, _)| s).collect();
    out.sort_unstable();
    if !out.is_empty() {
        tracing::debug!(
            "object {} ({}): {} of {} won segments lie behind it: {out:?}",
            object.id,
            object.label,
            out.len(),
            won.len()
        );
    }
    out
}

/// The top of the upright segments (not level: heights spread over
/// [`SegmentConfig::support_thickness_m`]) an object scores at least `min_score` on: mean height
/// plus `sqrt(3)` times the spread; minus infinity for none.
fn upright_top(segments: &ChunkSegments, candidates: &[Candidate], cfg: &SegmentConfig) -> f32 {
    candidates
        .iter()
        .filter(|c| c.score >= cfg.min_score && !segments.segments[c.segment as usize].structural)
        .filter_map(|c| segments.support.heights.get(c.segment as usize).copied().flatten())
        .filter(|(_, rms)| *rms > cfg.support_thickness_m)
        .map(|(h, rms)| h + 3f32.sqrt() * rms)
        .fold(f32::NEG_INFINITY, f32::max)
}

/// Whether the object's won segments stand in front of the structural segments its boxes hold by more
/// than [`SegmentConfig::structure_front_m`]: medians of their sample depths inside the boxes, in
/// most of the views that hold both.
fn stands_in_front(
    segments: &ChunkSegments,
    object: &ChunkObject,
    won: &FxHashSet<u32>,
    structure: &FxHashSet<u32>,
    cfg: &SegmentConfig,
) -> bool {
    let median = |d: &mut Vec<f32>| {
        d.sort_by(f32::total_cmp);
        d[d.len() / 2]
    };
    let (mut views, mut in_front) = (0u32, 0u32);
    for (f, b) in views_of(object, segments.views.len()) {
        let view = &segments.views[f];
        let Some((c0, c1, r0, r1)) = cells_in_box(&b, segments.stride, view.cols, view.rows) else {
            continue;
        };
        let (mut own, mut behind) = (Vec::new(), Vec::new());
        for row in r0..=r1 {
            for col in c0..=c1 {
                let i = (row * view.cols + col) as usize;
                let v = view.voxel[i];
                if v == NO_VOXEL {
                    continue;
                }
                let s = segments.segment_of_voxel[v as usize];
                if won.contains(&s) {
                    own.push(view.depth[i]);
                } else if structure.contains(&s) {
                    behind.push(view.depth[i]);
                }
            }
        }
        if own.is_empty() || behind.is_empty() {
            continue;
        }
        views += 1;
        if median(&mut own) < median(&mut behind) - cfg.structure_front_m {
            in_front += 1;
        }
    }
    2 * in_front > views
}

/// Runs the vote of the chunk's objects over its segments.
pub(crate) fn vote(segments: &ChunkSegments, objects: &[&ChunkObject], cfg: &SegmentConfig) -> Claims {
    let scored: Vec<(Vec<Candidate>, f32)> = objects.iter().map(|o| scores(segments, o, cfg)).collect();
    let structural = |segment: u32| segments.segments[segment as usize].structural;
    let threshold = |segment: u32| if structural(segment) { cfg.structural_min_score } else { cfg.min_score };
    let boxes: Vec<FxHashMap<usize, PixelBox>> =
        objects.iter().map(|o| views_of(o, segments.views.len()).collect()).collect();
    // Per object, the top of the upright segments it qualifies for: only an object rising above a
    // surface stands on it (a thin thing lying on a table, a remote or a book, is its top).
    let tops: Vec<f32> =
        scored.iter().map(|(candidates, _)| upright_top(segments, candidates, cfg)).collect();
    let mut owner: FxHashMap<u32, usize> = FxHashMap::default();
    // Objects claim the segments off structure first; only an object that won nothing there, or
    // crumbs ([`SegmentConfig::outvoted_share`]) beside what its boxes hold of structure it qualifies
    // for, may claim structure (a picture or a towel on a wall, a rug on the floor), so that the
    // wall or floor around an object stays out of it.
    for pass_structure in [false, true] {
        // Per segment its entrants: (object, score, score on its support surface).
        let mut contest: FxHashMap<u32, Vec<(usize, f32, f32)>> = FxHashMap::default();
        for (o, (candidates, _)) in scored.iter().enumerate() {
            if pass_structure {
                let inside = |keep: &dyn Fn(&Candidate) -> bool| -> u64 {
                    candidates.iter().filter(|c| keep(c)).map(|c| u64::from(c.inside)).sum()
                };
                let is_won = |c: &Candidate| owner.get(&c.segment) == Some(&o);
                let is_on = |c: &Candidate| structural(c.segment) && c.score >= cfg.structural_min_score;
                let won = inside(&is_won);
                let on_structure = inside(&is_on);
                if won as f64 >= (f64::from(cfg.outvoted_share) * on_structure as f64).max(1.0) {
                    continue;
                }
                // Crumbs it won standing well in front of that structure are its own surface (a
                // lamp's pole before a wall): the structure is behind it, not it.
                let of = |keep: &dyn Fn(&Candidate) -> bool| -> FxHashSet<u32> {
                    candidates.iter().filter(|c| keep(c)).map(|c| c.segment).collect()
                };
                if won > 0 && stands_in_front(segments, objects[o], &of(&is_won), &of(&is_on), cfg) {
                    continue;
                }
            }
            for c in candidates {
                if structural(c.segment) == pass_structure && c.score >= threshold(c.segment) {
                    contest.entry(c.segment).or_default().push((o, c.score, c.support));
                }
            }
        }
        for (segment, entrants) in &contest {
            let Some(&(mut winner, best, _)) =
                entrants.iter().max_by(|a, b| a.1.total_cmp(&b.1).then(b.0.cmp(&a.0)))
            else {
                continue;
            };
            // Nesting: a close candidate whose boxes lie inside the winner's, and are smaller, takes
            // the segment (the innermost of a chain: a mug on a tray on a table). The boxes shrink
            // at every step, so the chain ends (two ids with one box do not swap for ever).
            while let Some(inner) = entrants
                .iter()
                .filter(|e| {
                    e.0 != winner
                        && e.1 >= best - cfg.nesting_margin
                        && scored[e.0].1 < scored[winner].1
                        && nested(&boxes[e.0], &boxes[winner])
                })
                .min_by(|a, b| scored[a.0].1.total_cmp(&scored[b.0].1).then(a.0.cmp(&b.0)))
            {
                winner = inner.0;
            }
            // A piece of a support surface goes to an object holding the surface, not to one
            // standing on it whose boxes hold a small share of it (the counter around a sink).
            let holds = |o: usize| entrants.iter().find(|e| e.0 == o).map_or(0.0, |e| e.2);
            let rises = |o: usize| {
                let level = segments.support.heights.get(*segment as usize).copied().flatten();
                level.is_some_and(|(h, _)| tops[o] >= h + RISE_M)
            };
            if holds(winner) < cfg.min_score
                && rises(winner)
                && let Some(holder) = entrants
                    .iter()
                    .filter(|e| e.2 >= cfg.min_score)
                    .max_by(|a, b| a.2.total_cmp(&b.2).then(b.0.cmp(&a.0)))
            {
                winner = holder.0;
            }
            owner.insert(*segment, winner);
        }
    }
    let mut won: Vec<Vec<u32>> = vec![Vec::new(); objects.len()];
    for (&segment, &o) in &owner {
        won[o].push(segment);
    }
    for (o, segments_won) in won.iter().enumerate() {
        for s in behind_the_object(segments, objects[o], segments_won, cfg) {
            owner.remove(&s);
        }
        if cfg.support_surfaces {
            for s in stood_on(segments, segments_won, cfg) {
                owner.remove(&s);
            }
        }
    }
    let claims = scored
        .iter()
        .enumerate()
        .map(|(o, (candidates, _))| {
            let mut whole: Vec<u32> =
                candidates.iter().filter(|c| owner.get(&c.segment) == Some(&o)).map(|c| c.segment).collect();
            if !whole.is_empty() {
                // What it won against what it qualified for and others won: crumbs left beside
                // segments another object claimed more strongly make a mis-grounded object (a second
                // id the model gave one object, a box on another object's surface).
                // Pieces of a support surface it holds little of (the counter around a sink) were
                // never its to lose.
                let (mut kept, mut lost) = (0u64, 0u64);
                for c in candidates.iter().filter(|c| c.score >= threshold(c.segment)) {
                    match owner.get(&c.segment) {
                        Some(&w) if w == o => kept += u64::from(c.inside),
                        Some(_) if c.support >= cfg.min_score => lost += u64::from(c.inside),
                        _ => {}
                    }
                }
                if (kept as f64) < f64::from(cfg.outvoted_share) * (kept + lost) as f64 {
                    return Claim::Outvoted;
                }
                whole.sort_unstable();
                return Claim::Whole(whole);
            }
            let open = |c: &&Candidate| !segments.segments[c.segment as usize].structural;
            let partial: Vec<u32> = candidates
                .iter()
                .filter(open)
                .filter(|c| c.score >= cfg.partial_min_score && !owner.contains_key(&c.segment))
                .map(|c| c.segment)
                .collect();
            if !partial.is_empty() {
                return Claim::Partial(partial);
            }
            let lost = candidates.iter().any(|c| {
                owner.contains_key(&c.segment)
                    && (c.score >= threshold(c.segment) || (open(&c) && c.score >= cfg.partial_min_score))
            });
            if lost { Claim::Outvoted } else { Claim::Ungrounded }
        })
        .collect();
    if tracing::enabled!(tracing::Level::DEBUG) {
        for (o, ((candidates, area), claim)) in scored.iter().zip(&claims).enumerate() {
            let mut top = candidates.clone();
            top.sort_by(|a, b| b.score.total_cmp(&a.score));
            let top: Vec<String> = top
                .iter()
                .take(12)
                .map(|c| {
                    let seg = &segments.segments[c.segment as usize];
                    let h = segments.support.heights.get(c.segment as usize).copied().flatten();
                    format!(
                        "{}:{:.2}({:.2})/{}v@{}{}{}",
                        c.segment,
                        c.score,
                        c.support,
                        seg.voxels,
                        h.map_or(String::from("-"), |(h, rms)| format!("{h:.2}~{rms:.3}")),
                        if seg.structural { "/S" } else { "" },
                        owner.get(&c.segment).map_or(String::new(), |w| format!("->{w}"))
                    )
                })
                .collect();
            tracing::debug!(
                "object {o} {} ({} area {area:.3}): {claim:?}; top {}",
                objects[o].id,
                objects[o].label,
                top.join(" ")
            );
        }
    }
    Claims { claims }
}

impl Claims {
    /// The groundings of object `o` (its index in the chunk): per view with a box, the view's samples
    /// on its segments (whole segments anywhere in the view, partial ones inside the box), refined to
    /// the lift's pixel grid (`lift.pixel_stride`): a pixel of a sample's cell joins when its depth is
    /// within the depth-edge threshold of the sample's. Views with fewer than `lift.min_pixels`
    /// are left out.
    pub(crate) fn groundings(
        &self,
        segments: &ChunkSegments,
        o: usize,
        object: &ChunkObject,
        frames: &[Frame],
        cfg: &SegmentConfig,
        lift: &DepthLayerConfig,
    ) -> Vec<(usize, Grounding)> {
        let (lift_stride, min_pixels) = (lift.pixel_stride, lift.min_pixels);
        let (wanted, in_box_only): (FxHashSet<u32>, bool) = match &self.claims[o] {
            Claim::Whole(s) => (s.iter().copied().collect(), false),
            Claim::Partial(s) => (s.iter().copied().collect(), true),
            Claim::Outvoted | Claim::Ungrounded => return Vec::new(),
        };
        let mut out = Vec::new();
        let s = segments.stride;
        let ls = lift_stride.max(1);
        for (f, b) in views_of(object, frames.len().min(segments.views.len())) {
            let frame = &frames[f];
            let view = &segments.views[f];
            let (c0, c1, r0, r1) = if in_box_only {
                match cells_in_box(&b, s, view.cols, view.rows) {
                    Some(r) => r,
                    None => continue,
                }
            } else {
                (0, view.cols.saturating_sub(1), 0, view.rows.saturating_sub(1))
            };
            let (w, h) = (frame.depth.width(), frame.depth.height());
            let depth = frame.depth.as_slice();
            let k = &frame.intrinsics;
            let (fx, fy, cx, cy) = (k.fx as f32, k.fy as f32, k.cx as f32, k.cy as f32);
            let rotation = frame.world_from_camera.rotation.to_rotation_matrix().matrix().cast::<f32>();
            let translation = frame.world_from_camera.translation.vector.cast::<f32>();
            // Past the last sample row or column there is no other sample to tell.
            let wanted_at = |c: u32, r: u32| {
                if c >= view.cols || r >= view.rows {
                    return true;
                }
                let v = view.voxel[(r * view.cols + c) as usize];
                v != NO_VOXEL && wanted.contains(&segments.segment_of_voxel[v as usize])
            };
            let mut mask = Mask::new(w, h);
            let mut pixels = 0usize;
            let mut seeds = Vec::new();
            let (mut x0, mut y0, mut x1, mut y1) = (u32::MAX, u32::MAX, 0u32, 0u32);
            for row in r0..=r1 {
                for col in c0..=c1 {
                    let v = view.voxel[(row * view.cols + col) as usize];
                    if v == NO_VOXEL || !wanted.contains(&segments.segment_of_voxel[v as usize]) {
                        continue;
                    }
                    let (u0, v0) = (col * s, row * s);
                    let d0 = depth[(v0 * w + u0) as usize];
                    seeds.push(d0);
                    let limit = cfg.edge_limit_m(d0);
                    // A cell whose next samples right and below lie on the object too is inside it;
                    // on its edge, a pixel that falls in a voxel of some other segment (the wall just
                    // behind, within the depth threshold) is not the object's.
                    let interior =
                        wanted_at(col + 1, row) && wanted_at(col, row + 1) && wanted_at(col + 1, row + 1);
                    let ours = |x: u32, y: u32, d: f32| {
                        interior || {
                            let p = Vector3::new((x as f32 - cx) / fx * d, (y as f32 - cy) / fy * d, d);
                            segments
                                .segment_at(&(rotation * p + translation))
                                .is_none_or(|sg| wanted.contains(&sg))
                        }
                    };
                    let first = |a: u32| a.div_ceil(ls) * ls;
                    let mut y = first(v0);
                    while y < (v0 + s).min(h) {
                        let mut x = first(u0);
                        while x < (u0 + s).min(w) {
                            let d = depth[(y * w + x) as usize];
                            if d > 0.0 && d.is_finite() && (d - d0).abs() <= limit && ours(x, y, d) {
                                mask.set(x, y, true);
                                pixels += 1;
                                (x0, y0, x1, y1) = (x0.min(x), y0.min(y), x1.max(x + 1), y1.max(y + 1));
                            }
                            x += ls;
                        }
                        y += ls;
                    }
                }
            }
            if pixels < min_pixels.max(1) {
                continue;
            }
            seeds.sort_by(f32::total_cmp);
            let rect = PixelRect { x0, y0, x1, y1 };
            let box_area = (b.width_px() * b.height_px()).max(1.0);
            out.push((
                f,
                Grounding {
                    mask,
                    pixels,
                    seed_depth_m: seeds[seeds.len() / 2],
                    continuation: 0.0,
                    coverage: ((rect.area() as f64) / box_area).min(1.0) as f32,
                    mask_rect: Some(rect),
                },
            ));
        }
        out
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::segments::test_scene::{Scene, Solid};
    use crate::structure::{Structure, StructureConfig, StructureState};
    use zing3d_geometry::WorldUp;

    /// A table with a mug on it, a chair of three slats in front of a carpet, a floor and a wall.
    fn room() -> Scene {
        Scene::new(vec![
            Solid::new("floor", [-3.0, -1.0, -0.05], [3.0, 4.0, 0.0], [120, 120, 120]),
            Solid::new("wall", [-3.0, 3.0, 0.0], [3.0, 3.05, 2.5], [200, 200, 190]),
            Solid::new("table", [-1.0, 1.2, 0.0], [0.0, 1.8, 0.75], [140, 90, 40]),
            Solid::new("mug", [-0.55, 1.45, 0.75], [-0.45, 1.55, 0.85], [200, 30, 30]),
            Solid::new("carpet", [0.2, 0.4, 0.0], [1.6, 1.8, 0.02], [40, 60, 150]),
            Solid::new("slat", [0.6, 1.0, 0.02], [0.64, 1.04, 0.9], [90, 60, 30]),
            Solid::new("slat", [0.8, 1.0, 0.02], [0.84, 1.04, 0.9], [90, 60, 30]),
            Solid::new("slat", [1.0, 1.0, 0.02], [1.04, 1.04, 0.9], [90, 60, 30]),
        ])
    }

    /// A structure model that knows nothing (the segments alone decide).
    fn segments_structure() -> Structure {
        Structure::new(
            StructureConfig { enabled: false, ..Default::default() },
            WorldUp::z_up(),
            StructureState::default(),
        )
    }

    fn segments_of(scene: &Scene, frames: &[Frame]) -> (ChunkSegments, SegmentConfig) {
        let cfg = SegmentConfig { pixel_stride: 2, ..SegmentConfig::default() };
        let _ = scene;
        (ChunkSegments::build(frames, &segments_structure(), &cfg, (0.1, 8.0)), cfg)
    }

    /// Share of the object's grounded pixels (over all views) that show the solids named `names`,
    /// and share of the pixels showing them, in the grounded views, that are grounded.
    fn purity(
        scene: &Scene,
        frames: &[Frame],
        groundings: &[(usize, Grounding)],
        names: &[&str],
    ) -> (f64, f64) {
        let shown: usize = groundings
            .iter()
            .map(|(f, _)| {
                let inst = frames[*f].instances.as_ref().unwrap();
                inst.iter().filter(|&&id| names.contains(&scene.name_of(id))).count()
            })
            .sum();
        let (mut on, mut all) = (0usize, 0usize);
        for (f, g) in groundings {
            for (i, &m) in g.mask.as_slice().iter().enumerate() {
                if m {
                    all += 1;
                    let id = frames[*f].instances.as_ref().unwrap()[i];
                    on += usize::from(names.contains(&scene.name_of(id)));
                }
            }
        }
        (on as f64 / all.max(1) as f64, on as f64 / shown.max(1) as f64)
    }

    #[test]
    fn boxes_win_their_own_segments_and_leave_the_background() {
        let scene = room();
        let frames = scene.views();
        let (segments, cfg) = segments_of(&scene, &frames);
        assert!(segments.len() > 5, "{} segments", segments.len());
        let objects = [
            scene.object(1, "table", &frames, &["table"]),
            scene.object(2, "mug", &frames, &["mug"]),
            scene.object(3, "chair", &frames, &["slat"]),
            scene.object(4, "carpet", &frames, &["carpet"]),
        ];
        let refs: Vec<&ChunkObject> = objects.iter().collect();
        let claims = vote(&segments, &refs, &cfg);
        let lift = DepthLayerConfig { pixel_stride: 1, min_pixels: 5, ..Default::default() };
        for (i, (o, want)) in
            objects.iter().zip([&["table"][..], &["mug"], &["slat"], &["carpet"]]).enumerate()
        {
            assert!(matches!(claims.claims[i], Claim::Whole(_)), "{}: {:?}", o.label, claims.claims[i]);
            let g = claims.groundings(&segments, i, o, &frames, &cfg, &lift);
            assert!(g.len() >= 3, "{}: {} views grounded", o.label, g.len());
            let (on, found) = purity(&scene, &frames, &g, want);
            // The mug is nested in the table's boxes and still keeps its own surface; the table keeps
            // no mug; the slats keep none of the carpet seen between them. Where an object stands
            // on something, the voxels of the crease hold samples of both and go with the object:
            // a band one voxel (3 cm) high, a larger share of a 10 cm mug or of 4 cm slats.
            let least = if matches!(o.label.as_str(), "mug" | "chair") { 0.75 } else { 0.9 };
            assert!(on >= least, "{}: {on:.2} of its pixels on it", o.label);
            assert!(found >= 0.8, "{}: {found:.2} of what shows it grounded", o.label);
        }
    }

    /// A table top in two pieces, a pale inlay under a mug, and the mug boxed loosely enough to
    /// hold the whole inlay: nesting alone hands the inlay to the mug; as a piece of the table's
    /// surface, of which the mug's boxes hold a small share, it stays the table's. A remote lying
    /// flat on the table keeps its top either way.
    #[test]
    fn a_piece_of_a_table_top_under_a_mug_stays_the_tables() {
        let scene = Scene::new(vec![
            Solid::new("floor", [-3.0, -1.0, -0.05], [3.0, 4.0, 0.0], [120, 120, 120]),
            Solid::new("wall", [-3.0, 3.0, 0.0], [3.0, 3.05, 2.5], [200, 200, 190]),
            Solid::new("table", [-1.0, 1.2, 0.0], [0.0, 1.8, 0.75], [140, 90, 40]),
            Solid::new("inlay", [-0.62, 1.38, 0.75], [-0.38, 1.62, 0.752], [235, 235, 225]),
            Solid::new("mug", [-0.55, 1.45, 0.752], [-0.45, 1.55, 0.85], [200, 30, 30]),
            Solid::new("remote", [-0.3, 1.3, 0.75], [-0.1, 1.36, 0.765], [25, 25, 30]),
        ]);
        let frames = scene.views();
        let (segments, on) = segments_of(&scene, &frames);
        let table = scene.object(1, "table", &frames, &["table", "inlay"]);
        let mug = scene.object_at(2, "mug", &frames, [-0.62, 1.38, 0.75], [-0.38, 1.62, 0.85]);
        // Lying flat, 1.5 cm proud of the top: its top is all there is of it, and it keeps it.
        let remote = scene.object(3, "remote", &frames, &["remote"]);
        let lift = DepthLayerConfig { pixel_stride: 1, min_pixels: 5, ..Default::default() };
        let off = SegmentConfig { support_surfaces: false, ..on };
        let segments_off = ChunkSegments::build(&frames, &segments_structure(), &off, (0.1, 8.0));
        let mut mug_purity = Vec::new();
        for (segments, cfg) in [(&segments_off, &off), (&segments, &on)] {
            let claims = vote(segments, &[&table, &mug, &remote], cfg);
            for (i, o) in [&table, &mug, &remote].into_iter().enumerate() {
                assert!(matches!(claims.claims[i], Claim::Whole(_)), "{}: {:?}", o.label, claims.claims[i]);
            }
            let remote_g = claims.groundings(segments, 2, &remote, &frames, cfg, &lift);
            let (on_remote, remote_found) = purity(&scene, &frames, &remote_g, &["remote"]);
            assert!(on_remote >= 0.6 && remote_found >= 0.6, "remote: {on_remote:.2} / {remote_found:.2}");
            let mug_g = claims.groundings(segments, 1, &mug, &frames, cfg, &lift);
            mug_purity.push(purity(&scene, &frames, &mug_g, &["mug"]).0);
            let table_g = claims.groundings(segments, 0, &table, &frames, cfg, &lift);
            let inlay_found = purity(&scene, &frames, &table_g, &["inlay"]).1;
            if cfg.support_surfaces {
                // The inlay's band at the mug's foot shares voxels with the mug (the crease).
                assert!(inlay_found >= 0.6, "the table keeps {inlay_found:.2} of the inlay");
            } else {
                assert!(inlay_found < 0.2, "without surfaces the inlay is the mug's: {inlay_found:.2}");
            }
        }
        assert!(mug_purity[0] < 0.7, "without surfaces the mug holds much inlay: {mug_purity:?}");
        assert!(mug_purity[1] >= 0.85, "the mug keeps its own surface: {mug_purity:?}");
    }

    #[test]
    fn a_box_on_a_blank_wall_or_over_another_objects_surface_is_not_grounded() {
        let scene = room();
        let frames = scene.views();
        let (segments, cfg) = segments_of(&scene, &frames);
        let table = scene.object(1, "table", &frames, &["table"]);
        // A painting the model made up, on the wall above the table, and a "book" on the middle of
        // the table top where there is none.
        let painting = scene.object_at(2, "painting", &frames, [-0.8, 2.99, 1.4], [-0.3, 2.99, 1.8]);
        let book = scene.object_at(3, "book", &frames, [-0.35, 1.35, 0.75], [-0.2, 1.6, 0.76]);
        let claims = vote(&segments, &[&table, &painting, &book], &cfg);
        assert!(matches!(claims.claims[0], Claim::Whole(_)), "{:?}", claims.claims[0]);
        assert_eq!(claims.claims[1], Claim::Ungrounded);
        assert!(matches!(claims.claims[2], Claim::Outvoted | Claim::Ungrounded), "{:?}", claims.claims[2]);
        let lift = DepthLayerConfig { pixel_stride: 1, ..Default::default() };
        assert!(claims.groundings(&segments, 1, &painting, &frames, &cfg, &lift).is_empty());
    }

    #[test]
    fn frames_without_depth_boxes_off_the_image_and_broken_poses_ground_nothing() {
        let scene = room();
        let mut frames = scene.views();
        let table = scene.object(1, "table", &frames, &["table"]);
        let cfg = SegmentConfig::default();
        let lift = DepthLayerConfig::default();
        let structure = Structure::new(
            StructureConfig { enabled: false, ..Default::default() },
            WorldUp::z_up(),
            StructureState::default(),
        );
        // No depth anywhere.
        let mut empty = frames.clone();
        for f in &mut empty {
            f.depth = zing3d_geometry::DepthImage::from_metres(
                f.depth.width(),
                f.depth.height(),
                vec![0.0; (f.depth.width() * f.depth.height()) as usize],
            )
            .unwrap();
        }
        let segments = ChunkSegments::build(&empty, &structure, &cfg, (0.1, 8.0));
        assert_eq!(segments.len(), 0);
        let claims = vote(&segments, &[&table], &cfg);
        assert_eq!(claims.claims[0], Claim::Ungrounded);
        assert!(claims.groundings(&segments, 0, &table, &empty, &cfg, &lift).is_empty());
        // A pose that is not finite adds no voxel; the other views still ground the table.
        frames[0].world_from_camera.translation.vector.x = f64::NAN;
        let segments = ChunkSegments::build(&frames, &structure, &cfg, (0.1, 8.0));
        assert!(segments.views[0].voxel.iter().all(|&v| v == NO_VOXEL));
        // Boxes outside the image, inverted or not finite, and views of frames beyond the chunk.
        let mut odd = table.clone();
        odd.views[0].box_px = PixelBox { x_min: 5000.0, y_min: 5000.0, x_max: 6000.0, y_max: 6000.0 };
        odd.views[1].box_px = PixelBox { x_min: 100.0, y_min: 100.0, x_max: 10.0, y_max: 10.0 };
        odd.views[2].box_px = PixelBox { x_min: f64::NAN, y_min: 0.0, x_max: 10.0, y_max: f64::INFINITY };
        odd.views[3].frame = 99;
        let claims = vote(&segments, &[&odd], &cfg);
        let g = claims.groundings(&segments, 0, &odd, &frames, &cfg, &lift);
        assert!(
            g.iter().all(|(f, _)| *f == 4),
            "only the last view is usable: {:?}",
            g.iter().map(|x| x.0).collect::<Vec<_>>()
        );
    }

    #[test]
    fn a_second_box_over_an_object_already_won_keeps_no_crumbs() {
        let scene = room();
        let frames = scene.views();
        let (segments, cfg) = segments_of(&scene, &frames);
        // The model boxed the table twice, the second time loosely enough to take in the chair's
        // slats beside it: the tight box wins the table by nesting, and the loose one is left the
        // slats, a small share of what it scored on: mis-grounded, not a "table" of slats.
        let table = scene.object(1, "table", &frames, &["table"]);
        let loose = scene.object(2, "table", &frames, &["table", "slat"]);
        let claims = vote(&segments, &[&table, &loose], &cfg);
        assert!(matches!(claims.claims[0], Claim::Whole(_)), "{:?}", claims.claims[0]);
        assert_eq!(claims.claims[1], Claim::Outvoted);
        // With the crumbs rule off, it keeps the slats.
        let off = SegmentConfig { outvoted_share: 0.0, ..cfg };
        assert!(matches!(vote(&segments, &[&table, &loose], &off).claims[1], Claim::Whole(_)));
    }

    #[test]
    fn two_ids_with_one_box_end_the_nesting_and_one_of_them_wins() {
        let scene = room();
        let frames = scene.views();
        let (segments, cfg) = segments_of(&scene, &frames);
        let a = scene.object(1, "table", &frames, &["table"]);
        let b = scene.object(2, "wooden table", &frames, &["table"]);
        let claims = vote(&segments, &[&a, &b], &cfg);
        assert!(matches!(claims.claims[0], Claim::Whole(_)), "{:?}", claims.claims[0]);
        assert_eq!(claims.claims[1], Claim::Outvoted);
    }

    #[test]
    fn nesting_needs_the_inner_boxes_inside_the_outer_ones() {
        let b = |x0: f64, y0: f64, x1: f64, y1: f64| PixelBox { x_min: x0, y_min: y0, x_max: x1, y_max: y1 };
        let outer: FxHashMap<usize, PixelBox> =
            [(0, b(0.0, 0.0, 100.0, 100.0)), (1, b(10.0, 10.0, 110.0, 110.0))].into_iter().collect();
        let inner: FxHashMap<usize, PixelBox> =
            [(0, b(40.0, 40.0, 60.0, 60.0)), (1, b(50.0, 50.0, 70.0, 70.0))].into_iter().collect();
        let beside: FxHashMap<usize, PixelBox> =
            [(0, b(80.0, 40.0, 160.0, 90.0)), (1, b(90.0, 50.0, 170.0, 99.0))].into_iter().collect();
        assert!(nested(&inner, &outer));
        assert!(!nested(&outer, &inner));
        assert!(!nested(&beside, &outer));
        assert!(!nested(&inner, &FxHashMap::default()));
    }
}
