//! Small hand-built graphs, inventories and scene truths for unit tests.

use nalgebra::Point3;
use zing3d_geometry::{Aabb, PointCloud, WorldUp};
use zing3d_graph::{ChunkSource, GraphConfig, ObjectGeometry, ObjectId, ObjectNode, SceneGraph};

use crate::inventory::{Inventory, InventoryObject};
use crate::truth::{
    SCENE_TRUTH_FORMAT, SCENE_TRUTH_VERSION, SceneTruth, TruthBox, TruthObject, TruthRelation, TruthRoom,
};
use crate::{NodeVerdict, TruthEvalConfig, TruthReport, evaluate_truth};

/// Chunk objects `(chunk, id)`.
pub(crate) type Members<'a> = &'a [(u32, u32)];

/// A graph with one 0.2 m cube object per entry (label, sources), the i-th centred at x = i metres.
pub(crate) fn graph_of(objects: &[(&str, Members)]) -> SceneGraph {
    let centres: Vec<Point3<f64>> = (0..objects.len()).map(|i| Point3::new(i as f64, 0.0, 0.0)).collect();
    graph_at(&objects.iter().zip(centres).map(|(&(l, s), c)| (l, s, c)).collect::<Vec<_>>())
}

/// A graph with one 0.2 m cube object per entry (label, sources, centre in world, metres).
pub(crate) fn graph_at(objects: &[(&str, Members, Point3<f64>)]) -> SceneGraph {
    let mut g = SceneGraph::new(GraphConfig::default()).expect("default config is valid");
    for &(label, sources, c) in objects {
        let half = nalgebra::Vector3::new(0.1, 0.1, 0.1);
        let mut node = ObjectNode::new(label, ObjectGeometry::from_aabb(Aabb::new(c - half, c + half)));
        for &(chunk, id) in sources {
            node = node.with_source(chunk, id);
        }
        g.insert_object(node);
    }
    g
}

/// An inventory of (gid, label, members).
pub(crate) fn inventory_of(objects: &[(&str, &str, Members)]) -> Inventory {
    Inventory::new(
        objects
            .iter()
            .map(|&(gid, label, members)| InventoryObject {
                gid: gid.into(),
                label: label.into(),
                members: members.iter().map(|&m| ChunkSource::from(m)).collect(),
            })
            .collect(),
    )
    .expect("fixture inventory is valid")
}

// ----- scene truth -----

/// A seen truth object: an axis-aligned box (yaw 0) in room 1, centroid at the box centre.
pub(crate) fn object(
    id: u32,
    label: &str,
    synonyms: &[&str],
    centre: [f64; 3],
    half: [f64; 3],
) -> TruthObject {
    TruthObject {
        id,
        label: label.into(),
        synonyms: synonyms.iter().map(|s| (*s).to_owned()).collect(),
        category: "furniture".into(),
        colour: "red".into(),
        room: 1,
        obb: TruthBox { centre, half_extents: half, yaw_rad: 0.0 },
        aabb_min: [centre[0] - half[0], centre[1] - half[1], centre[2] - half[2]],
        aabb_max: [centre[0] + half[0], centre[1] + half[1], centre[2] + half[2]],
        centroid: centre,
        resting_on: None,
        frames_visible: 10,
    }
}

pub(crate) fn truth_of(objects: Vec<TruthObject>, relations: &[(u32, &str, u32)]) -> SceneTruth {
    SceneTruth {
        format: SCENE_TRUTH_FORMAT.into(),
        version: SCENE_TRUTH_VERSION,
        seed: 7,
        world_up: [0.0, 0.0, 1.0],
        rooms: vec![
            TruthRoom {
                id: 1,
                room_type: "kitchen".into(),
                extent_min: [-5.0, -5.0, 0.0],
                extent_max: [5.0, 5.0, 2.5],
                adjacent: vec![2],
                polygon: Vec::new(),
                floor: 0,
            },
            TruthRoom {
                id: 2,
                room_type: "bedroom".into(),
                extent_min: [5.0, -5.0, 0.0],
                extent_max: [10.0, 5.0, 2.5],
                adjacent: vec![1],
                polygon: Vec::new(),
                floor: 0,
            },
        ],
        objects,
        relations: relations
            .iter()
            .map(|&(subject, p, object)| TruthRelation { subject, predicate: p.into(), object })
            .collect(),
        doorways: Vec::new(),
        floors: Vec::new(),
        stairs: Vec::new(),
        visit: None,
        changes: Vec::new(),
    }
}

/// Table (1) at the origin, a mug (2) on it, a chair (3) beside it, a lamp (4) far away.
pub(crate) fn kitchen() -> SceneTruth {
    let mut mug = object(2, "mug", &["coffee mug"], [0.0, 0.0, 0.85], [0.05, 0.05, 0.05]);
    mug.resting_on = Some(1);
    truth_of(
        vec![
            object(1, "dining table", &["table"], [0.0, 0.0, 0.4], [0.6, 0.4, 0.4]),
            mug,
            object(3, "dining chair", &["chair", "seat"], [0.0, 0.8, 0.45], [0.25, 0.25, 0.45]),
            object(4, "floor lamp", &["lamp"], [3.0, 3.0, 0.8], [0.2, 0.2, 0.8]),
        ],
        &[(2, "on top of", 1), (3, "next to", 1)],
    )
}

/// Points on a 3-D grid filling the box `centre ± half`, faces included, spacing about 4 cm.
pub(crate) fn box_cloud(centre: [f64; 3], half: [f64; 3]) -> PointCloud {
    let steps = |h: f64| ((2.0 * h / 0.04).round() as usize).max(1);
    let (nx, ny, nz) = (steps(half[0]), steps(half[1]), steps(half[2]));
    let mut points = Vec::new();
    for i in 0..=nx {
        for j in 0..=ny {
            for k in 0..=nz {
                let at = |c: f64, h: f64, s: usize, n: usize| c - h + 2.0 * h * s as f64 / n as f64;
                points.push(
                    Point3::new(
                        at(centre[0], half[0], i, nx),
                        at(centre[1], half[1], j, ny),
                        at(centre[2], half[2], k, nz),
                    )
                    .cast::<f32>(),
                );
            }
        }
    }
    PointCloud::from_points(points)
}

pub(crate) fn cloud_of_truth(t: &TruthObject) -> PointCloud {
    box_cloud(t.obb.centre, t.obb.half_extents)
}

pub(crate) fn node_from(label: &str, cloud: PointCloud) -> ObjectNode {
    ObjectNode::from_cloud(label, cloud, WorldUp::z_up()).expect("finite cloud")
}

pub(crate) fn empty_graph() -> SceneGraph {
    SceneGraph::new(GraphConfig::default()).expect("default config")
}

/// One node per truth object, with its label and cloud.
pub(crate) fn exact_graph(truth: &SceneTruth) -> (SceneGraph, Vec<ObjectId>) {
    let mut g = empty_graph();
    let ids = truth.objects.iter().map(|t| g.insert_object(node_from(&t.label, cloud_of_truth(t)))).collect();
    (g, ids)
}

pub(crate) fn eval(g: &SceneGraph, t: &SceneTruth) -> TruthReport {
    evaluate_truth(g, t, &TruthEvalConfig::default())
}

pub(crate) fn verdict(r: &TruthReport, id: ObjectId) -> NodeVerdict {
    r.node(id).expect("node in report").verdict
}
