//! A small flat built with the zing3d-graph API: a kitchen and a living room with furniture whose clouds
//! are box surfaces (so gravity boxes are fitted, one of them yawed), box-only objects, an object in no
//! room, relations of every check status, and a label full of HTML.

use nalgebra::{Point3, Rotation3, Vector3};
use zing3d_geometry::{Aabb, PointCloud, WorldUp};
use zing3d_graph::{
    CheckStatus, Doorway, GraphConfig, ObjectGeometry, ObjectNode, Observation, RoomNode, RoomRegion,
    SceneGraph,
};

/// Points on the surface of a box of `size` (metres) centred at `center`, turned by `yaw_deg` about +Z,
/// spaced about `step_m`.
pub fn box_surface(center: [f32; 3], size: [f32; 3], yaw_deg: f32, rgb: [u8; 3], step_m: f32) -> PointCloud {
    let rot = Rotation3::from_axis_angle(&Vector3::z_axis(), yaw_deg.to_radians());
    let n = |s: f32| ((s / step_m).ceil() as usize).max(1);
    let (nx, ny, nz) = (n(size[0]), n(size[1]), n(size[2]));
    let mut cloud = PointCloud::with_capacity(2 * (nx * ny + ny * nz + nx * nz), true);
    for i in 0..=nx {
        for j in 0..=ny {
            for k in 0..=nz {
                let on_face = i == 0 || i == nx || j == 0 || j == ny || k == 0 || k == nz;
                if !on_face {
                    continue;
                }
                let local = Vector3::new(
                    size[0] * (i as f32 / nx as f32 - 0.5),
                    size[1] * (j as f32 / ny as f32 - 0.5),
                    size[2] * (k as f32 / nz as f32 - 0.5),
                );
                let shade = (200 + (k * 55 / nz.max(1))) as u32;
                let c = rgb.map(|v| (u32::from(v) * shade / 255).min(255) as u8);
                cloud.points.push(Point3::from(rot * local + Vector3::from(center)));
                cloud.colors.push(c);
            }
        }
    }
    cloud
}

fn aabb(min: [f64; 3], max: [f64; 3]) -> ObjectGeometry {
    ObjectGeometry::from_aabb(Aabb::new(Point3::from(min), Point3::from(max)))
}

/// Which way is up in the fixture's world. The flat is laid out Z-up; the Y-up version is the same flat
/// turned so that its Z-up becomes +Y: `(x, y, z) -> (x, z, -y)`.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Up {
    /// +Z up.
    Z,
    /// +Y up.
    Y,
}

impl Up {
    fn point(self, p: [f64; 3]) -> [f64; 3] {
        match self {
            Up::Z => p,
            Up::Y => [p[0], p[2], -p[1]],
        }
    }

    fn aabb(self, min: [f64; 3], max: [f64; 3]) -> Aabb {
        Aabb::new(Point3::from(self.point(min)), Point3::from(self.point(max)))
    }

    fn cloud(self, mut c: PointCloud) -> PointCloud {
        for p in &mut c.points {
            let q = self.point([p.x.into(), p.y.into(), p.z.into()]);
            *p = Point3::new(q[0] as f32, q[1] as f32, q[2] as f32);
        }
        c
    }

    fn region(self, outline: &[[f64; 2]], area_m2: f64) -> RoomRegion {
        let polygon_in_world = outline.iter().map(|p| Point3::from(self.point([p[0], p[1], 0.0]))).collect();
        RoomRegion { polygon_in_world, area_m2 }
    }

    fn world_up(self) -> WorldUp {
        match self {
            Up::Z => WorldUp::z_up(),
            Up::Y => WorldUp::y_up(),
        }
    }
}

fn observation(chunk: u32, frame: u32) -> Observation {
    Observation {
        chunk,
        frame_index: frame,
        frame_name: format!("frame{frame:06}"),
        bbox_px: [10.0, 20.0, 110.0, 220.0],
        mask_pixels: 900,
        num_points: 400,
    }
}

/// The hostile label: it tries to close the script the data sits in.
pub const HOSTILE_LABEL: &str = "spice jar </script><!-- & \"x\"";

/// The flat. Objects: table, 2 chairs, fridge, cup, spice jar (kitchen); sofa (yawed), tv, lamp, rug
/// (living room); a box in no room. Both rooms have regions of floor, as the engine's room segmentation
/// gives them: the kitchen's a rectangle with a corner cut off (6 corners), the living room's an L
/// (6 corners); a doorway 0.9 m wide joins them at x = 4.
pub fn flat() -> SceneGraph {
    flat_with(Up::Z)
}

/// [`flat`], with the given up axis.
pub fn flat_with(axis: Up) -> SceneGraph {
    let config = GraphConfig { world_up: axis.world_up(), ..GraphConfig::default() };
    let mut g = SceneGraph::new(config).expect("valid config");
    let aabb = |min, max| ObjectGeometry::from_aabb(axis.aabb(min, max));
    g.building_mut().name = "fixture flat".into();
    let kitchen =
        g.insert_room(RoomNode::new("kitchen").with_extent(axis.aabb([0.0, 0.0, 0.0], [4.0, 3.5, 2.6])));
    let living =
        g.insert_room(RoomNode::new("living room").with_extent(axis.aabb([4.0, 0.0, 0.0], [9.0, 4.5, 2.6])));
    let up = g.config().world_up;
    let mut cloud_object = |label: &str, category: &str, center, size, yaw, rgb| {
        let cloud = axis.cloud(box_surface(center, size, yaw, rgb, 0.05));
        g.insert_object(
            ObjectNode::from_cloud(label, cloud, up)
                .expect("finite cloud")
                .with_category(category)
                .with_description(&format!("a {label}"))
                .with_source(0, 1)
                .with_observation(observation(0, 4))
                .with_observation(observation(1, 12))
                .with_confidence(0.85),
        )
    };
    let table = cloud_object("table", "furniture", [2.0, 1.6, 0.375], [1.4, 0.8, 0.75], 0.0, [150, 100, 60]);
    let chair1 = cloud_object("chair", "furniture", [2.0, 0.8, 0.45], [0.45, 0.45, 0.9], 0.0, [90, 60, 40]);
    let chair2 = cloud_object("chair", "furniture", [2.0, 2.45, 0.45], [0.45, 0.45, 0.9], 0.0, [90, 60, 40]);
    let fridge = cloud_object("fridge", "appliance", [0.4, 3.0, 0.9], [0.7, 0.7, 1.8], 0.0, [220, 220, 225]);
    let sofa = cloud_object("sofa", "furniture", [6.5, 1.2, 0.4], [2.0, 0.9, 0.8], 20.0, [60, 90, 160]);
    let lamp = cloud_object("floor lamp", "lighting", [8.4, 0.5, 0.8], [0.3, 0.3, 1.6], 0.0, [230, 200, 120]);
    let cup = g.insert_object(
        ObjectNode::new("cup", aabb([1.9, 1.5, 0.75], [1.98, 1.58, 0.85]))
            .with_category("tableware")
            .with_source(1, 3)
            .with_confidence(0.7),
    );
    let jar = g.insert_object(
        ObjectNode::new(HOSTILE_LABEL, aabb([2.4, 1.7, 0.75], [2.5, 1.8, 0.9]))
            .with_description("<b>not bold</b> & <i>not italic</i>"),
    );
    let tv = g.insert_object(
        ObjectNode::new("tv", aabb([6.0, 4.2, 0.6], [7.2, 4.3, 1.3])).with_category("electronics"),
    );
    let rug = g.insert_object(
        ObjectNode::new("rug", aabb([5.5, 2.2, 0.0], [7.5, 3.6, 0.02])).with_category("textile"),
    );
    g.insert_object(ObjectNode::new("box", aabb([9.6, 5.0, 0.0], [10.0, 5.4, 0.4])));
    for (o, r) in [
        (table, kitchen),
        (chair1, kitchen),
        (chair2, kitchen),
        (fridge, kitchen),
        (cup, kitchen),
        (jar, kitchen),
    ] {
        g.set_object_room(o, Some(r)).expect("known ids");
    }
    for (o, r) in [(sofa, living), (tv, living), (lamp, living), (rug, living)] {
        g.set_object_room(o, Some(r)).expect("known ids");
    }
    let mut rel = |s, p: &str, o, support, status| {
        g.add_relation(s, p, o, support).expect("known ids");
        g.set_predicate_status(s, o, p, status).expect("known relation");
    };
    rel(cup, "on", table, 3, CheckStatus::Consistent);
    rel(jar, "on", table, 1, CheckStatus::Consistent);
    rel(chair1, "next to", table, 2, CheckStatus::Unchecked);
    rel(chair2, "next to", table, 2, CheckStatus::Unchecked);
    rel(tv, "facing", sofa, 2, CheckStatus::Indeterminate);
    rel(lamp, "next to", sofa, 1, CheckStatus::Consistent);
    rel(sofa, "on", rug, 1, CheckStatus::Contradicted);
    rel(cup, "inside", fridge, 1, CheckStatus::Contradicted);
    for id in [table, sofa, fridge] {
        g.refresh_relation_distances(id).expect("known object");
    }
    g.room_mut(kitchen).expect("kitchen").region = Some(
        axis.region(&[[0.05, 0.05], [3.95, 0.05], [3.95, 2.8], [3.0, 2.8], [3.0, 3.45], [0.05, 3.45]], 12.64),
    );
    g.room_mut(living).expect("living room").region = Some(
        axis.region(&[[4.05, 0.05], [8.95, 0.05], [8.95, 3.2], [8.0, 3.2], [8.0, 4.45], [4.05, 4.45]], 20.37),
    );
    let door = Doorway { position_in_world: Point3::from(axis.point([4.0, 1.4, 0.0])), width_m: 0.9 };
    g.set_room_edge(kitchen, living, 1, Some(door)).expect("known rooms");
    g
}

/// A bigger synthetic flat of `n` objects (for page-size checks): a grid of boxes with clouds of
/// `points_per_object` points (at most 4096 survive the graph's cap), in four rooms, each related to its
/// neighbour.
pub fn many(n: usize, points_per_object: usize) -> SceneGraph {
    let mut g = SceneGraph::new(GraphConfig::default()).expect("default config");
    let rooms: Vec<_> = ["kitchen", "living room", "bedroom", "bathroom"]
        .iter()
        .map(|t| g.insert_room(RoomNode::new(t)))
        .collect();
    let up = g.config().world_up;
    let mut ids = Vec::new();
    for i in 0..n {
        let (x, y) = ((i % 10) as f32, (i / 10) as f32);
        let mut cloud = PointCloud::with_capacity(points_per_object, true);
        // A 3 cm lattice (coarser than the graph's 2 cm voxels, so no point is merged away), 16 x 16 a layer.
        for k in 0..points_per_object {
            let (a, b, c) = (k % 16, (k / 16) % 16, k / 256);
            cloud.points.push(Point3::new(x + 0.03 * a as f32, y + 0.03 * b as f32, 0.03 * c as f32));
            cloud.colors.push([(k % 255) as u8, 100, 150]);
        }
        let node = if points_per_object > 0 {
            ObjectNode::from_cloud(&format!("object {i}"), cloud, up).expect("finite cloud")
        } else {
            ObjectNode::new(
                &format!("object {i}"),
                aabb([x.into(), y.into(), 0.0], [f64::from(x) + 0.5, f64::from(y) + 0.5, 0.8]),
            )
        };
        let id = g.insert_object(
            node.with_category("thing")
                .with_description("a thing in a synthetic flat")
                .with_source(i as u32 / 5, i as u32 % 5)
                .with_observation(observation(i as u32 / 5, i as u32)),
        );
        g.set_object_room(id, Some(rooms[i * rooms.len() / n.max(1)])).expect("known ids");
        ids.push(id);
    }
    for w in ids.windows(2) {
        g.add_relation(w[0], "next to", w[1], 1).expect("known ids");
    }
    g
}
