//! Storeys and the stairs between them, from the column map and the cameras' path.
//!
//! - **Storeys.** The lowest storey's floor is the structure model's floor (the lowest large
//!   horizontal surface below every camera). Above it, a storey's floor is a large horizontal
//!   surface *seen from above* (by a camera higher than it: the top of a slab, not the ceiling under
//!   it), at least [`StructureConfig::min_storey_height_m`] above the storey below, with at least
//!   [`StructureConfig::storey_min_cameras`] points of the cameras' path standing over it at a
//!   camera's height (between `camera_clearance_m` and [`StructureConfig::max_camera_above_floor_m`]
//!   above it). A bed or a large table is no storey: it is too close to the floor under it, and no
//!   camera walks on it.
//! - **Ceilings.** Below an upper storey, a storey's ceiling is the highest large horizontal surface
//!   between [`StructureConfig::storey_ceiling_min_m`] above its floor and the next floor; the top
//!   storey's is the model's ceiling rule (the highest large surface above every camera).
//! - **Stairs.** Where the cameras' path leaves a storey at its usual camera height and arrives at
//!   another's (within [`StructureConfig::stair_level_tolerance_m`] of the camera height usual
//!   there), it climbed or descended stairs: the stair's foot is the last point level on the lower
//!   storey, its head the first level on the upper one (or the other way round going down). Passes
//!   whose ends lie within [`STAIR_SAME_M`] of a known stair's are that stair again.

use std::collections::BTreeSet;

use serde::{Deserialize, Serialize};

use super::StructureConfig;
use super::wall_lines::WallLine;

/// Two passes between the same storeys whose feet and heads each lie within this of each other are
/// one stair, metres.
pub const STAIR_SAME_M: f64 = 2.0;
/// The cameras' path keeps a point when the camera moved at least this far from the last one kept,
/// metres (a camera turning on the spot adds none).
pub(super) const TRACK_STEP_M: f64 = 0.1;
/// The path keeps at most this many points (the oldest are thinned, every other one dropped).
pub(super) const MAX_TRACK_POINTS: usize = 20_000;

/// What the model learned of a storey above the lowest (the lowest's is in the model's state).
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
pub(super) struct UpperStorey {
    /// Floor height along up, metres.
    pub floor_m: f64,
    /// Ceiling height along up, metres, once seen.
    pub ceiling_m: Option<f64>,
    /// Wall cells.
    pub walls: BTreeSet<(i32, i32)>,
    /// Straight runs of wall.
    pub wall_lines: Vec<WallLine>,
}

/// A storey: its floor and ceiling heights along up.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Storey {
    /// Floor height along up, metres.
    pub floor_m: f64,
    /// Ceiling height along up, metres, when seen.
    pub ceiling_m: Option<f64>,
}

/// A flight of stairs the cameras climbed or descended, in the gravity frame (`x`, `y` horizontal,
/// `z` along up), metres.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct StairSpan {
    /// The lower storey (0 the lowest).
    pub lower: usize,
    /// The upper storey.
    pub upper: usize,
    /// The foot: where the cameras stood last (or first) at their height on the lower storey, at
    /// that storey's floor height.
    pub bottom: [f64; 3],
    /// The head, on the upper storey, at its floor height.
    pub top: [f64; 3],
    /// Passes up or down it.
    pub traversals: u32,
}

/// Floors of the storeys above `floor_m`: large horizontal surfaces seen from above (`area_up`, cells
/// per height bin, summed over three bins by `slab`) with cameras standing over them.
pub(super) fn upper_floors(
    floor_m: f64,
    track: &[[f64; 3]],
    c: &StructureConfig,
    bins: usize,
    height_of_bin: impl Fn(usize) -> f64,
    big_up: impl Fn(usize) -> bool,
    best_near: impl Fn(usize) -> usize,
) -> Vec<f64> {
    let mut floors = Vec::new();
    let mut below = floor_m;
    let standing = |h: f64| {
        track
            .iter()
            .filter(|p| p[2] >= h + c.camera_clearance_m && p[2] <= h + c.max_camera_above_floor_m)
            .count()
    };
    let mut b = 0;
    while b < bins {
        let h = height_of_bin(b);
        if h >= below + c.min_storey_height_m && big_up(b) {
            let level = height_of_bin(best_near(b));
            if standing(level) >= c.storey_min_cameras as usize {
                floors.push(level);
                below = level;
            }
        }
        b += 1;
    }
    floors
}

/// The usual camera height above each storey's floor: the median height of the path's points in its
/// band (`camera_clearance_m` to `max_camera_above_floor_m` above it, below the next storey's band).
fn camera_heights(track: &[[f64; 3]], floors: &[f64], c: &StructureConfig) -> Vec<Option<f64>> {
    (0..floors.len())
        .map(|k| {
            let lo = floors[k] + c.camera_clearance_m;
            let mut hi = floors[k] + c.max_camera_above_floor_m;
            if let Some(next) = floors.get(k + 1) {
                hi = hi.min(next + c.camera_clearance_m);
            }
            let mut above: Vec<f64> =
                track.iter().filter(|p| p[2] >= lo && p[2] < hi).map(|p| p[2] - floors[k]).collect();
            if above.is_empty() {
                return None;
            }
            above.sort_by(f64::total_cmp);
            Some(above[above.len() / 2])
        })
        .collect()
}

/// The stairs the path took between the storeys whose floors are `floors` (ascending).
pub(super) fn stairs_from_track(track: &[[f64; 3]], floors: &[f64], c: &StructureConfig) -> Vec<StairSpan> {
    if floors.len() < 2 {
        return Vec::new();
    }
    let usual = camera_heights(track, floors, c);
    let level_on = |p: &[f64; 3]| {
        (0..floors.len())
            .find(|&k| usual[k].is_some_and(|u| (p[2] - floors[k] - u).abs() <= c.stair_level_tolerance_m))
    };
    let mut stairs: Vec<StairSpan> = Vec::new();
    let mut last: Option<(usize, [f64; 3])> = None;
    for p in track {
        let Some(k) = level_on(p) else { continue };
        if let Some((j, q)) = last
            && j != k
        {
            let (lower, upper, foot, head) = if j < k { (j, k, q, *p) } else { (k, j, *p, q) };
            let bottom = [foot[0], foot[1], floors[lower]];
            let top = [head[0], head[1], floors[upper]];
            let near = |a: &[f64; 3], b: &[f64; 3]| (a[0] - b[0]).hypot(a[1] - b[1]) <= STAIR_SAME_M;
            match stairs.iter_mut().find(|s| {
                s.lower == lower && s.upper == upper && near(&s.bottom, &bottom) && near(&s.top, &top)
            }) {
                Some(s) => s.traversals += 1,
                None => stairs.push(StairSpan { lower, upper, bottom, top, traversals: 1 }),
            }
        }
        last = Some((k, *p));
    }
    stairs
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A robot path: 30 points on the ground floor at 1.25 m, a climb of 2.8 m over 4 m, 30 points
    /// upstairs, and back down the same flight.
    fn path(down_again: bool) -> Vec<[f64; 3]> {
        let mut t: Vec<[f64; 3]> = (0..30).map(|i| [f64::from(i) * 0.1, 0.0, 1.25]).collect();
        let climb = |s: f64| [3.0 + 4.0 * s, 0.0, 1.25 + 2.8 * s];
        t.extend((1..15).map(|i| climb(f64::from(i) / 15.0)));
        t.extend((0..30).map(|i| [7.0 + f64::from(i) * 0.1, 0.5, 4.05]));
        if down_again {
            t.extend((1..15).rev().map(|i| climb(f64::from(i) / 15.0)));
            t.push([2.9, 0.0, 1.25]);
        }
        t
    }

    #[test]
    fn a_climb_between_level_stretches_is_a_stair_and_the_way_back_is_it_again() {
        let c = StructureConfig::default();
        let floors = [0.0, 2.8];
        let up = stairs_from_track(&path(false), &floors, &c);
        assert_eq!(up.len(), 1, "{up:?}");
        let s = up[0];
        assert_eq!((s.lower, s.upper, s.traversals), (0, 1, 1));
        // The foot is the last level point downstairs (the first step rises less than the tolerance),
        // the head the first level one upstairs, each at its floor's height.
        assert!(s.bottom[0] >= 2.9 && s.bottom[0] < 3.5 && s.bottom[2] == 0.0, "{s:?}");
        assert!(s.top[0] > 6.5 && s.top[0] <= 7.0 && s.top[2] == 2.8, "{s:?}");
        let both = stairs_from_track(&path(true), &floors, &c);
        assert_eq!(both.len(), 1, "{both:?}");
        assert_eq!(both[0].traversals, 2);
        // One storey, or a path that never leaves its floor: no stairs.
        assert!(stairs_from_track(&path(true), &floors[..1], &c).is_empty());
        let flat: Vec<[f64; 3]> = (0..50).map(|i| [f64::from(i) * 0.1, 0.0, 1.25]).collect();
        assert!(stairs_from_track(&flat, &floors, &c).is_empty());
    }

    #[test]
    fn an_upper_floor_needs_cameras_standing_over_it_and_headroom_below() {
        let c = StructureConfig::default();
        let bin = 0.03;
        let height = |b: usize| -3.0 + (b as f64 + 0.5) * bin;
        let bin_of = |h: f64| ((h + 3.0) / bin).floor() as usize;
        // Large surfaces seen from above: a bed at 0.5 m and a slab's top at 2.8 m.
        let big_up = |b: usize| b == bin_of(0.5) || b == bin_of(2.8);
        let found = |track: &[[f64; 3]]| upper_floors(0.0, track, &c, 512, height, big_up, |b| b);
        assert!(found(&path(false)[..30]).is_empty(), "cameras only downstairs");
        let floors = found(&path(false));
        assert_eq!(floors.len(), 1, "{floors:?}");
        assert!((floors[0] - 2.8).abs() < bin, "{floors:?}");
    }
}
