//! Grounding: from a 2D object view (a box, maybe a mask) to the pixels of the object itself.
//!
//! - [`BoxDepthGrounder`] (the default, no model): inside the box, the object's own depth layer. Alone,
//!   the seed depth is the densest depth interval among the pixels of the box's central half; as
//!   [`Grounder::candidates`] it offers the few densest layers (of the centre, then of the whole box),
//!   and the mapper picks the one the chunk's other views agree with. The mask grows from
//!   seed pixels through 4-neighbours, stopping at depth discontinuities and at depths farther from the
//!   seed than the object can be deep (its box's metric size); pixels at depth edges (mixed pixels) are
//!   dropped.
//! - [`MaskGrounder`]: the VLM's own mask (Gemini 2.5), restricted to the same depth layer and with depth
//!   edges dropped; falls back to the box when a view has no mask.
//! - [`InstanceGrounder`]: ground-truth instance ids (Habitat dumps, synthetic scenes): the dominant id in
//!   the box's central half; falls back to the box when a frame has no instance image.
//!
//! A model-based grounder (Grounded-SAM 2, SAM) implements the same [`Grounder`] trait.

use std::borrow::Cow;

use serde::{Deserialize, Serialize};
use zing3d_geometry::{DepthImage, Frame, Mask, PixelRect};
use zing3d_scene2d::{ChunkObject, MASK_THRESHOLD, ObjectView, PixelBox};

use crate::depth_layers::{NEAREST_LAYER_DEPTH_M, dominant_depths, valley_between};

/// A view's grounded pixels.
#[derive(Debug, Clone)]
pub struct Grounding {
    /// The object's pixels (valid depth only).
    pub mask: Mask,
    /// Number of pixels in the mask.
    pub pixels: usize,
    /// The depth layer's seed depth, metres.
    pub seed_depth_m: f32,
    /// How much of the box's edge (where it is not the image border) the layer's surface crosses,
    /// continuing outside the box at the same depth, in `[0, 1]`: near 0 for an object inside its box,
    /// high for a surface behind or beside it (carpet, wall, the bed beside a nightstand).
    pub continuation: f32,
    /// The mask's bounding rectangle over the box's area, in `[0, 1]`: an object spans its box; a
    /// fragment of it does not.
    pub coverage: f32,
    /// The mask's bounding rectangle `[x0, x1) x [y0, y1)` when the grounder knows it (saves a scan of
    /// the whole image).
    pub mask_rect: Option<PixelRect>,
}

/// Turns a 2D view of an object into its pixels.
pub trait Grounder: Send + Sync {
    /// The grounder's name for reports.
    fn name(&self) -> &'static str;
    /// The object's pixels in `frame`, or `None` when there are none worth lifting.
    fn ground(&self, frame: &Frame, view: &ObjectView) -> Option<Grounding>;
    /// Candidate groundings of the view, most likely first, for a caller that can choose among them
    /// with other evidence (the chunk's other views). The default offers [`Grounder::ground`] only.
    fn candidates(&self, frame: &Frame, view: &ObjectView) -> Vec<Grounding> {
        self.ground(frame, view).into_iter().collect()
    }
}

/// Which grounder to use.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, Default)]
#[serde(rename_all = "kebab-case")]
pub enum GroundingKind {
    /// Box plus depth layer, no model.
    BoxDepth,
    /// The VLM's masks, box plus depth where there is none.
    Mask,
    /// Dataset instance ids, box plus depth where there are none.
    Instance,
    /// The chunk's class-agnostic 3D segments, which the boxes vote on (`segments` settings): the
    /// default. A single view without its chunk ([`Grounder`]) falls back to box plus depth.
    #[default]
    Segments,
}

impl GroundingKind {
    /// Every grounder.
    pub const ALL: [Self; 4] = [Self::BoxDepth, Self::Segments, Self::Mask, Self::Instance];

    /// The name in settings files and on the command line: `box-depth`, `segments`, `mask`,
    /// `instance`.
    pub fn name(self) -> &'static str {
        match self {
            Self::BoxDepth => "box-depth",
            Self::Segments => "segments",
            Self::Mask => "mask",
            Self::Instance => "instance",
        }
    }

    /// Other names accepted (`box` for `box-depth`).
    pub fn aliases(self) -> &'static [&'static str] {
        match self {
            Self::BoxDepth => &["box"],
            Self::Segments => &["segment"],
            Self::Mask | Self::Instance => &[],
        }
    }

    /// What the grounder uses, one line (for `--help`).
    pub fn summary(self) -> &'static str {
        match self {
            Self::BoxDepth => "the VLM's box and the depth layer inside it, no model",
            Self::Segments => {
                "class-agnostic 3D segments of each chunk that the VLM's boxes vote on, no model"
            }
            Self::Mask => "the VLM's masks, box and depth where there is none",
            Self::Instance => "the dataset's instance ids, box and depth where there are none",
        }
    }

    /// Parses a name or an alias.
    pub fn from_name(name: &str) -> Option<Self> {
        Self::ALL.into_iter().find(|k| k.name() == name || k.aliases().contains(&name))
    }
}

/// Settings of the box-depth layer search, shared by all grounders.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(default)]
pub struct DepthLayerConfig {
    /// Fraction of the box (per side) that is *not* central: 0.25 keeps the central half.
    pub center_margin: f32,
    /// Width of the densest-interval search at 1 m, metres; grows linearly with depth.
    pub layer_width_m: f32,
    /// Largest depth step between neighbouring pixels of one surface: `abs + rel * depth`, metres.
    pub discontinuity_abs_m: f32,
    /// Relative part of the discontinuity threshold.
    pub discontinuity_rel: f32,
    /// The object's depth extent is at most this times its box's larger metric side.
    pub depth_extent_factor: f32,
    /// Views with fewer grounded pixels are ignored.
    pub min_pixels: usize,
    /// Work on every n-th pixel in both directions (masks hold only those pixels; lifting samples the
    /// same grid). At 2 the pixel footprint stays well under a 2 cm voxel up to 4 m, and grounding and
    /// lifting do a quarter of the work.
    pub pixel_stride: u32,
    /// Candidate depth layers offered per view (the densest intervals of the box's depths): the mapper
    /// picks one by agreement with the chunk's other views and the scene's structure. 1 keeps only the
    /// densest, as a single-view grounder must.
    pub max_layers: usize,
    /// A further candidate layer holds at least this share of the sampled depths.
    pub min_layer_share: f32,
}

impl Default for DepthLayerConfig {
    fn default() -> Self {
        Self {
            center_margin: 0.25,
            layer_width_m: 0.06,
            discontinuity_abs_m: 0.02,
            discontinuity_rel: 0.02,
            depth_extent_factor: 1.0,
            min_pixels: 50,
            pixel_stride: 2,
            max_layers: 3,
            min_layer_share: 0.12,
        }
    }
}

impl DepthLayerConfig {
    /// Checks ranges: `center_margin` in `[0, 0.5)`, widths and the extent factor positive, the
    /// relative discontinuity not negative, `pixel_stride` in `[1, 8]`, `max_layers` in `[1, 5]`,
    /// `min_layer_share` in `[0, 1)`, `min_pixels` at least 1.
    ///
    /// # Errors
    /// The first value out of range, named by its path in the settings file.
    pub fn validate(&self) -> Result<(), String> {
        use crate::config::{at_least, non_negative, positive, within, within_below};
        within_below("depth_layer.center_margin", self.center_margin, 0.0, 0.5)?;
        positive("depth_layer.layer_width_m", self.layer_width_m)?;
        positive("depth_layer.discontinuity_abs_m", self.discontinuity_abs_m)?;
        non_negative("depth_layer.discontinuity_rel", self.discontinuity_rel)?;
        positive("depth_layer.depth_extent_factor", self.depth_extent_factor)?;
        at_least("depth_layer.min_pixels", self.min_pixels, 1)?;
        within("depth_layer.pixel_stride", self.pixel_stride, 1, 8)?;
        within("depth_layer.max_layers", self.max_layers, 1, 5)?;
        within_below("depth_layer.min_layer_share", self.min_layer_share, 0.0, 1.0)?;
        Ok(())
    }

    fn discontinuity(&self, d: f32) -> f32 {
        self.discontinuity_abs_m + self.discontinuity_rel * d
    }
}

/// Integer pixel rectangle `[x0, x1) x [y0, y1)` of a box, clipped to the image.
fn rect(b: &PixelBox, w: u32, h: u32) -> PixelRect {
    let c = |v: f64, max: u32| (v.max(0.0).min(f64::from(max))) as u32;
    let (x0, x1) = (c(b.x_min.floor(), w), c(b.x_max.ceil(), w));
    let (y0, y1) = (c(b.y_min.floor(), h), c(b.y_max.ceil(), h));
    PixelRect::new(x0, y0, x1.max(x0), y1.max(y0))
}

/// The central part of a rectangle, `margin` of its size in from each side (at least one pixel).
fn central(r: PixelRect, margin: f32) -> PixelRect {
    let PixelRect { x0, y0, x1, y1 } = r;
    let mx = ((x1 - x0) as f32 * margin) as u32;
    let my = ((y1 - y0) as f32 * margin) as u32;
    PixelRect::new(x0 + mx, y0 + my, (x1 - mx).max(x0 + mx + 1).min(x1), (y1 - my).max(y0 + my + 1).min(y1))
}

/// Grows the object's depth layer inside `allowed` pixels (row-major within `r`) from seed pixels.
fn grow_layer<F: Fn(u32, u32) -> bool>(
    depth: &DepthImage,
    r: PixelRect,
    allowed: &F,
    seed_region: PixelRect,
    seed_depth: f32,
    bounds_m: (f32, f32),
    cfg: &DepthLayerConfig,
) -> Grown {
    let (w, h) = (depth.width(), depth.height());
    let mut bounds: Option<PixelRect> = None;
    let data = depth.as_slice();
    let at = |u: u32, v: u32| data[(v * w + u) as usize];
    let mut mask = Mask::new(w, h);
    let mut crossings = 0usize;
    let PixelRect { x0, y0, x1, y1 } = r;
    let s = cfg.pixel_stride.max(1);
    let mut visited = vec![false; ((x1 - x0) * (y1 - y0)) as usize];
    let idx = |u: u32, v: u32| ((v - y0) * (x1 - x0) + (u - x0)) as usize;
    let on_grid = |a: u32| a.div_ceil(s) * s;
    let layer_tol = cfg.layer_width_m * seed_depth.max(NEAREST_LAYER_DEPTH_M);
    let mut stack: Vec<(u32, u32)> = Vec::new();
    let mut kept = 0usize;
    let PixelRect { x0: sx0, y0: sy0, x1: sx1, y1: sy1 } = seed_region;
    for v in (on_grid(sy0)..sy1).step_by(s as usize) {
        for u in (on_grid(sx0)..sx1).step_by(s as usize) {
            let d = at(u, v);
            if d > 0.0 && (d - seed_depth).abs() <= layer_tol && allowed(u, v) {
                visited[idx(u, v)] = true;
                stack.push((u, v));
            }
        }
    }
    while let Some((u, v)) = stack.pop() {
        let d = at(u, v);
        // Neighbours on the stride grid are `s` pixels apart: a surface's depth step grows with them.
        let step = cfg.discontinuity(d) * s as f32;
        let neighbours = [(u.wrapping_sub(s), v), (u + s, v), (u, v.wrapping_sub(s)), (u, v + s)];
        // Mixed pixels at depth edges (a jump to any grid neighbour) are grown through but not kept.
        let mut edge = false;
        for (nu, nv) in neighbours {
            if nu >= w || nv >= h {
                continue;
            }
            let nd = at(nu, nv);
            if nd > 0.0 && (nd - d).abs() > MIXED_PIXEL_JUMPS * step {
                edge = true;
            }
            let outside = nu < x0 || nu >= x1 || nv < y0 || nv >= y1;
            if outside && nd > 0.0 && (nd - d).abs() <= step {
                crossings += 1;
            }
            if outside || visited[idx(nu, nv)] {
                continue;
            }
            if nd > 0.0 && (nd - d).abs() <= step && nd >= bounds_m.0 && nd <= bounds_m.1 && allowed(nu, nv) {
                visited[idx(nu, nv)] = true;
                stack.push((nu, nv));
            }
        }
        if !edge {
            mask.set(u, v, true);
            kept += 1;
            bounds = Some(bounds.map_or(PixelRect::new(u, v, u + 1, v + 1), |b| {
                PixelRect::new(b.x0.min(u), b.y0.min(v), b.x1.max(u + 1), b.y1.max(v + 1))
            }));
        }
    }
    // Grid positions along the box's edges that have an outside (are not the image border).
    let across = |a: u32, b: u32| u64::from(b.saturating_sub(a).div_ceil(s));
    let mut perimeter = 0u64;
    if y0 >= s {
        perimeter += across(x0, x1);
    }
    if y1 + s <= h {
        perimeter += across(x0, x1);
    }
    if x0 >= s {
        perimeter += across(y0, y1);
    }
    if x1 + s <= w {
        perimeter += across(y0, y1);
    }
    let continuation =
        if perimeter > 0 { (crossings as f64 / perimeter as f64).min(1.0) as f32 } else { 0.0 };
    Grown { mask, pixels: kept * (s * s) as usize, continuation, rect: bounds }
}

/// What [`grow_layer`] grew: the mask, its pixels (grid pixels times the stride's area), its
/// continuation beyond the box and its bounding rectangle.
struct Grown {
    mask: Mask,
    pixels: usize,
    continuation: f32,
    rect: Option<PixelRect>,
}

/// The depth layer of the object inside its box, restricted to `allowed` pixels.
fn depth_layer<F: Fn(u32, u32) -> bool>(
    frame: &Frame,
    view: &ObjectView,
    cfg: &DepthLayerConfig,
    allowed: &F,
) -> Option<Grounding> {
    depth_layers(frame, view, cfg, allowed, 1).into_iter().next()
}

/// Up to `max_layers` candidate depth layers inside the box, densest first: the layers of the box's
/// central part, then of the whole box (a border-cut or slatted object may not fill the centre).
fn depth_layers<F: Fn(u32, u32) -> bool>(
    frame: &Frame,
    view: &ObjectView,
    cfg: &DepthLayerConfig,
    allowed: &F,
    max_layers: usize,
) -> Vec<Grounding> {
    let depth = &frame.depth;
    let (w, h) = (depth.width(), depth.height());
    let r = rect(&view.box_px, w, h);
    if r.is_empty() {
        return Vec::new();
    }
    let mut seed_region = central(r, cfg.center_margin);
    let collect_every = |reg: PixelRect, step: usize| {
        let mut v = Vec::new();
        for y in (reg.y0..reg.y1).step_by(step) {
            for x in (reg.x0..reg.x1).step_by(step) {
                let d = depth.get(x, y).unwrap_or(0.0);
                if d > 0.0 && allowed(x, y) {
                    v.push(d);
                }
            }
        }
        v
    };
    // Depth samples on a grid of about `MAX_SAMPLES` points at most (and at most the pixel stride
    // apart): enough for the histogram's peaks and valleys, cheap for a box that fills the image.
    let step_for = |reg: PixelRect| {
        let area = reg.area() as f64;
        ((area / MAX_SAMPLES).sqrt().ceil() as usize).clamp(1, cfg.pixel_stride.max(1) as usize)
    };
    let mut samples = collect_every(seed_region, step_for(seed_region));
    if samples.len() < MIN_SEED_SAMPLES {
        seed_region = r;
        samples = collect_every(r, 1);
    }
    let mut seeds: Vec<(f32, PixelRect)> =
        dominant_depths(samples, cfg.layer_width_m, max_layers, cfg.min_layer_share)
            .into_iter()
            .map(|d| (d, seed_region))
            .collect();
    let mut whole = collect_every(r, step_for(r));
    whole.sort_by(f32::total_cmp);
    // The whole box's surfaces, once: the first `max_layers` complete the candidates (a border-cut or
    // slatted object may not fill the centre), one more serves the valley test.
    let whole_seeds = dominant_depths(whole.clone(), cfg.layer_width_m, max_layers + 1, cfg.min_layer_share);
    let distinct = |seeds: &[(f32, PixelRect)], d: f32| {
        seeds.iter().all(|(s, _)| (s - d).abs() > cfg.layer_width_m * d.max(NEAREST_LAYER_DEPTH_M))
    };
    if seed_region != r {
        for &d in whole_seeds.iter().take(max_layers) {
            if seeds.len() < max_layers && distinct(&seeds, d) {
                seeds.push((d, r));
            }
        }
    }
    let k = &frame.intrinsics;
    let mut out = Vec::new();
    let mut all_seeds = seeds.clone();
    for &d in &whole_seeds {
        if distinct(&all_seeds, d) {
            all_seeds.push((d, r));
        }
    }
    // The object is about as deep as its box is wide: bound a layer by the box's metric size.
    let bounds_of = |seed: f32| {
        let size_m = (view.box_px.width_px() / k.fx).max(view.box_px.height_px() / k.fy) as f32 * seed;
        let max_offset =
            (cfg.depth_extent_factor * size_m).max(MIN_EXTENT_DISCONTINUITIES * cfg.discontinuity(seed));
        (seed - max_offset, seed + max_offset)
    };
    let grow = |seed: f32, region, bounds| {
        let Grown { mask, pixels, continuation, rect: mask_rect } =
            grow_layer(depth, r, allowed, region, seed, bounds, cfg);
        let coverage =
            mask_rect.map_or(0.0, |m| (m.area() as f64 / (r.area() as f64).max(1.0)).min(1.0) as f32);
        Grounding { mask, pixels, seed_depth_m: seed, continuation, coverage, mask_rect }
    };
    // Layers are grown on demand: a seed's unbounded layer only where its continuation is needed
    // (it sits across a valley from a candidate), a candidate's once more where it gets bounded.
    let mut grown: Vec<Option<Grounding>> = vec![None; all_seeds.len()];
    for (i, &(seed, region)) in seeds.iter().enumerate() {
        // A background surface in the box (one that runs out of it), across a valley of the depth
        // histogram, owns the depths beyond the valley's middle: a depth ramp at the edge between the
        // two (mixed pixels, smoothed sensor edges) must not carry this layer onto it. Parts of one
        // object (a chair's seat and back) are not cut apart: neither runs out of a loose box.
        let mut bounds = bounds_of(seed);
        for (j, &(other, other_region)) in all_seeds.iter().enumerate() {
            if j == i || !valley_between(&whole, seed, other, cfg.layer_width_m) {
                continue;
            }
            let layer = grown[j].get_or_insert_with(|| grow(other, other_region, bounds_of(other)));
            if layer.continuation >= BACKGROUND_CONTINUATION {
                let mid = (seed + other) / 2.0;
                if other > seed {
                    bounds.1 = bounds.1.min(mid);
                } else {
                    bounds.0 = bounds.0.max(mid);
                }
            }
        }
        let g = if bounds == bounds_of(seed) {
            grown[i].take().unwrap_or_else(|| grow(seed, region, bounds))
        } else {
            grow(seed, region, bounds)
        };
        if g.pixels >= cfg.min_pixels {
            out.push(g);
        }
    }
    out
}

/// Depth samples taken from a box for its histogram, at most (about).
const MAX_SAMPLES: f64 = 6000.0;

/// A pixel whose depth jumps from a grid neighbour's by more than this many growth steps (the
/// discontinuity that stops growth) is a mixed pixel at a depth edge, half foreground, half
/// background: it is grown through but not kept. Twice a step leaves a surface's own slope alone.
const MIXED_PIXEL_JUMPS: f32 = 2.0;

/// A layer reaches at least this many discontinuities in front of and behind its seed, however
/// small its box: a small or thin object still spans its sensor's depth noise.
const MIN_EXTENT_DISCONTINUITIES: f32 = 4.0;

/// Fewer valid depth samples than this in the box's centre make no histogram: the whole box is
/// sampled instead (a thin or ring-shaped object, a centre lost to depth holes).
const MIN_SEED_SAMPLES: usize = 10;

/// A layer whose surface crosses at least this share of its box's edge runs out of the box: a
/// background surface, not an object inside a loose box.
const BACKGROUND_CONTINUATION: f32 = 0.5;

/// Box plus depth layer: the model-free default.
#[derive(Debug, Clone, Default)]
pub struct BoxDepthGrounder {
    /// Depth layer settings.
    pub config: DepthLayerConfig,
}

impl Grounder for BoxDepthGrounder {
    fn name(&self) -> &'static str {
        "box-depth"
    }
    fn ground(&self, frame: &Frame, view: &ObjectView) -> Option<Grounding> {
        depth_layer(frame, view, &self.config, &|_, _| true)
    }
    fn candidates(&self, frame: &Frame, view: &ObjectView) -> Vec<Grounding> {
        depth_layers(frame, view, &self.config, &|_, _| true, self.config.max_layers)
    }
}

/// The VLM's masks where a view has one.
#[derive(Debug, Clone, Default)]
pub struct MaskGrounder {
    /// Depth layer settings.
    pub config: DepthLayerConfig,
}

impl Grounder for MaskGrounder {
    fn name(&self) -> &'static str {
        "mask"
    }
    fn ground(&self, frame: &Frame, view: &ObjectView) -> Option<Grounding> {
        // The mask is in colour pixels, as the box is: usable where depth has the colour's size.
        if view.mask.is_some() && frame.color.dimensions() == (frame.depth.width(), frame.depth.height()) {
            depth_layer(frame, view, &self.config, &|u, v| view.mask_at(u, v) > MASK_THRESHOLD)
        } else {
            depth_layer(frame, view, &self.config, &|_, _| true)
        }
    }
}

/// Ground-truth instance ids where a frame has them.
#[derive(Debug, Clone, Default)]
pub struct InstanceGrounder {
    /// Depth layer settings (used for the fallback and the edge test).
    pub config: DepthLayerConfig,
}

impl Grounder for InstanceGrounder {
    fn name(&self) -> &'static str {
        "instance"
    }
    fn ground(&self, frame: &Frame, view: &ObjectView) -> Option<Grounding> {
        let (w, h) = (frame.depth.width(), frame.depth.height());
        let Some(ids) = frame.instances.as_ref().filter(|ids| ids.len() == w as usize * h as usize) else {
            if frame.instances.is_some() {
                tracing::warn!(frame = %frame.name, "instance ids do not cover the depth image; grounding on depth");
            }
            return depth_layer(frame, view, &self.config, &|_, _| true);
        };
        let r = rect(&view.box_px, w, h);
        let c = central(r, self.config.center_margin);
        let mut counts: std::collections::BTreeMap<u32, usize> = std::collections::BTreeMap::new();
        for v in c.y0..c.y1 {
            for u in c.x0..c.x1 {
                let id = ids.get((v * w + u) as usize).copied().unwrap_or(0);
                if id != 0 {
                    *counts.entry(id).or_default() += 1;
                }
            }
        }
        let (&best, _) = counts.iter().max_by_key(|(id, n)| (**n, std::cmp::Reverse(**id)))?;
        depth_layer(frame, view, &self.config, &|u, v| ids.get((v * w + u) as usize) == Some(&best))
    }
}

/// The grounder for a kind, with shared settings.
pub fn grounder(kind: GroundingKind, config: DepthLayerConfig) -> Box<dyn Grounder> {
    match kind {
        GroundingKind::BoxDepth | GroundingKind::Segments => Box::new(BoxDepthGrounder { config }),
        GroundingKind::Mask => Box::new(MaskGrounder { config }),
        GroundingKind::Instance => Box::new(InstanceGrounder { config }),
    }
}

/// The object with its boxes in depth pixels. VLM boxes are drawn on the colour image, which may have
/// its own intrinsics (sensors whose colour is not registered to depth, as 7-Scenes'); a box is mapped
/// through the cameras' shared optical axis. VLM masks of such views are dropped (the box stands in).
pub(crate) fn in_depth_pixels<'a>(object: &'a ChunkObject, frames: &[Frame]) -> Cow<'a, ChunkObject> {
    let differs = |i: usize| frames.get(i).is_some_and(|f| f.color_intrinsics.is_some());
    if !object.views.iter().any(|v| differs(v.frame)) {
        return Cow::Borrowed(object);
    }
    let mut o = object.clone();
    for v in &mut o.views {
        let Some(f) = frames.get(v.frame) else { continue };
        let Some(c) = &f.color_intrinsics else { continue };
        let d = &f.intrinsics;
        let (w, h) = (f64::from(f.depth.width()), f64::from(f.depth.height()));
        let mu = |u: f64| (d.cx + d.fx * (u - c.cx) / c.fx).clamp(0.0, w);
        let mv = |y: f64| (d.cy + d.fy * (y - c.cy) / c.fy).clamp(0.0, h);
        let b = v.box_px;
        v.box_px = zing3d_scene2d::PixelBox {
            x_min: mu(b.x_min),
            y_min: mv(b.y_min),
            x_max: mu(b.x_max),
            y_max: mv(b.y_max),
        };
        v.mask = None;
    }
    Cow::Owned(o)
}

#[cfg(test)]
mod tests {
    use super::*;
    use zing3d_geometry::{PinholeIntrinsics, Pose};

    /// A 100x80 frame: a wall at 3 m with a box-shaped object at 1.5 m covering x 30..70, y 20..60.
    fn frame() -> Frame {
        let (w, h) = (100u32, 80u32);
        let mut d = vec![3.0f32; (w * h) as usize];
        for v in 20..60 {
            for u in 30..70 {
                d[(v * w + u) as usize] = 1.5 + (u as f32 - 30.0) * 0.002;
            }
        }
        let k = PinholeIntrinsics::new(w, h, 80.0, 80.0, 49.5, 39.5).unwrap();
        crate::test_frame::test_frame(0, d, k, Pose::identity())
    }

    fn view(x0: f64, y0: f64, x1: f64, y1: f64) -> ObjectView {
        ObjectView {
            frame: 0,
            box_2d: [0.0; 4],
            box_px: PixelBox { x_min: x0, y_min: y0, x_max: x1, y_max: y1 },
            mask: None,
        }
    }

    #[test]
    fn box_depth_rejects_the_wall_behind_a_loose_box() {
        let f = frame();
        // The box is 10 px too large on every side: the wall shows around the object.
        let full = BoxDepthGrounder { config: DepthLayerConfig { pixel_stride: 1, ..Default::default() } };
        let g = full.ground(&f, &view(20.0, 10.0, 80.0, 70.0)).unwrap();
        assert!((g.seed_depth_m - 1.54).abs() < 0.05, "{}", g.seed_depth_m);
        for v in 0..80 {
            for u in 0..100 {
                if g.mask.get(u, v) {
                    assert!((30..70).contains(&u) && (20..60).contains(&v), "wall pixel {u},{v} kept");
                }
            }
        }
        // Object pixels minus the one-pixel edge band.
        assert!(g.pixels >= 38 * 38 && g.pixels <= 40 * 40, "{}", g.pixels);
        // On the stride-2 grid: only even pixels, the same area within the coarser edge band.
        let coarse = BoxDepthGrounder::default().ground(&f, &view(20.0, 10.0, 80.0, 70.0)).unwrap();
        assert!(!coarse.mask.get(41, 41) && coarse.mask.get(40, 40));
        assert!(coarse.pixels >= 34 * 34 && coarse.pixels <= 40 * 40, "{}", coarse.pixels);
    }

    #[test]
    fn instance_grounder_picks_the_dominant_id() {
        let mut f = frame();
        let mut ids = vec![0u32; 100 * 80];
        for v in 20..60 {
            for u in 30..70 {
                ids[v * 100 + u] = if u < 35 { 9 } else { 4 };
            }
        }
        f.instances = Some(ids);
        let g = InstanceGrounder::default().ground(&f, &view(25.0, 15.0, 75.0, 65.0)).unwrap();
        assert!(!g.mask.get(31, 40) && g.mask.get(50, 40));
    }

    #[test]
    fn a_box_sized_mask_grounds_the_pixels_it_marks() {
        // Hardening issue, item 19: masks are kept at their box's size, not the frame's; the mask
        // grounder reads them in frame pixels through the box.
        let f = frame();
        // The box 20..80 x 10..70; its mask marks the object's right half only (x 50..70).
        let mut v = view(20.0, 10.0, 80.0, 70.0);
        let mut m = image::GrayImage::new(60, 60);
        for y in 10..50 {
            for x in 30..50 {
                m.put_pixel(x, y, image::Luma([255]));
            }
        }
        v.mask = Some(m);
        let config = DepthLayerConfig { pixel_stride: 1, ..Default::default() };
        let g = MaskGrounder { config }.ground(&f, &v).unwrap();
        assert!(g.mask.get(60, 40) && !g.mask.get(40, 40), "only the marked half");
        let whole = BoxDepthGrounder { config }.ground(&f, &view(20.0, 10.0, 80.0, 70.0)).unwrap();
        assert!(g.pixels < whole.pixels * 2 / 3, "{} of {}", g.pixels, whole.pixels);
    }

    #[test]
    fn instance_ids_of_the_wrong_length_fall_back_to_depth() {
        let mut f = frame();
        f.instances = Some(vec![4u32; 17]);
        let g = InstanceGrounder::default().ground(&f, &view(20.0, 10.0, 80.0, 70.0)).unwrap();
        let by_depth = BoxDepthGrounder::default().ground(&f, &view(20.0, 10.0, 80.0, 70.0)).unwrap();
        assert!(g.pixels > 0 && g.mask.get(50, 40) && !g.mask.get(22, 12));
        assert!((g.seed_depth_m - by_depth.seed_depth_m).abs() < 0.05);
    }

    #[test]
    fn empty_or_outside_boxes_ground_nothing() {
        let f = frame();
        assert!(BoxDepthGrounder::default().ground(&f, &view(200.0, 200.0, 300.0, 300.0)).is_none());
        assert!(BoxDepthGrounder::default().ground(&f, &view(10.0, 10.0, 10.0, 10.0)).is_none());
        let mut f2 = frame();
        f2.depth = DepthImage::from_metres(100, 80, vec![0.0; 8000]).unwrap();
        assert!(BoxDepthGrounder::default().ground(&f2, &view(20.0, 10.0, 80.0, 70.0)).is_none());
    }

    #[test]
    fn depth_layer_settings_out_of_range_are_refused_by_their_path() {
        crate::config::assert_refuses(
            DepthLayerConfig::validate,
            &[
                ("depth_layer.center_margin", &|c| c.center_margin = 0.5),
                ("depth_layer.layer_width_m", &|c| c.layer_width_m = f32::NAN),
                ("depth_layer.discontinuity_rel", &|c| c.discontinuity_rel = -0.1),
                ("depth_layer.min_pixels", &|c| c.min_pixels = 0),
                ("depth_layer.pixel_stride", &|c| c.pixel_stride = 9),
                ("depth_layer.max_layers", &|c| c.max_layers = 0),
                ("depth_layer.min_layer_share", &|c| c.min_layer_share = 1.0),
            ],
        );
    }
}
