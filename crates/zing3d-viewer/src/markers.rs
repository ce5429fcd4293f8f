//! The graph as ROS 2 markers (`visualization_msgs/MarkerArray` in MCAP), for Foxglove and RViz over
//! the bag it was built from: the page's view model (boxes, colours, room outlines, doorways, live
//! relations) turned into `zing3d-ros`'s marker scene.

use nalgebra::{Matrix3, UnitQuaternion, Vector3};
use zing3d_graph::SceneGraph;
use zing3d_ros::{MarkerBox, MarkerDoorway, MarkerLine, MarkerRoom, MarkerScene};

use crate::error::{Result, ViewerError};
use crate::model::{ModelOptions, build_view_model};

/// How the markers are written.
#[derive(Debug, Clone, PartialEq)]
pub struct MarkerOptions {
    /// The TF frame of the graph's world (`map`).
    pub frame_id: String,
    /// The messages' stamp, nanoseconds (0: the start of the bag's clock).
    pub stamp_ns: i64,
    /// A query result (`zing3d query --json`): its path and goal are drawn.
    pub query: Option<serde_json::Value>,
}

impl Default for MarkerOptions {
    fn default() -> Self {
        Self { frame_id: "map".into(), stamp_ns: 0, query: None }
    }
}

/// How far above the floor room outlines and doorway bars are drawn, metres.
const ROOM_OUTLINE_LIFT_M: f64 = 0.02;
/// How far above the floor a doorway's label is, metres.
const DOORWAY_LABEL_HEIGHT_M: f64 = 0.4;
/// The doorways' colour (the page's `DOORWAY_COLOR`).
const DOORWAY_COLOR: &str = "#f2ede2";

fn rgba(hex: &str, alpha: f32) -> [f32; 4] {
    let v = u32::from_str_radix(hex.trim_start_matches('#'), 16).unwrap_or(0x00ff_ffff);
    let c = |shift: u32| ((v >> shift) & 0xff) as f32 / 255.0;
    [c(16), c(8), c(0), alpha]
}

/// Centre, size and rotation of a box from its eight corners (bottom four in order, then the top).
fn box_of(corners: &[[f64; 3]]) -> Option<([f64; 3], [f64; 3], [f64; 4])> {
    let p: Vec<Vector3<f64>> = corners.iter().map(|c| Vector3::from(*c)).collect();
    if p.len() != 8 {
        return None;
    }
    let centre = p.iter().sum::<Vector3<f64>>() / 8.0;
    let (mut a, mut b, up) = (p[1] - p[0], p[3] - p[0], p[4] - p[0]);
    if a.cross(&b).dot(&up) < 0.0 {
        std::mem::swap(&mut a, &mut b);
    }
    let size = [a.norm(), b.norm(), up.norm()];
    let axes = [a, b, up].map(|v| v.try_normalize(1e-9));
    let [Some(x), Some(y), Some(z)] = axes else {
        return Some(([centre.x, centre.y, centre.z], size, [0.0, 0.0, 0.0, 1.0]));
    };
    let rotation =
        UnitQuaternion::from_rotation_matrix(&zing3d_geometry::nearest_rotation(&Matrix3::from_columns(&[
            x, y, z,
        ])));
    Some(([centre.x, centre.y, centre.z], size, [rotation.i, rotation.j, rotation.k, rotation.w]))
}

fn points_of(value: Option<&serde_json::Value>) -> Vec<[f64; 3]> {
    let Some(serde_json::Value::Array(items)) = value else { return Vec::new() };
    items
        .iter()
        .filter_map(|p| {
            let a = p.as_array()?;
            Some([a.first()?.as_f64()?, a.get(1)?.as_f64()?, a.get(2)?.as_f64()?])
        })
        .collect()
}

/// The graph's markers scene (boxes, labels, relation lines, room footprints, a query's path).
///
/// # Errors
/// [`ViewerError::Options`] when the query result is not one of `zing3d query --json`.
pub fn marker_scene(graph: &SceneGraph, graph_json: &str, options: &MarkerOptions) -> Result<MarkerScene> {
    let model = build_view_model(graph, &ModelOptions { include_clouds: false, max_cloud_points: 0 });
    let up = Vector3::from(model.world_up);
    let raise = |p: [f64; 3], by: f64| [p[0] + up.x * by, p[1] + up.y * by, p[2] + up.z * by];
    let mut centroids = std::collections::BTreeMap::new();
    let mut boxes = Vec::new();
    for o in &model.objects {
        let (Some(corners), Some(centroid)) = (&o.corners, o.centroid) else { continue };
        let Some((centre, size, rotation_xyzw)) = box_of(corners) else { continue };
        centroids.insert(o.id, centroid);
        boxes.push(MarkerBox {
            id: i32::try_from(o.id).unwrap_or(i32::MAX),
            label: format!("{} #{}", o.label, o.id),
            centre,
            size,
            rotation_xyzw,
            label_at: raise(centre, size[2] / 2.0 + 0.12),
            color: rgba(&o.color, 0.45),
        });
    }
    let relations = model
        .relations
        .iter()
        .filter(|r| r.status != "contradicted")
        .filter_map(|r| {
            let (from, to) = (*centroids.get(&r.source)?, *centroids.get(&r.target)?);
            let live: Vec<&str> =
                r.predicates.iter().filter(|p| p.2 != "contradicted").map(|p| p.0.as_str()).collect();
            Some(MarkerLine { from, to, label: live.join(", ") })
        })
        .collect();
    // A room's outline: its region of floor (a little above the floor, so the floor does not hide it),
    // else its extent's footprint; the writer closes it.
    let rooms = model
        .rooms
        .iter()
        .filter_map(|r| {
            let (outline, mid): (Vec<[f64; 3]>, [f64; 3]) = match &r.region {
                Some(g) => (g.polygon.iter().map(|p| raise(*p, ROOM_OUTLINE_LIFT_M)).collect(), g.centroid),
                None => {
                    let outline: Vec<[f64; 3]> = r.corners.as_ref()?.iter().take(4).copied().collect();
                    let n = outline.len().max(1) as f64;
                    (outline.clone(), [0, 1, 2].map(|k| outline.iter().map(|p| p[k]).sum::<f64>() / n))
                }
            };
            Some(MarkerRoom {
                id: i32::try_from(r.id).unwrap_or(i32::MAX),
                name: r.name.clone(),
                outline,
                label_at: raise(mid, 0.05),
                color: rgba(&r.color, 1.0),
            })
        })
        .collect();
    let doorways = model
        .doorways
        .iter()
        .enumerate()
        .map(|(i, d)| MarkerDoorway {
            id: i32::try_from(i).unwrap_or(i32::MAX),
            label: d.label.clone(),
            ends: d.ends.map(|e| raise(e, ROOM_OUTLINE_LIFT_M)),
            label_at: raise(d.position, DOORWAY_LABEL_HEIGHT_M),
            color: rgba(DOORWAY_COLOR, 1.0),
        })
        .collect();
    let stairs = model
        .stairs
        .iter()
        .enumerate()
        .map(|(i, st)| {
            let mid = [0, 1, 2].map(|a| (st.bottom[a] + st.top[a]) / 2.0);
            MarkerDoorway {
                id: i32::try_from(i).unwrap_or(i32::MAX),
                label: st.label.clone(),
                ends: [raise(st.bottom, ROOM_OUTLINE_LIFT_M), raise(st.top, ROOM_OUTLINE_LIFT_M)],
                label_at: raise(mid, DOORWAY_LABEL_HEIGHT_M),
                color: rgba(DOORWAY_COLOR, 1.0),
            }
        })
        .collect();
    let (path, goal) = match &options.query {
        None => (Vec::new(), None),
        Some(q) => {
            if !q.get("goal").is_some_and(|g| g.is_object()) {
                return Err(ViewerError::Options(
                    "the query result has no goal (is it `zing3d query --json`?)".into(),
                ));
            }
            let target = q.get("target").and_then(|t| t.get("position").or_else(|| t.get("point")));
            let goal = points_of(Some(&serde_json::Value::Array(target.into_iter().cloned().collect())))
                .first()
                .copied();
            let goal_id =
                q["goal"].get("id").and_then(serde_json::Value::as_u64).and_then(|id| u32::try_from(id).ok());
            (points_of(q.get("path")), goal.or_else(|| goal_id.and_then(|id| centroids.get(&id).copied())))
        }
    };
    Ok(MarkerScene {
        frame_id: options.frame_id.clone(),
        stamp_ns: options.stamp_ns,
        boxes,
        relations,
        rooms,
        doorways,
        stairs,
        path,
        goal,
        graph_json: graph_json.to_owned(),
    })
}

/// The graph (the text of its `graph.json`) as an MCAP file of ROS 2 markers and the graph's JSON.
///
/// # Errors
/// When the text is not a zing3d graph, the options are bad, or writing fails.
pub fn ros_markers(graph_json: &str, options: &MarkerOptions) -> Result<Vec<u8>> {
    if options.frame_id.trim().is_empty() {
        return Err(ViewerError::Options("the markers' frame id is empty".into()));
    }
    let graph = SceneGraph::from_json_str(graph_json)?;
    let scene = marker_scene(&graph, graph_json, options)?;
    zing3d_ros::write_markers(&scene).map_err(|e| ViewerError::Options(e.to_string()))
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::fixtures::fixture_graph;

    #[test]
    fn every_object_has_a_box_its_label_and_live_relations_a_line() {
        let graph = fixture_graph();
        let json = graph.to_json_string(&zing3d_graph::SaveOptions::default()).expect("json");
        let scene = marker_scene(&graph, &json, &MarkerOptions::default()).expect("scene");
        assert_eq!(scene.boxes.len(), graph.num_objects());
        for b in &scene.boxes {
            let node =
                graph.objects().find(|(id, _)| i32::try_from(id.0).ok() == Some(b.id)).expect("object").1;
            assert!(b.label.starts_with(node.label()));
            assert!(b.size.iter().all(|s| s.is_finite() && *s >= 0.0));
            let c = node.bbox().center();
            let off =
                ((b.centre[0] - c.x).powi(2) + (b.centre[1] - c.y).powi(2) + (b.centre[2] - c.z).powi(2))
                    .sqrt();
            assert!(
                node.gravity_box().is_some() || off < 1e-3,
                "an axis-aligned box keeps its centre: {off}"
            );
        }
        assert_eq!(scene.relations.len(), graph.num_live_relations());
        // The kitchen's outline is its region (six corners, lifted off the floor), the living room's
        // the footprint of its extent.
        let outlines: Vec<usize> = scene.rooms.iter().map(|r| r.outline.len()).collect();
        assert_eq!(outlines, [6, 4]);
        assert_eq!(scene.rooms[0].outline[1], [3.0, 0.0, ROOM_OUTLINE_LIFT_M]);
        assert_eq!(scene.rooms[0].label_at, [1.625, 1.375, 0.05]);
        assert_eq!(scene.rooms[0].color, rgba("#4e79a7", 1.0), "in the room's colour");
        assert_eq!(scene.doorways.len(), 1);
        let d = &scene.doorways[0];
        assert_eq!(d.ends, [[3.0, 0.55, ROOM_OUTLINE_LIFT_M], [3.0, 1.45, ROOM_OUTLINE_LIFT_M]]);
        assert_eq!(d.label, "doorway 0.9 m: kitchen #1 - living room");
        assert!(scene.path.is_empty() && scene.goal.is_none());
        assert!(scene.stairs.is_empty(), "one storey, no stairs");
    }

    #[test]
    fn stairs_are_a_line_from_foot_to_head_with_their_label() {
        use zing3d_geometry::nalgebra::Point3;
        use zing3d_graph::{FloorNode, Stair};
        let mut graph = fixture_graph();
        let floor = |index: u32, height_m: f64| FloorNode { index, height_m, ceiling_m: None, map: None };
        let stair = Stair {
            lower: 0,
            upper: 1,
            bottom_in_world: Point3::new(1.0, -0.5, 0.0),
            top_in_world: Point3::new(5.0, -0.5, 2.8),
            traversals: 2,
        };
        graph.set_floor_layer(vec![floor(0, 0.0), floor(1, 2.8)], vec![stair]).expect("valid layer");
        let json = graph.to_json_string(&zing3d_graph::SaveOptions::default()).expect("json");
        let scene = marker_scene(&graph, &json, &MarkerOptions::default()).expect("scene");
        assert_eq!(scene.stairs.len(), 1);
        let st = &scene.stairs[0];
        assert_eq!(st.ends, [[1.0, -0.5, ROOM_OUTLINE_LIFT_M], [5.0, -0.5, 2.8 + ROOM_OUTLINE_LIFT_M]]);
        assert_eq!(st.label, "stairs: floor 0 - floor 1");
        assert_eq!(st.label_at, [3.0, -0.5, 1.4 + DOORWAY_LABEL_HEIGHT_M]);
    }

    #[test]
    fn a_query_result_adds_its_path_and_goal_and_a_bad_one_is_refused() {
        let graph = fixture_graph();
        let json = graph.to_json_string(&zing3d_graph::SaveOptions::default()).expect("json");
        let (id, _) = graph.objects().next().expect("an object");
        let query = serde_json::json!({"goal": {"id": id.0}, "path": [[0.0, 0.0, 0.0], [1.0, 0.5, 0.0]]});
        let options = MarkerOptions { query: Some(query), ..MarkerOptions::default() };
        let scene = marker_scene(&graph, &json, &options).expect("scene");
        assert_eq!(scene.path, vec![[0.0, 0.0, 0.0], [1.0, 0.5, 0.0]]);
        assert!(scene.goal.is_some());
        let bad = MarkerOptions { query: Some(serde_json::json!({"path": []})), ..MarkerOptions::default() };
        assert!(marker_scene(&graph, &json, &bad).is_err());
        assert!(
            ros_markers(&json, &MarkerOptions { frame_id: " ".into(), ..MarkerOptions::default() }).is_err()
        );
        assert!(
            ros_markers(&json, &MarkerOptions::default())
                .expect("bytes")
                .starts_with(&[0x89, b'M', b'C', b'A', b'P'])
        );
    }

    #[test]
    fn a_box_from_corners_has_their_centre_size_and_axes() {
        let corners = [
            [0.0, 0.0, 0.0],
            [2.0, 0.0, 0.0],
            [2.0, 1.0, 0.0],
            [0.0, 1.0, 0.0],
            [0.0, 0.0, 3.0],
            [2.0, 0.0, 3.0],
            [2.0, 1.0, 3.0],
            [0.0, 1.0, 3.0],
        ];
        let (centre, size, q) = box_of(&corners).expect("a box");
        assert_eq!(centre, [1.0, 0.5, 1.5]);
        assert_eq!(size, [2.0, 1.0, 3.0]);
        assert!((q[3].abs() - 1.0).abs() < 1e-12, "axis-aligned: {q:?}");
        assert!(box_of(&corners[..4]).is_none());
    }
}
