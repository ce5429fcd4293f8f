//! A scene written as ROS 2 `visualization_msgs/MarkerArray` in an MCAP file (profile `ros2`, CDR
//! messages, `ros2msg` schemas with the Humble definitions), plus the graph itself as JSON in a
//! `std_msgs/String`, so that Foxglove or RViz shows the graph over the original bag.

use std::collections::BTreeMap;
use std::io::Cursor;

use crate::cdr::CdrWriter;
use crate::error::{Result, RosError};

/// The topic of the markers.
pub const MARKERS_TOPIC: &str = "/zing3d/markers";
/// The topic of the graph's JSON.
pub const GRAPH_TOPIC: &str = "/zing3d/graph";

/// An object: a box and its label.
#[derive(Debug, Clone, PartialEq)]
pub struct MarkerBox {
    /// The marker id (the object's id).
    pub id: i32,
    /// The text shown above it.
    pub label: String,
    /// The box centre, world frame.
    pub centre: [f64; 3],
    /// Full extents along the box's axes, metres.
    pub size: [f64; 3],
    /// The box's rotation, `[x, y, z, w]`.
    pub rotation_xyzw: [f64; 4],
    /// Where the label goes.
    pub label_at: [f64; 3],
    /// RGBA, 0..1.
    pub color: [f32; 4],
}

/// A relation: a line between two objects, with its predicate at the middle.
#[derive(Debug, Clone, PartialEq)]
pub struct MarkerLine {
    /// One end.
    pub from: [f64; 3],
    /// The other end.
    pub to: [f64; 3],
    /// The predicate.
    pub label: String,
}

/// A room: its outline on the floor and its name.
#[derive(Debug, Clone, PartialEq)]
pub struct MarkerRoom {
    /// The marker id (the room's id).
    pub id: i32,
    /// The name shown.
    pub name: String,
    /// The outline's corners in order (closed by the writer).
    pub outline: Vec<[f64; 3]>,
    /// Where the name goes.
    pub label_at: [f64; 3],
    /// RGBA, 0..1.
    pub color: [f32; 4],
}

/// A doorway between two rooms: a bar across the opening, and its label.
#[derive(Debug, Clone, PartialEq)]
pub struct MarkerDoorway {
    /// The marker id (the doorway's index).
    pub id: i32,
    /// The text shown ("doorway 0.8 m: kitchen #1 - hallway #1").
    pub label: String,
    /// The two ends of the bar, world frame (the opening's width apart).
    pub ends: [[f64; 3]; 2],
    /// Where the label goes.
    pub label_at: [f64; 3],
    /// RGBA, 0..1.
    pub color: [f32; 4],
}

/// Everything the markers show.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct MarkerScene {
    /// The frame the scene is in (`map`).
    pub frame_id: String,
    /// The stamp of the messages, nanoseconds.
    pub stamp_ns: i64,
    /// Objects.
    pub boxes: Vec<MarkerBox>,
    /// Relations.
    pub relations: Vec<MarkerLine>,
    /// Rooms.
    pub rooms: Vec<MarkerRoom>,
    /// Doorways between rooms.
    pub doorways: Vec<MarkerDoorway>,
    /// Stairs between storeys: the same shape as a doorway, a line from the foot (`ends[0]`, on the
    /// lower floor) to the head (`ends[1]`, on the upper one) and its label ("stairs: floor 0 -
    /// floor 1"); namespaces `stairs` and `stair_labels`.
    pub stairs: Vec<MarkerDoorway>,
    /// A planned path, in order (empty: none).
    pub path: Vec<[f64; 3]>,
    /// A query's goal point.
    pub goal: Option<[f64; 3]>,
    /// The graph as JSON, for the graph topic.
    pub graph_json: String,
}

const SEP: &str = "================================================================================";

const MARKER_DEF: &str = "int32 ARROW=0\nint32 CUBE=1\nint32 SPHERE=2\nint32 CYLINDER=3\nint32 LINE_STRIP=4\nint32 LINE_LIST=5\nint32 CUBE_LIST=6\nint32 SPHERE_LIST=7\nint32 POINTS=8\nint32 TEXT_VIEW_FACING=9\nint32 MESH_RESOURCE=10\nint32 TRIANGLE_LIST=11\nint32 ADD=0\nint32 MODIFY=0\nint32 DELETE=2\nint32 DELETEALL=3\nstd_msgs/Header header\nstring ns\nint32 id\nint32 type\nint32 action\ngeometry_msgs/Pose pose\ngeometry_msgs/Vector3 scale\nstd_msgs/ColorRGBA color\nbuiltin_interfaces/Duration lifetime\nbool frame_locked\ngeometry_msgs/Point[] points\nstd_msgs/ColorRGBA[] colors\nstring texture_resource\nsensor_msgs/CompressedImage texture\nUVCoordinate[] uv_coordinates\nstring text\nstring mesh_resource\nMeshFile mesh_file\nbool mesh_use_embedded_materials";

/// The concatenated definition of `visualization_msgs/msg/MarkerArray`, as rosbag2 stores it.
fn marker_array_schema() -> String {
    let deps: [(&str, &str); 11] = [
        ("visualization_msgs/Marker", MARKER_DEF),
        ("std_msgs/Header", "builtin_interfaces/Time stamp\nstring frame_id"),
        ("builtin_interfaces/Time", "int32 sec\nuint32 nanosec"),
        ("geometry_msgs/Pose", "Point position\nQuaternion orientation"),
        ("geometry_msgs/Point", "float64 x\nfloat64 y\nfloat64 z"),
        ("geometry_msgs/Quaternion", "float64 x 0\nfloat64 y 0\nfloat64 z 0\nfloat64 w 1"),
        ("geometry_msgs/Vector3", "float64 x\nfloat64 y\nfloat64 z"),
        ("std_msgs/ColorRGBA", "float32 r\nfloat32 g\nfloat32 b\nfloat32 a"),
        ("builtin_interfaces/Duration", "int32 sec\nuint32 nanosec"),
        ("sensor_msgs/CompressedImage", "std_msgs/Header header\nstring format\nuint8[] data"),
        ("visualization_msgs/UVCoordinate", "float32 u\nfloat32 v"),
    ];
    let mut out = String::from("visualization_msgs/Marker[] markers\n");
    for (name, def) in
        deps.iter().chain([("visualization_msgs/MeshFile", "string filename\nuint8[] data")].iter())
    {
        out.push_str(&format!("{SEP}\nMSG: {name}\n{def}\n"));
    }
    out
}

mod kind {
    pub const CUBE: i32 = 1;
    pub const SPHERE: i32 = 2;
    pub const LINE_STRIP: i32 = 4;
    pub const LINE_LIST: i32 = 5;
    pub const TEXT_VIEW_FACING: i32 = 9;
    pub const ADD: i32 = 0;
    pub const DELETEALL: i32 = 3;
}

/// One marker's fields (the texture and mesh fields are written empty).
#[derive(Debug, Clone)]
struct Marker<'a> {
    ns: &'a str,
    id: i32,
    kind: i32,
    action: i32,
    position: [f64; 3],
    orientation_xyzw: [f64; 4],
    scale: [f64; 3],
    color: [f32; 4],
    points: Vec<[f64; 3]>,
    text: &'a str,
}

impl<'a> Marker<'a> {
    fn new(ns: &'a str, id: i32, kind: i32) -> Self {
        Self {
            ns,
            id,
            kind,
            action: kind::ADD,
            position: [0.0; 3],
            orientation_xyzw: [0.0, 0.0, 0.0, 1.0],
            scale: [1.0; 3],
            color: [1.0; 4],
            points: Vec::new(),
            text: "",
        }
    }

    fn write(&self, w: &mut CdrWriter, frame_id: &str, stamp_ns: i64) {
        header(w, frame_id, stamp_ns);
        w.string(self.ns);
        w.i32(self.id);
        w.i32(self.kind);
        w.i32(self.action);
        self.position
            .iter()
            .chain(self.orientation_xyzw.iter())
            .chain(self.scale.iter())
            .for_each(|v| w.f64(*v));
        self.color.iter().for_each(|v| w.f32(*v));
        w.i32(0); // lifetime: forever
        w.u32(0);
        w.bool(false); // frame_locked
        w.count(self.points.len());
        self.points.iter().flatten().for_each(|v| w.f64(*v));
        w.count(0); // colors
        w.string(""); // texture_resource
        header(w, "", 0); // texture
        w.string("");
        w.bytes(&[]);
        w.count(0); // uv_coordinates
        w.string(self.text);
        w.string(""); // mesh_resource
        w.string(""); // mesh_file
        w.bytes(&[]);
        w.bool(false);
    }
}

fn header(w: &mut CdrWriter, frame_id: &str, stamp_ns: i64) {
    w.i32(i32::try_from(stamp_ns.div_euclid(1_000_000_000)).unwrap_or(i32::MAX));
    w.u32(u32::try_from(stamp_ns.rem_euclid(1_000_000_000)).unwrap_or(0));
    w.string(frame_id);
}

fn finite(v: &[f64]) -> bool {
    v.iter().all(|x| x.is_finite())
}

/// The scene's markers, in the order they are written.
/// A line with its label per doorway or stair (skipping any with a non-finite point): the lines in
/// namespace `ns.0`, `width` m wide, the labels in `ns.1`, `text` m high.
fn labelled_lines<'a>(
    out: &mut Vec<Marker<'a>>,
    lines: &'a [MarkerDoorway],
    ns: (&'static str, &'static str),
    width: f64,
    text: f64,
) {
    for d in lines.iter().filter(|d| d.ends.iter().all(|p| finite(p)) && finite(&d.label_at)) {
        out.push(Marker {
            scale: [width, 0.0, 0.0],
            color: d.color,
            points: d.ends.to_vec(),
            ..Marker::new(ns.0, d.id, kind::LINE_STRIP)
        });
        out.push(Marker {
            position: d.label_at,
            scale: [text; 3],
            color: d.color,
            text: &d.label,
            ..Marker::new(ns.1, d.id, kind::TEXT_VIEW_FACING)
        });
    }
}

fn markers(scene: &MarkerScene) -> Vec<Marker<'_>> {
    let mut out = vec![Marker { action: kind::DELETEALL, ..Marker::new("", 0, 0) }];
    for b in scene.boxes.iter().filter(|b| finite(&b.centre) && finite(&b.size) && finite(&b.rotation_xyzw)) {
        out.push(Marker {
            position: b.centre,
            orientation_xyzw: b.rotation_xyzw,
            scale: b.size.map(|s| s.max(0.01)),
            color: b.color,
            ..Marker::new("objects", b.id, kind::CUBE)
        });
        out.push(Marker {
            position: b.label_at,
            scale: [0.12; 3],
            text: &b.label,
            ..Marker::new("labels", b.id, kind::TEXT_VIEW_FACING)
        });
    }
    let lines: Vec<&MarkerLine> =
        scene.relations.iter().filter(|l| finite(&l.from) && finite(&l.to)).collect();
    if !lines.is_empty() {
        out.push(Marker {
            scale: [0.01, 0.0, 0.0],
            color: [0.85, 0.85, 0.85, 0.9],
            points: lines.iter().flat_map(|l| [l.from, l.to]).collect(),
            ..Marker::new("relations", 0, kind::LINE_LIST)
        });
        for (i, l) in lines.iter().enumerate() {
            let mid = [0, 1, 2].map(|k| (l.from[k] + l.to[k]) / 2.0);
            out.push(Marker {
                position: mid,
                scale: [0.07; 3],
                color: [0.85, 0.85, 0.85, 1.0],
                text: &l.label,
                ..Marker::new("relation_labels", i32::try_from(i).unwrap_or(i32::MAX), kind::TEXT_VIEW_FACING)
            });
        }
    }
    for r in scene.rooms.iter().filter(|r| r.outline.len() >= 2 && r.outline.iter().all(|p| finite(p))) {
        let mut points = r.outline.clone();
        points.push(r.outline[0]);
        out.push(Marker {
            scale: [0.03, 0.0, 0.0],
            color: r.color,
            points,
            ..Marker::new("rooms", r.id, kind::LINE_STRIP)
        });
        out.push(Marker {
            position: r.label_at,
            scale: [0.25; 3],
            color: r.color,
            text: &r.name,
            ..Marker::new("room_labels", r.id, kind::TEXT_VIEW_FACING)
        });
    }
    labelled_lines(&mut out, &scene.doorways, ("doorways", "doorway_labels"), 0.08, 0.12);
    labelled_lines(&mut out, &scene.stairs, ("stairs", "stair_labels"), 0.12, 0.15);
    if scene.path.len() >= 2 && scene.path.iter().all(|p| finite(p)) {
        out.push(Marker {
            scale: [0.04, 0.0, 0.0],
            color: [0.1, 0.9, 0.3, 1.0],
            points: scene.path.clone(),
            ..Marker::new("path", 0, kind::LINE_STRIP)
        });
    }
    if let Some(goal) = scene.goal.filter(|g| finite(g)) {
        out.push(Marker {
            position: goal,
            scale: [0.2; 3],
            color: [0.1, 0.9, 0.3, 1.0],
            ..Marker::new("goal", 0, kind::SPHERE)
        });
    }
    out
}

/// Writes the scene as one MCAP file (zstd chunks): the markers on [`MARKERS_TOPIC`] and the graph on
/// [`GRAPH_TOPIC`], both at the scene's stamp.
///
/// # Errors
/// [`RosError::Write`] if the MCAP writer fails.
pub fn write_markers(scene: &MarkerScene) -> Result<Vec<u8>> {
    let err = |e: mcap::McapError| RosError::Write(e.to_string());
    let options = mcap::WriteOptions::new()
        .profile("ros2")
        .library("zing3d")
        .compression(Some(mcap::Compression::Zstd));
    let mut writer = options.create(Cursor::new(Vec::new())).map_err(err)?;
    let no_metadata = BTreeMap::new();
    let array = writer
        .add_schema("visualization_msgs/msg/MarkerArray", "ros2msg", marker_array_schema().as_bytes())
        .map_err(err)?;
    let string = writer.add_schema("std_msgs/msg/String", "ros2msg", b"string data\n").map_err(err)?;
    let markers_channel = writer.add_channel(array, MARKERS_TOPIC, "cdr", &no_metadata).map_err(err)?;
    let graph_channel = writer.add_channel(string, GRAPH_TOPIC, "cdr", &no_metadata).map_err(err)?;

    let mut w = CdrWriter::new();
    let all = markers(scene);
    w.count(all.len());
    for m in &all {
        m.write(&mut w, &scene.frame_id, scene.stamp_ns);
    }
    let time = u64::try_from(scene.stamp_ns).unwrap_or(0);
    let message = |channel_id, sequence| mcap::records::MessageHeader {
        channel_id,
        sequence,
        log_time: time,
        publish_time: time,
    };
    writer.write_to_known_channel(&message(markers_channel, 0), &w.finish()).map_err(err)?;
    let mut g = CdrWriter::new();
    g.string(&scene.graph_json);
    writer.write_to_known_channel(&message(graph_channel, 0), &g.finish()).map_err(err)?;
    writer.finish().map_err(err)?;
    Ok(writer.into_inner().into_inner())
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::cdr::CdrReader;
    use crate::container::{MessageReader, scan};

    fn scene() -> MarkerScene {
        MarkerScene {
            frame_id: "map".into(),
            stamp_ns: 1_700_000_000_000_000_000,
            boxes: vec![MarkerBox {
                id: 7,
                label: "sofa".into(),
                centre: [1.0, 2.0, 0.4],
                size: [2.0, 0.9, 0.8],
                rotation_xyzw: [0.0, 0.0, 0.0, 1.0],
                label_at: [1.0, 2.0, 1.0],
                color: [0.2, 0.4, 0.8, 0.4],
            }],
            relations: vec![MarkerLine {
                from: [1.0, 2.0, 0.4],
                to: [3.0, 2.0, 0.4],
                label: "next to".into(),
            }],
            rooms: vec![MarkerRoom {
                id: 1,
                name: "living room".into(),
                outline: vec![[0.0, 0.0, 0.0], [4.0, 0.0, 0.0], [4.0, 4.0, 0.0]],
                label_at: [2.0, 2.0, 0.0],
                color: [1.0, 0.5, 0.0, 1.0],
            }],
            doorways: vec![MarkerDoorway {
                id: 0,
                label: "doorway 0.8 m: living room - hall".into(),
                ends: [[4.0, 1.6, 0.02], [4.0, 2.4, 0.02]],
                label_at: [4.0, 2.0, 0.3],
                color: [0.95, 0.93, 0.88, 1.0],
            }],
            stairs: vec![MarkerDoorway {
                id: 0,
                label: "stairs: floor 0 - floor 1".into(),
                ends: [[5.0, -0.5, 0.0], [9.0, -0.5, 2.8]],
                label_at: [7.0, -0.5, 1.9],
                color: [0.95, 0.93, 0.88, 1.0],
            }],
            path: vec![[0.0, 0.0, 0.0], [1.0, 1.0, 0.0]],
            goal: Some([1.0, 1.0, 0.0]),
            graph_json: "{\"objects\":[]}".into(),
        }
    }

    /// Reads a marker back field by field; returns (ns, id, type, scale, points, text).
    fn read_marker(r: &mut CdrReader<'_>) -> (String, i32, i32, [f64; 3], usize, String) {
        let _ = (r.i32(), r.u32());
        assert_eq!(r.string().expect("frame"), "map");
        let ns = r.string().expect("ns");
        let (id, ty, _action) = (r.i32().expect("id"), r.i32().expect("type"), r.i32().expect("action"));
        let _pose = r.f64_array::<7>().expect("pose");
        let scale = r.f64_array::<3>().expect("scale");
        for _ in 0..4 {
            r.f32().expect("colour");
        }
        let _ = (r.i32(), r.u32(), r.bool());
        let n = r.count(24).expect("points");
        for _ in 0..n {
            r.f64_array::<3>().expect("point");
        }
        assert_eq!(r.count(16), Ok(0));
        r.string().expect("texture resource");
        let _ = (r.i32(), r.u32(), r.string(), r.string(), r.bytes());
        assert_eq!(r.count(8), Ok(0));
        let text = r.string().expect("text");
        let _ = (r.string(), r.string(), r.bytes(), r.bool());
        (ns, id, ty, scale, n, text)
    }

    #[test]
    fn the_markers_file_holds_one_array_of_every_kind_and_the_graph() {
        let bytes = write_markers(&scene()).expect("writes");
        let mut found = Vec::new();
        let summary =
            scan(Cursor::new(&bytes), |c, m, _| found.push((c.topic.clone(), c.type_name.clone(), m)))
                .expect("scan");
        assert!(!summary.truncated);
        assert_eq!(found.len(), 2);
        assert_eq!(found[0].1, "visualization_msgs/msg/MarkerArray");
        let mut reader = MessageReader::new(Cursor::new(&bytes)).expect("reader");
        let payload = reader.payload(found[0].2.location).expect("markers");
        let mut r = CdrReader::new(&payload).expect("cdr");
        let n = r.count(1).expect("count");
        let markers: Vec<_> = (0..n).map(|_| read_marker(&mut r)).collect();
        let kinds: Vec<(&str, i32)> = markers.iter().map(|m| (m.0.as_str(), m.2)).collect();
        assert_eq!(
            kinds,
            [
                ("", 0),
                ("objects", 1),
                ("labels", 9),
                ("relations", 5),
                ("relation_labels", 9),
                ("rooms", 4),
                ("room_labels", 9),
                ("doorways", 4),
                ("doorway_labels", 9),
                ("stairs", 4),
                ("stair_labels", 9),
                ("path", 4),
                ("goal", 2)
            ]
        );
        assert_eq!((markers[1].1, markers[1].3), (7, [2.0, 0.9, 0.8]));
        assert_eq!(markers[2].5, "sofa");
        assert_eq!(markers[3].4, 2, "a line list holds two points per relation");
        assert_eq!(markers[5].4, 4, "the room's outline is closed");
        assert_eq!((markers[7].3[0], markers[7].4), (0.08, 2), "a doorway is a bar of its two ends");
        assert_eq!(markers[8].5, "doorway 0.8 m: living room - hall");
        assert_eq!((markers[9].3[0], markers[9].4), (0.12, 2), "stairs are a line from foot to head");
        assert_eq!(markers[10].5, "stairs: floor 0 - floor 1");
        let graph = reader.payload(found[1].2.location).expect("graph");
        assert_eq!(CdrReader::new(&graph).expect("cdr").string().as_deref(), Ok("{\"objects\":[]}"));
        assert!(marker_array_schema().contains("MSG: visualization_msgs/Marker\nint32 ARROW=0"));
    }

    #[test]
    fn non_finite_geometry_is_left_out_not_written() {
        let mut s = scene();
        s.boxes[0].centre[0] = f64::NAN;
        s.path[1][2] = f64::INFINITY;
        s.doorways[0].ends[1][0] = f64::NAN;
        s.stairs[0].label_at[2] = f64::NAN;
        let kinds: Vec<&str> = markers(&s).iter().map(|m| m.ns).collect();
        assert!(!kinds.contains(&"stairs") && !kinds.contains(&"stair_labels"), "{kinds:?}");
        assert!(!kinds.contains(&"objects") && !kinds.contains(&"path"), "{kinds:?}");
        assert!(!kinds.contains(&"doorways") && !kinds.contains(&"doorway_labels"), "{kinds:?}");
    }
}
