//! The traversability grid of an explored floor: which cells a robot can stand in.

use std::collections::BTreeMap;

use nalgebra::Rotation3;

/// Free and occupied cells of the explored floor (the mapping engine's structure model fills it; the query layer plans on it).
#[derive(Debug, Clone)]
pub struct Traversability {
    /// Cell size, metres.
    pub cell_m: f64,
    /// Floor height along up, metres.
    pub floor_m: f64,
    /// The rotation into the frame whose `x`, `y` index the cells (+Z up).
    pub gravity_from_world: Rotation3<f64>,
    /// `(i, j)` -> free (`true`) or obstacle (`false`); unknown cells are absent.
    pub cells: BTreeMap<(i32, i32), bool>,
}

/// The storey a height along up belongs to, on storeys whose floor heights are `floors_m` (lowest
/// first): the highest whose floor lies at least `clearance_m` below the height (a negative clearance:
/// at most that far above it), else the lowest (0). A camera stands on the floor 0.3 m below it or
/// lower; an object's box bottom lies on its floor or a little under it (depth noise).
pub fn storey_of_height(floors_m: &[f64], height_m: f64, clearance_m: f64) -> usize {
    floors_m.iter().rposition(|f| height_m >= f + clearance_m).unwrap_or(0)
}

/// Whether `q` lies inside the polygon `p` (even-odd rule, either orientation; fewer than three
/// points hold nothing). Polygons and the point in one horizontal frame, e.g. a room's outline in the
/// gravity frame.
pub fn point_in_polygon(p: &[[f64; 2]], q: [f64; 2]) -> bool {
    let n = p.len();
    if n < 3 {
        return false;
    }
    let mut inside = false;
    let mut j = n - 1;
    for i in 0..n {
        let (a, b) = (p[i], p[j]);
        if (a[1] > q[1]) != (b[1] > q[1]) && q[0] < (b[0] - a[0]) * (q[1] - a[1]) / (b[1] - a[1]) + a[0] {
            inside = !inside;
        }
        j = i;
    }
    inside
}

/// Squared Euclidean distances, in cells, from every cell of a `width x height` grid to the nearest
/// cell where `site` holds (infinite where there is none): the two-pass exact transform of
/// Felzenszwalb and Huttenlocher (2012), linear in the cells.
pub fn squared_distance_transform(width: usize, height: usize, site: impl Fn(usize) -> bool) -> Vec<f64> {
    let mut d: Vec<f64> = (0..width * height).map(|i| if site(i) { 0.0 } else { f64::INFINITY }).collect();
    let mut line = Vec::new();
    let mut out = Vec::new();
    for x in 0..width {
        line.clear();
        line.extend((0..height).map(|y| d[y * width + x]));
        lower_envelope(&line, &mut out);
        for y in 0..height {
            d[y * width + x] = out[y];
        }
    }
    for y in 0..height {
        line.clear();
        line.extend_from_slice(&d[y * width..(y + 1) * width]);
        lower_envelope(&line, &mut out);
        d[y * width..(y + 1) * width].copy_from_slice(&out);
    }
    d
}

/// One dimension of [`squared_distance_transform`]: `out[q] = min_p (q - p)^2 + f[p]`.
fn lower_envelope(f: &[f64], out: &mut Vec<f64>) {
    let n = f.len();
    out.clear();
    out.resize(n, f64::INFINITY);
    // Parabolas of the finite samples, and where each starts to be the lowest.
    let mut v: Vec<usize> = Vec::with_capacity(n);
    let mut z: Vec<f64> = Vec::with_capacity(n + 1);
    for q in (0..n).filter(|&q| f[q].is_finite()) {
        let fq = f[q] + (q * q) as f64;
        loop {
            let Some(&p) = v.last() else {
                v.push(q);
                z.push(f64::NEG_INFINITY);
                break;
            };
            let s = (fq - (f[p] + (p * p) as f64)) / (2.0 * (q as f64 - p as f64));
            if s <= *z.last().unwrap_or(&f64::NEG_INFINITY) {
                v.pop();
                z.pop();
            } else {
                v.push(q);
                z.push(s);
                break;
            }
        }
    }
    if v.is_empty() {
        return;
    }
    let mut k = 0;
    for (q, o) in out.iter_mut().enumerate() {
        while k + 1 < v.len() && z[k + 1] < q as f64 {
            k += 1;
        }
        let p = v[k];
        let dq = q as f64 - p as f64;
        *o = dq * dq + f[p];
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_height_is_on_the_highest_storey_far_enough_below_it() {
        let floors = [0.0, 2.8];
        assert_eq!(storey_of_height(&floors, 1.25, 0.3), 0);
        assert_eq!(storey_of_height(&floors, 4.05, 0.3), 1);
        // A camera on the stairs 0.2 m above the upper floor is still below its band.
        assert_eq!(storey_of_height(&floors, 3.0, 0.3), 0);
        // A box dipping 0.1 m under the upper floor is on it; below every floor is the lowest.
        assert_eq!(storey_of_height(&floors, 2.7, -0.3), 1);
        assert_eq!(storey_of_height(&floors, -1.0, 0.0), 0);
        assert_eq!(storey_of_height(&[], 1.0, 0.0), 0);
    }

    #[test]
    fn points_in_polygons() {
        let l = [[0.0, 0.0], [2.0, 0.0], [2.0, 1.0], [1.0, 1.0], [1.0, 2.0], [0.0, 2.0]];
        assert!(point_in_polygon(&l, [0.5, 1.5]));
        assert!(!point_in_polygon(&l, [1.5, 1.5]));
        assert!(!point_in_polygon(&l, [3.0, 0.5]));
        assert!(!point_in_polygon(&l[..2], [0.5, 0.0]), "two points hold nothing");
    }
}
