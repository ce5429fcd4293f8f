//! The 2D traversability map of the explored space, in the ROS `map_server` convention, and paths on it.
//!
//! Cells are square, in the gravity-aligned frame of the dataset (`gravity_from_world`: +Z up; its `x`,
//! `y` index the map). A cell is free floor, an obstacle at robot height, or unknown (never seen).
//! [`OccupancyMap::write_pgm`] and [`OccupancyMap::yaml`] give `map.pgm` + `map.yaml` as `map_server`
//! loads them: 254 free, 0 occupied, 205 unknown; the first image row is the map's top (largest `y`);
//! `origin` is the pose of the lower-left cell's corner in the map frame.
//!
//! The map frame: its `x`, `y` are the gravity frame's, its +Z is the world's up and `z = 0` is the
//! floor, so a map point `(x, y, 0)` is a world point on the floor ([`OccupancyMap::world_from_map`]).
//! Extra keys (`map_server` ignores keys it does not know) tie it to world coordinates when the world
//! is not Z-up (ICL-NUIM is -Y up, 7-Scenes tilted): `zing3d_up` and `zing3d_floor_m`, and the whole
//! transform as `zing3d_world_from_map` (a 4x4 matrix, row-major) and as
//! `zing3d_world_from_map_translation` + `zing3d_world_from_map_quaternion_xyzw`.
//!
//! Paths: 8-connected Dijkstra over the map inflated by the robot's radius. Through free cells only
//! ([`OccupancyMap::distances_from`]), or also through unknown cells at [`UNKNOWN_COST`] times the
//! cost ([`OccupancyMap::distances_through`]), which is what a query does by default
//! (`QueryOptions::allow_unknown`).

use std::collections::HashMap;
use std::io::{Read, Write};

use serde::{Deserialize, Serialize};
use zing3d_geometry::Traversability;
use zing3d_geometry::WorldUp;
use zing3d_geometry::nalgebra::{Isometry3, Point3, Rotation3, Translation3, UnitQuaternion, Vector3};

use crate::error::{QueryError, Result};

/// One cell of the map.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
pub enum Cell {
    /// Never seen.
    Unknown,
    /// Floor with nothing at robot height.
    Free,
    /// Something at robot height.
    Occupied,
}

/// PGM grey values of the `map_server` convention.
const PGM_FREE: u8 = 254;
const PGM_OCCUPIED: u8 = 0;
const PGM_UNKNOWN: u8 = 205;

/// A dense 2D occupancy map.
#[derive(Debug, Clone, PartialEq)]
pub struct OccupancyMap {
    /// Cell size, metres.
    pub resolution_m: f64,
    /// Gravity-frame `x`, `y` of the lower-left cell's corner, metres.
    pub origin: [f64; 2],
    /// Cells along `x`.
    pub width: usize,
    /// Cells along `y`.
    pub height: usize,
    /// Row-major from the lower-left cell (`index = j * width + i`).
    pub cells: Vec<Cell>,
    /// The world's up axis (the map frame is `gravity_from_world` of it).
    pub up: [f64; 3],
    /// Floor height along up, metres.
    pub floor_m: f64,
}

/// A cell index `(i, j)`.
pub type CellIndex = (usize, usize);

impl OccupancyMap {
    /// The dense map of a traversability model, with a one-cell unknown border.
    pub fn from_traversability(t: &Traversability, up: WorldUp) -> Result<Self> {
        let (Some(i0), Some(i1)) = (t.cells.keys().map(|k| k.0).min(), t.cells.keys().map(|k| k.0).max())
        else {
            return Err(QueryError::Map {
                what: "traversability".into(),
                message: "no cell was seen".into(),
            });
        };
        let j0 = t.cells.keys().map(|k| k.1).min().unwrap_or(0);
        let j1 = t.cells.keys().map(|k| k.1).max().unwrap_or(0);
        let (width, height) = ((i1 - i0 + 3) as usize, (j1 - j0 + 3) as usize);
        if width * height > MAX_CELLS {
            return Err(QueryError::Map {
                what: "traversability".into(),
                message: format!("{width} x {height} cells is more than {MAX_CELLS}"),
            });
        }
        let mut cells = vec![Cell::Unknown; width * height];
        for (&(i, j), &free) in &t.cells {
            let (x, y) = ((i - i0 + 1) as usize, (j - j0 + 1) as usize);
            cells[y * width + x] = if free { Cell::Free } else { Cell::Occupied };
        }
        let u = up.up();
        Ok(Self {
            resolution_m: t.cell_m,
            origin: [f64::from(i0 - 1) * t.cell_m, f64::from(j0 - 1) * t.cell_m],
            width,
            height,
            cells,
            up: [u.x, u.y, u.z],
            floor_m: t.floor_m,
        })
    }

    /// The rotation into the map's frame (+Z up; its `x`, `y` index the cells).
    pub fn gravity_from_world(&self) -> Rotation3<f64> {
        WorldUp::from_up(Vector3::new(self.up[0], self.up[1], self.up[2]))
            .unwrap_or_default()
            .gravity_from_world()
    }

    /// The map frame in world coordinates: a map point `(x, y, z)` (the `x`, `y` that `origin` and the
    /// cells are in, `z` up from the floor) is the world point `world_from_map * (x, y, z)`.
    pub fn world_from_map(&self) -> Isometry3<f64> {
        let world_from_gravity = self.gravity_from_world().inverse();
        let floor_in_world = world_from_gravity * Vector3::new(0.0, 0.0, self.floor_m);
        Isometry3::from_parts(
            Translation3::from(floor_in_world),
            UnitQuaternion::from_rotation_matrix(&world_from_gravity),
        )
    }

    /// The map-frame point (`z = 0`, on the floor) at a cell's centre.
    pub fn centre_in_map(&self, (i, j): CellIndex) -> Point3<f64> {
        Point3::new(
            self.origin[0] + (i as f64 + 0.5) * self.resolution_m,
            self.origin[1] + (j as f64 + 0.5) * self.resolution_m,
            0.0,
        )
    }

    /// The cell holding a world point, if inside the map.
    pub fn cell_of(&self, point_in_world: &Point3<f64>) -> Option<CellIndex> {
        let g = self.gravity_from_world() * point_in_world.coords;
        let i = ((g.x - self.origin[0]) / self.resolution_m).floor();
        let j = ((g.y - self.origin[1]) / self.resolution_m).floor();
        (i >= 0.0 && j >= 0.0 && (i as usize) < self.width && (j as usize) < self.height)
            .then_some((i as usize, j as usize))
    }

    /// The cell nearest a world point: the cell holding it, or the map's border cell nearest it.
    pub fn nearest_cell(&self, point_in_world: &Point3<f64>) -> CellIndex {
        let g = self.gravity_from_world() * point_in_world.coords;
        let clamp = |v: f64, n: usize| (v.floor().max(0.0) as usize).min(n.saturating_sub(1));
        (
            clamp((g.x - self.origin[0]) / self.resolution_m, self.width),
            clamp((g.y - self.origin[1]) / self.resolution_m, self.height),
        )
    }

    /// The world point at a cell's centre, on the floor.
    pub fn centre_of(&self, cell: CellIndex) -> Point3<f64> {
        self.world_from_map() * self.centre_in_map(cell)
    }

    /// A cell's state (unknown outside the map).
    pub fn get(&self, (i, j): CellIndex) -> Cell {
        if i < self.width && j < self.height { self.cells[j * self.width + i] } else { Cell::Unknown }
    }

    /// Share of the cells seen that are free.
    pub fn free_share(&self) -> f64 {
        let seen = self.cells.iter().filter(|c| **c != Cell::Unknown).count();
        let free = self.cells.iter().filter(|c| **c == Cell::Free).count();
        if seen == 0 { 0.0 } else { free as f64 / seen as f64 }
    }

    /// The map with every free cell within `radius_m` of an obstacle made an obstacle: where a robot of
    /// that radius can stand.
    pub fn inflated(&self, radius_m: f64) -> Self {
        let mut out = self.clone();
        // Squared distances (cells) to the nearest occupied cell, by the exact Euclidean distance
        // transform: linear in the cells whatever the radius (a window per cell would not be).
        let d2 = zing3d_geometry::squared_distance_transform(self.width, self.height, |i| {
            self.cells[i] == Cell::Occupied
        });
        let limit = (radius_m / self.resolution_m).powi(2);
        for (i, c) in out.cells.iter_mut().enumerate() {
            if *c == Cell::Free && d2[i] <= limit {
                *c = Cell::Occupied;
            }
        }
        out
    }

    /// The free cell nearest `cell` (itself if free), searching up to `max_m` away.
    pub fn nearest_free(&self, cell: CellIndex, max_m: f64) -> Option<CellIndex> {
        // No farther than across the map (w + h is more than its diagonal), so that r * r fits.
        let r = (max_m / self.resolution_m).ceil().clamp(0.0, (self.width + self.height) as f64) as i64;
        let mut best: Option<(i64, CellIndex)> = None;
        for (c, d) in self.cells_around(cell, r) {
            if self.get(c) == Cell::Free && d <= r * r && best.is_none_or(|(bd, _)| d < bd) {
                best = Some((d, c));
            }
        }
        best.map(|(_, c)| c)
    }

    /// The map's cells within `k` cells of `centre` along both axes (a square), row by row, each with
    /// its squared offset in cells.
    pub fn cells_around(&self, centre: CellIndex, k: i64) -> impl Iterator<Item = (CellIndex, i64)> + '_ {
        // Beyond the map there is nothing to find: a radius wider than it visits it once.
        let k = k.min(self.width.max(self.height) as i64);
        (-k..=k).flat_map(move |dj| {
            (-k..=k).filter_map(move |di| {
                let (x, y) = (centre.0 as i64 + di, centre.1 as i64 + dj);
                (x >= 0 && y >= 0 && (x as usize) < self.width && (y as usize) < self.height)
                    .then_some(((x as usize, y as usize), di * di + dj * dj))
            })
        })
    }

    /// Path distances (metres) from `start` to every free cell reachable through free cells, with each
    /// cell's predecessor on a shortest path.
    pub fn distances_from(&self, start: CellIndex) -> HashMap<CellIndex, (CellIndex, f64)> {
        self.distances_through(start, false)
    }

    /// [`OccupancyMap::distances_from`], also through unknown cells when `allow_unknown` (at
    /// [`UNKNOWN_COST`] times the cost, as ROS navigation planners do by default: space never seen is
    /// not known to be blocked).
    pub fn distances_through(
        &self,
        start: CellIndex,
        allow_unknown: bool,
    ) -> HashMap<CellIndex, (CellIndex, f64)> {
        if self.get(start) != Cell::Free {
            return HashMap::new();
        }
        let passable = |c: CellIndex| match self.get(c) {
            Cell::Free => Some(1u64),
            Cell::Unknown if allow_unknown && c.0 < self.width && c.1 < self.height => Some(UNKNOWN_COST),
            _ => None,
        };
        // Integer costs: 10 per straight step, 14 per diagonal (the diagonal's length to 1 %).
        let successors = |&(i, j): &CellIndex| -> Vec<(CellIndex, u64)> {
            let mut out = Vec::with_capacity(8);
            for (di, dj, cost) in [
                (1, 0, 10),
                (-1, 0, 10),
                (0, 1, 10),
                (0, -1, 10),
                (1, 1, 14),
                (1, -1, 14),
                (-1, 1, 14),
                (-1, -1, 14),
            ] {
                let (x, y) = (i as i64 + di, j as i64 + dj);
                if x < 0 || y < 0 {
                    continue;
                }
                let c = (x as usize, y as usize);
                // No corner cutting: a diagonal step needs both straight neighbours passable.
                let corner_ok = di == 0
                    || dj == 0
                    || (passable((x as usize, j)).is_some() && passable((i, y as usize)).is_some());
                if let Some(factor) = passable(c).filter(|_| corner_ok) {
                    out.push((c, cost * factor));
                }
            }
            out
        };
        let reached = pathfinding::prelude::dijkstra_all(&start, successors);
        let mut out: HashMap<CellIndex, (CellIndex, f64)> = reached
            .into_iter()
            .map(|(c, (parent, cost))| (c, (parent, cost as f64 / 10.0 * self.resolution_m)))
            .collect();
        out.insert(start, (start, 0.0));
        out
    }

    /// The cells from `start` to `goal` along the predecessors of [`OccupancyMap::distances_from`].
    pub fn path_to(reached: &HashMap<CellIndex, (CellIndex, f64)>, goal: CellIndex) -> Vec<CellIndex> {
        let mut path = vec![goal];
        let mut c = goal;
        while let Some(&(parent, _)) = reached.get(&c) {
            if parent == c || path.len() > reached.len() {
                break;
            }
            path.push(parent);
            c = parent;
        }
        path.reverse();
        path
    }

    /// Whether the straight line between two cells crosses no obstacle (the end cells excluded): the
    /// goal is visible from a cell.
    pub fn line_of_sight(&self, a: CellIndex, b: CellIndex) -> bool {
        self.line_of_sight_to(a, b, |_| false)
    }

    /// Like [`OccupancyMap::line_of_sight`], the line ending where it first enters a cell of the goal
    /// (`is_goal`): the goal's own footprint does not hide it.
    pub fn line_of_sight_to(&self, a: CellIndex, b: CellIndex, is_goal: impl Fn(CellIndex) -> bool) -> bool {
        self.line_of_sight_over(a, b, is_goal, |_| false)
    }

    /// Like [`OccupancyMap::line_of_sight_to`], looking over the occupied cells `is_low` says stand
    /// lower than the goal (a cabinet under a TV).
    pub fn line_of_sight_over(
        &self,
        a: CellIndex,
        b: CellIndex,
        is_goal: impl Fn(CellIndex) -> bool,
        is_low: impl Fn(CellIndex) -> bool,
    ) -> bool {
        let (x0, y0, x1, y1) = (a.0 as i64, a.1 as i64, b.0 as i64, b.1 as i64);
        let n = (x1 - x0).abs().max((y1 - y0).abs()).max(1);
        for k in 1..n {
            let c = ((x0 + (x1 - x0) * k / n) as usize, (y0 + (y1 - y0) * k / n) as usize);
            if is_goal(c) {
                return true;
            }
            if self.get(c) == Cell::Occupied && !is_low(c) {
                return false;
            }
        }
        true
    }

    /// Writes the binary PGM (P5) image, top row first.
    pub fn write_pgm<W: Write>(&self, mut w: W) -> Result<()> {
        write!(w, "P5\n# zing3d traversability map\n{} {}\n255\n", self.width, self.height)?;
        let mut row = vec![0u8; self.width];
        for j in (0..self.height).rev() {
            for (i, v) in row.iter_mut().enumerate() {
                *v = match self.cells[j * self.width + i] {
                    Cell::Free => PGM_FREE,
                    Cell::Occupied => PGM_OCCUPIED,
                    Cell::Unknown => PGM_UNKNOWN,
                };
            }
            w.write_all(&row)?;
        }
        Ok(())
    }

    /// The `map.yaml` text for an image file name: the `map_server` keys, then the extra keys that tie
    /// the map frame to the world ([`OccupancyMap::world_from_map`]).
    pub fn yaml(&self, image: &str) -> String {
        let list = |v: &[f64]| v.iter().map(|x| clean(*x).to_string()).collect::<Vec<_>>().join(", ");
        let world_from_map = self.world_from_map();
        let matrix = world_from_map.to_homogeneous();
        let rows: Vec<f64> = (0..4).flat_map(|r| (0..4).map(move |c| matrix[(r, c)])).collect();
        let t = world_from_map.translation.vector;
        let q = world_from_map.rotation.coords;
        // The quaternion with w >= 0 (q and -q are the same rotation).
        let q = if q.w < 0.0 { -q } else { q };
        format!(
            "image: {image}\nmode: trinary\nresolution: {}\norigin: [{}, {}, 0.0]\nnegate: 0\n\
             occupied_thresh: 0.65\nfree_thresh: 0.196\nzing3d_up: [{}]\nzing3d_floor_m: {}\n\
             zing3d_world_from_map: [{}]\nzing3d_world_from_map_translation: [{}]\n\
             zing3d_world_from_map_quaternion_xyzw: [{}]\n",
            clean(self.resolution_m),
            clean(self.origin[0]),
            clean(self.origin[1]),
            list(&self.up),
            clean(self.floor_m),
            list(&rows),
            list(&[t.x, t.y, t.z]),
            list(&[q.x, q.y, q.z, q.w]),
        )
    }

    /// Reads a map from its YAML text and PGM image (as written by [`OccupancyMap::yaml`] and
    /// [`OccupancyMap::write_pgm`], or by `map_saver`).
    pub fn read(yaml: &str, pgm: impl Read) -> Result<Self> {
        let bad = |what: &str, message: String| QueryError::Map { what: what.into(), message };
        let field = |key: &str| {
            yaml.lines().find_map(|l| {
                l.split_once(':').filter(|(k, _)| k.trim() == key).map(|(_, v)| v.trim().to_string())
            })
        };
        let numbers = |v: &str| -> Vec<f64> {
            v.trim_matches(|c| c == '[' || c == ']')
                .split(',')
                .filter_map(|x| x.trim().parse().ok())
                .collect()
        };
        let resolution_m: f64 = field("resolution")
            .and_then(|v| v.parse().ok())
            .filter(|r: &f64| (MIN_RESOLUTION_M..=MAX_RESOLUTION_M).contains(r))
            .ok_or_else(|| {
                bad("yaml", format!("no resolution of {MIN_RESOLUTION_M} to {MAX_RESOLUTION_M} m per cell"))
            })?;
        let origin = field("origin").map(|v| numbers(&v)).unwrap_or_default();
        if origin.len() < 2 {
            return Err(bad("yaml", "origin needs [x, y, yaw]".into()));
        }
        if !origin.iter().all(|v| v.is_finite() && v.abs() <= MAX_COORDINATE_M) {
            return Err(bad("yaml", format!("origin {origin:?} is not finite within {MAX_COORDINATE_M} m")));
        }
        let up =
            field("zing3d_up").map(|v| numbers(&v)).filter(|u| u.len() == 3).unwrap_or(vec![0.0, 0.0, 1.0]);
        let up_norm = up.iter().map(|v| v * v).sum::<f64>().sqrt();
        if !(up_norm.is_finite() && up_norm > 0.0) {
            return Err(bad("yaml", format!("zing3d_up {up:?} is not a direction")));
        }
        let floor_m: f64 = field("zing3d_floor_m").and_then(|v| v.parse().ok()).unwrap_or(0.0);
        if !(floor_m.is_finite() && floor_m.abs() <= MAX_COORDINATE_M) {
            return Err(bad(
                "yaml",
                format!("zing3d_floor_m {floor_m} is not finite within {MAX_COORDINATE_M} m"),
            ));
        }
        let mut bytes = Vec::new();
        pgm.take(MAX_CELLS as u64 + 1024).read_to_end(&mut bytes)?;
        let (width, height, data) = parse_pgm(&bytes).map_err(|m| bad("pgm", m))?;
        let mut cells = vec![Cell::Unknown; width * height];
        for j in 0..height {
            for i in 0..width {
                let v = data[(height - 1 - j) * width + i];
                cells[j * width + i] = if v >= 250 {
                    Cell::Free
                } else if v <= 50 {
                    Cell::Occupied
                } else {
                    Cell::Unknown
                };
            }
        }
        Ok(Self {
            resolution_m,
            origin: [origin[0], origin[1]],
            width,
            height,
            cells,
            up: [up[0], up[1], up[2]],
            floor_m,
        })
    }
}

/// Cost factor of a step through an unknown cell.
pub const UNKNOWN_COST: u64 = 2;

/// The largest map read or built, cells (100 x 100 m at 5 cm).
const MAX_CELLS: usize = 4_000_000;
/// A number as map.yaml writes it: rounded to a nanometre (a sum of cells prints as
/// `-1.7000000000000002` otherwise) and never `-0`.
fn clean(x: f64) -> f64 {
    let r = (x * 1e9).round() / 1e9;
    if r.is_finite() { r + 0.0 } else { x }
}

/// The finest map resolution read, metres per cell.
pub const MIN_RESOLUTION_M: f64 = 0.001;
/// The coarsest map resolution read, metres per cell.
pub const MAX_RESOLUTION_M: f64 = 100.0;
/// Map coordinates (origin, floor height) beyond this are refused, metres.
pub const MAX_COORDINATE_M: f64 = 1.0e6;

/// Width, height and pixels of an 8-bit binary PGM (comments allowed in the header).
fn parse_pgm(bytes: &[u8]) -> std::result::Result<(usize, usize, &[u8]), String> {
    let mut pos = 0usize;
    let mut token = || -> std::result::Result<String, String> {
        loop {
            while pos < bytes.len() && bytes[pos].is_ascii_whitespace() {
                pos += 1;
            }
            if pos < bytes.len() && bytes[pos] == b'#' {
                while pos < bytes.len() && bytes[pos] != b'\n' {
                    pos += 1;
                }
                continue;
            }
            break;
        }
        let start = pos;
        while pos < bytes.len() && !bytes[pos].is_ascii_whitespace() && pos - start < 16 {
            pos += 1;
        }
        if start == pos {
            Err("truncated header".into())
        } else {
            Ok(String::from_utf8_lossy(&bytes[start..pos]).into())
        }
    };
    if token()? != "P5" {
        return Err("not a binary PGM (P5)".into());
    }
    let num = |t: String| t.parse::<usize>().map_err(|_| format!("bad number {t:?}"));
    let (w, h, max) = (num(token()?)?, num(token()?)?, num(token()?)?);
    if max != 255 || w == 0 || h == 0 || w.saturating_mul(h) > MAX_CELLS {
        return Err(format!("unsupported {w} x {h} image with maximum {max}"));
    }
    let data = bytes.get(pos + 1..).ok_or("no pixels")?;
    if data.len() < w * h {
        return Err(format!("{} pixels for {w} x {h}", data.len()));
    }
    Ok((w, h, &data[..w * h]))
}

/// A `w x h` map of 10 cm cells at the origin, z up, floor at 0: free inside an occupied border,
/// with the cells where `wall(i, j)` holds occupied too (for tests).
#[cfg(test)]
pub(crate) fn walled_map(w: usize, h: usize, wall: impl Fn(usize, usize) -> bool) -> OccupancyMap {
    let mut cells = vec![Cell::Free; w * h];
    for j in 0..h {
        for i in 0..w {
            let border = i == 0 || j == 0 || i == w - 1 || j == h - 1;
            if border || wall(i, j) {
                cells[j * w + i] = Cell::Occupied;
            }
        }
    }
    OccupancyMap {
        resolution_m: 0.1,
        origin: [0.0, 0.0],
        width: w,
        height: h,
        cells,
        up: [0.0, 0.0, 1.0],
        floor_m: 0.0,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A 4 x 3 m room (10 cm cells) with a wall across the middle that has a door at the top.
    fn room() -> OccupancyMap {
        walled_map(40, 30, |i, j| i == 20 && j < 22)
    }

    #[test]
    fn paths_go_around_walls_and_through_doors() {
        let m = room();
        let a = m.cell_of(&Point3::new(1.0, 0.5, 0.0)).unwrap();
        let b = m.cell_of(&Point3::new(3.0, 0.5, 0.0)).unwrap();
        let reached = m.distances_from(a);
        let d = reached[&b].1;
        // Straight line 2 m; around the wall's end at y = 2.2: twice the diagonal to it, about 4 m.
        assert!(d > 3.8 && d < 5.0, "path {d}");
        let path = OccupancyMap::path_to(&reached, b);
        assert_eq!((path[0], *path.last().unwrap()), (a, b));
        assert!(path.iter().all(|c| m.get(*c) == Cell::Free));
        assert!(!m.line_of_sight(a, b));
        // Unknown space is not known to be blocked: with it allowed, a path may cross it at a cost.
        let mut unknown = m.clone();
        for j in 1..29 {
            unknown.cells[j * m.width + 15] = Cell::Unknown;
        }
        assert!(unknown.distances_through(a, true)[&b].1 > d);
        assert!(!unknown.distances_through(a, false).contains_key(&b));
        // Inflated by 25 cm, the door (7 cells) still lets the robot through; by 40 cm it does not.
        assert!(m.inflated(0.25).distances_from(a).contains_key(&b));
        assert!(!m.inflated(0.4).distances_from(a).contains_key(&b));
    }

    #[test]
    fn pgm_and_yaml_round_trip_in_the_map_server_convention() {
        let m = room();
        let mut pgm = Vec::new();
        m.write_pgm(&mut pgm).unwrap();
        let yaml = m.yaml("map.pgm");
        assert!(yaml.contains("resolution: 0.1") && yaml.contains("origin: [0, 0, 0.0]"), "{yaml}");
        let back = OccupancyMap::read(&yaml, &pgm[..]).unwrap();
        assert_eq!(back, m);
        // The first image row is the top of the map: the wall's door rows are near the top.
        let header_len = pgm.len() - m.width * m.height;
        assert_eq!(pgm[header_len + 20], PGM_OCCUPIED, "top border");
        assert!(OccupancyMap::read(&yaml, &pgm[..pgm.len() - 5]).is_err());
        assert!(OccupancyMap::read("resolution: -1\norigin: [0, 0, 0]", &pgm[..]).is_err());
        assert!(OccupancyMap::read(&yaml, &b"P2\n1 1\n255\n0"[..]).is_err());
    }

    #[test]
    fn map_yaml_has_no_float_noise_or_negative_zero() {
        // Issue 22, item 11: `origin: [-1.7000000000000002, 0.6000000000000001, 0.0]` and
        // `zing3d_up: [-0, -1, -0]`.
        let mut m = room();
        m.origin = [-17.0 * 0.1, 6.0 * 0.1 + 1e-17];
        m.up = [-0.0, -1.0, -0.0];
        m.floor_m = -0.405_000_000_000_000_25;
        let yaml = m.yaml("map.pgm");
        assert!(yaml.contains("origin: [-1.7, 0.6, 0.0]"), "{yaml}");
        assert!(yaml.contains("zing3d_up: [0, -1, 0]") && yaml.contains("zing3d_floor_m: -0.405"), "{yaml}");
    }

    /// The numbers of a `key: [a, b, ...]` line of a map.yaml text.
    fn yaml_numbers(yaml: &str, key: &str) -> Vec<f64> {
        let line =
            yaml.lines().find(|l| l.starts_with(&format!("{key}:"))).unwrap_or_else(|| panic!("{key}"));
        let (_, v) = line.split_once(':').unwrap();
        v.trim().trim_matches(['[', ']']).split(',').map(|x| x.trim().parse().unwrap()).collect()
    }

    #[test]
    fn map_yaml_says_how_map_coordinates_relate_to_a_world_that_is_not_z_up() {
        // Hardening issue, item 9: map.yaml gave `origin` in the gravity frame and only `zing3d_up`,
        // so on ICL-NUIM (-Y up) nobody reading it could say where a cell is in the world.
        let up = WorldUp::minus_y_up();
        let gravity_from_world = up.gravity_from_world();
        // A floor 1.2 m below the world origin (world y = +1.2), seen at these world points.
        let floor_points_in_world =
            [Point3::new(0.35, 1.2, 2.05), Point3::new(-1.45, 1.2, 0.65), Point3::new(2.05, 1.2, -1.25)];
        let cell_m = 0.1;
        let mut cells = std::collections::BTreeMap::new();
        for p in &floor_points_in_world {
            let g = gravity_from_world * p.coords;
            cells.insert(((g.x / cell_m).floor() as i32, (g.y / cell_m).floor() as i32), true);
        }
        let t = Traversability {
            cell_m,
            floor_m: up.height_of(&floor_points_in_world[0].coords),
            gravity_from_world,
            cells,
        };
        let built = OccupancyMap::from_traversability(&t, up).unwrap();
        let mut pgm = Vec::new();
        built.write_pgm(&mut pgm).unwrap();
        let yaml = built.yaml("map.pgm");
        let map = OccupancyMap::read(&yaml, &pgm[..]).unwrap();
        // What a ROS user has: resolution, origin, and the written transform.
        let resolution = yaml_numbers(&yaml, "resolution")[0];
        let origin = yaml_numbers(&yaml, "origin");
        let m = yaml_numbers(&yaml, "zing3d_world_from_map");
        assert_eq!(m.len(), 16, "{yaml}");
        assert_eq!(&m[12..], &[0.0, 0.0, 0.0, 1.0], "{yaml}");
        // The map's +Z (column 2) is the world's up, -Y.
        assert_eq!([m[2], m[6], m[10]], [0.0, -1.0, 0.0], "{yaml}");
        let translation = yaml_numbers(&yaml, "zing3d_world_from_map_translation");
        let q = yaml_numbers(&yaml, "zing3d_world_from_map_quaternion_xyzw");
        let rotation = UnitQuaternion::from_quaternion(zing3d_geometry::nalgebra::Quaternion::new(
            q[3], q[0], q[1], q[2],
        ));
        for p in &floor_points_in_world {
            let (i, j) = map.cell_of(p).expect("a seen point is in the map");
            assert_eq!(map.get((i, j)), Cell::Free);
            // The cell's centre in the map frame (on the map plane, z = 0), as map_server reads it.
            let x = origin[0] + (i as f64 + 0.5) * resolution;
            let y = origin[1] + (j as f64 + 0.5) * resolution;
            let by_matrix = Vector3::new(
                m[0] * x + m[1] * y + m[3],
                m[4] * x + m[5] * y + m[7],
                m[8] * x + m[9] * y + m[11],
            );
            let by_quaternion = rotation * Vector3::new(x, y, 0.0) + Vector3::from_column_slice(&translation);
            for world in [by_matrix, by_quaternion] {
                // On the floor (world y = 1.2), within half a cell's diagonal of the point seen.
                assert!((world.y - 1.2).abs() < 1e-9, "{world:?} is not on the floor");
                assert!((world - p.coords).norm() <= cell_m * 0.5f64.sqrt() + 1e-9, "{world:?} for {p:?}");
            }
            assert!((map.centre_of((i, j)).coords - by_matrix).norm() < 1e-9);
        }
    }

    #[test]
    fn inflation_by_the_distance_transform_is_the_disk_of_the_radius() {
        // The window test the distance transform replaced, on a room with a wall and scattered cells.
        let mut m = room();
        for k in 0..40usize {
            let (i, j) = ((k * 17) % m.width, (k * 11) % m.height);
            m.cells[j * m.width + i] = if k % 3 == 0 { Cell::Unknown } else { Cell::Occupied };
        }
        for radius in [0.0, 0.05, 0.1, 0.15, 0.26, 0.4, 1.0] {
            let fast = m.inflated(radius);
            let r = (radius / m.resolution_m).ceil() as i64;
            for j in 0..m.height as i64 {
                for i in 0..m.width as i64 {
                    let c = m.cells[j as usize * m.width + i as usize];
                    let near = (-r..=r).any(|dj| {
                        (-r..=r).any(|di| {
                            let (x, y) = (i + di, j + dj);
                            (di * di + dj * dj) as f64 * m.resolution_m * m.resolution_m <= radius * radius
                                && x >= 0
                                && y >= 0
                                && (x as usize) < m.width
                                && (y as usize) < m.height
                                && m.cells[y as usize * m.width + x as usize] == Cell::Occupied
                        })
                    });
                    let expected = if c == Cell::Free && near { Cell::Occupied } else { c };
                    assert_eq!(
                        fast.cells[j as usize * m.width + i as usize],
                        expected,
                        "radius {radius} at {i},{j}"
                    );
                }
            }
        }
    }

    #[test]
    fn a_huge_radius_or_a_tiny_resolution_is_refused_or_bounded_not_hung() {
        // Issue 22, item 21: `--robot-radius=1e9` and `resolution: 1e-300` never returned; a NaN
        // origin was accepted.
        let m = room();
        let started = std::time::Instant::now();
        let all = m.inflated(1e9);
        assert!(all.cells.iter().all(|c| *c != Cell::Free), "nothing is free for a robot that large");
        assert_eq!(m.cells_around((5, 5), i64::MAX / 4).count(), m.width * m.height);
        assert!(m.nearest_free((0, 0), 1e12).is_some());
        assert!(started.elapsed().as_secs() < 5, "{:?}", started.elapsed());
        let mut pgm = Vec::new();
        m.write_pgm(&mut pgm).unwrap();
        for (yaml, says) in [
            ("resolution: 1e-300\norigin: [0, 0, 0]", "resolution"),
            ("resolution: 0.1\norigin: [NaN, 0.6, 0.0]", "origin"),
            ("resolution: 0.1\norigin: [0, 1e300, 0.0]", "origin"),
            ("resolution: 0.1\norigin: [0, 0, 0]\nzing3d_up: [0, 0, 0]", "zing3d_up"),
            ("resolution: 0.1\norigin: [0, 0, 0]\nzing3d_floor_m: inf", "zing3d_floor_m"),
        ] {
            let e = OccupancyMap::read(yaml, &pgm[..]).unwrap_err().to_string();
            assert!(e.contains(says), "{yaml}: {e}");
        }
    }
}
