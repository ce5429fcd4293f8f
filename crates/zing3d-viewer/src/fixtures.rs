//! Fixture builders shared by the unit tests.

use nalgebra::Point3;
use zing3d_geometry::{Aabb, PointCloud};
use zing3d_graph::{
    CheckStatus, Doorway, GraphConfig, ObjectGeometry, ObjectNode, Observation, RoomNode, RoomRegion,
    SceneGraph,
};

/// A grid of `n^3` points spaced 5 cm apart, its min corner at `min`, coloured when `rgb` is given.
pub(crate) fn grid_cloud(min: [f32; 3], n: usize, rgb: Option<[u8; 3]>) -> PointCloud {
    let mut c = PointCloud::with_capacity(n * n * n, rgb.is_some());
    for i in 0..n {
        for j in 0..n {
            for k in 0..n {
                let d = |t: usize| t as f32 * 0.05 + 0.01;
                c.points.push(Point3::new(min[0] + d(i), min[1] + d(j), min[2] + d(k)));
                if let Some(rgb) = rgb {
                    c.colors.push(rgb);
                }
            }
        }
    }
    c
}

fn aabb(min: [f64; 3], max: [f64; 3]) -> ObjectGeometry {
    ObjectGeometry::from_aabb(Aabb::new(Point3::from(min), Point3::from(max)))
}

/// Two rooms (the kitchen with an extent and an L-shaped region of floor, the living room with neither),
/// six objects (four with clouds, two box-only), one of them with a label full of HTML, relations of
/// every status, one room adjacency through a doorway 0.9 m wide in the kitchen's east side (x = 3).
pub(crate) fn fixture_graph() -> SceneGraph {
    let mut g = SceneGraph::new(GraphConfig::default()).expect("default config");
    g.building_mut().name = "test flat".into();
    let kitchen = g.insert_room(
        RoomNode::new("kitchen")
            .with_instance(1)
            .with_extent(Aabb::new(Point3::origin(), Point3::new(3.0, 3.0, 2.5))),
    );
    let living = g.insert_room(RoomNode::new("living room"));
    let up = g.config().world_up;
    let from = |label: &str, min: [f32; 3], n: usize, rgb: Option<[u8; 3]>| {
        ObjectNode::from_cloud(label, grid_cloud(min, n, rgb), up).expect("finite cloud")
    };
    let table =
        g.insert_object(from("table", [1.0, 1.0, 0.0], 8, Some([120, 80, 40])).with_category("furniture"));
    let cup = g.insert_object(
        from("cup", [1.1, 1.1, 0.4], 2, Some([250, 250, 250]))
            .with_description("a white mug")
            .with_source(0, 3)
            .with_observation(Observation {
                chunk: 0,
                frame_index: 7,
                frame_name: "frame000007".into(),
                bbox_px: [1.0, 2.0, 3.0, 4.0],
                mask_pixels: 10,
                num_points: 8,
            })
            .with_confidence(0.8),
    );
    let jar = g.insert_object(
        ObjectNode::new("jar </script><!-- & \"spice\"", aabb([2.0, 2.0, 1.0], [2.2, 2.2, 1.3]))
            .with_description("<b>not bold</b>"),
    );
    let sofa = g.insert_object(from("sofa", [4.0, 0.0, 0.0], 6, None).with_category("furniture"));
    let tv = g.insert_object(ObjectNode::new("tv", aabb([4.0, 2.5, 0.5], [5.0, 2.6, 1.1])));
    let loose = g.insert_object(from("box", [6.0, 6.0, 0.0], 3, Some([10, 200, 10])));
    for (o, r) in [(table, kitchen), (cup, kitchen), (jar, kitchen), (sofa, living), (tv, living)] {
        g.set_object_room(o, Some(r)).expect("known ids");
    }
    g.add_relation(cup, "on", table, 3).expect("known ids");
    g.set_predicate_status(cup, table, "on", CheckStatus::Consistent).expect("known relation");
    g.add_relation(jar, "inside", cup, 1).expect("known ids");
    g.set_predicate_status(jar, cup, "inside", CheckStatus::Contradicted).expect("known relation");
    g.add_relation(tv, "facing", sofa, 2).expect("known ids");
    g.add_relation(loose, "near", sofa, 1).expect("known ids");
    g.set_predicate_status(loose, sofa, "near", CheckStatus::Indeterminate).expect("known relation");
    for id in [table, sofa] {
        g.refresh_relation_distances(id).expect("known object");
    }
    g.room_mut(kitchen).expect("kitchen").region = Some(RoomRegion {
        polygon_in_world: [[0.0, 0.0], [3.0, 0.0], [3.0, 3.0], [1.0, 3.0], [1.0, 2.0], [0.0, 2.0]]
            .iter()
            .map(|p| Point3::new(p[0], p[1], 0.0))
            .collect(),
        area_m2: 8.0,
    });
    let doorway = Doorway { position_in_world: Point3::new(3.0, 1.0, 0.0), width_m: 0.9 };
    g.set_room_edge(kitchen, living, 1, Some(doorway)).expect("known rooms");
    g
}
