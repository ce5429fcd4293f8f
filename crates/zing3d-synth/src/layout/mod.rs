//! The procedural generator: a grid of rooms joined by doors, walls with windows, and furniture
//! placed by room-type rules (a sofa, a TV and a coffee table in the living room; a bed and
//! nightstands in the bedroom; identical chairs around a dining table; small objects on tables,
//! counters and shelves).
//!
//! Identical objects side by side are placed on purpose, as the hard case for association: a row of
//! copies of one built model ([`Builder::place_row`], [`Builder::place_row_on`]) gives twin armchairs
//! in the living room, twin monitors on the office desk, twin single beds with twin nightstands in the
//! first bedroom, and twin nightstands beside a double bed.
//!
//! A two-storey house ([`LayoutConfig::floors`] = 2) puts a second grid of rooms on the same
//! footprint at [`STOREY_M`], joined to the ground floor by a staircase in a stairwell outside the
//! house ([`stairs`]); the ground floor draws its rooms as a one-storey house does.
//!
//! Every room keeps a free disc at its centre and free corridors from the centre to its doors, so a
//! camera can move through the rooms without passing through furniture.

use zing3d_geometry::nalgebra::{Point3, Vector3};

use crate::models::{self, Kind, Model, Surface};
use crate::rng::Rng;
use crate::scene::{Cuboid, Door, Material, Room, RoomType, Scene, SceneObject, Texture};

mod furnish;
mod revisit;
mod stairs;

pub use revisit::{Change, ChangeKind, Revisit, generate_revisit};
pub use stairs::{LANDING_M, STAIR_RISERS, STAIR_TREAD_M, STAIR_WIDTH_M, STOREY_M};

/// Wall thickness, metres.
pub const WALL_THICKNESS_M: f64 = 0.1;
/// Ceiling height, metres.
pub const CEILING_M: f64 = 2.6;
/// Door opening: width and height, metres.
pub const DOOR_WIDTH_M: f64 = 0.9;
/// The range door widths are clamped to, metres.
const DOOR_WIDTH_RANGE_M: (f64, f64) = (0.6, 1.2);
const DOOR_HEIGHT_M: f64 = 2.1;
/// Radius of the free disc at each room's centre, metres.
pub const FREE_DISC_M: f64 = 0.55;
/// Half width of the free corridors from a room's centre to its doors, metres.
pub const CORRIDOR_HALF_M: f64 = 0.5;
const PLACE_TRIES: usize = 60;

/// A horizontal rectangle (x, y), for footprints.
#[derive(Debug, Clone, Copy, PartialEq)]
struct Rect {
    min: [f64; 2],
    max: [f64; 2],
}

impl Rect {
    fn overlaps(&self, o: &Rect) -> bool {
        self.min[0] < o.max[0] && o.min[0] < self.max[0] && self.min[1] < o.max[1] && o.min[1] < self.max[1]
    }

    fn inside(&self, o: &Rect) -> bool {
        self.min[0] >= o.min[0]
            && self.max[0] <= o.max[0]
            && self.min[1] >= o.min[1]
            && self.max[1] <= o.max[1]
    }

    /// Distance from a point to the rectangle (0 inside).
    fn distance_to(&self, x: f64, y: f64) -> f64 {
        let dx = (self.min[0] - x).max(x - self.max[0]).max(0.0);
        let dy = (self.min[1] - y).max(y - self.max[1]).max(0.0);
        dx.hypot(dy)
    }

    /// Distance from a segment to the rectangle (sampled; exact enough for clearances).
    fn distance_to_segment(&self, a: [f64; 2], b: [f64; 2]) -> f64 {
        (0..=20)
            .map(|i| {
                let t = f64::from(i) / 20.0;
                self.distance_to(a[0] + t * (b[0] - a[0]), a[1] + t * (b[1] - a[1]))
            })
            .fold(f64::INFINITY, f64::min)
    }
}

/// Which wall of a room: the side of the floor rectangle.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Side {
    South,
    North,
    West,
    East,
}

impl Side {
    const ALL: [Side; 4] = [Side::South, Side::North, Side::West, Side::East];

    /// Yaw that turns a model's front (+y) towards the room's interior.
    fn yaw(self) -> f64 {
        use std::f64::consts::{FRAC_PI_2, PI};
        match self {
            Side::South => 0.0,
            Side::North => PI,
            Side::West => -FRAC_PI_2,
            Side::East => FRAC_PI_2,
        }
    }
}

/// What the generator is asked for.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct LayoutConfig {
    /// Seed.
    pub seed: u64,
    /// Number of rooms, 2 to 8 (per storey).
    pub rooms: usize,
    /// Storeys, 1 or 2 (values above 2 are read as 2); with 2 a staircase joins them.
    pub floors: usize,
    /// Door widths between rooms, metres: each door's width is drawn uniformly from
    /// `[min, max]` (clamped to 0.6..1.2 m) with draws of its own, so the rest of the house does not
    /// change with it. Default `[0.9, 0.9]` ([`DOOR_WIDTH_M`]).
    pub door_width_m: [f64; 2],
    /// Make one pair of rooms on each storey an open-plan space: the wall between them is removed
    /// but for [`OPEN_PLAN_STUB_M`] at each end (a living room open to the kitchen or dining room
    /// where the grid puts them side by side, else the first pair of the door chain). Default false.
    pub open_plan: bool,
}

impl Default for LayoutConfig {
    fn default() -> Self {
        Self { seed: 1, rooms: 4, floors: 1, door_width_m: [DOOR_WIDTH_M; 2], open_plan: false }
    }
}

/// What is left of the wall at each end of an open-plan opening, metres.
pub const OPEN_PLAN_STUB_M: f64 = 0.3;

/// The world footprint of a model placed at `(x, y)` with `yaw` (multiples of 90 degrees).
fn footprint(model: &Model, x: f64, y: f64, yaw: f64) -> Rect {
    let (lo, hi) = model.extent();
    world_rect([lo.x, lo.y], [hi.x, hi.y], x, y, yaw)
}

/// The world rectangle of a rectangle `lo..hi` of a model's frame, the model placed at `(x, y)` with
/// `yaw` (multiples of 90 degrees).
fn world_rect(lo: [f64; 2], hi: [f64; 2], x: f64, y: f64, yaw: f64) -> Rect {
    let (lo, hi) = (Vector3::new(lo[0], lo[1], 0.0), Vector3::new(hi[0], hi[1], 0.0));
    let (s, c) = yaw.sin_cos();
    let mut r = Rect { min: [f64::INFINITY; 2], max: [f64::NEG_INFINITY; 2] };
    for (lx, ly) in [(lo.x, lo.y), (hi.x, lo.y), (lo.x, hi.y), (hi.x, hi.y)] {
        let (wx, wy) = (x + c * lx - s * ly, y + s * lx + c * ly);
        r.min = [r.min[0].min(wx), r.min[1].min(wy)];
        r.max = [r.max[0].max(wx), r.max[1].max(wy)];
    }
    r
}

/// Offsets along x of the origins of models laid side by side, `gap_m` apart, the row centred on 0.
fn row_offsets(extents: &[(Vector3<f64>, Vector3<f64>)], gap_m: f64) -> Vec<f64> {
    let width: f64 = extents.iter().map(|(lo, hi)| hi.x - lo.x).sum::<f64>()
        + gap_m * extents.len().saturating_sub(1) as f64;
    let mut x = -width / 2.0;
    extents
        .iter()
        .map(|(lo, hi)| {
            let origin = x - lo.x;
            x += hi.x - lo.x + gap_m;
            origin
        })
        .collect()
}

/// Builds scenes; holds the state of one generation.
struct Builder {
    rng: Rng,
    rooms: Vec<Room>,
    doors: Vec<Door>,
    objects: Vec<SceneObject>,
    cuboids: Vec<Cuboid>,
    /// Per room: occupied floor footprints.
    occupied: Vec<Vec<Rect>>,
    /// Per room: occupied wall spans for hanging objects: (side, u0, u1).
    wall_spans: Vec<Vec<(Side, f64, f64)>>,
    /// Per object: its model's surfaces and the rectangles used on them.
    surfaces: Vec<Vec<(Surface, Vec<Rect>)>>,
    /// The storey being built (0 or 1; built at z = 0 and raised afterwards).
    storey: u32,
    /// Grid lines (x, y) to build on instead of drawing them (the upper storey takes the ground's).
    grid: Option<(Vec<f64>, Vec<f64>)>,
    /// Seed, for the staircase's own draws.
    seed: u64,
    /// Whether the house has a staircase (to plan on the ground storey, or planned already).
    two_storeys: bool,
    /// Where the stairwell stands, once planned.
    stair: Option<stairs::StairPlan>,
    /// Doors to the stairwell: (room, centre of the opening at floor height). Kept free like doors.
    portals: Vec<(usize, Point3<f64>)>,
    /// Door widths and open plan, as asked.
    door_width_m: [f64; 2],
    open_plan: bool,
}

impl Builder {
    fn new(rng: Rng, cfg: &LayoutConfig, storey: u32) -> Self {
        let (seed, two_storeys) = (cfg.seed, cfg.floors >= 2);
        Self {
            rng,
            rooms: Vec::new(),
            doors: Vec::new(),
            objects: Vec::new(),
            cuboids: Vec::new(),
            occupied: Vec::new(),
            wall_spans: Vec::new(),
            surfaces: Vec::new(),
            storey,
            grid: None,
            seed,
            two_storeys,
            stair: None,
            portals: Vec::new(),
            door_width_m: cfg.door_width_m,
            open_plan: cfg.open_plan,
        }
    }

    /// The width of door `k` of this storey: drawn from the asked range with a draw of its own.
    fn door_width(&self, k: usize) -> f64 {
        let (lo, hi) = DOOR_WIDTH_RANGE_M;
        let [a, b] = self.door_width_m.map(|w| if w.is_finite() { w.clamp(lo, hi) } else { DOOR_WIDTH_M });
        let (a, b) = (a.min(b), a.max(b));
        if b - a < 1e-9 {
            return a;
        }
        Rng::derive(self.seed, "door", u64::from(self.storey) * 1000 + k as u64).range(a, b)
    }
}

/// Generates a scene.
#[must_use]
pub fn generate(cfg: &LayoutConfig) -> Scene {
    let n = cfg.rooms.clamp(2, 8);
    let two = cfg.floors >= 2;
    let mut b = Builder::new(Rng::derive(cfg.seed, "layout", 0), cfg, 0);
    let grid = b.rooms_and_walls(n);
    for r in 0..b.rooms.len() {
        b.furnish(r);
    }
    if !two {
        return Scene {
            seed: cfg.seed,
            rooms: b.rooms,
            doors: b.doors,
            objects: b.objects,
            cuboids: b.cuboids,
            stairs: Vec::new(),
        };
    }
    let mut up = Builder::new(Rng::derive(cfg.seed, "upper", 0), cfg, 1);
    up.grid = Some(grid.clone());
    up.stair = b.stair;
    up.rooms_and_walls(n);
    for r in 0..up.rooms.len() {
        up.furnish(r);
    }
    stack(cfg.seed, b, up, &grid)
}

/// Puts the upper storey `up` (built at z = 0) on the ground storey `ground` at [`STOREY_M`], with
/// the slab between them and the stairwell; the upper rooms and objects are numbered after the
/// ground's.
fn stack(seed: u64, ground: Builder, up: Builder, grid: &(Vec<f64>, Vec<f64>)) -> Scene {
    let (n, first_id) = (ground.rooms.len(), ground.objects.len() as u32);
    let lift = Vector3::new(0.0, 0.0, STOREY_M);
    let raise = |c: &Cuboid| Cuboid {
        centre: c.centre + lift,
        instance: if c.instance == 0 { 0 } else { c.instance + first_id },
        ..*c
    };
    let (g_structure, g_parts): (Vec<Cuboid>, Vec<Cuboid>) =
        ground.cuboids.iter().partition(|c| c.instance == 0);
    let (u_structure, u_parts): (Vec<Cuboid>, Vec<Cuboid>) = up.cuboids.iter().partition(|c| c.instance == 0);
    let mut cuboids = g_structure;
    cuboids.extend(u_structure.iter().map(raise));
    // The slab over the whole footprint, outer wall faces included.
    let half_t = WALL_THICKNESS_M / 2.0;
    let (w, h) = (grid.0.last().copied().unwrap_or(0.0), grid.1.last().copied().unwrap_or(0.0));
    cuboids.push(Cuboid {
        centre: Point3::new(w / 2.0, h / 2.0, (CEILING_M + STOREY_M) / 2.0),
        half: Vector3::new(w / 2.0 + half_t, h / 2.0 + half_t, (STOREY_M - CEILING_M) / 2.0),
        yaw_rad: 0.0,
        instance: 0,
        material: Material::new([0.9, 0.9, 0.88], Texture::Plain),
    });
    let plan = ground.stair.unwrap_or(stairs::StairPlan { x0: 0.3 });
    let lower_room = ground.portals.first().map_or(0, |p| p.0);
    let upper_room = up.portals.first().map_or(0, |p| p.0) + n;
    let (well, stair) = stairs::stairwell(&plan, lower_room, upper_room);
    cuboids.extend(well);
    cuboids.extend(g_parts);
    cuboids.extend(u_parts.iter().map(raise));
    let mut rooms = ground.rooms;
    rooms.extend(up.rooms.into_iter().map(|r| Room {
        index: r.index + n,
        floor: 1,
        floor_height_m: STOREY_M,
        ..r
    }));
    let mut doors = ground.doors;
    doors.extend(up.doors.into_iter().map(|d| Door {
        rooms: (d.rooms.0 + n, d.rooms.1 + n),
        centre: d.centre + lift,
        ..d
    }));
    let mut objects = ground.objects;
    objects.extend(up.objects.into_iter().map(|o| SceneObject {
        id: o.id + first_id,
        room: o.room + n,
        resting_on: o.resting_on.map(|p| p + first_id),
        centre: o.centre + lift,
        ..o
    }));
    Scene { seed, rooms, doors, objects, cuboids, stairs: vec![stair] }
}

/// The pair of rooms of the door chain `pairs` made one open-plan space: a living room with a
/// kitchen or dining room, else a kitchen with a dining room, else any pair with a living room or
/// kitchen, else the first.
fn open_plan_pair(pairs: &[(usize, usize)], types: &[RoomType]) -> Option<(usize, usize)> {
    use RoomType::{DiningRoom, Kitchen, LivingRoom};
    let is = |p: &(usize, usize), a: RoomType, b: RoomType| {
        let (x, y) = (types[p.0], types[p.1]);
        (x == a && y == b) || (x == b && y == a)
    };
    let either = |p: &(usize, usize), a: RoomType| types[p.0] == a || types[p.1] == a;
    let preferred = [(LivingRoom, Kitchen), (LivingRoom, DiningRoom), (Kitchen, DiningRoom)];
    preferred
        .iter()
        .find_map(|&(a, b)| pairs.iter().find(|p| is(p, a, b)))
        .or_else(|| pairs.iter().find(|p| either(p, LivingRoom) || either(p, Kitchen)))
        .or_else(|| pairs.first())
        .copied()
}

/// Room types for `n` rooms: a living room and a kitchen, then others without repeats where possible.
fn room_types(rng: &mut Rng, n: usize) -> Vec<RoomType> {
    let mut types = vec![RoomType::LivingRoom, RoomType::Kitchen];
    let mut others = vec![
        RoomType::Bedroom,
        RoomType::DiningRoom,
        RoomType::Office,
        RoomType::Bathroom,
        RoomType::Hallway,
    ];
    rng.shuffle(&mut others);
    others.push(RoomType::Bedroom);
    types.extend(others.into_iter().take(n.saturating_sub(2)));
    types.truncate(n);
    rng.shuffle(&mut types);
    types
}

impl Builder {
    /// Builds the rooms, their walls, floors and ceilings; returns the grid lines (x, y).
    fn rooms_and_walls(&mut self, n: usize) -> (Vec<f64>, Vec<f64>) {
        let cols = if n <= 2 {
            n
        } else if n <= 4 {
            2
        } else {
            3
        };
        let rows = n.div_ceil(cols);
        // Cells in snake order, so consecutive rooms share a wall.
        let cells: Vec<(usize, usize)> = (0..rows)
            .flat_map(|r| (0..cols).map(move |c| (r, if r % 2 == 0 { c } else { cols - 1 - c })))
            .take(n)
            .collect();
        let types = room_types(&mut self.rng, n);
        let (x0, y0) = match self.grid.clone() {
            Some(grid) => grid,
            None => self.grid_lines(&cells, &types, cols, rows),
        };
        let half_t = WALL_THICKNESS_M / 2.0;
        for (i, (&(r, c), &t)) in cells.iter().zip(&types).enumerate() {
            self.rooms.push(Room {
                index: i,
                room_type: t,
                min: [x0[c] + half_t, y0[r] + half_t],
                max: [x0[c + 1] - half_t, y0[r + 1] - half_t],
                height_m: CEILING_M,
                floor: self.storey,
                floor_height_m: 0.0,
            });
            self.occupied.push(Vec::new());
            self.wall_spans.push(Vec::new());
        }
        // The stairwell, planned on the ground storey with draws of its own; its door on this storey
        // opens into the first-row room behind it.
        if self.two_storeys && self.stair.is_none() {
            self.stair = Some(stairs::plan(&x0, &mut Rng::derive(self.seed, "stairs", 0)));
        }
        if let Some(p) = self.stair {
            let x = p.door_x(self.storey);
            if let Some(i) = cells.iter().position(|&(r, c)| r == 0 && x > x0[c] && x < x0[c + 1]) {
                self.portals.push((i, Point3::new(x, y0[0], 0.0)));
            }
        }
        // Doors: consecutive cells (a spanning chain) and, sometimes, one more between neighbours.
        let cell_of = |rc: (usize, usize)| cells.iter().position(|&x| x == rc);
        let mut pairs: Vec<(usize, usize)> = (1..n).map(|i| (i - 1, i)).collect();
        let mut extra = Vec::new();
        for (i, &(r, c)) in cells.iter().enumerate() {
            for (dr, dc) in [(0usize, 1usize), (1, 0)] {
                if let Some(j) = cell_of((r + dr, c + dc)) {
                    let p = (i.min(j), i.max(j));
                    if !pairs.contains(&p) {
                        extra.push(p);
                    }
                }
            }
        }
        if !extra.is_empty() && self.rng.chance(0.5) {
            pairs.push(*self.rng.pick(&extra));
        }
        let open_pair = self.open_plan.then(|| open_plan_pair(&pairs, &types)).flatten();
        // Walls: every grid line segment between two cells or a cell and the outside.
        // (runs along y, grid coordinate, from, to, the two rooms it parts, the room that owns it)
        type WallLine = (bool, f64, f64, f64, Option<(usize, usize)>, usize);
        let mut segments: Vec<WallLine> = Vec::new();
        for (i, &(r, c)) in cells.iter().enumerate() {
            // West and south walls of each cell, plus east/north when there is no room beyond.
            let west = c.checked_sub(1).and_then(|cc| cell_of((r, cc)));
            let south = r.checked_sub(1).and_then(|rr| cell_of((rr, c)));
            segments.push((true, x0[c], y0[r], y0[r + 1], west.map(|j| (j.min(i), j.max(i))), i));
            segments.push((false, y0[r], x0[c], x0[c + 1], south.map(|j| (j.min(i), j.max(i))), i));
            if cell_of((r, c + 1)).is_none() {
                segments.push((true, x0[c + 1], y0[r], y0[r + 1], None, i));
            }
            if cell_of((r + 1, c)).is_none() {
                segments.push((false, y0[r + 1], x0[c], x0[c + 1], None, i));
            }
        }
        for (along_y, at, u0, u1, between, owner) in segments {
            let wall = self.wall_material(owner);
            let door = between.filter(|p| pairs.contains(p));
            let mut openings: Vec<(f64, f64, f64, f64)> = Vec::new();
            if let Some(p) = door {
                // The position is drawn for a door of the default width whatever its own, so the
                // layout's draws do not depend on the widths.
                let u = self.rng.range(u0 + 0.8, u1 - 0.8 - DOOR_WIDTH_M);
                let open = open_pair == Some(p);
                let (a, width_m) = if open {
                    (u0 + OPEN_PLAN_STUB_M, u1 - u0 - 2.0 * OPEN_PLAN_STUB_M)
                } else {
                    let w = self.door_width(self.doors.len());
                    (u + (DOOR_WIDTH_M - w) / 2.0, w)
                };
                openings.push((a, a + width_m, 0.0, if open { CEILING_M + 0.1 } else { DOOR_HEIGHT_M }));
                let mid = a + width_m / 2.0;
                let centre = if along_y { Point3::new(at, mid, 0.0) } else { Point3::new(mid, at, 0.0) };
                self.doors.push(Door { rooms: p, centre, crossed_along_x: along_y, width_m, open });
            } else if between.is_none() && self.rng.chance(0.6) {
                let w = self.rng.range(0.8, 1.4);
                let u = self.rng.range(u0 + 0.5, u1 - 0.5 - w);
                openings.push((u, u + w, 0.95, 2.05));
            }
            // The south wall in front of the stairwell: no windows, and the door to its landing.
            if let Some(p) = self.stair.filter(|_| !along_y && between.is_none() && at == y0[0]) {
                openings.retain(|o| !p.covers(o.0, o.1));
                let x = p.door_x(self.storey);
                if x > u0 && x < u1 {
                    openings.push((x - DOOR_WIDTH_M / 2.0, x + DOOR_WIDTH_M / 2.0, 0.0, DOOR_HEIGHT_M));
                }
            }
            self.wall(along_y, at, u0 - WALL_THICKNESS_M / 2.0, u1 + WALL_THICKNESS_M / 2.0, &openings, wall);
        }
        for r in 0..n {
            let room = self.rooms[r].clone();
            let floor = match room.room_type {
                RoomType::Kitchen | RoomType::Bathroom => Material::new([0.62, 0.6, 0.56], Texture::Tiles),
                RoomType::Bedroom | RoomType::Office => {
                    Material::new(*self.rng.pick(&[[0.35, 0.3, 0.3], [0.3, 0.33, 0.4]]), Texture::Fabric)
                }
                _ => Material::new([0.55, 0.4, 0.25], Texture::Wood),
            };
            let (cx, cy) = ((room.min[0] + room.max[0]) / 2.0, (room.min[1] + room.max[1]) / 2.0);
            let (hx, hy) =
                ((room.max[0] - room.min[0]) / 2.0 + 0.06, (room.max[1] - room.min[1]) / 2.0 + 0.06);
            self.structure(Point3::new(cx, cy, -0.05), Vector3::new(hx, hy, 0.05), floor);
            self.structure(
                Point3::new(cx, cy, CEILING_M + 0.05),
                Vector3::new(hx, hy, 0.05),
                Material::new([0.9, 0.9, 0.88], Texture::Plain),
            );
        }
        (x0, y0)
    }

    /// Draws the column widths and row depths of the grid (wider for big rooms); returns the grid
    /// lines (x, y) from 0.
    fn grid_lines(
        &mut self,
        cells: &[(usize, usize)],
        types: &[RoomType],
        cols: usize,
        rows: usize,
    ) -> (Vec<f64>, Vec<f64>) {
        let big = |t: RoomType| matches!(t, RoomType::DiningRoom | RoomType::LivingRoom | RoomType::Bedroom);
        let col_w: Vec<f64> = (0..cols)
            .map(|c| {
                let needs_big = cells.iter().zip(types).any(|(&(_, cc), &t)| cc == c && big(t));
                if needs_big { self.rng.range(5.0, 5.8) } else { self.rng.range(3.8, 5.0) }
            })
            .collect();
        let row_h: Vec<f64> = (0..rows)
            .map(|r| {
                let needs_big = cells.iter().zip(types).any(|(&(rr, _), &t)| rr == r && big(t));
                if needs_big { self.rng.range(4.8, 5.6) } else { self.rng.range(3.8, 4.8) }
            })
            .collect();
        let x0: Vec<f64> = (0..=cols).map(|c| col_w[..c].iter().sum()).collect();
        let y0: Vec<f64> = (0..=rows).map(|r| row_h[..r].iter().sum()).collect();
        (x0, y0)
    }

    fn wall_material(&mut self, owner: usize) -> Material {
        let tints =
            [[0.82, 0.8, 0.74], [0.75, 0.8, 0.82], [0.85, 0.78, 0.7], [0.78, 0.82, 0.74], [0.88, 0.88, 0.86]];
        let t = tints[(owner + self.rng.below(2)) % tints.len()];
        Material::new([t[0] as f32, t[1] as f32, t[2] as f32], Texture::Plain)
    }

    fn structure(&mut self, centre: Point3<f64>, half: Vector3<f64>, material: Material) {
        self.cuboids.push(Cuboid { centre, half, yaw_rad: 0.0, instance: 0, material });
    }

    /// A wall along y (at x = `at`) or along x (at y = `at`) from `u0` to `u1`, with openings
    /// `(u0, u1, z0, z1)`.
    fn wall(
        &mut self,
        along_y: bool,
        at: f64,
        u0: f64,
        u1: f64,
        openings: &[(f64, f64, f64, f64)],
        m: Material,
    ) {
        let half_t = WALL_THICKNESS_M / 2.0;
        let mut boxes: Vec<(f64, f64, f64, f64)> = Vec::new();
        let mut u = u0;
        for &(a, b, z0, z1) in openings {
            boxes.push((u, a, 0.0, CEILING_M));
            if z0 > 0.0 {
                boxes.push((a, b, 0.0, z0));
            }
            boxes.push((a, b, z1, CEILING_M));
            u = b;
        }
        boxes.push((u, u1, 0.0, CEILING_M));
        for (a, b, z0, z1) in boxes {
            if b - a < 1e-3 || z1 - z0 < 1e-3 {
                continue;
            }
            let (cu, hu, cz, hz) = ((a + b) / 2.0, (b - a) / 2.0, (z0 + z1) / 2.0, (z1 - z0) / 2.0);
            let (centre, half) = if along_y {
                (Point3::new(at, cu, cz), Vector3::new(half_t, hu, hz))
            } else {
                (Point3::new(cu, at, cz), Vector3::new(hu, half_t, hz))
            };
            self.structure(centre, half, m);
        }
    }

    /// Whether a footprint is free in room `r`: inside the floor, off other furniture, the centre disc,
    /// the corridors to the doors.
    fn is_free(&self, r: usize, fp: &Rect) -> bool {
        let room = &self.rooms[r];
        let floor = Rect {
            min: [room.min[0] + 0.02, room.min[1] + 0.02],
            max: [room.max[0] - 0.02, room.max[1] - 0.02],
        };
        if !fp.inside(&floor) {
            return false;
        }
        let inflated =
            Rect { min: [fp.min[0] - 0.06, fp.min[1] - 0.06], max: [fp.max[0] + 0.06, fp.max[1] + 0.06] };
        if self.occupied[r].iter().any(|o| o.overlaps(&inflated)) {
            return false;
        }
        let c = room.centre();
        if fp.distance_to(c.x, c.y) < FREE_DISC_M {
            return false;
        }
        // Around a door, room to pass (an open-plan opening is kept clear on its corridor only).
        let doors = self
            .doors
            .iter()
            .filter(|d| d.rooms.0 == r || d.rooms.1 == r)
            .map(|d| (d.centre, if d.open { DOOR_WIDTH_M } else { d.width_m }));
        let portals = self.portals.iter().filter(|p| p.0 == r).map(|p| (p.1, DOOR_WIDTH_M));
        doors.chain(portals).all(|(d, w)| {
            fp.distance_to_segment([c.x, c.y], [d.x, d.y]) >= CORRIDOR_HALF_M
                && fp.distance_to(d.x, d.y) >= DOOR_WIDTH_M.max(w / 2.0 + 0.45)
        })
    }

    /// Adds a placed model as an object and its parts as cuboids; returns its id.
    fn add(&mut self, model: Model, r: usize, at: Point3<f64>, yaw: f64, resting_on: Option<u32>) -> u32 {
        let id = self.objects.len() as u32 + 1;
        let (lo, hi) = model.extent();
        let sem = model.kind.semantics();
        let (s, c) = yaw.sin_cos();
        let local_centre = (lo + hi) / 2.0;
        let centre = Point3::new(
            at.x + c * local_centre.x - s * local_centre.y,
            at.y + s * local_centre.x + c * local_centre.y,
            at.z + local_centre.z,
        );
        for part in &model.parts {
            let p = part.centre;
            self.cuboids.push(Cuboid {
                centre: Point3::new(at.x + c * p.x - s * p.y, at.y + s * p.x + c * p.y, at.z + p.z),
                half: part.half,
                yaw_rad: yaw,
                instance: id,
                material: part.material,
            });
        }
        self.objects.push(SceneObject {
            id,
            label: sem.label.into(),
            synonyms: sem.synonyms.iter().map(|s| (*s).to_string()).collect(),
            category: sem.category,
            colour: model.colour.clone(),
            traits: model.traits.clone(),
            room: r,
            resting_on,
            on_wall: model.kind.on_wall(),
            centre,
            yaw_rad: yaw,
            half: (hi - lo) / 2.0,
            confusable: sem.confusable.iter().map(|s| (*s).to_string()).collect(),
        });
        let surfaces = model
            .surfaces
            .iter()
            .map(|sf| {
                let (x, y) =
                    (at.x + c * sf.centre[0] - s * sf.centre[1], at.y + s * sf.centre[0] + c * sf.centre[1]);
                // World-aligned surface (yaw is a multiple of 90 degrees).
                let (hx, hy) = if (s.abs() - 1.0).abs() < 1e-6 {
                    (sf.half[1], sf.half[0])
                } else {
                    (sf.half[0], sf.half[1])
                };
                (Surface { centre: [x, y], half: [hx, hy], z: at.z + sf.z }, Vec::new())
            })
            .collect();
        self.surfaces.push(surfaces);
        id
    }

    /// Places a model against a wall of room `r` (optionally a given side); returns its id.
    fn place_wall(&mut self, r: usize, kind: Kind, side: Option<Side>, palette: Option<&str>) -> Option<u32> {
        let model = models::build(kind, &mut self.rng, palette);
        let (lo, _) = model.extent();
        let room = self.rooms[r].clone();
        for _ in 0..PLACE_TRIES {
            let side = side.unwrap_or_else(|| *self.rng.pick(&Side::ALL));
            let yaw = side.yaw();
            let back = -lo.y + 0.03;
            let (x, y) = match side {
                Side::South => (self.rng.range(room.min[0], room.max[0]), room.min[1] + back),
                Side::North => (self.rng.range(room.min[0], room.max[0]), room.max[1] - back),
                Side::West => (room.min[0] + back, self.rng.range(room.min[1], room.max[1])),
                Side::East => (room.max[0] - back, self.rng.range(room.min[1], room.max[1])),
            };
            let fp = footprint(&model, x, y, yaw);
            if self.is_free(r, &fp) {
                self.occupied[r].push(fp);
                return Some(self.add(model, r, Point3::new(x, y, 0.0), yaw, None));
            }
        }
        None
    }

    /// Places a model anywhere free on the floor of room `r`, axis-aligned.
    /// Keeps `margin` free around it, along its own x and y (room for chairs).
    fn place_free(&mut self, r: usize, model: Model, margin: [f64; 2]) -> Option<(u32, Point3<f64>, f64)> {
        let room = self.rooms[r].clone();
        for _ in 0..PLACE_TRIES {
            let turned = !self.rng.chance(0.5);
            let yaw = if turned { std::f64::consts::FRAC_PI_2 } else { 0.0 };
            let (mx, my) = if turned { (margin[1], margin[0]) } else { (margin[0], margin[1]) };
            let (x, y) = (self.rng.range(room.min[0], room.max[0]), self.rng.range(room.min[1], room.max[1]));
            let fp = footprint(&model, x, y, yaw);
            let grown = Rect { min: [fp.min[0] - mx, fp.min[1] - my], max: [fp.max[0] + mx, fp.max[1] + my] };
            if self.is_free(r, &grown) {
                self.occupied[r].push(grown);
                let at = Point3::new(x, y, 0.0);
                return Some((self.add(model, r, at, yaw, None), at, yaw));
            }
        }
        None
    }

    /// Places a model with one end (its -x side) against a wall of room `r`, keeping `margin` free
    /// around the rest of it (along its own x and y); as [`Builder::place_free`] otherwise.
    fn place_end_to_wall(
        &mut self,
        r: usize,
        model: Model,
        margin: [f64; 2],
    ) -> Option<(u32, Point3<f64>, f64)> {
        let (lo, hi) = model.extent();
        let room = self.rooms[r].clone();
        for _ in 0..PLACE_TRIES {
            let side = *self.rng.pick(&Side::ALL);
            // The model's x points into the room.
            let yaw = side.yaw() + std::f64::consts::FRAC_PI_2;
            let back = -lo.x + 0.03;
            let (x, y) = match side {
                Side::South => (self.rng.range(room.min[0], room.max[0]), room.min[1] + back),
                Side::North => (self.rng.range(room.min[0], room.max[0]), room.max[1] - back),
                Side::West => (room.min[0] + back, self.rng.range(room.min[1], room.max[1])),
                Side::East => (room.max[0] - back, self.rng.range(room.min[1], room.max[1])),
            };
            let grown = world_rect([lo.x, lo.y - margin[1]], [hi.x + margin[0], hi.y + margin[1]], x, y, yaw);
            if self.is_free(r, &grown) {
                self.occupied[r].push(grown);
                let at = Point3::new(x, y, 0.0);
                return Some((self.add(model, r, at, yaw, None), at, yaw));
            }
        }
        None
    }

    /// Places a small model on one of the surfaces of object `parent`.
    fn place_on(&mut self, parent: u32, kind: Kind, surface: Option<usize>) -> Option<u32> {
        let p = parent as usize - 1;
        let r = self.objects[p].room;
        let model = models::build(kind, &mut self.rng, None);
        let n = self.surfaces[p].len();
        if n == 0 {
            return None;
        }
        for _ in 0..PLACE_TRIES {
            let si = surface.unwrap_or_else(|| self.rng.below(n)).min(n - 1);
            let (sf, _) = self.surfaces[p][si];
            let yaw = self.objects[p].yaw_rad + std::f64::consts::FRAC_PI_2 * self.rng.below(4) as f64;
            let x = sf.centre[0] + self.rng.range(-sf.half[0], sf.half[0]);
            let y = sf.centre[1] + self.rng.range(-sf.half[1], sf.half[1]);
            let fp = footprint(&model, x, y, yaw);
            let area = Rect {
                min: [sf.centre[0] - sf.half[0] - 0.06, sf.centre[1] - sf.half[1] - 0.06],
                max: [sf.centre[0] + sf.half[0] + 0.06, sf.centre[1] + sf.half[1] + 0.06],
            };
            let grown =
                Rect { min: [fp.min[0] - 0.03, fp.min[1] - 0.03], max: [fp.max[0] + 0.03, fp.max[1] + 0.03] };
            if fp.inside(&area) && !self.surfaces[p][si].1.iter().any(|o| o.overlaps(&grown)) {
                self.surfaces[p][si].1.push(fp);
                return Some(self.add(model, r, Point3::new(x, y, sf.z), yaw, Some(parent)));
            }
        }
        None
    }

    /// Hangs a model on a wall of room `r` with its bottom at `z`. A model deeper than a picture (a
    /// shelf) needs the floor below it free of furniture, and keeps it free.
    fn place_on_wall(&mut self, r: usize, kind: Kind, z: f64) -> Option<u32> {
        let model = models::build(kind, &mut self.rng, None);
        let (lo, hi) = model.extent();
        let deep = hi.y - lo.y > 0.06;
        let w = hi.x - lo.x;
        let room = self.rooms[r].clone();
        for _ in 0..PLACE_TRIES {
            let side = *self.rng.pick(&Side::ALL);
            let (a, b) = match side {
                Side::South | Side::North => (room.min[0], room.max[0]),
                Side::West | Side::East => (room.min[1], room.max[1]),
            };
            let u = self.rng.range(a + 0.3 + w / 2.0, b - 0.3 - w / 2.0);
            let (u0, u1) = (u - w / 2.0 - 0.2, u + w / 2.0 + 0.2);
            if self.wall_spans[r].iter().any(|&(s, x0, x1)| s == side && x0 < u1 && u0 < x1) {
                continue;
            }
            let back = -lo.y + 0.005;
            let (x, y) = match side {
                Side::South => (u, room.min[1] + back),
                Side::North => (u, room.max[1] - back),
                Side::West => (room.min[0] + back, u),
                Side::East => (room.max[0] - back, u),
            };
            // Not over a door or a window: keep clear of door centres; windows are skipped by height.
            if self
                .doors
                .iter()
                .map(|d| (d.centre, d.width_m))
                .chain(self.portals.iter().map(|p| (p.1, DOOR_WIDTH_M)))
                .any(|(d, dw)| (d.x - x).hypot(d.y - y) < 0.5 + w / 2.0 + dw / 2.0)
            {
                continue;
            }
            if self.window_behind(side, &room, u, w) {
                continue;
            }
            if deep {
                let fp = footprint(&model, x, y, side.yaw());
                let grown = Rect {
                    min: [fp.min[0] - 0.06, fp.min[1] - 0.06],
                    max: [fp.max[0] + 0.06, fp.max[1] + 0.06],
                };
                if self.occupied[r].iter().any(|o| o.overlaps(&grown)) {
                    continue;
                }
                self.occupied[r].push(fp);
            }
            self.wall_spans[r].push((side, u0, u1));
            return Some(self.add(model, r, Point3::new(x, y, z), side.yaw(), None));
        }
        None
    }

    /// Whether a hanging object at `u` of width `w` on `side` would cover a window opening.
    fn window_behind(&self, side: Side, room: &Room, u: f64, w: f64) -> bool {
        // A window is a gap in the structure at 0.95..2.05 m: probe structure cuboids along the span.
        let probe = |t: f64| -> (f64, f64) {
            match side {
                Side::South => (t, room.min[1] - WALL_THICKNESS_M / 2.0),
                Side::North => (t, room.max[1] + WALL_THICKNESS_M / 2.0),
                Side::West => (room.min[0] - WALL_THICKNESS_M / 2.0, t),
                Side::East => (room.max[0] + WALL_THICKNESS_M / 2.0, t),
            }
        };
        (0..=8).any(|i| {
            let t = u - w / 2.0 + w * f64::from(i) / 8.0;
            let (x, y) = probe(t);
            !self.cuboids.iter().any(|c| {
                c.instance == 0
                    && (x - c.centre.x).abs() <= c.half.x + 1e-6
                    && (y - c.centre.y).abs() <= c.half.y + 1e-6
                    && (1.5 - c.centre.z).abs() <= c.half.z
            })
        })
    }
}

#[cfg(test)]
mod tests;
