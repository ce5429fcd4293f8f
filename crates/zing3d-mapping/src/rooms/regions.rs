//! The room segmentation: a floor plan cut into rooms at its doorways.
//!
//! The method is the distance-transform watershed of the room-segmentation literature (the
//! distance-transform method that Bormann et al., ICRA 2016, compare with morphological, Voronoi and
//! feature-based ones), with the doorway decided at each passage rather than by one global radius:
//!
//! 1. The floor plan is a grid of floor cells (free floor, and the floor under furniture: furniture
//!    parts no rooms) and walls; cells never seen count as walls. Holes up to `max_hole_m2` that
//!    touch no edge of the grid are floor (a pillar, a patch never seen).
//! 2. Each floor cell's clearance is its distance to the nearest wall. Flooding the cells from the
//!    highest clearance down grows one basin from each local maximum; where two basins meet first is
//!    the widest passage between them, its clearance the passage's half width (the saddle).
//! 3. Saddles are taken widest first. Two regions are one when the passage is hardly narrower than
//!    the narrower region's widest point (`ripple_m`, a ripple of the clearance, not a constriction),
//!    when it is wider than a door (`door_max_width_m`: an opening, so an open-plan space stays one
//!    region), or when its half width is more than `door_share` of the narrower region's widest
//!    half width (a corridor's own width is no doorway). Any other passage is a doorway.
//! 4. Regions under `min_room_area_m2` join the neighbour across their widest passage; one with no
//!    neighbour is not a room.
//!
//! The result is a label per cell, each region's area and widest point, and a doorway (the saddle's
//! cell and the passage's width) between each pair of regions that touch.

use std::collections::{BTreeMap, VecDeque};

use zing3d_geometry::squared_distance_transform;

use crate::config::RoomConfig;

/// A dense floor plan: `width x height` cells of `cell_m`, cell `(x, y)` at grid coordinates
/// `(origin.0 + x, origin.1 + y)`.
#[derive(Debug, Clone, PartialEq)]
pub(crate) struct FloorPlan {
    /// Grid coordinates of cell `(0, 0)`.
    pub origin: (i32, i32),
    /// Cells along x.
    pub width: usize,
    /// Cells along y.
    pub height: usize,
    /// Cell side, metres.
    pub cell_m: f64,
    /// `true` for a floor cell, row-major (`y * width + x`).
    pub floor: Vec<bool>,
}

impl FloorPlan {
    /// The plan of sparse cells (`true` floor, `false` wall; absent cells unknown), with a border of
    /// one unknown cell; `None` when there is no floor cell or the grid would exceed `max_cells`.
    pub(crate) fn from_cells(
        cells: &BTreeMap<(i32, i32), bool>,
        cell_m: f64,
        max_cells: usize,
    ) -> Option<Self> {
        let floor_keys = || cells.iter().filter(|(_, f)| **f).map(|(k, _)| *k);
        let (i0, i1) = (floor_keys().map(|k| k.0).min()?, floor_keys().map(|k| k.0).max()?);
        let (j0, j1) = (floor_keys().map(|k| k.1).min()?, floor_keys().map(|k| k.1).max()?);
        let width = usize::try_from(i64::from(i1) - i64::from(i0) + 3).ok()?;
        let height = usize::try_from(i64::from(j1) - i64::from(j0) + 3).ok()?;
        if width.checked_mul(height)? > max_cells {
            return None;
        }
        let origin = (i0.checked_sub(1)?, j0.checked_sub(1)?);
        i1.checked_add(1)?;
        j1.checked_add(1)?;
        let mut floor = vec![false; width * height];
        for (&(i, j), &is_floor) in cells {
            let (x, y) = (i64::from(i) - i64::from(origin.0), i64::from(j) - i64::from(origin.1));
            if x < 0 || y < 0 || x as usize >= width || y as usize >= height {
                continue;
            }
            let c = y as usize * width + x as usize;
            floor[c] = is_floor;
        }
        Some(Self { origin, width, height, cell_m, floor })
    }

    /// The cell index of grid coordinates, if inside.
    pub(crate) fn index_of(&self, (i, j): (i32, i32)) -> Option<usize> {
        let (x, y) = (i64::from(i) - i64::from(self.origin.0), i64::from(j) - i64::from(self.origin.1));
        (x >= 0 && y >= 0 && (x as usize) < self.width && (y as usize) < self.height)
            .then(|| y as usize * self.width + x as usize)
    }

    /// Grid coordinates of a cell index.
    pub(crate) fn coords_of(&self, index: usize) -> (i32, i32) {
        (self.origin.0 + (index % self.width) as i32, self.origin.1 + (index / self.width) as i32)
    }

    /// The 8 neighbours of a cell index that lie inside the grid.
    fn neighbours8(&self, index: usize) -> impl Iterator<Item = usize> + '_ {
        let (x, y) = ((index % self.width) as i64, (index / self.width) as i64);
        (-1..=1i64).flat_map(move |dy| (-1..=1i64).map(move |dx| (dx, dy))).filter_map(move |(dx, dy)| {
            let (nx, ny) = (x + dx, y + dy);
            ((dx, dy) != (0, 0)
                && nx >= 0
                && ny >= 0
                && (nx as usize) < self.width
                && (ny as usize) < self.height)
                .then(|| ny as usize * self.width + nx as usize)
        })
    }

    /// The 4 neighbours of a cell index that lie inside the grid.
    fn neighbours4(&self, index: usize) -> impl Iterator<Item = usize> + '_ {
        let (x, y) = (index % self.width, index / self.width);
        [
            (x > 0).then(|| index - 1),
            (x + 1 < self.width).then(|| index + 1),
            (y > 0).then(|| index - self.width),
            (y + 1 < self.height).then(|| index + self.width),
        ]
        .into_iter()
        .flatten()
    }

    /// Fills the holes of the plan: 4-connected non-floor components touching no edge of the grid, of
    /// at most `max_cells` cells (a patch never seen, a pillar, a lamp's shade or a wardrobe's top in
    /// the wall band: measured, leaving walled holes apart split rooms at the gaps around them).
    fn fill_holes(&mut self, max_cells: usize) {
        let n = self.floor.len();
        let mut seen = vec![false; n];
        let mut component = Vec::new();
        for start in 0..n {
            if self.floor[start] || seen[start] {
                continue;
            }
            component.clear();
            let mut edge = false;
            let mut queue = VecDeque::from([start]);
            seen[start] = true;
            while let Some(c) = queue.pop_front() {
                component.push(c);
                let (x, y) = (c % self.width, c / self.width);
                edge |= x == 0 || y == 0 || x + 1 == self.width || y + 1 == self.height;
                for nb in self.neighbours4(c) {
                    if !self.floor[nb] && !seen[nb] {
                        seen[nb] = true;
                        queue.push_back(nb);
                    }
                }
            }
            if !edge && component.len() <= max_cells {
                for &c in &component {
                    self.floor[c] = true;
                }
            }
        }
    }
}

/// A doorway between two regions: where the widest passage between them is.
#[derive(Debug, Clone, Copy, PartialEq)]
pub(crate) struct RegionDoor {
    /// The two regions (indices into [`Segmentation::regions`]), smaller first.
    pub regions: (usize, usize),
    /// The saddle cell (index into the plan).
    pub cell: usize,
    /// Width of the passage, metres: twice the saddle's clearance (the free cells across it and
    /// one cell more, since a wall's edge lies on average in the middle of its cells).
    pub width_m: f64,
}

/// One region of the plan.
#[derive(Debug, Clone, PartialEq)]
pub(crate) struct Region {
    /// Its cells (indices into the plan), ascending.
    pub cells: Vec<usize>,
    /// Floor area, square metres.
    pub area_m2: f64,
    /// Half width at its widest point (the highest clearance), metres.
    pub widest_m: f64,
}

/// The plan cut into regions.
#[derive(Debug, Clone, PartialEq)]
pub(crate) struct Segmentation {
    /// The plan, holes filled.
    pub plan: FloorPlan,
    /// Per cell, its region (index into `regions`), `None` off the floor or in no room.
    pub labels: Vec<Option<usize>>,
    /// Regions, ordered by their lowest cell index.
    pub regions: Vec<Region>,
    /// Doorways, one per pair of regions that touch, ordered by their regions.
    pub doors: Vec<RegionDoor>,
}

/// Union-find over basins, each root holding its group's widest clearance.
struct Groups {
    parent: Vec<usize>,
    peak: Vec<f64>,
}

impl Groups {
    fn find(&mut self, mut a: usize) -> usize {
        while self.parent[a] != a {
            self.parent[a] = self.parent[self.parent[a]];
            a = self.parent[a];
        }
        a
    }

    fn union(&mut self, a: usize, b: usize) -> usize {
        let (ra, rb) = (self.find(a), self.find(b));
        if ra == rb {
            return ra;
        }
        let (keep, gone) = if ra < rb { (ra, rb) } else { (rb, ra) };
        self.parent[gone] = keep;
        self.peak[keep] = self.peak[keep].max(self.peak[gone]);
        keep
    }
}

/// Cuts a floor plan into regions at its doorways (the module docs give the rules).
pub(crate) fn segment(mut plan: FloorPlan, config: &RoomConfig) -> Segmentation {
    let cell_m = plan.cell_m;
    let cell_area = cell_m * cell_m;
    plan.fill_holes((config.max_hole_m2 / cell_area).floor() as usize);
    let n = plan.floor.len();
    let clearance: Vec<f64> = squared_distance_transform(plan.width, plan.height, |i| !plan.floor[i])
        .into_iter()
        .map(|d2| d2.sqrt() * cell_m)
        .collect();
    // Flooding from the highest clearance down (ties in index order, so the result is deterministic).
    let mut order: Vec<usize> = (0..n).filter(|&i| plan.floor[i]).collect();
    order.sort_by(|&a, &b| clearance[b].total_cmp(&clearance[a]).then(a.cmp(&b)));
    let mut basin: Vec<Option<usize>> = vec![None; n];
    let mut peaks: Vec<f64> = Vec::new();
    // (smaller basin, larger basin) -> (saddle clearance, saddle cell), the first (widest) meeting.
    let mut saddles: BTreeMap<(usize, usize), (f64, usize)> = BTreeMap::new();
    for &c in &order {
        // The cell joins the basin of its highest flooded neighbour (the way uphill).
        let mut best: Option<(f64, usize)> = None;
        let mut met: Vec<usize> = Vec::new();
        for nb in plan.neighbours8(c) {
            if let Some(b) = basin[nb] {
                if !met.contains(&b) {
                    met.push(b);
                }
                if best.is_none_or(|(h, x)| clearance[nb] > h || (clearance[nb] == h && b < x)) {
                    best = Some((clearance[nb], b));
                }
            }
        }
        let own = match best {
            Some((_, b)) => b,
            None => {
                peaks.push(clearance[c]);
                peaks.len() - 1
            }
        };
        basin[c] = Some(own);
        for &b in met.iter().filter(|&&b| b != own) {
            saddles.entry((own.min(b), own.max(b))).or_insert((clearance[c], c));
        }
    }
    let mut groups = Groups { parent: (0..peaks.len()).collect(), peak: peaks.clone() };
    let mut passages: Vec<((usize, usize), (f64, usize))> = saddles.into_iter().collect();
    passages.sort_by(|a, b| b.1.0.total_cmp(&a.1.0).then(a.0.cmp(&b.0)));
    // A passage's width is twice its clearance (as reported for doorways).
    let door_half = config.door_max_width_m / 2.0;
    for &((a, b), (s, _)) in &passages {
        let (ra, rb) = (groups.find(a), groups.find(b));
        if ra == rb {
            continue;
        }
        let narrower = groups.peak[ra].min(groups.peak[rb]);
        if narrower - s < config.ripple_m || s > door_half || s > config.door_share * narrower {
            groups.union(ra, rb);
        }
    }
    // Areas per group; small groups join the neighbour across their widest passage, smallest first.
    let min_cells = (config.min_room_area_m2 / cell_area).ceil() as usize;
    loop {
        let mut size: BTreeMap<usize, usize> = BTreeMap::new();
        for b in basin.iter().flatten() {
            *size.entry(groups.find(*b)).or_default() += 1;
        }
        let Some((&small, _)) = size.iter().filter(|(_, s)| **s < min_cells).min_by_key(|(g, s)| (**s, **g))
        else {
            break;
        };
        let across = passages
            .iter()
            .filter_map(|&((a, b), (s, _))| {
                let (ra, rb) = (groups.find(a), groups.find(b));
                (ra != rb && (ra == small || rb == small)).then_some((s, if ra == small { rb } else { ra }))
            })
            .max_by(|x, y| x.0.total_cmp(&y.0).then(y.1.cmp(&x.1)));
        match across {
            Some((_, other)) => {
                groups.union(small, other);
            }
            None => {
                // No neighbour: not a room. Its cells leave the flooding's basins.
                for b in &mut basin {
                    if b.is_some_and(|x| groups.find(x) == small) {
                        *b = None;
                    }
                }
            }
        }
    }
    // Regions in order of their lowest cell.
    let mut region_of_group: BTreeMap<usize, usize> = BTreeMap::new();
    let mut labels: Vec<Option<usize>> = vec![None; n];
    let mut regions: Vec<Region> = Vec::new();
    for c in 0..n {
        let Some(b) = basin[c] else { continue };
        let g = groups.find(b);
        let r = *region_of_group.entry(g).or_insert_with(|| {
            regions.push(Region { cells: Vec::new(), area_m2: 0.0, widest_m: groups.peak[g] });
            regions.len() - 1
        });
        labels[c] = Some(r);
        regions[r].cells.push(c);
    }
    for r in &mut regions {
        r.area_m2 = r.cells.len() as f64 * cell_area;
    }
    // A doorway per pair of regions: their widest passage.
    let mut doors: BTreeMap<(usize, usize), RegionDoor> = BTreeMap::new();
    for &((a, b), (s, cell)) in &passages {
        let (Some(&ra), Some(&rb)) =
            (region_of_group.get(&groups.find(a)), region_of_group.get(&groups.find(b)))
        else {
            continue;
        };
        if ra == rb {
            continue;
        }
        let key = (ra.min(rb), ra.max(rb));
        doors.entry(key).or_insert(RegionDoor { regions: key, cell, width_m: 2.0 * s });
    }
    Segmentation { plan, labels, regions, doors: doors.into_values().collect() }
}

/// The outline of a region: the boundary of its cells (the loop enclosing the most area, holes and
/// detached bits left out) in grid units (cell corners, x to the east, y to the north),
/// counter-clockwise, simplified to within `tolerance_cells`.
pub(crate) fn outline(
    plan: &FloorPlan,
    labels: &[Option<usize>],
    region: usize,
    cells: &[usize],
    tolerance_cells: f64,
) -> Vec<[f64; 2]> {
    let inside = |x: i64, y: i64| {
        x >= 0
            && y >= 0
            && (x as usize) < plan.width
            && (y as usize) < plan.height
            && labels[y as usize * plan.width + x as usize] == Some(region)
    };
    // Directed boundary edges with the region on their left, keyed by their start corner.
    let mut edges: BTreeMap<(i64, i64), Vec<(i64, i64)>> = BTreeMap::new();
    for &c in cells {
        let (x, y) = ((c % plan.width) as i64, (c / plan.width) as i64);
        {
            if !inside(x, y) {
                continue;
            }
            let mut push = |a: (i64, i64), b: (i64, i64)| edges.entry(a).or_default().push(b);
            if !inside(x, y - 1) {
                push((x, y), (x + 1, y));
            }
            if !inside(x + 1, y) {
                push((x + 1, y), (x + 1, y + 1));
            }
            if !inside(x, y + 1) {
                push((x + 1, y + 1), (x, y + 1));
            }
            if !inside(x - 1, y) {
                push((x, y + 1), (x, y));
            }
        }
    }
    let mut best: Vec<(i64, i64)> = Vec::new();
    let mut best_area = 0i64;
    while let Some((&start, _)) = edges.iter().find(|(_, v)| !v.is_empty()) {
        let mut ring = vec![start];
        let mut at = start;
        let mut heading = (0i64, 0i64);
        while let Some(outs) = edges.get_mut(&at).filter(|o| !o.is_empty()) {
            // Where two boundaries touch at a corner, turn left first: the region's cells meeting
            // only at a corner are two loops.
            let pick = (0..outs.len())
                .max_by_key(|&k| {
                    let d = (outs[k].0 - at.0, outs[k].1 - at.1);
                    heading.0 * d.1 - heading.1 * d.0
                })
                .unwrap_or(0);
            let next = outs.swap_remove(pick);
            heading = (next.0 - at.0, next.1 - at.1);
            at = next;
            if at == start {
                break;
            }
            ring.push(at);
        }
        let twice_area: i64 = (0..ring.len())
            .map(|k| {
                let (a, b) = (ring[k], ring[(k + 1) % ring.len()]);
                a.0 * b.1 - b.0 * a.1
            })
            .sum();
        if twice_area > best_area {
            best_area = twice_area;
            best = ring;
        }
    }
    let points: Vec<[f64; 2]> = best.iter().map(|&(x, y)| [x as f64, y as f64]).collect();
    simplify_ring(&points, tolerance_cells)
}

/// Douglas-Peucker on a closed ring: split at the first point and the point farthest from it.
fn simplify_ring(ring: &[[f64; 2]], tolerance: f64) -> Vec<[f64; 2]> {
    if ring.len() <= 4 {
        return ring.to_vec();
    }
    let far = (1..ring.len())
        .max_by(|&a, &b| dist2(ring[0], ring[a]).total_cmp(&dist2(ring[0], ring[b])))
        .unwrap_or(ring.len() / 2);
    let mut first: Vec<[f64; 2]> = ring[..=far].to_vec();
    let mut second: Vec<[f64; 2]> = ring[far..].to_vec();
    second.push(ring[0]);
    first = douglas_peucker(&first, tolerance);
    second = douglas_peucker(&second, tolerance);
    first.pop();
    second.pop();
    first.extend(second);
    if first.len() < 3 { ring.to_vec() } else { first }
}

fn douglas_peucker(line: &[[f64; 2]], tolerance: f64) -> Vec<[f64; 2]> {
    if line.len() < 3 {
        return line.to_vec();
    }
    let (a, b) = (line[0], line[line.len() - 1]);
    let (k, d) = (1..line.len() - 1)
        .map(|k| (k, distance_to_segment(line[k], a, b)))
        .max_by(|x, y| x.1.total_cmp(&y.1))
        .unwrap_or((0, 0.0));
    if d <= tolerance {
        return vec![a, b];
    }
    let mut left = douglas_peucker(&line[..=k], tolerance);
    let right = douglas_peucker(&line[k..], tolerance);
    left.pop();
    left.extend(right);
    left
}

fn dist2(a: [f64; 2], b: [f64; 2]) -> f64 {
    (a[0] - b[0]).powi(2) + (a[1] - b[1]).powi(2)
}

fn distance_to_segment(p: [f64; 2], a: [f64; 2], b: [f64; 2]) -> f64 {
    let (dx, dy) = (b[0] - a[0], b[1] - a[1]);
    let len2 = dx * dx + dy * dy;
    let t = if len2 > 0.0 { (((p[0] - a[0]) * dx + (p[1] - a[1]) * dy) / len2).clamp(0.0, 1.0) } else { 0.0 };
    dist2(p, [a[0] + t * dx, a[1] + t * dy]).sqrt()
}

/// Per cell of the plan, the region of the nearest labelled cell (breadth first over the whole grid,
/// walls and unknown cells included), `None` where no cell is labelled.
pub(crate) fn nearest_labels(plan: &FloorPlan, labels: &[Option<usize>]) -> Vec<Option<usize>> {
    let mut out = labels.to_vec();
    let mut queue: VecDeque<usize> = (0..labels.len()).filter(|&i| labels[i].is_some()).collect();
    while let Some(c) = queue.pop_front() {
        for nb in plan.neighbours4(c) {
            if out[nb].is_none() {
                out[nb] = out[c];
                queue.push_back(nb);
            }
        }
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A plan from rows of text, the first row the northmost: `.` floor, `#` wall, ` ` unknown.
    fn plan(rows: &[&str], cell_m: f64) -> FloorPlan {
        let mut cells = BTreeMap::new();
        for (r, row) in rows.iter().enumerate() {
            let j = (rows.len() - 1 - r) as i32;
            for (i, ch) in row.chars().enumerate() {
                match ch {
                    '.' => cells.insert((i as i32, j), true),
                    '#' => cells.insert((i as i32, j), false),
                    _ => None,
                };
            }
        }
        FloorPlan::from_cells(&cells, cell_m, 1 << 20).unwrap()
    }

    /// Two rooms side by side, `w x h` cells each, parted by a wall with a door of `door` cells.
    fn two_rooms(w: usize, h: usize, door: usize, door_at: usize) -> Vec<String> {
        let mut rows = Vec::new();
        rows.push("#".repeat(2 * w + 3));
        for y in 0..h {
            let mid = if y >= door_at && y < door_at + door { '.' } else { '#' };
            rows.push(format!("#{}{mid}{}#", ".".repeat(w), ".".repeat(w)));
        }
        rows.push("#".repeat(2 * w + 3));
        rows
    }

    fn segment_rows(rows: &[String], cell_m: f64) -> Segmentation {
        let refs: Vec<&str> = rows.iter().map(String::as_str).collect();
        segment(plan(&refs, cell_m), &RoomConfig::default())
    }

    #[test]
    fn a_door_parts_two_rooms_and_is_found_where_it_is() {
        // 4 m x 4 m rooms at 0.1 m, a 0.9 m door.
        let s = segment_rows(&two_rooms(40, 40, 9, 10), 0.1);
        assert_eq!(s.regions.len(), 2, "{:?}", s.regions.iter().map(|r| r.area_m2).collect::<Vec<_>>());
        for r in &s.regions {
            assert!((r.area_m2 - 16.0).abs() < 0.8, "area {}", r.area_m2);
        }
        assert_eq!(s.doors.len(), 1);
        let d = s.doors[0];
        assert!((d.width_m - 1.0).abs() <= 0.15, "width {}", d.width_m);
        let (i, j) = s.plan.coords_of(d.cell);
        // The door is in the wall's column, x = 41, on rows 10..19 counted from the north wall's
        // row (42 rows: grid row j is text row 41 - j).
        assert!((i - 41).abs() <= 1, "door at {i},{j}");
        assert!((41 - 19..=41 - 11).contains(&j), "door at {i},{j}");
    }

    #[test]
    fn an_opening_wider_than_a_door_joins_the_rooms() {
        let s = segment_rows(&two_rooms(40, 40, 20, 10), 0.1);
        assert_eq!(s.regions.len(), 1);
        assert!(s.doors.is_empty());
        assert!((s.regions[0].area_m2 - 32.2).abs() < 0.05, "area {}", s.regions[0].area_m2);
    }

    #[test]
    fn a_corridor_is_not_cut_at_its_own_width_and_a_closet_joins_its_room() {
        // A 1.0 m wide corridor, 6 m long, with nothing else: one region (its ripples are no doors).
        let mut rows = vec!["#".repeat(62)];
        for _ in 0..10 {
            rows.push(format!("#{}#", ".".repeat(60)));
        }
        rows.push("#".repeat(62));
        let s = segment_rows(&rows, 0.1);
        assert_eq!(s.regions.len(), 1);
        // A 4 x 4 m room with a 1 m x 1.2 m closet behind a 0.7 m door: too small to be a room.
        let mut rows = vec!["#".repeat(53)];
        for y in 0..40 {
            let door = if (2..9).contains(&y) { '.' } else { '#' };
            let closet = if y < 12 { ".".repeat(10) } else { "#".repeat(10) };
            rows.push(format!("#{}{door}{closet}#", ".".repeat(40)));
        }
        rows.push("#".repeat(53));
        let s = segment_rows(&rows, 0.1);
        assert_eq!(s.regions.len(), 1, "{:?}", s.regions.iter().map(|r| r.area_m2).collect::<Vec<_>>());
        assert!((s.regions[0].area_m2 - 17.3).abs() < 0.3);
    }

    #[test]
    fn small_holes_are_floor_and_unknown_outside_is_wall() {
        let mut rows = two_rooms(40, 40, 9, 10);
        // A patch of 4 x 4 cells never seen in the west room, a pillar of 3 x 3 in the east one.
        for row in rows.iter_mut().skip(20).take(4) {
            row.replace_range(20..24, "    ");
            row.replace_range(60..63, "###");
        }
        let s = segment_rows(&rows, 0.1);
        assert_eq!(s.regions.len(), 2);
        // Both are floor.
        assert!(s.regions.iter().all(|r| (r.area_m2 - 16.0).abs() < 0.8));
        assert!(s.plan.floor[s.plan.index_of((21, 41 - 21)).unwrap()]);
        assert!(s.plan.floor[s.plan.index_of((61, 41 - 21)).unwrap()]);
    }

    #[test]
    fn outlines_are_counter_clockwise_and_simplified() {
        let s = segment_rows(&two_rooms(40, 40, 9, 10), 0.1);
        for r in 0..s.regions.len() {
            let ring = outline(&s.plan, &s.labels, r, &s.regions[r].cells, 1.0);
            assert!(ring.len() >= 4 && ring.len() <= 10, "{} points: {ring:?}", ring.len());
            let twice: f64 = (0..ring.len())
                .map(|k| {
                    let (a, b) = (ring[k], ring[(k + 1) % ring.len()]);
                    a[0] * b[1] - b[0] * a[1]
                })
                .sum();
            // In cells: about 40 x 40 (the door's cells go to one side).
            assert!(twice > 0.0 && (twice / 2.0 - 1600.0).abs() < 120.0, "area {}", twice / 2.0);
        }
    }

    #[test]
    fn every_cell_gets_its_nearest_region() {
        let s = segment_rows(&two_rooms(10, 10, 3, 2), 0.2);
        assert_eq!(s.regions.len(), 2);
        let near = nearest_labels(&s.plan, &s.labels);
        assert!(near.iter().all(Option::is_some));
        // The west wall belongs to the west room.
        let west = s.labels[s.plan.index_of((s.plan.origin.0 + 3, s.plan.origin.1 + 5)).unwrap()];
        assert_eq!(near[s.plan.index_of((s.plan.origin.0 + 1, s.plan.origin.1 + 5)).unwrap()], west);
    }
}
