//! The storeys of the structure model as the graph's floor layer, and as the room floor plans the
//! room layout cuts (docs/mapping.md, "Storeys and stairs").

use zing3d_geometry::nalgebra::{Point3, Vector3};
use zing3d_graph::{FloorNode, Stair};

use super::layout::StoreyPlan;
use crate::config::RoomConfig;
use crate::structure::Structure;

/// A stair for the room layout: lower and upper storey, foot and head in the world, passes.
pub(crate) type StairEnds = (usize, usize, Point3<f64>, Point3<f64>, u32);

/// The room floor plan of every storey seen, lowest first (stopping at the first without one), and
/// the stairs between them in the world frame.
pub(crate) fn storey_plans(structure: &Structure, rooms: &RoomConfig) -> (Vec<StoreyPlan>, Vec<StairEnds>) {
    let plans: Vec<StoreyPlan> = structure
        .storeys()
        .iter()
        .enumerate()
        .map_while(|(k, storey)| {
            let floor = structure.room_floor_on(k, rooms.wall_from_m, rooms.wall_to_m)?;
            Some(StoreyPlan { floor, ceiling_m: storey.ceiling_m })
        })
        .collect();
    let world = world_of(structure);
    let stairs = structure
        .stairs()
        .iter()
        .filter(|s| s.upper < plans.len())
        .map(|s| (s.lower, s.upper, world(s.bottom), world(s.top), s.traversals))
        .collect();
    (plans, stairs)
}

/// The floor layer: a [`FloorNode`] per storey (keeping the map file `old` names for it: the pipeline
/// names the maps it writes) and the stairs, world frame.
pub(crate) fn floor_layer(structure: &Structure, old: &[FloorNode]) -> (Vec<FloorNode>, Vec<Stair>) {
    let floors: Vec<FloorNode> = structure
        .storeys()
        .iter()
        .enumerate()
        .filter_map(|(k, s)| {
            let index = u32::try_from(k).ok()?;
            let map = old.get(k).and_then(|f| f.map.clone());
            Some(FloorNode { index, height_m: s.floor_m, ceiling_m: s.ceiling_m, map })
        })
        .collect();
    let world = world_of(structure);
    let stairs: Vec<Stair> = structure
        .stairs()
        .iter()
        .filter_map(|s| {
            Some(Stair {
                lower: u32::try_from(s.lower).ok()?,
                upper: u32::try_from(s.upper).ok()?,
                bottom_in_world: world(s.bottom),
                top_in_world: world(s.top),
                traversals: s.traversals,
            })
        })
        .collect();
    (floors, stairs)
}

/// Gravity-frame points to the world.
fn world_of(structure: &Structure) -> impl Fn([f64; 3]) -> Point3<f64> {
    let w_from_g = structure.world_from_gravity();
    move |p| Point3::from(w_from_g * Vector3::from(p))
}
