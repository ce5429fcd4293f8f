//! Evidence from all of a chunk object's views: the VLM said which boxes across the chunk's frames are
//! one object, so a 3D point belongs to the object only where it projects inside the object's box in
//! the other views that see that spot (space carving with boxes; depth tells what a view sees).
//!
//! For a world point and one view of the object (frame, pose, box):
//! - behind the view's depth at its pixel (occluded) or outside the image: the view says nothing;
//! - at the view's depth: the view sees the point; *agree* when the pixel lies inside the box (grown by
//!   a margin: box edges are approximate), *disagree* when outside;
//! - in front of the view's depth: the camera saw past the point (free space); *disagree*.
//!
//! Each view's vote is weighted by its quality: a box cut by the image border holds only part of the
//! object, and a far view has coarse, noisy depth. [`ObjectViews::carve`] drops points that the views
//! outvote; [`ObjectViews::layer_agreement`] scores a candidate depth layer of one view by how the other
//! views vote on its points, so the object's layer is chosen by agreement, not by density in one view.

use serde::{Deserialize, Serialize};
use zing3d_geometry::nalgebra::Point3;
use zing3d_geometry::{Frame, PixelRect, Pose};
use zing3d_scene2d::ChunkObject;

use crate::grounding::Grounding;

/// Settings of the multi-view evidence.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(default)]
pub struct MultiViewConfig {
    /// Drop lifted points that the object's other views see outside its box.
    pub carving: bool,
    /// Choose each view's depth layer by the other views' votes (else: the densest layer).
    pub layer_agreement: bool,
    /// Weight views by quality (border cut, distance) in votes and in the centroid's support.
    pub view_weighting: bool,
    /// Boxes are grown by this share of their size on each side before testing a pixel: VLM box edges
    /// are within a few per cent of the image.
    pub box_margin: f64,
    /// ... and by at least this many pixels.
    pub box_margin_px: f64,
    /// A point is at a view's depth within `abs + rel * depth`, metres: the sensor's noise at that depth
    /// plus a voxel.
    pub depth_tolerance_abs_m: f64,
    /// Relative part of the depth tolerance.
    pub depth_tolerance_rel: f64,
    /// A point is carved when the disagreeing views' weight exceeds the agreeing views' weight times this.
    pub carve_ratio: f64,
    /// Carving never keeps less than this share of an object's points (when the views disagree with
    /// nearly everything, the boxes or poses are wrong, not the points).
    pub carve_keep_share: f64,
    /// Pixels sampled from a candidate layer to score it.
    pub layer_samples: usize,
    /// A box within this many pixels of the image border is cut by it.
    pub border_px: f64,
    /// Weight of a border-cut view: its box holds only part of the object, whose centroid it pulls.
    pub border_weight: f64,
    /// Weight of a view falls as `1 / (1 + (depth / far_m)^2)`: depth noise grows with its square.
    pub far_m: f64,
    /// A candidate layer's score loses this much per share of its points on structural surfaces.
    pub structural_penalty: f64,
    /// The densest candidate layer gets this bonus: density is the prior where the views are silent.
    pub density_prior: f64,
    /// A candidate layer's score loses this much per share of the box's edge its surface crosses
    /// ([`Grounding::continuation`]): a loose box holds its object; what runs out of it is background.
    pub continuation_penalty: f64,
    /// A candidate layer's score gains this much per share of its box that the layer spans
    /// ([`Grounding::coverage`]): a box bounds its object, not a fragment of it.
    pub coverage_bonus: f64,
}

impl Default for MultiViewConfig {
    fn default() -> Self {
        Self {
            carving: true,
            layer_agreement: true,
            view_weighting: true,
            box_margin: 0.04,
            box_margin_px: 3.0,
            depth_tolerance_abs_m: 0.04,
            depth_tolerance_rel: 0.03,
            carve_ratio: 1.0,
            carve_keep_share: 0.3,
            layer_samples: 96,
            border_px: 3.0,
            border_weight: 0.35,
            far_m: 4.0,
            structural_penalty: 1.0,
            density_prior: 0.15,
            continuation_penalty: 1.0,
            coverage_bonus: 0.3,
        }
    }
}

impl MultiViewConfig {
    /// Checks ranges: margins, shares and weights in `[0, 1]`, pixel margins, the relative depth
    /// tolerance, penalties and bonuses not negative, the absolute depth tolerance, `carve_ratio` and
    /// `far_m` positive, `layer_samples` at least 1.
    ///
    /// # Errors
    /// The first value out of range, named by its path in the settings file.
    pub fn validate(&self) -> Result<(), String> {
        use crate::config::{at_least, non_negative, positive, share};
        share("multiview.box_margin", self.box_margin)?;
        non_negative("multiview.box_margin_px", self.box_margin_px)?;
        positive("multiview.depth_tolerance_abs_m", self.depth_tolerance_abs_m)?;
        non_negative("multiview.depth_tolerance_rel", self.depth_tolerance_rel)?;
        positive("multiview.carve_ratio", self.carve_ratio)?;
        share("multiview.carve_keep_share", self.carve_keep_share)?;
        at_least("multiview.layer_samples", self.layer_samples, 1)?;
        non_negative("multiview.border_px", self.border_px)?;
        share("multiview.border_weight", self.border_weight)?;
        positive("multiview.far_m", self.far_m)?;
        non_negative("multiview.structural_penalty", self.structural_penalty)?;
        non_negative("multiview.density_prior", self.density_prior)?;
        non_negative("multiview.continuation_penalty", self.continuation_penalty)?;
        non_negative("multiview.coverage_bonus", self.coverage_bonus)?;
        Ok(())
    }
}

/// Weighted votes of views on a point.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct Votes {
    /// Weight of the views that see the point inside the object's box.
    pub agree: f64,
    /// Weight of the views that see it outside the box, or see past it.
    pub disagree: f64,
    /// Views that agreed.
    pub agreeing: u32,
}

impl Votes {
    fn add(&mut self, other: Votes) {
        self.agree += other.agree;
        self.disagree += other.disagree;
        self.agreeing += other.agreeing;
    }

    /// `(agree - disagree) / (agree + disagree)`, 0 when no view voted.
    pub fn balance(&self) -> f64 {
        let t = self.agree + self.disagree;
        if t > 0.0 { (self.agree - self.disagree) / t } else { 0.0 }
    }
}

/// One view of the object, ready for projection.
#[derive(Debug, Clone)]
struct View<'a> {
    frame: &'a Frame,
    camera_from_world: Pose,
    /// Grown box, pixels.
    bx: [f64; 4],
    weight: f64,
    border_cut: bool,
}

/// The views of one chunk object.
#[derive(Debug, Clone)]
pub struct ObjectViews<'a> {
    views: Vec<View<'a>>,
    config: MultiViewConfig,
}

impl<'a> ObjectViews<'a> {
    /// The object's views whose frames are in `frames` (views outside the chunk are skipped, as the
    /// grounding skips them). A view's distance weight uses the median depth in its box.
    pub fn new(object: &ChunkObject, frames: &'a [Frame], config: MultiViewConfig) -> Self {
        let mut views = Vec::with_capacity(object.views.len());
        for v in &object.views {
            let Some(frame) = frames.get(v.frame) else { continue };
            let b = v.box_px;
            let (w, h) = (f64::from(frame.depth.width()), f64::from(frame.depth.height()));
            let mx = (config.box_margin * b.width_px()).max(config.box_margin_px);
            let my = (config.box_margin * b.height_px()).max(config.box_margin_px);
            let e = config.border_px;
            let border_cut = b.x_min <= e || b.y_min <= e || b.x_max >= w - 1.0 - e || b.y_max >= h - 1.0 - e;
            let depth = box_median_depth(frame, [b.x_min, b.y_min, b.x_max, b.y_max]);
            let weight = if config.view_weighting {
                let far = depth.map_or(1.0, |d| 1.0 / (1.0 + (d / config.far_m).powi(2)));
                far * if border_cut { config.border_weight } else { 1.0 }
            } else {
                1.0
            };
            views.push(View {
                frame,
                camera_from_world: frame.world_from_camera.inverse(),
                bx: [b.x_min - mx, b.y_min - my, b.x_max + mx, b.y_max + my],
                weight,
                border_cut,
            });
        }
        Self { views, config }
    }

    /// Number of views.
    pub fn len(&self) -> usize {
        self.views.len()
    }

    /// Whether there are none.
    pub fn is_empty(&self) -> bool {
        self.views.is_empty()
    }

    /// Share of the views cut by the image border.
    pub fn border_cut_share(&self) -> f64 {
        if self.views.is_empty() {
            return 0.0;
        }
        self.views.iter().filter(|v| v.border_cut).count() as f64 / self.views.len() as f64
    }

    /// Mean weight of the views.
    pub fn mean_weight(&self) -> f64 {
        if self.views.is_empty() {
            return 0.0;
        }
        self.views.iter().map(|v| v.weight).sum::<f64>() / self.views.len() as f64
    }

    /// The views' votes on a world point, leaving out view `skip`.
    pub fn vote(&self, p: &Point3<f64>, skip: Option<usize>) -> Votes {
        let mut votes = Votes::default();
        for (i, v) in self.views.iter().enumerate() {
            if Some(i) == skip {
                continue;
            }
            votes.add(self.vote_of(v, p));
        }
        votes
    }

    fn vote_of(&self, v: &View<'_>, p: &Point3<f64>) -> Votes {
        let pc = v.camera_from_world * p;
        let none = Votes::default();
        if pc.z <= 0.05 {
            return none;
        }
        let k = &v.frame.intrinsics;
        let Some(px) = k.project(&pc) else { return none };
        let Some((u, r)) = k.pixel_index(&px) else { return none };
        let Some(d) = v.frame.depth.get(u, r).filter(|d| *d > 0.0) else { return none };
        let d = f64::from(d);
        let tol = self.config.depth_tolerance_abs_m + self.config.depth_tolerance_rel * pc.z;
        if pc.z > d + tol {
            return none;
        }
        let inside = px.x >= v.bx[0] && px.x <= v.bx[2] && px.y >= v.bx[1] && px.y <= v.bx[3];
        if pc.z >= d - tol && inside {
            Votes { agree: v.weight, disagree: 0.0, agreeing: 1 }
        } else {
            Votes { agree: 0.0, disagree: v.weight, agreeing: 0 }
        }
    }

    /// Carving: indices of the points to keep and, per kept point, the mean weight of the views that saw
    /// it in the box (1 where none did: the point stays at full weight).
    pub fn carve(&self, points: &[Point3<f32>]) -> (Vec<usize>, Vec<f32>) {
        let mut keep = Vec::with_capacity(points.len());
        let mut quality = Vec::with_capacity(points.len());
        let mut all_quality = Vec::with_capacity(points.len());
        for (i, p) in points.iter().enumerate() {
            let votes = self.vote(&p.cast::<f64>(), None);
            let q = if votes.agreeing > 0 { (votes.agree / f64::from(votes.agreeing)) as f32 } else { 1.0 };
            all_quality.push(q);
            if !self.config.carving || votes.disagree <= self.config.carve_ratio * votes.agree {
                keep.push(i);
                quality.push(q);
            }
        }
        if (keep.len() as f64) < self.config.carve_keep_share * points.len() as f64 {
            return ((0..points.len()).collect(), all_quality);
        }
        (keep, quality)
    }

    /// How the other views vote on a candidate layer of view `view` (index among the object's views):
    /// the balance of their votes over a sample of its pixels, back-projected.
    pub fn layer_agreement(&self, view: usize, grounding: &Grounding) -> LayerScore {
        let Some(v) = self.views.get(view) else { return LayerScore::default() };
        let points = sample_points(v.frame, grounding, self.config.layer_samples);
        let mut votes = Votes::default();
        for p in &points {
            votes.add(self.vote(p, Some(view)));
        }
        LayerScore { votes, points }
    }
    /// The candidate layer of view `view` (index among the object's views) that the object is on: the
    /// one the other views agree with, off structural surfaces (`is_structural`), that stays inside
    /// its box and spans it, with the densest (rank 0) preferred where the views are silent:
    ///
    /// `score = vote balance - structural_penalty * structural share - continuation_penalty *
    /// continuation + coverage_bonus * coverage (+ density_prior for rank 0)`.
    ///
    /// Without [`MultiViewConfig::layer_agreement`], or with one candidate, the densest. `context`
    /// names the object and frame in the debug log.
    pub fn choose_layer(
        &self,
        view: usize,
        candidates: &[Grounding],
        is_structural: impl Fn(&Point3<f64>) -> bool,
        context: impl Fn() -> String,
    ) -> usize {
        let mv = &self.config;
        if candidates.len() <= 1 || !mv.layer_agreement {
            return 0;
        }
        let mut best = (f64::NEG_INFINITY, 0usize);
        for (rank, c) in candidates.iter().enumerate() {
            let score = self.layer_agreement(view, c);
            let n = score.points.len().max(1) as f64;
            let structural = score.points.iter().filter(|p| is_structural(p)).count() as f64 / n;
            let s = score.votes.balance()
                - mv.structural_penalty * structural
                - mv.continuation_penalty * f64::from(c.continuation)
                + mv.coverage_bonus * f64::from(c.coverage)
                + if rank == 0 { mv.density_prior } else { 0.0 };
            tracing::debug!(
                "{}: layer {rank} at {:.2} m, {} px: balance {:.2}, structural {:.2}, continuation {:.2}, \
                 coverage {:.2}, score {s:.2}",
                context(),
                c.seed_depth_m,
                c.pixels,
                score.votes.balance(),
                structural,
                c.continuation,
                c.coverage
            );
            if s > best.0 {
                best = (s, rank);
            }
        }
        best.1
    }
}

/// The other views' verdict on a candidate layer, with the sampled world points.
#[derive(Debug, Clone, Default)]
pub struct LayerScore {
    /// Summed votes.
    pub votes: Votes,
    /// The sampled points, world frame.
    pub points: Vec<Point3<f64>>,
}

/// Up to `n` pixels of a grounding's mask, evenly spread, back-projected to the world.
fn sample_points(frame: &Frame, g: &Grounding, n: usize) -> Vec<Point3<f64>> {
    let Some(PixelRect { x0, y0, x1, y1 }) = g.mask_rect.or_else(|| g.mask.bounding_rect()) else {
        return Vec::new();
    };
    let mut total = 0usize;
    for v in y0..y1 {
        for u in x0..x1 {
            total += usize::from(g.mask.get(u, v));
        }
    }
    let total = total.max(1);
    let step = (total / n.max(1)).max(1);
    let mut out = Vec::with_capacity(n);
    let mut seen = 0usize;
    for v in y0..y1 {
        for u in x0..x1 {
            if !g.mask.get(u, v) {
                continue;
            }
            if seen.is_multiple_of(step)
                && let Some(d) = frame.depth.get(u, v).filter(|d| *d > 0.0)
            {
                let pc = frame.intrinsics.unproject(f64::from(u), f64::from(v), f64::from(d));
                out.push(frame.world_from_camera * pc);
            }
            seen += 1;
        }
    }
    out
}

/// Median valid depth over a sparse grid of the box, metres.
fn box_median_depth(frame: &Frame, b: [f64; 4]) -> Option<f64> {
    let (w, h) = (frame.depth.width(), frame.depth.height());
    let c = |x: f64, m: u32| (x.max(0.0) as u32).min(m.saturating_sub(1));
    let (x0, y0, x1, y1) = (c(b[0], w), c(b[1], h), c(b[2], w), c(b[3], h));
    let step = (((x1 - x0) * (y1 - y0)) as f64 / 400.0).sqrt().max(1.0) as usize;
    let mut d: Vec<f32> = Vec::new();
    for v in (y0..=y1).step_by(step) {
        for u in (x0..=x1).step_by(step) {
            if let Some(z) = frame.depth.get(u, v).filter(|z| *z > 0.0) {
                d.push(z);
            }
        }
    }
    if d.is_empty() {
        return None;
    }
    d.sort_by(f32::total_cmp);
    Some(f64::from(d[d.len() / 2]))
}

#[cfg(test)]
mod tests {
    use super::*;
    use zing3d_geometry::nalgebra::{Translation3, UnitQuaternion};
    use zing3d_geometry::{Mask, PinholeIntrinsics};
    use zing3d_scene2d::{ObjectView, PixelBox};

    /// Two cameras 1 m apart looking along +z at a wall at z = 3 with a 0.4 m cube face at z = 1.5,
    /// centred at x = 0.5 (between the cameras).
    fn frames() -> Vec<Frame> {
        let (w, h) = (120u32, 90u32);
        let k = PinholeIntrinsics::new(w, h, 100.0, 100.0, 59.5, 44.5).unwrap();
        [0.0, 1.0]
            .iter()
            .enumerate()
            .map(|(i, &x)| {
                let pose = Pose::from_parts(Translation3::new(x, 0.0, 0.0), UnitQuaternion::identity());
                let mut d = vec![3.0f32; (w * h) as usize];
                for v in 0..h {
                    for u in 0..w {
                        let ray = k.unproject(f64::from(u), f64::from(v), 1.0);
                        let p = pose.translation.vector + ray.coords * 1.5;
                        if (0.3..0.7).contains(&p.x) && (-0.2..0.2).contains(&p.y) {
                            d[(v * w + u) as usize] = 1.5;
                        }
                    }
                }
                crate::test_frame::test_frame(i, d, k, pose)
            })
            .collect()
    }

    fn cube_box(f: &Frame) -> PixelBox {
        let k = &f.intrinsics;
        let cam = f.world_from_camera.inverse();
        let mut b = PixelBox { x_min: f64::MAX, y_min: f64::MAX, x_max: f64::MIN, y_max: f64::MIN };
        for x in [0.3, 0.7] {
            for y in [-0.2, 0.2] {
                let px = k.project(&(cam * Point3::new(x, y, 1.5))).unwrap();
                b.x_min = b.x_min.min(px.x);
                b.x_max = b.x_max.max(px.x);
                b.y_min = b.y_min.min(px.y);
                b.y_max = b.y_max.max(px.y);
            }
        }
        b
    }

    fn object(frames: &[Frame]) -> ChunkObject {
        ChunkObject {
            id: 1,
            label: "box".into(),
            description: String::new(),
            category: String::new(),
            room_type: String::new(),
            views: frames
                .iter()
                .enumerate()
                .map(|(i, f)| ObjectView { frame: i, box_2d: [0.0; 4], box_px: cube_box(f), mask: None })
                .collect(),
        }
    }

    #[test]
    fn views_agree_on_the_object_and_carve_the_wall_behind_it() {
        let f = frames();
        let views = ObjectViews::new(&object(&f), &f, MultiViewConfig::default());
        assert_eq!(views.len(), 2);
        // The cube's face: both views see it in their boxes.
        let on = views.vote(&Point3::new(0.5, 0.0, 1.5), None);
        assert_eq!(on.agreeing, 2);
        assert!(on.balance() > 0.99);
        // The wall just beside the cube as seen from camera 0 (inside camera 0's box, grown): camera 1
        // sees that spot outside its box.
        let wall = Point3::new(0.8 * 2.0, 0.0, 3.0);
        let from_other = views.vote(&wall, Some(0));
        assert!(from_other.disagree > 0.0 && from_other.agree == 0.0, "{from_other:?}");
        // A point in mid-air in front of the wall: camera 1 sees past it.
        let air = views.vote(&Point3::new(1.0, 0.0, 2.2), Some(0));
        assert!(air.disagree > 0.0);
        // Carving keeps the cube, drops the wall points.
        let pts = [Point3::new(0.5f32, 0.0, 1.5), Point3::new(0.45, 0.1, 1.5), Point3::new(1.6, 0.0, 3.0)];
        let (keep, _) = views.carve(&pts);
        assert_eq!(keep, vec![0, 1]);
        // Switched off, nothing is carved.
        let off = ObjectViews::new(&object(&f), &f, MultiViewConfig { carving: false, ..Default::default() });
        assert_eq!(off.carve(&pts).0.len(), 3);
    }

    #[test]
    fn a_layer_on_the_object_scores_above_a_layer_on_the_background() {
        let f = frames();
        let views = ObjectViews::new(&object(&f), &f, MultiViewConfig::default());
        let (w, h) = (120u32, 90u32);
        let b = cube_box(&f[0]);
        let mut on = Mask::new(w, h);
        let mut behind = Mask::new(w, h);
        for v in 0..h {
            for u in 0..w {
                let inside = f64::from(u) >= b.x_min - 8.0 && f64::from(u) <= b.x_max + 8.0;
                let inside = inside && f64::from(v) >= b.y_min - 8.0 && f64::from(v) <= b.y_max + 8.0;
                if !inside {
                    continue;
                }
                if f[0].depth.get(u, v) == Some(1.5) {
                    on.set(u, v, true);
                } else {
                    behind.set(u, v, true);
                }
            }
        }
        let g = |m: Mask| Grounding {
            pixels: m.count(),
            mask: m,
            seed_depth_m: 1.5,
            continuation: 0.0,
            coverage: 1.0,
            mask_rect: None,
        };
        let s_on = views.layer_agreement(0, &g(on));
        let s_behind = views.layer_agreement(0, &g(behind));
        assert!(s_on.votes.balance() > 0.9, "{:?}", s_on.votes);
        assert!(s_behind.votes.balance() < 0.0, "{:?}", s_behind.votes);
    }

    #[test]
    fn border_cut_and_far_views_weigh_less() {
        let f = frames();
        let mut o = object(&f);
        o.views[1].box_px.x_min = 0.0;
        let views = ObjectViews::new(&o, &f, MultiViewConfig::default());
        assert!((views.border_cut_share() - 0.5).abs() < 1e-9);
        assert!(views.views[1].weight < 0.5 * views.views[0].weight);
        let flat = ObjectViews::new(&o, &f, MultiViewConfig { view_weighting: false, ..Default::default() });
        assert_eq!(flat.mean_weight(), 1.0);
    }

    #[test]
    fn multiview_settings_out_of_range_are_refused_by_their_path() {
        crate::config::assert_refuses(
            MultiViewConfig::validate,
            &[
                ("multiview.carve_ratio", &|c| c.carve_ratio = f64::NAN),
                ("multiview.carve_ratio", &|c| c.carve_ratio = 0.0),
                ("multiview.carve_keep_share", &|c| c.carve_keep_share = 1.5),
                ("multiview.border_weight", &|c| c.border_weight = -0.1),
                ("multiview.depth_tolerance_abs_m", &|c| c.depth_tolerance_abs_m = f64::INFINITY),
                ("multiview.layer_samples", &|c| c.layer_samples = 0),
                ("multiview.far_m", &|c| c.far_m = -1.0),
            ],
        );
    }
}
