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
