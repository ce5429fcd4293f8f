//! Synthetic indoor scenes with exact truth, for zing3d's offline demo, tests and benchmarks.
//!
//! # Concepts
//! - A **scene** ([`Scene`]) is a layout of 2 to 8 rooms (kitchen, living room, bedroom,
//!   bathroom, office, dining room, hallway) joined by doors, with walls, floors, ceilings and windows,
//!   furnished by room-type rules ([`generate`]); one storey, or two ([`LayoutConfig::floors`]) on one
//!   footprint, the upper at [`STOREY_M`], joined by a straight flight of stairs ([`Stair`]) in a
//!   stairwell outside the house. Furniture is built of cuboids with thin parts and gaps
//!   (slatted chair backs, legs, open shelves, thin-legged side tables, wall shelves, lamp stands,
//!   foliage), so a box around it holds background depth as in real frames; small objects rest on
//!   tables, counters and shelf boards; identical objects stand side by side (twin armchairs, twin
//!   monitors, twin beds and nightstands, identical chairs around a table); near-alike objects (a mug
//!   and a cup) share a table.
//! - A **trajectory** ([`trajectory`]) moves a camera at robot height through every room, looks
//!   around in each, and comes back through rooms already seen; views cut objects at the image border
//!   and see them from across the room. In a two-storey house it tours the ground floor, climbs the
//!   stairs and tours the upper storey.
//! - The **renderer** ([`Renderer`]) draws colour, planar depth in metres and instance ids on the CPU;
//!   the depth goes through a sensor model ([`SensorModel`]: Kinect axial noise, flying pixels at depth
//!   edges, holes on dark and glancing surfaces, disparity quantisation), the exact depth kept beside.
//! - A **dataset** ([`write_dataset`]) is written in the documented `zing3d-manifest` layout (with
//!   instance images) plus `truth.json` ([`zing3d_eval::SceneTruth`]): objects with labels, synonyms,
//!   categories, rooms, boxes and seen-surface centroids; rooms with extents and adjacency; relations.
//! - The **simulated VLM** ([`SimVlm`], `--vlm sim`) answers chunks of such a dataset from the truth and
//!   the instance images, with seeded noise around a documented default profile ([`SimProfile`]). It
//!   is a simulator for offline use and tests, not a model.
//!
//! Everything is deterministic for a seed (the crate's own [`Rng`], independent of dependency versions).
//!
//! # Implementation
//! World frame: z up, metres, ground floor at z = 0; poses are `world_from_camera` with OpenCV camera axes.
//!
//! ```
//! use zing3d_synth::{SynthConfig, scene_and_trajectory};
//! let cfg = SynthConfig { rooms: 3, frames: 20, ..SynthConfig::default() };
//! let (scene, poses) = scene_and_trajectory(&cfg);
//! assert_eq!(scene.rooms.len(), 3);
//! assert_eq!(poses.len(), 20);
//! assert!(scene.objects.len() > 10);
//! ```
#![deny(missing_docs)]

mod dataset;
mod error;
mod layout;
mod models;
#[cfg(test)]
mod regression;
mod render;
mod rng;
mod scene;
mod sensor;
mod sim;
mod sim_query;
mod trajectory;
mod truth;
#[cfg(test)]
mod two_storeys;

pub use dataset::{
    FRAMES_PER_STOREY, MANIFEST_FILE, RevisitSummary, SynthConfig, SynthSummary, TRUTH_FILE, VISIT_DIRS,
    scene_and_trajectory, write_dataset, write_revisit,
};
pub use error::{Result, SynthError};
pub use layout::{
    CEILING_M, Change, ChangeKind, DOOR_WIDTH_M, LANDING_M, LayoutConfig, OPEN_PLAN_STUB_M, Revisit,
    STAIR_RISERS, STAIR_TREAD_M, STAIR_WIDTH_M, STOREY_M, WALL_THICKNESS_M, generate, generate_revisit,
};
pub use models::{COLOURS, Kind, Model, Part, Semantics, Surface};
pub use render::{RenderConfig, RenderedView, Renderer};
pub use rng::Rng;
pub use scene::{Cuboid, Door, Material, Room, RoomType, Scene, SceneObject, Stair, Texture};
pub use sensor::{DepthQuantisation, SensorModel};
pub use sim::{SIM_REPORT_FILE, SimProfile, SimReport, SimVlm, write_reference_answers};
pub use sim_query::SimQueryVlm;
pub use trajectory::{CAMERA_HEIGHT_M, camera_pose, trajectory};
pub use truth::{CENTROID_VOXEL_M, NEXT_TO_M, Seen, scene_truth};
