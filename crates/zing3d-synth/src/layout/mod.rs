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
//! Every room keeps a free disc at its centre and free corridors from the centre to its doors, so a
//! camera can move through the rooms without passing through furniture.

use zing3d_geometry::nalgebra::{Point3, Vector3};

use crate::models::{self, Kind, Model, Surface};
use crate::rng::Rng;
use crate::scene::{Cuboid, Door, Material, Room, RoomType, Scene, SceneObject, Texture};

mod furnish;

/// Wall thickness, metres.
pub const WALL_THICKNESS_M: f64 = 0.1;
/// Ceiling height, metres.
pub const CEILING_M: f64 = 2.6;
/// Door opening: width and height, metres.
pub const DOOR_WIDTH_M: f64 = 0.9;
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
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct LayoutConfig {
    /// Seed.
    pub seed: u64,
    /// Number of rooms, 2 to 8.
    pub rooms: usize,
}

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
}

/// Generates a scene.
#[must_use]
pub fn generate(cfg: &LayoutConfig) -> Scene {
    let n = cfg.rooms.clamp(2, 8);
    let mut b = Builder {
        rng: Rng::derive(cfg.seed, "layout", 0),
        rooms: Vec::new(),
        doors: Vec::new(),
        objects: Vec::new(),
        cuboids: Vec::new(),
        occupied: Vec::new(),
        wall_spans: Vec::new(),
        surfaces: Vec::new(),
    };
    b.rooms_and_walls(n);
    for r in 0..b.rooms.len() {
        b.furnish(r);
    }
    Scene { seed: cfg.seed, rooms: b.rooms, doors: b.doors, objects: b.objects, cuboids: b.cuboids }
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
    fn rooms_and_walls(&mut self, n: usize) {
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
        let big = |t: RoomType| matches!(t, RoomType::DiningRoom | RoomType::LivingRoom | RoomType::Bedroom);
        let col_w: Vec<f64> = (0..cols)
            .map(|c| {
                let needs_big = cells.iter().zip(&types).any(|(&(_, cc), &t)| cc == c && big(t));
                if needs_big { self.rng.range(5.0, 5.8) } else { self.rng.range(3.8, 5.0) }
            })
            .collect();
        let row_h: Vec<f64> = (0..rows)
            .map(|r| {
                let needs_big = cells.iter().zip(&types).any(|(&(rr, _), &t)| rr == r && big(t));
                if needs_big { self.rng.range(4.8, 5.6) } else { self.rng.range(3.8, 4.8) }
            })
            .collect();
        let x0: Vec<f64> = (0..=cols).map(|c| col_w[..c].iter().sum()).collect();
        let y0: Vec<f64> = (0..=rows).map(|r| row_h[..r].iter().sum()).collect();
        let half_t = WALL_THICKNESS_M / 2.0;
        for (i, (&(r, c), &t)) in cells.iter().zip(&types).enumerate() {
            self.rooms.push(Room {
                index: i,
                room_type: t,
                min: [x0[c] + half_t, y0[r] + half_t],
                max: [x0[c + 1] - half_t, y0[r + 1] - half_t],
                height_m: CEILING_M,
            });
            self.occupied.push(Vec::new());
            self.wall_spans.push(Vec::new());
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
                let u = self.rng.range(u0 + 0.8, u1 - 0.8 - DOOR_WIDTH_M);
                openings.push((u, u + DOOR_WIDTH_M, 0.0, DOOR_HEIGHT_M));
                let mid = u + DOOR_WIDTH_M / 2.0;
                let centre = if along_y { Point3::new(at, mid, 0.0) } else { Point3::new(mid, at, 0.0) };
                self.doors.push(Door { rooms: p, centre, crossed_along_x: along_y });
            } else if between.is_none() && self.rng.chance(0.6) {
                let w = self.rng.range(0.8, 1.4);
                let u = self.rng.range(u0 + 0.5, u1 - 0.5 - w);
                openings.push((u, u + w, 0.95, 2.05));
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
        self.doors.iter().filter(|d| d.rooms.0 == r || d.rooms.1 == r).all(|d| {
            fp.distance_to_segment([c.x, c.y], [d.centre.x, d.centre.y]) >= CORRIDOR_HALF_M
                && fp.distance_to(d.centre.x, d.centre.y) >= DOOR_WIDTH_M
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
                .any(|d| (d.centre.x - x).hypot(d.centre.y - y) < 0.5 + w / 2.0 + DOOR_WIDTH_M / 2.0)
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
mod tests {
    use zing3d_eval::{SceneTruth, TruthObject};

    use super::*;
    use crate::truth::{Seen, scene_truth};

    /// The truth of the default scene of `seed` (4 rooms), nothing seen.
    fn truth(seed: u64) -> (Scene, SceneTruth) {
        let s = generate(&LayoutConfig { seed, rooms: 4 });
        let t = scene_truth(&s, &Seen::default());
        (s, t)
    }

    /// Gap between two axis-aligned boxes, metres (0 when they touch or overlap).
    fn gap(a: &TruthObject, b: &TruthObject) -> f64 {
        (0..3)
            .map(|i| (a.aabb_min[i] - b.aabb_max[i]).max(b.aabb_min[i] - a.aabb_max[i]).max(0.0).powi(2))
            .sum::<f64>()
            .sqrt()
    }

    fn same_model(a: &TruthObject, b: &TruthObject) -> bool {
        a.label == b.label
            && a.room == b.room
            && (0..3).all(|i| (a.obb.half_extents[i] - b.obb.half_extents[i]).abs() < 1e-9)
    }

    /// Pairs of distinct objects of one model in one room whose boxes are within `within_m`.
    fn twins<'a>(t: &'a SceneTruth, label: &str, within_m: f64) -> Vec<(&'a TruthObject, &'a TruthObject)> {
        let of: Vec<&TruthObject> =
            t.objects.iter().filter(|o| label.is_empty() || o.label == label).collect();
        let mut out = Vec::new();
        for (i, a) in of.iter().enumerate() {
            for b in &of[i + 1..] {
                if same_model(a, b) && gap(a, b) <= within_m {
                    out.push((*a, *b));
                }
            }
        }
        out
    }

    #[test]
    fn default_scenes_hold_identical_objects_side_by_side_and_chairs_around_a_table() {
        for seed in 1..=5 {
            let (s, t) = truth(seed);
            // Same ballpark as before the twins: 4 rooms, 30-45 objects.
            assert_eq!(s.rooms.len(), 4);
            assert!((30..=45).contains(&s.objects.len()), "seed {seed}: {} objects", s.objects.len());
            // At least one pair of one model side by side, in its own truth objects, "next to" each other.
            let pairs = twins(&t, "", 0.5);
            let furniture: Vec<_> = pairs
                .iter()
                .filter(|(a, _)| a.category == "furniture" || a.category == "electronics")
                .collect();
            assert!(!furniture.is_empty(), "seed {seed}: no identical furniture side by side");
            for (a, b) in &furniture {
                assert_ne!(a.id, b.id);
                if gap(a, b) <= crate::truth::NEXT_TO_M && a.resting_on == b.resting_on {
                    assert!(
                        t.relations.iter().any(|r| r.predicate == "next to"
                            && ((r.subject, r.object) == (a.id, b.id)
                                || (r.subject, r.object) == (b.id, a.id))),
                        "seed {seed}: twins {} and {} not next to each other",
                        a.id,
                        b.id
                    );
                }
            }
            // A table with at least two identical chairs around it.
            let around = t
                .objects
                .iter()
                .filter(|o| o.label == "dining table" || o.label == "kitchen table")
                .map(|table| {
                    let chairs: Vec<_> = t
                        .objects
                        .iter()
                        .filter(|c| c.label == "dining chair" && c.room == table.room && gap(c, table) < 0.3)
                        .collect();
                    assert!(chairs.iter().all(|c| same_model(c, chairs[0]) && c.colour == chairs[0].colour));
                    chairs.len()
                })
                .max()
                .unwrap_or(0);
            assert!(around >= 2, "seed {seed}: no table with chairs around it");
        }
    }

    #[test]
    fn bedrooms_hold_twin_beds_or_a_double_bed_between_twin_nightstands() {
        let (mut twin_rooms, mut double_rooms) = (Vec::new(), 0);
        for (seed, rooms) in (1..=5).map(|s| (s, 4)).chain((1..=6).map(|s| (s, 8))) {
            let s = generate(&LayoutConfig { seed, rooms });
            let t = scene_truth(&s, &Seen::default());
            for room in s.rooms.iter().filter(|r| r.room_type == RoomType::Bedroom) {
                let id = room.index as u32 + 1;
                let beds: Vec<_> = t.objects.iter().filter(|o| o.room == id && o.label == "bed").collect();
                let stands: Vec<_> =
                    t.objects.iter().filter(|o| o.room == id && o.label == "nightstand").collect();
                assert!(stands.iter().all(|n| same_model(n, stands[0]) && n.colour == stands[0].colour));
                if beds.len() == 2 {
                    assert!(same_model(beds[0], beds[1]) && beds[0].colour == beds[1].colour);
                    // Side by side against one wall, a nightstand between them.
                    assert!((beds[0].obb.yaw_rad - beds[1].obb.yaw_rad).abs() < 1e-9);
                    assert!(
                        gap(beds[0], beds[1]) < 0.7,
                        "seed {seed}: beds {:.2} m apart",
                        gap(beds[0], beds[1])
                    );
                    assert_eq!(stands.len(), 2, "seed {seed}");
                    twin_rooms.push((seed, rooms));
                } else {
                    assert!(beds.len() <= 1, "seed {seed}: {} beds", beds.len());
                    double_rooms += usize::from(beds.len() == 1 && stands.len() == 2);
                }
            }
        }
        // The first bedroom is a twin room where the row fits: among the default scenes only seed 1 has a
        // bedroom, and it is one.
        println!("twin rooms (seed, rooms): {twin_rooms:?}; {double_rooms} double bedrooms");
        assert!(twin_rooms.contains(&(1, 4)), "{twin_rooms:?}");
        assert!(twin_rooms.len() >= 3, "{twin_rooms:?}");
        assert!(double_rooms >= 2, "{double_rooms} double bedrooms with two nightstands");
    }

    #[test]
    fn twin_monitors_stand_side_by_side_on_the_desk() {
        let mut seen = 0;
        for seed in 1..=12 {
            let s = generate(&LayoutConfig { seed, rooms: 6 });
            let t = scene_truth(&s, &Seen::default());
            for (a, b) in twins(&t, "computer monitor", 0.1) {
                let desk = a.resting_on.expect("a monitor stands on the desk");
                assert_eq!(b.resting_on, Some(desk));
                assert!(
                    t.relations
                        .iter()
                        .any(|r| r.subject == a.id && r.object == desk && r.predicate == "on top of")
                );
                assert!((a.obb.yaw_rad - b.obb.yaw_rad).abs() < 1e-9);
                seen += 1;
            }
        }
        println!("{seen} desks with twin monitors");
        assert!(seen >= 3, "{seen} desks with twin monitors");
    }

    #[test]
    fn thin_furniture_appears_and_wall_shelves_hang_over_free_floor() {
        let (mut side_tables, mut shelves) = (0, 0);
        for seed in 1..=10 {
            let s = generate(&LayoutConfig { seed, rooms: 5 });
            let t = scene_truth(&s, &Seen::default());
            side_tables += t.objects.iter().filter(|o| o.label == "side table").count();
            for shelf in t.objects.iter().filter(|o| o.label == "wall shelf") {
                shelves += 1;
                assert!(shelf.aabb_min[2] > 1.0);
                // Nothing standing on the floor reaches under it.
                for o in t
                    .objects
                    .iter()
                    .filter(|o| o.room == shelf.room && o.resting_on.is_none() && o.id != shelf.id)
                {
                    let overlap_xy = (0..2)
                        .all(|i| o.aabb_min[i] < shelf.aabb_max[i] && shelf.aabb_min[i] < o.aabb_max[i]);
                    assert!(
                        !overlap_xy || o.aabb_max[2] < shelf.aabb_min[2] - 0.1 || o.label == "wall shelf",
                        "seed {seed}: {} under the shelf",
                        o.label
                    );
                }
            }
        }
        println!("{side_tables} side tables, {shelves} wall shelves");
        assert!(side_tables >= 2 && shelves >= 2, "{side_tables} side tables, {shelves} wall shelves");
    }
}
