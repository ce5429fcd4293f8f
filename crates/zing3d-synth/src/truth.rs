//! The scene's exact truth (`truth.json`): objects with their boxes and the centroid of their seen
//! surface, rooms with extents, floor outlines and doors, the doorways, the storeys and the stairs
//! between them, and the viewpoint-free relations that hold in the geometry.

use std::collections::{HashMap, HashSet};

use zing3d_eval::{
    SCENE_TRUTH_FORMAT, SCENE_TRUTH_VERSION, SceneTruth, TruthBox, TruthDoorway, TruthFloor, TruthObject,
    TruthRelation, TruthRoom, TruthStair,
};
use zing3d_scene2d::PredicateKind;

use crate::layout::STOREY_M;
use crate::scene::{Room, Scene};

/// The text the truth and the simulated answers write for a predicate kind: its canonical form in the
/// shared vocabulary.
pub(crate) fn stated(kind: PredicateKind) -> String {
    kind.canonical().unwrap_or_default().to_owned()
}

/// Objects whose boxes are at most this far apart (and neither rests on the other) are "next to" each
/// other, metres. Inside the engine's consistent range for "next to".
pub const NEXT_TO_M: f64 = 0.4;
/// Voxel size of the seen-surface centroid, metres.
pub const CENTROID_VOXEL_M: f64 = 0.02;

/// What the renderer saw of each object over the sequence.
#[derive(Debug, Default, Clone)]
pub struct Seen {
    /// Instance id -> voxels of its surface seen in any frame.
    pub voxels: HashMap<u32, HashSet<[i32; 3]>>,
    /// Instance id -> frames in which it has at least one pixel.
    pub frames: HashMap<u32, u32>,
}

impl Seen {
    /// Adds one frame's surface points of instance `id`.
    pub fn add_points(&mut self, id: u32, points: impl Iterator<Item = [f64; 3]>) {
        let set = self.voxels.entry(id).or_default();
        for p in points {
            set.insert(p.map(|c| (c / CENTROID_VOXEL_M).floor() as i32));
        }
        *self.frames.entry(id).or_default() += 1;
    }

    /// Merges another accumulator (frames rendered in parallel).
    pub fn merge(&mut self, other: Seen) {
        for (id, v) in other.voxels {
            self.voxels.entry(id).or_default().extend(v);
        }
        for (id, n) in other.frames {
            *self.frames.entry(id).or_default() += n;
        }
    }
}

/// World AABB of an instance's cuboids.
fn aabb(scene: &Scene, id: u32) -> ([f64; 3], [f64; 3]) {
    let (mut lo, mut hi) = ([f64::INFINITY; 3], [f64::NEG_INFINITY; 3]);
    for c in scene.cuboids.iter().filter(|c| c.instance == id) {
        for p in c.corners() {
            for a in 0..3 {
                lo[a] = lo[a].min(p[a]);
                hi[a] = hi[a].max(p[a]);
            }
        }
    }
    (lo, hi)
}

/// A room's floor outline: the corners of its inner floor rectangle at its floor height,
/// counter-clockwise seen from above (+z).
fn floor_outline(r: &Room) -> Vec<[f64; 3]> {
    let ([x0, y0], [x1, y1], z) = (r.min, r.max, r.floor_height_m);
    vec![[x0, y0, z], [x1, y0, z], [x1, y1, z], [x0, y1, z]]
}

/// Builds the truth of a scene from what the sequence saw.
#[must_use]
pub fn scene_truth(scene: &Scene, seen: &Seen) -> SceneTruth {
    let boxes: Vec<([f64; 3], [f64; 3])> = scene.objects.iter().map(|o| aabb(scene, o.id)).collect();
    let objects = scene
        .objects
        .iter()
        .zip(&boxes)
        .map(|(o, b)| {
            let centre = [(b.0[0] + b.1[0]) / 2.0, (b.0[1] + b.1[1]) / 2.0, (b.0[2] + b.1[2]) / 2.0];
            let centroid = match seen.voxels.get(&o.id) {
                Some(v) if !v.is_empty() => {
                    // Integer sums of the voxel keys: exact in any order (the set's order changes from
                    // run to run, and a float sum would follow it in its last digits).
                    let mut s = [0i64; 3];
                    for k in v {
                        for a in 0..3 {
                            s[a] += i64::from(k[a]);
                        }
                    }
                    s.map(|x| (x as f64 / v.len() as f64 + 0.5) * CENTROID_VOXEL_M)
                }
                _ => centre,
            };
            TruthObject {
                id: o.id,
                label: o.label.clone(),
                synonyms: o.synonyms.clone(),
                category: o.category.into(),
                colour: o.colour.clone(),
                room: o.room as u32 + 1,
                obb: TruthBox {
                    centre: [o.centre.x, o.centre.y, o.centre.z],
                    half_extents: [o.half.x, o.half.y, o.half.z],
                    yaw_rad: o.yaw_rad,
                },
                aabb_min: b.0,
                aabb_max: b.1,
                centroid,
                resting_on: o.resting_on,
                frames_visible: seen.frames.get(&o.id).copied().unwrap_or(0),
            }
        })
        .collect();
    let mut relations = Vec::new();
    for (i, o) in scene.objects.iter().enumerate() {
        if let Some(parent) = o.resting_on {
            let p = &boxes[parent as usize - 1];
            // On the top of the parent, or on a board inside it (a shelf).
            let on_top = (boxes[i].0[2] - p.1[2]).abs() < 0.03;
            let kind = if on_top { PredicateKind::OnTopOf } else { PredicateKind::Inside };
            relations.push(TruthRelation { subject: o.id, predicate: stated(kind), object: parent });
        }
    }
    for (i, a) in scene.objects.iter().enumerate() {
        for (j, b) in scene.objects.iter().enumerate().skip(i + 1) {
            if a.room != b.room || a.on_wall || b.on_wall {
                continue;
            }
            if a.resting_on == Some(b.id) || b.resting_on == Some(a.id) || a.resting_on != b.resting_on {
                continue;
            }
            if zing3d_eval::box_gap_m((&boxes[i].0, &boxes[i].1), (&boxes[j].0, &boxes[j].1)) <= NEXT_TO_M {
                relations.push(TruthRelation {
                    subject: a.id,
                    predicate: stated(PredicateKind::Near),
                    object: b.id,
                });
            }
        }
    }
    let rooms = scene
        .rooms
        .iter()
        .map(|r| {
            let mut adjacent: Vec<u32> = scene
                .doors
                .iter()
                .filter_map(|d| {
                    if d.rooms.0 == r.index {
                        Some(d.rooms.1 as u32 + 1)
                    } else if d.rooms.1 == r.index {
                        Some(d.rooms.0 as u32 + 1)
                    } else {
                        None
                    }
                })
                .collect();
            adjacent.sort_unstable();
            adjacent.dedup();
            TruthRoom {
                id: r.index as u32 + 1,
                room_type: r.room_type.name().into(),
                extent_min: [r.min[0], r.min[1], r.floor_height_m],
                extent_max: [r.max[0], r.max[1], r.floor_height_m + r.height_m],
                adjacent,
                polygon: floor_outline(r),
                floor: r.floor,
            }
        })
        .collect();
    let doorways = scene
        .doors
        .iter()
        .map(|d| {
            let (a, b) = (d.rooms.0 as u32 + 1, d.rooms.1 as u32 + 1);
            TruthDoorway {
                position: [d.centre.x, d.centre.y, d.centre.z],
                width_m: d.width_m,
                rooms: [a.min(b), a.max(b)],
                open: d.open,
            }
        })
        .collect();
    SceneTruth {
        format: SCENE_TRUTH_FORMAT.into(),
        version: SCENE_TRUTH_VERSION,
        seed: scene.seed,
        world_up: [0.0, 0.0, 1.0],
        rooms,
        objects,
        relations,
        doorways,
        floors: (0..scene.floors() as u32)
            .map(|index| TruthFloor { index, floor_height_m: f64::from(index) * STOREY_M })
            .collect(),
        stairs: scene
            .stairs
            .iter()
            .map(|s| TruthStair {
                lower_floor: s.lower_floor,
                upper_floor: s.upper_floor,
                bottom: [s.bottom.x, s.bottom.y, s.bottom.z],
                top: [s.top.x, s.top.y, s.top.z],
                width_m: s.width_m,
            })
            .collect(),
        visit: None,
        changes: Vec::new(),
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::layout::{LayoutConfig, generate};

    #[test]
    fn rooms_have_counter_clockwise_outlines_and_doors_are_doorways() {
        let scene = generate(&LayoutConfig { seed: 11, rooms: 4, ..LayoutConfig::default() });
        let truth = scene_truth(&scene, &Seen::default());
        assert_eq!(truth.rooms.len(), scene.rooms.len());
        for (t, r) in truth.rooms.iter().zip(&scene.rooms) {
            assert_eq!((t.polygon.len(), t.floor), (4, 0));
            // Shoelace area: positive (counter-clockwise from +z) and the rectangle's.
            let p = &t.polygon;
            let twice: f64 = (0..4).map(|i| p[i][0] * p[(i + 1) % 4][1] - p[(i + 1) % 4][0] * p[i][1]).sum();
            let area = (r.max[0] - r.min[0]) * (r.max[1] - r.min[1]);
            assert!((twice / 2.0 - area).abs() < 1e-9 && area > 0.0, "room {}: {twice} vs {area}", t.id);
            assert!(p.iter().all(|q| q[2] == 0.0 && r.contains_xy(q[0], q[1])));
        }
        assert_eq!(truth.doorways.len(), scene.doors.len());
        assert!(!truth.doorways.is_empty(), "four rooms have doors");
        for (d, door) in truth.doorways.iter().zip(&scene.doors) {
            let [a, b] = d.rooms;
            assert!(a < b && truth.room(a).is_some_and(|r| r.adjacent.contains(&b)), "{d:?}");
            assert_eq!(d.position, [door.centre.x, door.centre.y, door.centre.z]);
            assert_eq!(d.width_m, crate::DOOR_WIDTH_M);
            assert!(!d.open);
            // The opening lies on the wall between its two rooms: within a wall's thickness of both.
            for id in [a, b] {
                let r = &scene.rooms[id as usize - 1];
                let out = |v: f64, lo: f64, hi: f64| (lo - v).max(v - hi).max(0.0);
                let gap =
                    out(d.position[0], r.min[0], r.max[0]).hypot(out(d.position[1], r.min[1], r.max[1]));
                assert!(gap <= crate::layout::WALL_THICKNESS_M, "doorway {d:?} is {gap} m off room {id}");
            }
        }
        assert_eq!(truth.num_floors(), 1);
        let text = truth.to_json_string().expect("finite");
        assert_eq!(SceneTruth::from_json_str(&text).expect("valid"), truth);
    }
}
