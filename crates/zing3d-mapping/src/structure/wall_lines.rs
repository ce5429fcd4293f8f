//! Straight walls in the structure model's column map: a Hough transform over the columns that rise
//! like a wall, so that the pieces of one wall seen apart (between a lamp and a bookcase, at a glancing
//! angle where the sensor leaves holes) join the wall the other pieces show.
//!
//! Each wall-like column gives its points' mean position in the horizontal plane (metres, gravity
//! frame). A line is found where at least `min_columns` of them lie within a cell of one `(angle,
//! offset)` bin (2 degree angles, offsets in cells); it is refitted to them by total least squares
//! and split into runs wherever they leave a gap over `max_gap_m` along it. Runs of fewer than
//! `min_columns` columns are not walls. A found line's columns leave the pool, and the next line is
//! sought among the rest.

use serde::{Deserialize, Serialize};

/// Angles of the Hough transform over half a turn.
const ANGLES: usize = 90;
/// At most this many lines (a building's walls; a bound on the work).
const MAX_LINES: usize = 128;
/// A column whose mean lies within this many cells of a line is on it.
const ON_LINE_CELLS: f64 = 0.75;

/// One straight run of wall in the gravity frame's horizontal plane, metres.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub(crate) struct WallLine {
    /// Unit normal of the line.
    pub normal: [f64; 2],
    /// `normal . p = offset` on the line.
    pub offset: f64,
    /// Extent along the direction `(-normal.y, normal.x)`: from the first to the last column on it.
    pub along: [f64; 2],
    /// Wall-like columns on it.
    pub support: usize,
}

impl WallLine {
    /// Whether horizontal point `p` lies within `margin_m` of the line and within `slack_m` of its
    /// extent.
    pub(crate) fn holds(&self, p: [f64; 2], margin_m: f64, slack_m: f64) -> bool {
        let d = self.normal[0] * p[0] + self.normal[1] * p[1] - self.offset;
        let t = -self.normal[1] * p[0] + self.normal[0] * p[1];
        d.abs() <= margin_m && t >= self.along[0] - slack_m && t <= self.along[1] + slack_m
    }
}

/// The total least-squares line through points: unit normal and offset.
fn fit(points: &[[f64; 2]]) -> Option<([f64; 2], f64)> {
    let n = points.len() as f64;
    if points.len() < 2 {
        return None;
    }
    let mx = points.iter().map(|p| p[0]).sum::<f64>() / n;
    let my = points.iter().map(|p| p[1]).sum::<f64>() / n;
    let (mut sxx, mut sxy, mut syy) = (0.0, 0.0, 0.0);
    for p in points {
        let (dx, dy) = (p[0] - mx, p[1] - my);
        sxx += dx * dx;
        sxy += dx * dy;
        syy += dy * dy;
    }
    // The direction of most spread; the normal is across it.
    let angle = 0.5 * (2.0 * sxy).atan2(sxx - syy);
    let normal = [-angle.sin(), angle.cos()];
    let offset = normal[0] * mx + normal[1] * my;
    (normal.iter().all(|v| v.is_finite()) && offset.is_finite()).then_some((normal, offset))
}

/// The straight runs of wall through the wall-like columns' mean positions `points` (metres), binned
/// at `cell_m` (see the module's text).
pub(crate) fn wall_lines(
    points: &[[f64; 2]],
    cell_m: f64,
    min_columns: usize,
    max_gap_m: f64,
) -> Vec<WallLine> {
    let min_columns = min_columns.max(2);
    let trig: Vec<(f64, f64)> = (0..ANGLES)
        .map(|k| {
            let a = k as f64 * std::f64::consts::PI / ANGLES as f64;
            (a.cos(), a.sin())
        })
        .collect();
    let mut pool: Vec<[f64; 2]> =
        points.iter().copied().filter(|p| p.iter().all(|v| v.is_finite())).collect();
    if pool.len() < min_columns {
        return Vec::new();
    }
    // The accumulator, voted once and decremented by every line's columns as they leave the pool.
    let reach = pool.iter().map(|p| p[0].hypot(p[1])).fold(0.0, f64::max) / cell_m;
    let rho_max = reach.ceil() as i64 + 1;
    let width = (2 * rho_max + 1) as usize;
    let bin = |p: &[f64; 2], k: usize| {
        let (c, s) = trig[k];
        ((p[0] * c + p[1] * s) / cell_m).round() as i64
    };
    let mut votes = vec![0u32; ANGLES * width];
    let tally = |votes: &mut Vec<u32>, p: &[f64; 2], add: bool| {
        for k in 0..ANGLES {
            let i = k * width + (bin(p, k) + rho_max) as usize;
            votes[i] = if add { votes[i] + 1 } else { votes[i].saturating_sub(1) };
        }
    };
    for p in &pool {
        tally(&mut votes, p, true);
    }
    let mut lines = Vec::new();
    while pool.len() >= min_columns && lines.len() < MAX_LINES {
        // The fullest bin; the first of equals, so the result depends on nothing but the input.
        let Some((best, &count)) = votes.iter().enumerate().max_by(|a, b| a.1.cmp(b.1).then(b.0.cmp(&a.0)))
        else {
            break;
        };
        if (count as usize) < min_columns {
            break;
        }
        let (k, rho) = (best / width, (best % width) as i64 - rho_max);
        let (c, s) = trig[k];
        let in_bin = |p: &[f64; 2]| ((p[0] * c + p[1] * s) / cell_m - rho as f64).abs() <= 1.0;
        let near: Vec<[f64; 2]> = pool.iter().copied().filter(in_bin).collect();
        let (normal, fitted) = fit(&near).unwrap_or(([c, s], rho as f64 * cell_m));
        // The offset is the median of the columns' (a lamp or a shelf by the wall pulls a few of them
        // off it; a mean would follow).
        let mut offsets: Vec<f64> = near.iter().map(|p| normal[0] * p[0] + normal[1] * p[1]).collect();
        offsets.sort_by(f64::total_cmp);
        let offset = offsets.get(offsets.len() / 2).copied().unwrap_or(fitted);
        let on =
            |p: &[f64; 2]| (normal[0] * p[0] + normal[1] * p[1] - offset).abs() <= ON_LINE_CELLS * cell_m;
        let leaving: Vec<[f64; 2]> = pool.iter().copied().filter(|p| on(p) || in_bin(p)).collect();
        let mut along: Vec<f64> =
            pool.iter().filter(|p| on(p)).map(|p| -normal[1] * p[0] + normal[0] * p[1]).collect();
        along.sort_by(f64::total_cmp);
        let mut start = 0;
        for i in 1..=along.len() {
            if i == along.len() || along[i] - along[i - 1] > max_gap_m {
                if i - start >= min_columns {
                    lines.push(WallLine {
                        normal,
                        offset,
                        along: [along[start], along[i - 1]],
                        support: i - start,
                    });
                }
                start = i;
            }
        }
        // The bin's columns leave too, so that the same bin is not found again.
        for p in &leaving {
            tally(&mut votes, p, false);
        }
        pool.retain(|p| !(on(p) || in_bin(p)));
    }
    lines
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Points along x at height `y` for cells `xs`, 10 cm apart.
    fn along_x(xs: impl Iterator<Item = i32>, y: f64) -> Vec<[f64; 2]> {
        xs.map(|x| [f64::from(x) * 0.1 + 0.05, y]).collect()
    }

    #[test]
    fn a_wall_seen_in_pieces_is_one_line_that_holds_the_wall_between() {
        // A wall at y = 0.03 from x = 0 to 4 m seen in two pieces (0-1.5 and 2.5-4 m), a wall at
        // x = 4.22 from y = 0.2 to 3.2 m, and a wardrobe's front 1 m wide at y = 1.
        let mut points = along_x((0..15).chain(25..40), 0.03);
        points.extend((0..30).map(|y| [4.22, f64::from(y) * 0.1 + 0.25]));
        points.extend(along_x(5..15, 1.0));
        let lines = wall_lines(&points, 0.1, 15, 3.0);
        assert_eq!(lines.len(), 2, "{lines:?}");
        let wall = lines.iter().find(|l| l.normal[1].abs() > 0.99).expect("the wall along x");
        assert_eq!(wall.support, 30);
        assert!((wall.offset * wall.normal[1] - 0.03).abs() < 1e-6, "{wall:?}");
        // The wall behind the lamp, between the pieces, is on it; a headboard 6 cm in front, the
        // wardrobe and the floor beyond the wall's end are not.
        assert!(wall.holds([2.0, 0.05], 0.04, 0.05));
        assert!(!wall.holds([2.0, 0.09], 0.04, 0.05));
        assert!(!wall.holds([1.0, 1.0], 0.04, 0.05));
        assert!(!wall.holds([-0.3, 0.03], 0.04, 0.05));
        assert!(lines.iter().any(|l| l.normal[0].abs() > 0.99 && l.holds([4.2, 1.5], 0.04, 0.05)));
    }

    #[test]
    fn a_gap_wider_than_allowed_splits_a_line_and_short_runs_are_no_walls() {
        // Two pieces of one line 4 m apart: two runs. A run of 1 m alone, far off, is no wall.
        let mut points = along_x((0..20).chain(60..80), 0.55);
        points.extend((0..10).map(|y| [14.05, f64::from(y) * 0.1]));
        let lines = wall_lines(&points, 0.1, 15, 3.0);
        assert_eq!(lines.len(), 2, "{lines:?}");
        assert!(lines.iter().all(|l| l.support == 20), "{lines:?}");
        assert!(!lines.iter().any(|l| l.holds([4.0, 0.55], 0.04, 0.05)), "the gap is not wall");
        assert!(wall_lines(&points[40..], 0.1, 15, 3.0).is_empty());
        assert!(wall_lines(&[], 0.1, 15, 3.0).is_empty());
    }

    #[test]
    fn a_slanted_noisy_wall_is_found_and_refitted() {
        // A wall at 30 degrees, 4 m long, its column means jittered by up to 2 cm.
        let (c, s) = (30f64.to_radians().cos(), 30f64.to_radians().sin());
        let points: Vec<[f64; 2]> = (0..40)
            .map(|i| {
                let t = f64::from(i) * 0.1;
                let jitter = 0.02 * f64::from(i % 5 - 2) / 2.0;
                [t * c - jitter * s, t * s + jitter * c]
            })
            .collect();
        let lines = wall_lines(&points, 0.1, 15, 3.0);
        let l = lines.iter().max_by_key(|l| l.support).expect("a line");
        let angle = l.normal[1].atan2(l.normal[0]).to_degrees().rem_euclid(180.0);
        assert!((angle - 120.0).abs() < 1.0, "normal at {angle} degrees");
        assert_eq!(l.support, 40);
        assert!(l.offset.abs() < 0.01, "{l:?}");
    }
}
