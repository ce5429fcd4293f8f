//! Two storeys and the staircase between them.
//!
//! The upper storey has the ground storey's footprint (the same grid of rooms, its own room types,
//! doors, windows and furniture) and stands on a slab from [`CEILING_M`] to [`STOREY_M`]. The
//! staircase is a straight flight in an enclosed stairwell built against the outside of the house's
//! south wall, so that neither storey's rooms change shape:
//!
//! ```text
//!        house, ground floor: door into room A          upper floor: door into room B
//!  y = 0 ======|  |=======================================|  |===========  (south wall)
//!              | bottom  | 14 treads of 0.28 m, 15 risers  |  top    |
//!              | landing | of 2.8 / 15 m, rising to +x     | landing |    1.0 m wide
//!              +---------+---------------------------------+---------+    (outer wall)
//! ```
//!
//! The bottom landing is the stairwell's floor at 0 m, the top landing a solid block up to 2.8 m;
//! each step is a solid block from the floor to its tread. The stairwell's ceiling is the upper
//! storey's ([`STOREY_M`] + [`CEILING_M`]), so the flight has full headroom; the slab covers the
//! house's footprint only.

use zing3d_geometry::nalgebra::{Point3, Vector3};

use super::{CEILING_M, DOOR_WIDTH_M, WALL_THICKNESS_M};
use crate::rng::Rng;
use crate::scene::{Cuboid, Material, Stair, Texture};

/// Height of the upper storey's floor: the ground ceiling ([`CEILING_M`]) and a 0.2 m slab, metres.
pub const STOREY_M: f64 = 2.8;
/// Clear width of the flight and the landings, metres.
pub const STAIR_WIDTH_M: f64 = 1.0;
/// Risers of the flight (the last one steps onto the top landing).
pub const STAIR_RISERS: usize = 15;
/// Tread depth, metres.
pub const STAIR_TREAD_M: f64 = 0.28;
/// Length of each landing along the flight, metres.
pub const LANDING_M: f64 = 1.0;
/// Clearance from a door's edge to a crossing wall, metres.
const DOOR_CLEARANCE_M: f64 = 0.35;

/// Where the stairwell goes along the house's south wall (y = 0).
#[derive(Debug, Clone, Copy, PartialEq)]
pub(crate) struct StairPlan {
    /// West end of the stairwell's inside (the bottom landing's west edge), metres.
    pub x0: f64,
}

impl StairPlan {
    /// Inside length of the stairwell: two landings and the treads.
    pub fn run_m() -> f64 {
        2.0 * LANDING_M + (STAIR_RISERS - 1) as f64 * STAIR_TREAD_M
    }

    /// East end of the stairwell's inside.
    pub fn x1(&self) -> f64 {
        self.x0 + Self::run_m()
    }

    /// The door of a storey (0: bottom landing, 1: top landing): x of its centre in the south wall.
    pub fn door_x(&self, storey: u32) -> f64 {
        if storey == 0 { self.x0 + LANDING_M / 2.0 } else { self.x1() - LANDING_M / 2.0 }
    }

    /// The y of the flight's centre line (inside the stairwell, south of the wall).
    pub fn centre_y() -> f64 {
        -WALL_THICKNESS_M / 2.0 - STAIR_WIDTH_M / 2.0
    }

    /// Whether a wall opening `[a, b]` along the south wall lies in front of the stairwell.
    pub fn covers(&self, a: f64, b: f64) -> bool {
        a < self.x1() + WALL_THICKNESS_M && b > self.x0 - WALL_THICKNESS_M
    }
}

/// Chooses where the stairwell stands along the south wall, whose rooms' walls cross it at the grid
/// lines `x_lines`: both doors at least [`DOOR_CLEARANCE_M`] from every crossing wall.
pub(crate) fn plan(x_lines: &[f64], rng: &mut Rng) -> StairPlan {
    let width = x_lines.last().copied().unwrap_or(0.0);
    let clear = |centre: f64| {
        let (a, b) = (centre - DOOR_WIDTH_M / 2.0, centre + DOOR_WIDTH_M / 2.0);
        x_lines.iter().all(|&l| b < l - DOOR_CLEARANCE_M || a > l + DOOR_CLEARANCE_M)
    };
    let steps = ((width - StairPlan::run_m()) / 0.05).floor().max(0.0) as usize;
    let fits: Vec<StairPlan> = (0..=steps)
        .map(|i| StairPlan { x0: 0.05 * i as f64 })
        .filter(|p| p.x0 >= 0.0 && p.x1() <= width && clear(p.door_x(0)) && clear(p.door_x(1)))
        .collect();
    if fits.is_empty() { StairPlan { x0: 0.3 } } else { *rng.pick(&fits) }
}

/// The stairwell's solids (walls, floor, ceiling, steps, top landing) and its [`Stair`], the landings
/// opening into ground room `lower_room` and upper room `upper_room`.
pub(crate) fn stairwell(p: &StairPlan, lower_room: usize, upper_room: usize) -> (Vec<Cuboid>, Stair) {
    let t = WALL_THICKNESS_M;
    let (y_in0, y_in1) = (-t / 2.0 - STAIR_WIDTH_M, -t / 2.0);
    let top_z = STOREY_M + CEILING_M;
    let wall = Material::new([0.84, 0.82, 0.76], Texture::Plain);
    let wood = Material::new([0.5, 0.36, 0.22], Texture::Wood);
    let mut out = Vec::new();
    let mut block = |lo: [f64; 3], hi: [f64; 3], material: Material| {
        out.push(Cuboid {
            centre: Point3::new((lo[0] + hi[0]) / 2.0, (lo[1] + hi[1]) / 2.0, (lo[2] + hi[2]) / 2.0),
            half: Vector3::new((hi[0] - lo[0]) / 2.0, (hi[1] - lo[1]) / 2.0, (hi[2] - lo[2]) / 2.0),
            yaw_rad: 0.0,
            instance: 0,
            material,
        });
    };
    let (x0, x1) = (p.x0, p.x1());
    // Floor (under the house wall too, so the doorway has floor), ceiling, outer and end walls.
    block([x0 - t, y_in0 - t, -0.1], [x1 + t, t / 2.0, 0.0], wood);
    block(
        [x0 - t, y_in0 - t, top_z],
        [x1 + t, y_in1, top_z + 0.1],
        Material::new([0.9, 0.9, 0.88], Texture::Plain),
    );
    block([x0 - t, y_in0 - t, 0.0], [x1 + t, y_in0, top_z], wall);
    block([x0 - t, y_in0, 0.0], [x0, y_in1, top_z], wall);
    block([x1, y_in0, 0.0], [x1 + t, y_in1, top_z], wall);
    // Steps: solid from the floor to each tread; then the top landing, solid up to the upper floor.
    let riser = STOREY_M / STAIR_RISERS as f64;
    let flight0 = x0 + LANDING_M;
    for i in 1..STAIR_RISERS {
        let (a, b) = (flight0 + (i - 1) as f64 * STAIR_TREAD_M, flight0 + i as f64 * STAIR_TREAD_M);
        block([a, y_in0, 0.0], [b, y_in1, i as f64 * riser], wood);
    }
    let flight1 = flight0 + (STAIR_RISERS - 1) as f64 * STAIR_TREAD_M;
    block([flight1, y_in0, 0.0], [x1, y_in1, STOREY_M], wood);
    let cy = StairPlan::centre_y();
    let stair = Stair {
        lower_floor: 0,
        upper_floor: 1,
        bottom: Point3::new(x0 + LANDING_M / 2.0, cy, 0.0),
        top: Point3::new(x1 - LANDING_M / 2.0, cy, STOREY_M),
        width_m: STAIR_WIDTH_M,
        lower_room,
        upper_room,
        lower_door: Point3::new(p.door_x(0), 0.0, 0.0),
        upper_door: Point3::new(p.door_x(1), 0.0, STOREY_M),
        flight_start: Point3::new(flight0, cy, 0.0),
        flight_end: Point3::new(flight1, cy, STOREY_M),
        risers: STAIR_RISERS,
    };
    (out, stair)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_flight_has_comfortable_steps_and_doors_clear_of_crossing_walls() {
        let riser = STOREY_M / STAIR_RISERS as f64;
        assert!((0.18..=0.2).contains(&riser), "riser {riser}");
        // The usual comfort rule: two risers and a tread about 0.63 m.
        assert!((2.0 * riser + STAIR_TREAD_M - 0.63).abs() < 0.03);
        let lines = [0.0, 3.8, 7.6];
        let mut rng = Rng::new(3);
        for _ in 0..20 {
            let p = plan(&lines, &mut rng);
            assert!(p.x0 >= 0.0 && p.x1() <= 7.6, "{p:?}");
            for d in [p.door_x(0), p.door_x(1)] {
                assert!(lines.iter().all(|&l| (d - l).abs() >= DOOR_WIDTH_M / 2.0 + DOOR_CLEARANCE_M));
            }
        }
        let (solids, stair) = stairwell(&StairPlan { x0: 1.0 }, 0, 4);
        assert!(solids.iter().all(|c| c.instance == 0));
        assert_eq!(solids.len(), 5 + STAIR_RISERS);
        assert!((stair.flight_end.x - stair.flight_start.x - 14.0 * STAIR_TREAD_M).abs() < 1e-9);
        assert_eq!((stair.bottom.z, stair.top.z), (0.0, STOREY_M));
    }
}
