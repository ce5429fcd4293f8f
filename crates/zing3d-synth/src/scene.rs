//! The scene model: rooms, objects and the cuboids they are built of.
//!
//! World frame: x and y horizontal, z up, metres, ground floor at z = 0 (an upper storey's floor at
//! [`crate::STOREY_M`]). Every solid is a [`Cuboid`] turned about z; furniture is a set of cuboids (legs, slats, boards), so boxes around it hold background as
//! they do in real frames.

use zing3d_geometry::nalgebra::{Point3, Vector3};

/// How a surface is textured (procedural, from the world position of the surface point).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Texture {
    /// Uniform, with faint noise.
    Plain,
    /// Wood grain stripes.
    Wood,
    /// Floor or wall tiles with grout lines.
    Tiles,
    /// Woven fabric noise.
    Fabric,
    /// Book spines: bands of varying brightness.
    Spines,
    /// Leaves: blotchy noise.
    Leaves,
    /// A screen: dark with a faint glow gradient.
    Screen,
}

/// A surface material: linear RGB albedo in `[0, 1]` and a texture.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Material {
    /// Albedo, RGB in `[0, 1]`.
    pub albedo: [f32; 3],
    /// Texture.
    pub texture: Texture,
}

impl Material {
    /// A material.
    #[must_use]
    pub const fn new(albedo: [f32; 3], texture: Texture) -> Self {
        Self { albedo, texture }
    }
}

/// A solid box turned about the up axis.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Cuboid {
    /// Centre, world frame, metres.
    pub centre: Point3<f64>,
    /// Half extents along the box's own x, y and z, metres.
    pub half: Vector3<f64>,
    /// Rotation about z, radians.
    pub yaw_rad: f64,
    /// Instance id (0 = structure: walls, floors, ceilings).
    pub instance: u32,
    /// Surface material.
    pub material: Material,
}

impl Cuboid {
    /// The eight corners, world frame (bit 0: +x, bit 1: +y, bit 2: +z).
    #[must_use]
    pub fn corners(&self) -> [Point3<f64>; 8] {
        let (s, c) = self.yaw_rad.sin_cos();
        std::array::from_fn(|i| {
            let lx = if i & 1 == 1 { self.half.x } else { -self.half.x };
            let ly = if i & 2 == 2 { self.half.y } else { -self.half.y };
            let lz = if i & 4 == 4 { self.half.z } else { -self.half.z };
            Point3::new(self.centre.x + c * lx - s * ly, self.centre.y + s * lx + c * ly, self.centre.z + lz)
        })
    }

    /// Top height (z of the upper face).
    #[must_use]
    pub fn top(&self) -> f64 {
        self.centre.z + self.half.z
    }
}

/// What kind of room, by the names a VLM uses.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum RoomType {
    /// Living room.
    LivingRoom,
    /// Kitchen.
    Kitchen,
    /// Bedroom.
    Bedroom,
    /// Bathroom.
    Bathroom,
    /// Office.
    Office,
    /// Dining room.
    DiningRoom,
    /// Hallway.
    Hallway,
}

impl RoomType {
    /// All room types.
    pub const ALL: [Self; 7] = [
        Self::LivingRoom,
        Self::Kitchen,
        Self::Bedroom,
        Self::Bathroom,
        Self::Office,
        Self::DiningRoom,
        Self::Hallway,
    ];

    /// The name a VLM would use.
    #[must_use]
    pub fn name(self) -> &'static str {
        match self {
            Self::LivingRoom => "living room",
            Self::Kitchen => "kitchen",
            Self::Bedroom => "bedroom",
            Self::Bathroom => "bathroom",
            Self::Office => "office",
            Self::DiningRoom => "dining room",
            Self::Hallway => "hallway",
        }
    }
}

/// A door between two rooms: the centre of its opening on the floor, and the wall's normal axis.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Door {
    /// The two rooms (indices into [`Scene::rooms`]).
    pub rooms: (usize, usize),
    /// Centre of the opening at floor height.
    pub centre: Point3<f64>,
    /// Whether the wall runs along y (the door is crossed along x).
    pub crossed_along_x: bool,
    /// Width of the opening, metres.
    pub width_m: f64,
    /// An open-plan opening: the wall between the two rooms is gone but for short stubs at its ends
    /// ([`crate::LayoutConfig::open_plan`]), so the two rooms are one space.
    pub open: bool,
}

/// A room: a rectangle of floor with walls.
#[derive(Debug, Clone, PartialEq)]
pub struct Room {
    /// Index in the scene (= truth room id - 1).
    pub index: usize,
    /// Its type.
    pub room_type: RoomType,
    /// Inner floor rectangle: minimum corner (x, y).
    pub min: [f64; 2],
    /// Inner floor rectangle: maximum corner (x, y).
    pub max: [f64; 2],
    /// Ceiling height above the room's floor, metres.
    pub height_m: f64,
    /// Storey: 0 for the ground floor, 1 above it.
    pub floor: u32,
    /// Height of the room's floor, metres (0 on the ground floor, [`crate::STOREY_M`] above).
    pub floor_height_m: f64,
}

impl Room {
    /// Centre of the floor, at floor height.
    #[must_use]
    pub fn centre(&self) -> Point3<f64> {
        Point3::new((self.min[0] + self.max[0]) / 2.0, (self.min[1] + self.max[1]) / 2.0, self.floor_height_m)
    }

    /// Whether a point lies in the room: over its floor rectangle, between its floor and ceiling.
    #[must_use]
    pub fn contains(&self, p: &Point3<f64>) -> bool {
        self.contains_xy(p.x, p.y) && p.z >= self.floor_height_m && p.z <= self.floor_height_m + self.height_m
    }

    /// Whether a horizontal point lies inside the floor rectangle.
    #[must_use]
    pub fn contains_xy(&self, x: f64, y: f64) -> bool {
        x >= self.min[0] && x <= self.max[0] && y >= self.min[1] && y <= self.max[1]
    }
}

/// A straight flight of stairs between two storeys, in a stairwell with a landing at each end; each
/// landing opens by a door into one room. The stairwell is not a room.
#[derive(Debug, Clone, PartialEq)]
pub struct Stair {
    /// Storey at the bottom.
    pub lower_floor: u32,
    /// Storey at the top.
    pub upper_floor: u32,
    /// Centre of the bottom landing, at its floor height, world frame.
    pub bottom: Point3<f64>,
    /// Centre of the top landing, at its floor height, world frame.
    pub top: Point3<f64>,
    /// Clear width of the flight and the landings, metres.
    pub width_m: f64,
    /// The room the bottom landing opens into (index into [`Scene::rooms`]).
    pub lower_room: usize,
    /// The room the top landing opens into.
    pub upper_room: usize,
    /// Centre of the bottom landing's door, at floor height (in the house's wall).
    pub lower_door: Point3<f64>,
    /// Centre of the top landing's door, at floor height.
    pub upper_door: Point3<f64>,
    /// Foot of the first riser on the flight's centre line, at the lower floor's height.
    pub flight_start: Point3<f64>,
    /// Top of the last riser on the centre line, at the upper floor's height.
    pub flight_end: Point3<f64>,
    /// Number of risers (the last one steps onto the top landing).
    pub risers: usize,
}

impl Stair {
    /// Unit horizontal vector up the flight.
    #[must_use]
    pub fn direction(&self) -> Vector3<f64> {
        let d = self.flight_end - self.flight_start;
        Vector3::new(d.x, d.y, 0.0).normalize()
    }

    /// Where a horizontal point lies in the stairwell: its distance up the flight from the bottom
    /// landing's far end (negative on the bottom landing), or `None` outside the stairwell.
    fn along(&self, x: f64, y: f64) -> Option<f64> {
        let d = self.direction();
        let side = Vector3::new(-d.y, d.x, 0.0);
        let p = Vector3::new(x - self.flight_start.x, y - self.flight_start.y, 0.0);
        let run = (self.flight_end - self.flight_start).xy().norm();
        let (u, v) = (p.dot(&d), p.dot(&side));
        let landing_bottom = (self.flight_start - self.bottom).xy().norm() * 2.0;
        let landing_top = (self.top - self.flight_end).xy().norm() * 2.0;
        (v.abs() <= self.width_m / 2.0 && u >= -landing_bottom && u <= run + landing_top).then_some(u)
    }

    /// The height of the walking surface at a horizontal point of the stairwell (landing floor or tread),
    /// or `None` outside it.
    #[must_use]
    pub fn surface_at(&self, x: f64, y: f64) -> Option<f64> {
        let u = self.along(x, y)?;
        let (z0, z1) = (self.flight_start.z, self.flight_end.z);
        let run = (self.flight_end - self.flight_start).xy().norm();
        let treads = self.risers.saturating_sub(1).max(1) as f64;
        Some(if u < 0.0 {
            z0
        } else if u >= run {
            z1
        } else {
            z0 + (z1 - z0) / self.risers as f64 * ((u / run * treads).floor() + 1.0)
        })
    }

    /// The smooth line of the flight (through the nosings' mid-heights): landing height on the
    /// landings, rising linearly from the foot of the first riser to the top of the last.
    #[must_use]
    pub fn ramp_at(&self, x: f64, y: f64) -> Option<f64> {
        let u = self.along(x, y)?;
        let run = (self.flight_end - self.flight_start).xy().norm();
        let t = (u / run).clamp(0.0, 1.0);
        Some(self.flight_start.z + (self.flight_end.z - self.flight_start.z) * t)
    }
}

/// One physical object and what the truth says of it.
#[derive(Debug, Clone, PartialEq)]
pub struct SceneObject {
    /// Instance id (>= 1).
    pub id: u32,
    /// Canonical label.
    pub label: String,
    /// Other names.
    pub synonyms: Vec<String>,
    /// VLM category.
    pub category: &'static str,
    /// Colour name.
    pub colour: String,
    /// A few words on material and shape, for descriptions.
    pub traits: Vec<String>,
    /// Room index.
    pub room: usize,
    /// The object it rests on.
    pub resting_on: Option<u32>,
    /// Whether it hangs on or stands against a wall.
    pub on_wall: bool,
    /// Footprint centre and yaw of the object's frame.
    pub centre: Point3<f64>,
    /// Yaw of the object's frame.
    pub yaw_rad: f64,
    /// Half extents of its oriented box in its own frame.
    pub half: Vector3<f64>,
    /// Labels it is easily confused with (a mug and a cup).
    pub confusable: Vec<String>,
}

/// A generated scene: rooms, doors, objects and all solids.
#[derive(Debug, Clone)]
pub struct Scene {
    /// Seed it was made from.
    pub seed: u64,
    /// Rooms.
    pub rooms: Vec<Room>,
    /// Doors.
    pub doors: Vec<Door>,
    /// Objects, in id order (id = index + 1).
    pub objects: Vec<SceneObject>,
    /// Every solid: structure first, then object parts.
    pub cuboids: Vec<Cuboid>,
    /// Staircases between storeys (none in a one-storey house).
    pub stairs: Vec<Stair>,
}

impl Scene {
    /// The room that holds a point: over its floor, between its floor and ceiling (so the storeys are
    /// told apart), if any.
    #[must_use]
    pub fn room_at(&self, p: &Point3<f64>) -> Option<usize> {
        self.rooms.iter().position(|r| r.contains(p))
    }

    /// Storeys: 1 plus the highest room floor index.
    #[must_use]
    pub fn floors(&self) -> usize {
        self.rooms.iter().map(|r| r.floor as usize + 1).max().unwrap_or(1)
    }

    /// The object with an instance id.
    #[must_use]
    pub fn object(&self, id: u32) -> Option<&SceneObject> {
        id.checked_sub(1).and_then(|i| self.objects.get(i as usize))
    }
}
