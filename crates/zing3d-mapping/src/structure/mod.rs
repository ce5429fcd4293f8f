//! Structural surfaces: the floor, the ceiling and walls, learned from every frame with the world's up
//! axis, so that grounding can tell an object from the surfaces behind and under it.
//!
//! Every frame adds a sparse sample of its depth (every `sample_stride`-th pixel) to a column map: the
//! horizontal plane is cut into square cells, and each cell records which height bins its points fell
//! into (a bit per bin, confirmed once two points agree). From the map:
//! - **floor**: the lowest height whose *horizontal* cells (occupied at that height, empty a little above
//!   and below, so a wall or a chair leg does not count) cover at least `min_plane_area_m2`, and that lies
//!   below every camera; the **ceiling** likewise from above, above every camera;
//! - **walls**: cells whose points run continuously down from near the ceiling over `wall_min_span_m`
//!   (the part of a wall behind furniture is never seen), or, where no ceiling was seen, from near the
//!   floor to `wall_min_height_m` above it.
//!
//! - **wall lines** ([`wall_lines`]): straight runs through the cells whose columns rise like a wall
//!   (reaching the top with `wall_line_fill` of the height segments, a looser test than the one
//!   above), at least `wall_line_min_m` long; every cell on such a run with points above the floor
//!   is wall too (a wall seen in pieces, behind a lamp or at a glancing angle).
//!
//! - **storeys** ([`storeys`]): the floors above the lowest (a large surface seen from above with
//!   cameras standing over it), each storey with its own ceiling, walls and wall lines, and the stairs
//!   the cameras' path took between them.
//!
//! A world point is structural when it lies within `surface_margin_m` of its storey's floor or ceiling,
//! or in a wall cell of its storey. Grounding drops an object's structural points unless they are most of the object (a rug,
//! a picture on a wall), see [`StructureConfig::keep_object_share`].

mod storeys;
mod wall_lines;

pub use storeys::{StairSpan, Storey};

use std::collections::{BTreeMap, BTreeSet};

use serde::{Deserialize, Serialize};
use zing3d_geometry::Traversability;
use zing3d_geometry::nalgebra::{Point3, Rotation3, Vector3};
use zing3d_geometry::{Frame, WorldUp};

/// Height bins per cell column (15.4 m at 3 cm: storeys above and below the first camera).
const BINS: usize = 512;
const WORDS: usize = BINS / 64;

/// Settings of the structural-surface model.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(default)]
pub struct StructureConfig {
    /// Learn and remove structural surfaces at all.
    pub enabled: bool,
    /// Look for storeys above the lowest ([`storeys`]).
    pub storeys: bool,
    /// An upper storey's floor lies at least this far above the floor below, metres: above a bed, a
    /// table or a counter, below any storey's height.
    pub min_storey_height_m: f64,
    /// A camera stands on a floor when it is between `camera_clearance_m` and this far above it,
    /// metres (a robot's camera, or a camera held by a person).
    pub max_camera_above_floor_m: f64,
    /// An upper storey has at least this many points of the cameras' path standing over it (one per
    /// 0.1 m moved): a camera walked there.
    pub storey_min_cameras: u32,
    /// Below an upper storey, a storey's ceiling lies at least this far above its floor, metres.
    pub storey_ceiling_min_m: f64,
    /// A camera is level on a storey within this of the camera height usual there, metres; the
    /// stairs are where the path leaves one level and reaches another.
    pub stair_level_tolerance_m: f64,
    /// Horizontal cell size, metres. 10 cm keeps a wall's band of cells narrow while a room of 10 x 10 m
    /// is only 10,000 cells.
    pub cell_m: f64,
    /// Height bin, metres. 3 cm resolves a floor from a rug on it while 256 bins span 7.7 m.
    pub bin_m: f64,
    /// Every n-th pixel of a frame in both directions is sampled: a coarse sample is enough for surfaces
    /// metres wide (4,800 points of a 640 x 480 frame at 8).
    pub sample_stride: u32,
    /// Depth beyond this is not sampled (noise grows with the square of depth), metres.
    pub max_depth_m: f32,
    /// A horizontal surface this large is a floor or a ceiling: larger than tables and counters
    /// (1-2 m^2), smaller than the floor seen in any room-scale sequence.
    pub min_plane_area_m2: f64,
    /// A horizontal cell is empty this far above and below its surface, metres (walls and legs are not).
    pub plane_clearance_m: f64,
    /// The floor lies at least this far below the lowest camera, the ceiling this far above the highest:
    /// a camera is inside the room, and a table top under a hand-held camera is not a floor.
    pub camera_clearance_m: f64,
    /// Points this close to the floor or the ceiling are structural, metres (depth noise at 3-4 m).
    pub surface_margin_m: f64,
    /// Where no ceiling was seen, a wall runs at least this high above the floor, metres: higher than a
    /// fridge or a wardrobe.
    pub wall_min_height_m: f64,
    /// A wall column starts within this of the floor and ends within this of the ceiling, metres.
    pub wall_end_slack_m: f64,
    /// Where a ceiling was seen, a wall column holds points over at least this height below it (less
    /// where the room is lower), metres: more than a shelf or a cabinet top shows below a ceiling,
    /// less than a fridge leaves of the wall above it.
    pub wall_min_span_m: f64,
    /// Share of a wall column's height segments that hold points (a wall is continuous; furniture
    /// stacked in front of one is not).
    pub wall_fill: f64,
    /// Height segment of the wall test, metres: coarser than the bins, so that a sparse sample of a
    /// far wall still fills it.
    pub wall_segment_m: f64,
    /// Join the pieces of straight walls: cells on a straight run of wall-like columns are walls.
    pub wall_lines: bool,
    /// A column is wall-like (a candidate of a wall line) when it reaches the wall's top and this share
    /// of its height segments hold points: looser than `wall_fill`, as one column of a wall seen at a
    /// glancing angle is holed, and a line needs many of them.
    pub wall_line_fill: f64,
    /// A wall line holds at least this length of wall-like cells, metres: longer than a wardrobe or a
    /// bookcase is wide.
    pub wall_line_min_m: f64,
    /// A wall line is cut where its wall-like cells leave a gap over this, metres (a wall behind a
    /// row of furniture is unseen for a few metres; collinear walls of rooms apart are not one).
    pub wall_line_max_gap_m: f64,
    /// Drop the surface a small object rests on (a table top in a mug's box): see
    /// [`Structure::support_surface_indices`].
    pub support_removal: bool,
    /// A support surface holds at least this share of the object's points in one height slab ...
    pub support_min_share: f64,
    /// ... of this thickness, metres (depth noise of a surface at room distances) ...
    pub support_slab_m: f64,
    /// ... while at least this share of the points stand above it ...
    pub support_above_share: f64,
    /// ... and what stands above spans at most this share of the slab's narrower side (a mug on a
    /// table; a chair's or sofa's back runs the whole width of its seat and does not rest on it).
    pub support_footprint_ratio: f64,
    /// Structural points are kept when removing them would leave less than this share of an object's
    /// points: the object is itself on a structural surface (a rug, a picture, a wall cabinet). A table
    /// seen from above with the floor around and under it in its box keeps well above this share.
    pub keep_object_share: f64,
}

impl Default for StructureConfig {
    fn default() -> Self {
        Self {
            enabled: true,
            storeys: true,
            min_storey_height_m: 2.0,
            max_camera_above_floor_m: 2.2,
            storey_min_cameras: 5,
            storey_ceiling_min_m: 1.8,
            stair_level_tolerance_m: 0.2,
            cell_m: 0.1,
            bin_m: 0.03,
            sample_stride: 8,
            max_depth_m: 6.0,
            min_plane_area_m2: 3.0,
            plane_clearance_m: 0.09,
            camera_clearance_m: 0.3,
            surface_margin_m: 0.04,
            wall_min_height_m: 2.1,
            wall_end_slack_m: 0.3,
            wall_min_span_m: 0.6,
            wall_fill: 0.7,
            wall_segment_m: 0.15,
            wall_lines: true,
            wall_line_fill: 0.35,
            wall_line_min_m: 1.5,
            wall_line_max_gap_m: 3.0,
            keep_object_share: 0.15,
            support_removal: true,
            support_min_share: 0.25,
            support_slab_m: 0.03,
            support_above_share: 0.2,
            support_footprint_ratio: 0.7,
        }
    }
}

impl StructureConfig {
    /// Checks ranges: cell, bin, segment, slab, depth and plane area positive, clearances, margins,
    /// slack and wall heights not negative, shares in `[0, 1]`, `sample_stride` at least 1.
    ///
    /// # Errors
    /// The first value out of range, named by its path in the settings file.
    pub fn validate(&self) -> Result<(), String> {
        use crate::config::{at_least, non_negative, positive, share};
        positive("structure.cell_m", self.cell_m)?;
        positive("structure.bin_m", self.bin_m)?;
        at_least("structure.sample_stride", self.sample_stride, 1)?;
        positive("structure.max_depth_m", self.max_depth_m)?;
        positive("structure.min_plane_area_m2", self.min_plane_area_m2)?;
        non_negative("structure.plane_clearance_m", self.plane_clearance_m)?;
        non_negative("structure.camera_clearance_m", self.camera_clearance_m)?;
        non_negative("structure.surface_margin_m", self.surface_margin_m)?;
        non_negative("structure.wall_min_height_m", self.wall_min_height_m)?;
        non_negative("structure.wall_end_slack_m", self.wall_end_slack_m)?;
        non_negative("structure.wall_min_span_m", self.wall_min_span_m)?;
        share("structure.wall_fill", self.wall_fill)?;
        positive("structure.wall_segment_m", self.wall_segment_m)?;
        share("structure.wall_line_fill", self.wall_line_fill)?;
        positive("structure.wall_line_min_m", self.wall_line_min_m)?;
        non_negative("structure.wall_line_max_gap_m", self.wall_line_max_gap_m)?;
        share("structure.support_min_share", self.support_min_share)?;
        positive("structure.support_slab_m", self.support_slab_m)?;
        share("structure.support_above_share", self.support_above_share)?;
        share("structure.support_footprint_ratio", self.support_footprint_ratio)?;
        share("structure.keep_object_share", self.keep_object_share)?;
        positive("structure.min_storey_height_m", self.min_storey_height_m)?;
        positive("structure.max_camera_above_floor_m", self.max_camera_above_floor_m)?;
        positive("structure.storey_ceiling_min_m", self.storey_ceiling_min_m)?;
        non_negative("structure.stair_level_tolerance_m", self.stair_level_tolerance_m)?;
        Ok(())
    }
}

/// One cell's column: height bins seen once and seen at least twice, and the mean horizontal position
/// of its points above the cameras' feet (the wall's, where a wall rises there: furniture tops and the
/// floor beside a wall lie lower).
#[derive(Debug, Clone, Copy, Default, PartialEq, Serialize, Deserialize)]
struct Column {
    #[serde(deserialize_with = "words")]
    once: [u64; WORDS],
    #[serde(deserialize_with = "words")]
    twice: [u64; WORDS],
    /// Bins hit by a point lower than the camera that saw it (by more than [`ABOVE_CAMERA_M`]): a
    /// surface seen from above, a floor rather than the ceiling under it.
    #[serde(default, deserialize_with = "words")]
    above: [u64; WORDS],
    /// Sum of the gravity-frame `x`, `y` of the points counted in `high`.
    #[serde(default)]
    high_sum: [f64; 2],
    /// Its points higher than [`HIGH_BELOW_CAMERA_M`] below the camera that saw them.
    #[serde(default)]
    high: u32,
}

/// A point is seen from above when it lies this far below its camera, metres.
const ABOVE_CAMERA_M: f64 = 0.3;

/// A column's bit words as saved: fewer than [`WORDS`] (a state saved with fewer bins) are padded
/// with empty bins above, more are refused.
fn words<'de, D: serde::Deserializer<'de>>(d: D) -> Result<[u64; WORDS], D::Error> {
    let v: Vec<u64> = Vec::deserialize(d)?;
    if v.len() > WORDS {
        return Err(serde::de::Error::invalid_length(v.len(), &"at most 8 words of height bins"));
    }
    let mut out = [0u64; WORDS];
    out[..v.len()].copy_from_slice(&v);
    Ok(out)
}

/// A point counts towards its column's mean position when it lies above the camera's height minus
/// this, metres: above tables, counters and beds seen from a hand-held or robot camera.
const HIGH_BELOW_CAMERA_M: f64 = 0.3;

impl Column {
    fn add_high(&mut self, x: f64, y: f64) {
        self.high_sum[0] += x;
        self.high_sum[1] += y;
        self.high += 1;
    }

    /// The mean horizontal position of its high points, if any.
    fn high_mean(&self) -> Option<[f64; 2]> {
        (self.high > 0)
            .then(|| [self.high_sum[0] / f64::from(self.high), self.high_sum[1] / f64::from(self.high)])
    }

    fn add(&mut self, bin: usize, from_above: bool) {
        let (w, b) = (bin / 64, 1u64 << (bin % 64));
        if self.once[w] & b != 0 {
            self.twice[w] |= b;
        }
        self.once[w] |= b;
        if from_above {
            self.above[w] |= b;
        }
    }

    /// The bins seen at least twice, ascending.
    fn twice_bins(&self) -> impl Iterator<Item = usize> + '_ {
        (0..WORDS).flat_map(move |w| {
            let mut x = self.twice[w];
            std::iter::from_fn(move || {
                (x != 0).then(|| {
                    let t = x.trailing_zeros() as usize;
                    x &= x - 1;
                    w * 64 + t
                })
            })
        })
    }

    /// Whether a bin within one of `bin` was hit from above.
    fn above_near(&self, bin: usize) -> bool {
        (bin.saturating_sub(1)..=(bin + 1).min(BINS - 1))
            .any(|b| self.above[b / 64] & (1u64 << (b % 64)) != 0)
    }

    fn has(&self, bin: i64) -> bool {
        (0..BINS as i64).contains(&bin) && self.twice[bin as usize / 64] & (1u64 << (bin % 64)) != 0
    }

    fn any(&self, lo: i64, hi: i64) -> bool {
        (lo..=hi).any(|b| self.has(b))
    }

    /// How many bins in `lo..=hi` were hit at all.
    fn count_once(&self, lo: i64, hi: i64) -> u32 {
        (lo.max(0)..=hi.min(BINS as i64 - 1))
            .filter(|&b| self.once[b as usize / 64] & (1u64 << (b % 64)) != 0)
            .count() as u32
    }

    /// Whether any bin in `lo..=hi` was hit at all (sparse samples of a wall hit a bin once).
    fn any_once(&self, lo: i64, hi: i64) -> bool {
        (lo.max(0)..=hi.min(BINS as i64 - 1)).any(|b| self.once[b as usize / 64] & (1u64 << (b % 64)) != 0)
    }
}

/// A room floor plan's wall holds points in at least this many height bins of its band: a wall is
/// seen at several heights, while a stray point behind a door's jamb (a mixed pixel at the depth
/// edge) hits a cell at one. Three walled off fewer such strips but opened the walls beside a door
/// that 40 frames of a two-room house see only in passing.
const ROOM_WALL_MIN_BINS: u32 = 2;

/// What stands lower than this above the floor does not keep a cell out of the room floor plan
/// (a threshold, a rug), metres.
const ROOM_FLOOR_STEP_M: f64 = 0.1;

/// What the model knows of the scene's structural surfaces (saved with the mapper's state).
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
pub struct StructureState {
    /// Height of bin 0 along up, metres (fixed by the first camera).
    base_height_m: Option<f64>,
    /// Lowest and highest camera heights seen.
    camera_range_m: Option<[f64; 2]>,
    /// Cell columns, keyed by cell coordinates.
    columns: Vec<((i32, i32), Column)>,
    /// Floor height, once seen.
    pub floor_m: Option<f64>,
    /// Ceiling height, once seen.
    pub ceiling_m: Option<f64>,
    /// Wall cells.
    walls: BTreeSet<(i32, i32)>,
    /// Straight runs of wall ([`StructureConfig::wall_lines`]).
    #[serde(default)]
    wall_lines: Vec<wall_lines::WallLine>,
    /// The storeys above the lowest ([`storeys`]); the fields above are the lowest's.
    #[serde(default)]
    upper: Vec<storeys::UpperStorey>,
    /// The cameras' path, gravity frame, a point per [`storeys::TRACK_STEP_M`] moved.
    #[serde(default)]
    camera_track: Vec<[f64; 3]>,
    /// Stairs the path took between storeys.
    #[serde(default)]
    stairs: Vec<StairSpan>,
}

/// The structural-surface model: its settings, the up axis and what it has learned.
#[derive(Debug, Clone)]
pub struct Structure {
    config: StructureConfig,
    up: WorldUp,
    gravity_from_world: Rotation3<f64>,
    columns: BTreeMap<(i32, i32), Column>,
    state: StructureState,
    /// The storeys' floor heights, lowest first (derived from the state).
    floors_m: Vec<f64>,
}

/// The storeys' floor heights of a state, lowest first.
fn floor_heights(state: &StructureState) -> Vec<f64> {
    state.floor_m.into_iter().chain(state.upper.iter().map(|u| u.floor_m)).collect()
}

impl Structure {
    /// A model over `up`, continuing from `state`.
    pub fn new(config: StructureConfig, up: WorldUp, state: StructureState) -> Self {
        let columns = state.columns.iter().copied().collect();
        let floors_m = floor_heights(&state);
        Self { config, up, gravity_from_world: up.gravity_from_world(), columns, state, floors_m }
    }

    /// The state to save (columns included).
    pub fn state(&self) -> StructureState {
        let mut s = self.state.clone();
        s.columns = self.columns.iter().map(|(k, c)| (*k, *c)).collect();
        s
    }

    /// Floor height along up, if seen.
    pub fn floor_m(&self) -> Option<f64> {
        self.state.floor_m
    }

    /// Ceiling height along up, if seen.
    pub fn ceiling_m(&self) -> Option<f64> {
        self.state.ceiling_m
    }

    /// Number of wall cells.
    pub fn wall_cells(&self) -> usize {
        self.state.walls.len()
    }

    /// The up axis the model was built over.
    pub fn up(&self) -> WorldUp {
        self.up
    }

    fn gravity(&self, p: &Point3<f64>) -> Vector3<f64> {
        self.gravity_from_world * p.coords
    }

    fn cell(&self, g: &Vector3<f64>) -> (i32, i32) {
        ((g.x / self.config.cell_m).floor() as i32, (g.y / self.config.cell_m).floor() as i32)
    }

    fn bin(&self, height: f64) -> Option<i64> {
        let base = self.state.base_height_m?;
        Some(((height - base) / self.config.bin_m).floor() as i64)
    }

    /// Adds a sparse sample of the frames' depth, then re-derives floor, ceiling and walls.
    pub fn observe(&mut self, frames: &[Frame]) {
        if !self.config.enabled {
            return;
        }
        for f in frames {
            let cam = self.gravity(&Point3::from(f.world_from_camera.translation.vector)).z;
            if self.state.base_height_m.is_none() {
                // Bins span from 6 m below the first camera to 9.4 m above it: two storeys down,
                // three up.
                self.state.base_height_m = Some(cam - 6.0);
            }
            self.track(self.gravity(&Point3::from(f.world_from_camera.translation.vector)));
            let r = self.state.camera_range_m.get_or_insert([cam, cam]);
            r[0] = r[0].min(cam);
            r[1] = r[1].max(cam);
            let (w, h) = (f.depth.width(), f.depth.height());
            let s = self.config.sample_stride as usize;
            let data = f.depth.as_slice();
            for v in (s / 2..h as usize).step_by(s) {
                for u in (s / 2..w as usize).step_by(s) {
                    let d = data[v * w as usize + u];
                    if !(d > 0.0 && d <= self.config.max_depth_m) {
                        continue;
                    }
                    let pc = f.intrinsics.unproject(u as f64, v as f64, f64::from(d));
                    let g = self.gravity(&(f.world_from_camera * pc));
                    let Some(bin) = self.bin(g.z) else { continue };
                    if (0..BINS as i64).contains(&bin) {
                        let key = self.cell(&g);
                        let col = self.columns.entry(key).or_default();
                        col.add(bin as usize, g.z < cam - ABOVE_CAMERA_M);
                        if g.z >= cam - HIGH_BELOW_CAMERA_M {
                            col.add_high(g.x, g.y);
                        }
                    }
                }
            }
        }
        self.derive();
    }

    /// Adds a camera position (gravity frame) to the path, when it moved far enough from the last.
    fn track(&mut self, g: Vector3<f64>) {
        let t = &mut self.state.camera_track;
        if t.last().is_some_and(|l| (Vector3::from(*l) - g).norm() < storeys::TRACK_STEP_M) {
            return;
        }
        if t.len() >= storeys::MAX_TRACK_POINTS {
            let mut i = 0;
            t.retain(|_| {
                i += 1;
                i % 2 == 1
            });
        }
        t.push([g.x, g.y, g.z]);
    }

    fn derive(&mut self) {
        let c = self.config;
        let clear = (c.plane_clearance_m / c.bin_m).round().max(1.0) as i64;
        let cell_area = c.cell_m * c.cell_m;
        // Horizontal area at each bin: cells occupied within one bin, empty `clear` bins above and
        // below; and the part of it seen from above.
        let mut area = vec![0usize; BINS];
        let mut area_up = vec![0usize; BINS];
        for col in self.columns.values() {
            for b in col.twice_bins() {
                let bi = b as i64;
                if !col.any(bi + clear, bi + clear + 1) && !col.any(bi - clear - 1, bi - clear) {
                    area[b] += 1;
                    if col.above_near(b) {
                        area_up[b] += 1;
                    }
                }
            }
        }
        let slab = |a: &[usize], b: usize| a[b.saturating_sub(1)..(b + 2).min(BINS)].iter().sum::<usize>();
        let big = |b: usize| slab(&area, b) as f64 * cell_area >= c.min_plane_area_m2;
        let big_up = |b: usize| slab(&area_up, b) as f64 * cell_area >= c.min_plane_area_m2;
        let [lo_cam, hi_cam] = self.state.camera_range_m.unwrap_or([f64::NAN; 2]);
        let best_in = |a: &[usize], b: usize| {
            // The bin of the slab's densest row, so the height is the surface's, not its edge's.
            (b.saturating_sub(1)..(b + 2).min(BINS))
                .max_by_key(|&x| (a[x], std::cmp::Reverse(x)))
                .unwrap_or(b)
        };
        let base = self.state.base_height_m.unwrap_or(0.0);
        let height = |b: usize| base + (b as f64 + 0.5) * c.bin_m;
        self.state.floor_m = (0..BINS)
            .find(|&b| big(b) && height(b) <= lo_cam - c.camera_clearance_m)
            .map(|b| height(best_in(&area, b)));
        let upper_floors = match self.state.floor_m {
            Some(floor) if c.storeys => {
                storeys::upper_floors(floor, &self.state.camera_track, &c, BINS, height, big_up, |b| {
                    best_in(&area_up, b)
                })
            }
            _ => Vec::new(),
        };
        // The top storey's ceiling: the highest large surface above every camera; a lower storey's:
        // the highest between headroom above its floor and the next floor.
        let top_ceiling = (0..BINS)
            .rev()
            .find(|&b| big(b) && height(b) >= hi_cam + c.camera_clearance_m)
            .map(|b| height(best_in(&area, b)));
        let ceiling_below = |floor: f64, next: f64| {
            (0..BINS)
                .rev()
                .find(|&b| {
                    let h = height(b);
                    big(b) && h >= floor + c.storey_ceiling_min_m && h < next - c.surface_margin_m
                })
                .map(|b| height(best_in(&area, b)))
        };
        let floors: Vec<f64> = self.state.floor_m.into_iter().chain(upper_floors.iter().copied()).collect();
        let ceilings: Vec<Option<f64>> = (0..floors.len())
            .map(|k| match floors.get(k + 1) {
                Some(&next) => ceiling_below(floors[k], next),
                None => top_ceiling,
            })
            .collect();
        self.state.ceiling_m = if floors.is_empty() { top_ceiling } else { ceilings[0] };
        self.state.walls.clear();
        self.state.wall_lines.clear();
        self.state.upper.clear();
        self.state.stairs = storeys::stairs_from_track(&self.state.camera_track, &floors, &c);
        for (k, &floor) in floors.iter().enumerate() {
            let (walls, wall_lines) = self.walls_of(floor, ceilings[k]);
            if k == 0 {
                self.state.walls = walls;
                self.state.wall_lines = wall_lines;
            } else {
                self.state.upper.push(storeys::UpperStorey {
                    floor_m: floor,
                    ceiling_m: ceilings[k],
                    walls,
                    wall_lines,
                });
            }
        }
        self.floors_m = floors;
    }

    /// The wall cells and wall lines of the storey with this floor and ceiling.
    fn walls_of(
        &self,
        floor: f64,
        ceiling: Option<f64>,
    ) -> (BTreeSet<(i32, i32)>, Vec<wall_lines::WallLine>) {
        let c = &self.config;
        let mut walls = BTreeSet::new();
        let Some(base) = self.state.base_height_m else { return (walls, Vec::new()) };
        let to_bin = |h: f64| ((h - base) / c.bin_m).floor() as i64;
        // With a ceiling, a wall is what runs down from it: the part of a wall that furniture hides (a
        // fridge, a wardrobe against it) is never seen, so a wall need not reach the floor. Without
        // one, a wall runs from the floor to above any furniture.
        let (bottom, top) = match ceiling {
            Some(ceil) => {
                ((ceil - c.wall_min_span_m).max(floor + c.wall_end_slack_m), ceil - c.wall_end_slack_m)
            }
            None => (floor + c.wall_end_slack_m, floor + c.wall_min_height_m),
        };
        let (lo, hi) = (to_bin(bottom), to_bin(top));
        if hi <= lo {
            return (walls, Vec::new());
        }
        let start = if ceiling.is_some() { lo } else { to_bin(floor + c.surface_margin_m) };
        let seg = ((c.wall_segment_m / c.bin_m).round() as i64).max(1);
        let segments: Vec<(i64, i64)> =
            (lo..=hi).step_by(seg as usize).map(|a| (a, (a + seg - 1).min(hi))).collect();
        let mut wall_like = Vec::new();
        for (key, col) in &self.columns {
            let reaches_floor = col.any_once(start, lo);
            let reaches_top = col.any_once(hi, hi + (c.wall_end_slack_m / c.bin_m) as i64);
            let filled = segments.iter().filter(|(a, b)| col.any_once(*a, *b)).count() as f64;
            if reaches_floor && reaches_top && filled >= c.wall_fill * segments.len() as f64 {
                walls.insert(*key);
            }
            if reaches_top
                && filled >= c.wall_line_fill * segments.len() as f64
                && let Some(mean) = col.high_mean()
            {
                wall_like.push(mean);
            }
        }
        let lines = if c.wall_lines {
            let min_columns = (c.wall_line_min_m / c.cell_m).round() as usize;
            wall_lines::wall_lines(&wall_like, c.cell_m, min_columns, c.wall_line_max_gap_m)
        } else {
            Vec::new()
        };
        (walls, lines)
    }

    /// The storeys, lowest first (empty before a floor was seen).
    pub fn storeys(&self) -> Vec<Storey> {
        let Some(floor_m) = self.state.floor_m else { return Vec::new() };
        std::iter::once(Storey { floor_m, ceiling_m: self.state.ceiling_m })
            .chain(self.state.upper.iter().map(|u| Storey { floor_m: u.floor_m, ceiling_m: u.ceiling_m }))
            .collect()
    }

    /// The stairs the cameras took between storeys, gravity frame (see [`Self::world_from_gravity`]).
    pub fn stairs(&self) -> &[StairSpan] {
        &self.state.stairs
    }

    /// The rotation from the gravity frame the model works in (`z` along up) to the world.
    pub fn world_from_gravity(&self) -> Rotation3<f64> {
        self.gravity_from_world.inverse()
    }

    /// The storey a height along up belongs to: the highest whose floor lies below it (within
    /// `surface_margin_m`), else the lowest.
    pub fn storey_at(&self, height_m: f64) -> usize {
        zing3d_geometry::storey_of_height(&self.floors_m, height_m, -self.config.surface_margin_m)
    }

    /// Floor, ceiling, wall cells and wall lines of storey `k` (the lowest for `k` beyond the last).
    #[allow(clippy::type_complexity)]
    fn storey_parts(
        &self,
        k: usize,
    ) -> (Option<f64>, Option<f64>, &BTreeSet<(i32, i32)>, &[wall_lines::WallLine]) {
        match k.checked_sub(1).and_then(|i| self.state.upper.get(i)) {
            Some(u) => (Some(u.floor_m), u.ceiling_m, &u.walls, &u.wall_lines),
            None => (self.state.floor_m, self.state.ceiling_m, &self.state.walls, &self.state.wall_lines),
        }
    }

    /// The height above which a vertical surface is a wall rather than furniture, for a surface at
    /// `height_m` along up: its storey's floor plus [`StructureConfig::wall_min_height_m`], once a
    /// floor was seen (and the model is on).
    pub fn wall_top_at(&self, height_m: f64) -> Option<f64> {
        let (floor, ..) = self.storey_parts(self.storey_at(height_m));
        floor.filter(|_| self.config.enabled).map(|f| f + self.config.wall_min_height_m)
    }

    /// Whether a world point lies on the floor, the ceiling or a wall.
    pub fn is_structural(&self, p: &Point3<f64>) -> bool {
        self.is_structural_within(p, self.config.surface_margin_m)
    }

    /// Whether a world point lies within `margin_m` of the floor, the ceiling or a wall line, or in a
    /// wall cell: [`Structure::is_structural`] with a margin of the caller's (the depth noise of a
    /// far view exceeds [`StructureConfig::surface_margin_m`]).
    pub fn is_structural_within(&self, p: &Point3<f64>, margin_m: f64) -> bool {
        if !self.config.enabled {
            return false;
        }
        let g = self.gravity(p);
        let m = margin_m;
        let (floor, ceiling, walls, lines) = self.storey_parts(self.storey_at(g.z));
        floor.is_some_and(|f| g.z <= f + m)
            || ceiling.is_some_and(|c| g.z >= c - m)
            || walls.contains(&self.cell(&g))
            || Self::on_wall_line(&g, floor, lines, m, self.config.cell_m / 2.0)
    }

    /// Whether a gravity-frame point lies on one of its storey's wall lines: within `margin_m` of it
    /// horizontally, within `half_m` (half a cell) of its extent, above the floor.
    fn on_wall_line(
        g: &Vector3<f64>,
        floor: Option<f64>,
        lines: &[wall_lines::WallLine],
        margin_m: f64,
        half_m: f64,
    ) -> bool {
        floor.is_some_and(|f| g.z > f) && lines.iter().any(|l| l.holds([g.x, g.y], margin_m, half_m))
    }

    /// Number of wall lines (of every storey).
    pub fn wall_lines(&self) -> usize {
        self.state.wall_lines.len() + self.state.upper.iter().map(|u| u.wall_lines.len()).sum::<usize>()
    }

    /// The traversability of every cell seen: `Some(true)` free floor, `Some(false)` an obstacle, per
    /// cell of `cell_m` in the gravity frame (`x`, `y` of `gravity_from_world * p`). A cell is an
    /// obstacle where points stand between `step_m` above the floor and `robot_height_m`; free where the
    /// floor was seen and nothing stands there; cells never seen are absent. `None` before a floor was
    /// seen.
    pub fn traversability(&self, step_m: f64, robot_height_m: f64) -> Option<Traversability> {
        self.traversability_on(0, step_m, robot_height_m)
    }

    /// [`Self::traversability`] of storey `k` (0 the lowest, see [`Self::storeys`]): its floor's cells,
    /// obstacles from `step_m` to `robot_height_m` above that floor. `None` for a storey not seen.
    pub fn traversability_on(&self, k: usize, step_m: f64, robot_height_m: f64) -> Option<Traversability> {
        let floor = self.storeys().get(k)?.floor_m;
        let base = self.state.base_height_m?;
        let c = &self.config;
        let to_bin = |h: f64| ((h - base) / c.bin_m).floor() as i64;
        let (f0, f1) = (to_bin(floor - c.surface_margin_m), to_bin(floor + c.surface_margin_m));
        let (o0, o1) = (to_bin(floor + step_m), to_bin(floor + robot_height_m));
        let mut cells = BTreeMap::new();
        for (key, col) in &self.columns {
            if col.any(o0, o1) {
                cells.insert(*key, false);
            } else if col.any(f0, f1) || col.any_once(f0, f1) {
                cells.insert(*key, true);
            }
        }
        Some(Traversability {
            cell_m: c.cell_m,
            floor_m: floor,
            gravity_from_world: self.gravity_from_world,
            cells,
        })
    }

    /// The floor plan for the room segmentation, on the cells of [`Self::traversability`] (obstacles
    /// up to `wall_from_m`): `true` for a room's floor (free floor, or floor under furniture:
    /// furniture parts no rooms), `false` for a wall: a cell with points in at least two height bins between `wall_from_m` and
    /// `wall_to_m` above the floor. That band lies above most furniture and below a door's lintel
    /// (about 2 m), so a door stays open and a wall is closed even where furniture hides its foot;
    /// tall furniture in it (a wardrobe, a fridge) stands at a room's edge. Cells never seen are absent.
    /// `None` before a floor was seen.
    pub fn room_floor(&self, wall_from_m: f64, wall_to_m: f64) -> Option<Traversability> {
        self.room_floor_on(0, wall_from_m, wall_to_m)
    }

    /// [`Self::room_floor`] of storey `k`. `None` for a storey not seen.
    pub fn room_floor_on(&self, k: usize, wall_from_m: f64, wall_to_m: f64) -> Option<Traversability> {
        let floor = self.storeys().get(k)?.floor_m;
        let base = self.state.base_height_m?;
        let mut plan = self.traversability_on(k, ROOM_FLOOR_STEP_M, wall_from_m)?;
        let to_bin = |h: f64| ((h - base) / self.config.bin_m).floor() as i64;
        let (lo, hi) = (to_bin(floor + wall_from_m), to_bin(floor + wall_to_m));
        for (key, col) in &self.columns {
            if col.count_once(lo, hi) >= ROOM_WALL_MIN_BINS {
                plan.cells.insert(*key, false);
            } else if let Some(cell) = plan.cells.get_mut(key) {
                *cell = true;
            }
        }
        Some(plan)
    }

    /// Indices of an object cloud's points that lie on the surface it rests on, to drop: the lowest
    /// height slab that holds [`StructureConfig::support_min_share`] of the points, when at least
    /// [`StructureConfig::support_above_share`] stand above it, spanning much less than the slab. A mug's box holds the table top around it; a chair's seat or a sofa's seat is not such a
    /// slab (what stands above it spans its width).
    pub fn support_surface_indices(&self, points: &[Point3<f32>]) -> Vec<usize> {
        let c = &self.config;
        if !c.enabled || !c.support_removal || points.len() < 20 {
            return Vec::new();
        }
        let g: Vec<Vector3<f64>> = points.iter().map(|p| self.gravity(&p.cast::<f64>())).collect();
        let zmin = g.iter().map(|v| v.z).fold(f64::INFINITY, f64::min);
        let zmax = g.iter().map(|v| v.z).fold(f64::NEG_INFINITY, f64::max);
        let n = points.len() as f64;
        // Horizontal extent (sides of the bounding rectangle) of a selection of the points.
        let extent = |sel: &dyn Fn(&Vector3<f64>) -> bool| {
            let (mut lo, mut hi) = ([f64::INFINITY; 2], [f64::NEG_INFINITY; 2]);
            for v in g.iter().filter(|v| sel(v)) {
                lo = [lo[0].min(v.x), lo[1].min(v.y)];
                hi = [hi[0].max(v.x), hi[1].max(v.y)];
            }
            [hi[0] - lo[0], hi[1] - lo[1]]
        };
        let mut z = zmin;
        while z < zmax - c.support_slab_m {
            let (lo, hi) = (z, z + c.support_slab_m);
            let in_slab = g.iter().filter(|v| v.z >= lo && v.z < hi).count() as f64;
            if in_slab >= c.support_min_share * n {
                let above = g.iter().filter(|v| v.z >= hi).count() as f64;
                if above < c.support_above_share * n {
                    return Vec::new();
                }
                let slab = extent(&|v| v.z >= lo && v.z < hi);
                let up = extent(&|v| v.z >= hi);
                if up[0].max(up[1]) > c.support_footprint_ratio * slab[0].min(slab[1]) {
                    return Vec::new();
                }
                return (0..g.len()).filter(|&i| g[i].z < hi).collect();
            }
            z += c.support_slab_m / 2.0;
        }
        Vec::new()
    }

    /// Indices of the points to keep of an object cloud: the non-structural ones, or all of them when
    /// those would be less than [`StructureConfig::keep_object_share`] of the points. Also returns how
    /// many were structural.
    pub fn keep_indices(&self, points: &[Point3<f32>]) -> (Vec<usize>, usize) {
        let keep: Vec<usize> =
            (0..points.len()).filter(|&i| !self.is_structural(&points[i].cast::<f64>())).collect();
        let structural = points.len() - keep.len();
        if (keep.len() as f64) < self.config.keep_object_share * points.len() as f64 {
            ((0..points.len()).collect(), structural)
        } else {
            (keep, structural)
        }
    }
}

#[cfg(test)]
mod tests;
