//! Fixture builders shared by the unit tests.

use nalgebra::Point3;
use zing3d_geometry::PointCloud;

use crate::{CheckStatus, GraphConfig, ObjectId, ObjectNode, Observation, RoomId, RoomNode, SceneGraph};

/// A coloured grid of `n^3` points spaced 5 cm apart, its min corner at `min`.
pub(crate) fn grid_cloud(min: [f32; 3], n: usize, rgb: [u8; 3]) -> PointCloud {
    let mut c = PointCloud::with_capacity(n * n * n, true);
    for i in 0..n {
        for j in 0..n {
            for k in 0..n {
                let d = |t: usize| t as f32 * 0.05 + 0.01;
                c.points.push(Point3::new(min[0] + d(i), min[1] + d(j), min[2] + d(k)));
                c.colors.push(rgb);
            }
        }
    }
    c
}

pub(crate) fn observation(chunk: u32, frame: u32) -> Observation {
    Observation {
        chunk,
        frame_index: frame,
        frame_name: format!("frame{frame:06}"),
        bbox_px: [10.0, 20.0, 110.0, 220.5],
        mask_pixels: 1500,
        num_points: 300,
    }
}

/// The ids of [`tiny_graph`]'s nodes.
#[derive(Debug, Clone, Copy)]
pub(crate) struct TinyIds {
    pub living: RoomId,
    pub bedroom: RoomId,
    pub sofa: ObjectId,
    pub table: ObjectId,
    pub cup: ObjectId,
    pub lamp: ObjectId,
}

/// Two rooms (living room, bedroom #2), four objects with clouds, relations including a contradicted
/// one (lamp on cup) and one whose only predicate is contradicted, a room adjacency traversed twice.
pub(crate) fn tiny_graph() -> (SceneGraph, TinyIds) {
    let mut g = SceneGraph::new(GraphConfig::default()).expect("default config");
    g.building_mut().name = "test flat".into();
    let living = g.insert_room(RoomNode::new("living room"));
    let bedroom = g.insert_room(RoomNode::new("bedroom").with_instance(2));
    let up = g.config().world_up;
    let node = |label: &str, min: [f32; 3], n: usize, rgb: [u8; 3]| {
        ObjectNode::from_cloud(label, grid_cloud(min, n, rgb), up).expect("finite cloud")
    };
    let sofa = g.insert_object(
        node("sofa", [0.0, 0.0, 0.0], 6, [200, 30, 30])
            .with_category("furniture")
            .with_description("a red fabric sofa")
            .with_source(0, 1)
            .with_observation(observation(0, 3))
            .with_confidence(0.9),
    );
    let table = g.insert_object(
        node("table", [1.0, 0.0, 0.0], 5, [120, 80, 40]).with_category("furniture").with_source(0, 2),
    );
    let cup = g.insert_object(node("cup", [1.05, 0.05, 0.26], 2, [250, 250, 250]).with_source(1, 0));
    let lamp = g.insert_object(
        node("lamp \"A&B\" <tall>", [5.0, 5.0, 0.0], 3, [10, 10, 200])
            .with_description("it's <b>bright</b> & \"tall\"")
            .with_source(1, 4),
    );
    for (o, r) in [(sofa, living), (table, living), (cup, living), (lamp, bedroom)] {
        g.set_object_room(o, Some(r)).expect("known ids");
    }
    g.add_relation(cup, "on", table, 3).expect("known ids");
    g.set_predicate_status(cup, table, "on", CheckStatus::Consistent).expect("known relation");
    g.add_relation(cup, "inside", table, 1).expect("known ids");
    g.set_predicate_status(cup, table, "inside", CheckStatus::Contradicted).expect("known relation");
    g.add_relation(sofa, "next to", table, 2).expect("known ids");
    g.add_relation(lamp, "on", cup, 1).expect("known ids");
    g.set_predicate_status(lamp, cup, "on", CheckStatus::Contradicted).expect("known relation");
    g.refresh_relation_distances(table).expect("known object");
    g.add_room_adjacency(living, bedroom).expect("known rooms");
    g.add_room_adjacency(bedroom, living).expect("known rooms");
    (g, TinyIds { living, bedroom, sofa, table, cup, lamp })
}
