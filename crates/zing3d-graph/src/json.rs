//! The versioned JSON file format (`zing3d-scene-graph`, version 1). `docs/graph.md` documents it field
//! by field.
//!
//! Non-finite floats are written as `null` and read back as NaN (so infinities come back as NaN).

use std::collections::{BTreeMap, BTreeSet};
use std::io::{Read, Write};

use nalgebra::{Point3, Vector3};
use serde::{Deserialize, Deserializer, Serialize, Serializer};
use zing3d_geometry::{Aabb, GravityBox, PointCloud, WorldUp, voxel_downsample_capped};
use zing3d_vocab::normalize_predicate;

use crate::config::GraphConfig;
use crate::error::{GraphError, Result};
use crate::graph::{GraphParts, SceneGraph};
use crate::ids::{ObjectId, RoomId};
use crate::object::{ChunkSource, LabelVotes, ObjectGeometry, ObjectNode, Observation};
use crate::relation::{CheckStatus, PredicateSupport, Relation};
use crate::room::{BuildingNode, Doorway, RoomNode, RoomRegion};

/// The `format` field of a scene-graph file.
pub const FORMAT_NAME: &str = "zing3d-scene-graph";
/// The `version` field this build writes and reads.
pub const FORMAT_VERSION: u32 = 1;

/// How to save a graph.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct SaveOptions {
    /// Write each object's cloud (`cloud` is `null` otherwise, and loads as an empty cloud). Default true.
    pub include_clouds: bool,
    /// Indent the JSON. Default false.
    pub pretty: bool,
}

impl Default for SaveOptions {
    fn default() -> Self {
        Self { include_clouds: true, pretty: false }
    }
}

/// An `f64` written as a number, or `null` when not finite (read back as NaN).
#[derive(Debug, Clone, Copy)]
struct F64(f64);

impl Serialize for F64 {
    fn serialize<S: Serializer>(&self, s: S) -> std::result::Result<S::Ok, S::Error> {
        if self.0.is_finite() { s.serialize_f64(self.0) } else { s.serialize_none() }
    }
}

impl<'de> Deserialize<'de> for F64 {
    fn deserialize<D: Deserializer<'de>>(d: D) -> std::result::Result<Self, D::Error> {
        Ok(F64(Option::<f64>::deserialize(d)?.unwrap_or(f64::NAN)))
    }
}

/// An `f32` written as a number, or `null` when not finite (read back as NaN).
#[derive(Debug, Clone, Copy)]
struct F32(f32);

impl Serialize for F32 {
    fn serialize<S: Serializer>(&self, s: S) -> std::result::Result<S::Ok, S::Error> {
        if self.0.is_finite() { s.serialize_f32(self.0) } else { s.serialize_none() }
    }
}

impl<'de> Deserialize<'de> for F32 {
    fn deserialize<D: Deserializer<'de>>(d: D) -> std::result::Result<Self, D::Error> {
        Ok(F32(Option::<f32>::deserialize(d)?.unwrap_or(f32::NAN)))
    }
}

fn xyz(p: &Point3<f64>) -> [F64; 3] {
    [F64(p.x), F64(p.y), F64(p.z)]
}

fn point(v: &[F64; 3]) -> Point3<f64> {
    Point3::new(v[0].0, v[1].0, v[2].0)
}

#[derive(Debug, Serialize, Deserialize)]
struct FileV1 {
    format: String,
    version: u32,
    world_up: [F64; 3],
    config: FileConfig,
    building: FileBuilding,
    next_object_id: u32,
    next_room_id: u32,
    rooms: Vec<FileRoom>,
    objects: Vec<FileObject>,
    edges: Vec<FileEdge>,
    room_edges: Vec<FileRoomEdge>,
}

#[derive(Debug, Serialize, Deserialize)]
#[serde(default)]
struct FileConfig {
    voxel_size_m: f32,
    max_points_per_object: usize,
    max_descriptions: usize,
    max_observations: usize,
    spatial_cell_m: f64,
}

impl Default for FileConfig {
    fn default() -> Self {
        let c = GraphConfig::default();
        Self {
            voxel_size_m: c.voxel_size_m,
            max_points_per_object: c.max_points_per_object,
            max_descriptions: c.max_descriptions,
            max_observations: c.max_observations,
            spatial_cell_m: c.spatial_cell_m,
        }
    }
}

#[derive(Debug, Serialize, Deserialize)]
struct FileBuilding {
    name: String,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    map: Option<String>,
}

#[derive(Debug, Serialize, Deserialize)]
struct FileAabb {
    min: [F64; 3],
    max: [F64; 3],
}

impl From<&Aabb> for FileAabb {
    fn from(b: &Aabb) -> Self {
        Self { min: xyz(&b.min), max: xyz(&b.max) }
    }
}

impl From<&FileAabb> for Aabb {
    fn from(b: &FileAabb) -> Self {
        // Not `Aabb::new`: that would reorder corners and hide NaNs.
        Aabb { min: point(&b.min), max: point(&b.max) }
    }
}

#[derive(Debug, Serialize, Deserialize)]
struct FileGravityBox {
    center: [F64; 3],
    half_extents: [F64; 3],
    yaw_rad: F64,
    up: [F64; 3],
}

#[derive(Debug, Serialize, Deserialize)]
struct FileRoom {
    id: RoomId,
    room_type: String,
    instance: Option<u32>,
    name: String,
    extent: Option<FileAabb>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    region: Option<FileRegion>,
    #[serde(default)]
    objects: Vec<ObjectId>,
}

#[derive(Debug, Serialize, Deserialize)]
struct FileRegion {
    polygon: Vec<[F64; 3]>,
    area_m2: F64,
}

#[derive(Debug, Serialize, Deserialize)]
struct FileDoorway {
    position: [F64; 3],
    width_m: F64,
}

#[derive(Debug, Serialize, Deserialize)]
struct FileObservation {
    chunk: u32,
    frame_index: u32,
    frame_name: String,
    bbox_px: [F32; 4],
    mask_pixels: u32,
    num_points: u32,
}

#[derive(Debug, Serialize, Deserialize)]
struct FileCloud {
    num_points: usize,
    points: Vec<F32>,
    colors: Vec<u8>,
}

#[derive(Debug, Serialize, Deserialize)]
struct FileObject {
    id: ObjectId,
    label: String,
    category: String,
    room_id: Option<RoomId>,
    centroid: [F64; 3],
    bbox: FileAabb,
    gravity_box: Option<FileGravityBox>,
    confidence: F64,
    label_votes: BTreeMap<String, u32>,
    descriptions: Vec<String>,
    sources: Vec<ChunkSource>,
    observations: Vec<FileObservation>,
    cloud: Option<FileCloud>,
}

#[derive(Debug, Serialize, Deserialize)]
struct FilePredicate {
    predicate: String,
    support: u32,
    status: CheckStatus,
}

#[derive(Debug, Serialize, Deserialize)]
struct FileEdge {
    source: ObjectId,
    target: ObjectId,
    predicates: Vec<String>,
    distance_m: F64,
    closest_distance_m: F64,
    predicate_details: Vec<FilePredicate>,
}

#[derive(Debug, Serialize, Deserialize)]
struct FileRoomEdge {
    source: RoomId,
    target: RoomId,
    traversals: u32,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    doorway: Option<FileDoorway>,
}

fn file_from_graph(g: &SceneGraph, options: &SaveOptions) -> FileV1 {
    let c = g.config();
    let (next_object_id, next_room_id) = g.next_ids();
    let rooms = g
        .rooms()
        .map(|(id, r)| FileRoom {
            id,
            room_type: r.room_type.clone(),
            instance: r.instance,
            name: r.name(),
            extent: r.extent.as_ref().map(FileAabb::from),
            region: r.region.as_ref().map(|reg| FileRegion {
                polygon: reg.polygon_in_world.iter().map(xyz).collect(),
                area_m2: F64(reg.area_m2),
            }),
            objects: g.room_objects(id).collect(),
        })
        .collect();
    let objects = g
        .objects()
        .map(|(id, n)| FileObject {
            id,
            label: n.label().to_owned(),
            category: n.category.clone(),
            room_id: n.room(),
            centroid: xyz(&n.centroid()),
            bbox: n.bbox().into(),
            gravity_box: n.gravity_box().map(|b| FileGravityBox {
                center: xyz(&b.center),
                half_extents: xyz(&Point3::from(b.half_extents)),
                yaw_rad: F64(b.yaw_rad),
                up: xyz(&Point3::from(b.up.up().into_inner())),
            }),
            confidence: F64(n.confidence),
            label_votes: n.label_votes().iter().map(|(l, c)| (l.to_owned(), c)).collect(),
            descriptions: n.descriptions.clone(),
            sources: n.sources.iter().copied().collect(),
            observations: n
                .observations
                .iter()
                .map(|o| FileObservation {
                    chunk: o.chunk,
                    frame_index: o.frame_index,
                    frame_name: o.frame_name.clone(),
                    bbox_px: o.bbox_px.map(F32),
                    mask_pixels: o.mask_pixels,
                    num_points: o.num_points,
                })
                .collect(),
            cloud: options.include_clouds.then(|| FileCloud {
                num_points: n.cloud().len(),
                points: n.cloud().points.iter().flat_map(|p| [F32(p.x), F32(p.y), F32(p.z)]).collect(),
                colors: if n.cloud().has_colors() { n.cloud().colors.concat() } else { Vec::new() },
            }),
        })
        .collect();
    let edges = g
        .relations()
        .map(|((source, target), r)| FileEdge {
            source,
            target,
            predicates: r.live_predicates().map(|(p, _)| p.to_owned()).collect(),
            distance_m: F64(r.distance_m),
            closest_distance_m: F64(r.closest_distance_m),
            predicate_details: r
                .predicates()
                .map(|(p, s)| FilePredicate { predicate: p.to_owned(), support: s.support, status: s.status })
                .collect(),
        })
        .collect();
    let room_edges = g
        .room_adjacencies()
        .map(|((source, target), traversals)| FileRoomEdge {
            source,
            target,
            traversals,
            doorway: g
                .doorway(source, target)
                .map(|d| FileDoorway { position: xyz(&d.position_in_world), width_m: F64(d.width_m) }),
        })
        .collect();
    FileV1 {
        format: FORMAT_NAME.to_owned(),
        version: FORMAT_VERSION,
        world_up: xyz(&Point3::from(c.world_up.up().into_inner())),
        config: FileConfig {
            voxel_size_m: c.voxel_size_m,
            max_points_per_object: c.max_points_per_object,
            max_descriptions: c.max_descriptions,
            max_observations: c.max_observations,
            spatial_cell_m: c.spatial_cell_m,
        },
        building: FileBuilding { name: g.building().name.clone(), map: g.building().map.clone() },
        next_object_id,
        next_room_id,
        rooms,
        objects,
        edges,
        room_edges,
    }
}

fn invalid(msg: String) -> GraphError {
    GraphError::InvalidFile(msg)
}

fn check_header(v: &serde_json::Value) -> Result<()> {
    let format = v.get("format").and_then(|f| f.as_str());
    if format != Some(FORMAT_NAME) {
        return Err(GraphError::WrongFormat { found: format.map(str::to_owned) });
    }
    let version = v.get("version").and_then(|f| f.as_u64());
    if version != Some(u64::from(FORMAT_VERSION)) {
        return Err(GraphError::UnsupportedVersion { found: version, supported: FORMAT_VERSION });
    }
    Ok(())
}

fn world_up_from(v: &[F64; 3]) -> Result<WorldUp> {
    WorldUp::from_up(Vector3::new(v[0].0, v[1].0, v[2].0))
        .map_err(|e| invalid(format!("world_up {:?}: {e}", [v[0].0, v[1].0, v[2].0])))
}

fn graph_from_file(f: FileV1) -> Result<SceneGraph> {
    let config = GraphConfig {
        world_up: world_up_from(&f.world_up)?,
        voxel_size_m: f.config.voxel_size_m,
        max_points_per_object: f.config.max_points_per_object,
        max_descriptions: f.config.max_descriptions,
        max_observations: f.config.max_observations,
        spatial_cell_m: f.config.spatial_cell_m,
    };
    config.validate()?;
    let mut rooms = BTreeMap::new();
    for r in f.rooms {
        let room = RoomNode {
            room_type: r.room_type,
            instance: r.instance,
            extent: r.extent.as_ref().map(Aabb::from),
            region: match r.region {
                Some(reg) => {
                    Some(region_from_file(&reg).map_err(|m| invalid(format!("room {}: {m}", r.id.0)))?)
                }
                None => None,
            },
        };
        if rooms.insert(r.id, room).is_some() {
            return Err(invalid(format!("duplicate room id {}", r.id.0)));
        }
    }
    let mut objects = BTreeMap::new();
    for o in f.objects {
        let id = o.id;
        if let Some(r) = o.room_id
            && !rooms.contains_key(&r)
        {
            return Err(invalid(format!("object {} is in unknown room {}", id.0, r.0)));
        }
        let mut votes = LabelVotes::new();
        for (label, count) in &o.label_votes {
            votes.add(label, *count);
        }
        if votes.is_empty() {
            votes.add(&o.label, 1);
        }
        let gravity_box = match &o.gravity_box {
            Some(b) => Some(GravityBox {
                center: point(&b.center),
                half_extents: point(&b.half_extents).coords,
                yaw_rad: b.yaw_rad.0,
                up: world_up_from(&b.up)?,
            }),
            None => None,
        };
        let geometry = ObjectGeometry { centroid: point(&o.centroid), bbox: (&o.bbox).into(), gravity_box };
        let mut node = ObjectNode::new("", geometry);
        node.set_label_votes(votes);
        node.category = o.category;
        node.descriptions = o.descriptions;
        node.room = o.room_id;
        node.sources = o.sources.into_iter().collect::<BTreeSet<_>>();
        node.confidence = o.confidence.0;
        node.observations = o
            .observations
            .into_iter()
            .map(|x| Observation {
                chunk: x.chunk,
                frame_index: x.frame_index,
                frame_name: x.frame_name,
                bbox_px: x.bbox_px.map(|v| v.0),
                mask_pixels: x.mask_pixels,
                num_points: x.num_points,
            })
            .collect();
        if let Some(c) = o.cloud {
            node.cloud = cloud_from_file(id, c)?;
            if node.cloud.len() > config.max_points_per_object {
                node.cloud =
                    voxel_downsample_capped(&node.cloud, config.voxel_size_m, config.max_points_per_object);
            }
        }
        node.normalize(config.max_descriptions, config.max_observations);
        if objects.insert(id, node).is_some() {
            return Err(invalid(format!("duplicate object id {}", id.0)));
        }
    }
    let mut relations = BTreeMap::new();
    for e in f.edges {
        let key = (e.source, e.target);
        for id in [e.source, e.target] {
            if !objects.contains_key(&id) {
                return Err(invalid(format!(
                    "edge {} -> {} names unknown object {}",
                    key.0.0, key.1.0, id.0
                )));
            }
        }
        if e.source == e.target {
            return Err(invalid(format!("edge {} -> {} is a self-loop", key.0.0, key.1.0)));
        }
        let mut r = Relation {
            distance_m: e.distance_m.0,
            closest_distance_m: e.closest_distance_m.0,
            ..Default::default()
        };
        for p in e.predicate_details {
            let name = normalize_predicate(&p.predicate);
            if name.is_empty() {
                return Err(invalid(format!("edge {} -> {} has an empty predicate", key.0.0, key.1.0)));
            }
            if r.predicates.insert(name, PredicateSupport { support: p.support, status: p.status }).is_some()
            {
                return Err(invalid(format!(
                    "edge {} -> {} repeats predicate {:?}",
                    key.0.0, key.1.0, p.predicate
                )));
            }
        }
        if relations.insert(key, r).is_some() {
            return Err(invalid(format!("duplicate edge {} -> {}", key.0.0, key.1.0)));
        }
    }
    let mut room_adjacency = BTreeMap::new();
    let mut doorways = BTreeMap::new();
    for e in f.room_edges {
        for id in [e.source, e.target] {
            if !rooms.contains_key(&id) {
                return Err(invalid(format!("room edge names unknown room {}", id.0)));
            }
        }
        if e.source == e.target {
            return Err(invalid(format!("room edge {} -> {} is a self-loop", e.source.0, e.target.0)));
        }
        let key = (e.source.min(e.target), e.source.max(e.target));
        if room_adjacency.insert(key, e.traversals).is_some() {
            return Err(invalid(format!("duplicate room edge {} - {}", key.0.0, key.1.0)));
        }
        if let Some(d) = e.doorway {
            let position_in_world = point(&d.position);
            let finite = position_in_world.iter().all(|v| v.is_finite());
            if !(finite && d.width_m.0.is_finite() && d.width_m.0 > 0.0) {
                return Err(invalid(format!(
                    "room edge {} - {}: doorway needs a finite position and a positive width",
                    key.0.0, key.1.0
                )));
            }
            doorways.insert(key, Doorway { position_in_world, width_m: d.width_m.0 });
        }
    }
    check_next_id("object", objects.keys().next_back().map(|id| id.0), f.next_object_id)?;
    check_next_id("room", rooms.keys().next_back().map(|id| id.0), f.next_room_id)?;
    Ok(SceneGraph::from_parts(GraphParts {
        config,
        building: BuildingNode { name: f.building.name, map: f.building.map },
        next_object: f.next_object_id,
        next_room: f.next_room_id,
        rooms,
        objects,
        relations,
        room_adjacency,
        doorways,
    }))
}

/// A room's region from its file form: at least three finite outline points and a finite area.
fn region_from_file(r: &FileRegion) -> std::result::Result<RoomRegion, String> {
    let polygon_in_world: Vec<Point3<f64>> = r.polygon.iter().map(point).collect();
    if polygon_in_world.len() < 3 || !polygon_in_world.iter().all(|p| p.iter().all(|v| v.is_finite())) {
        return Err("a region needs at least three finite outline points".into());
    }
    if !(r.area_m2.0.is_finite() && r.area_m2.0 >= 0.0) {
        return Err(format!("region area {} is not a finite non-negative number", r.area_m2.0));
    }
    Ok(RoomRegion { polygon_in_world, area_m2: r.area_m2.0 })
}

/// Checks that a file's `next_<layer>_id` is above its largest `<layer>` id, so that no id is handed out
/// twice (the graph never assigns `u32::MAX`, so a file holding that id is rejected too). Files written
/// by [`SceneGraph::save_json`] always pass; a file that fails was edited or corrupted, and is rejected
/// rather than repaired, since which of the ids or the counter is wrong cannot be told.
fn check_next_id(layer: &str, largest: Option<u32>, next: u32) -> Result<()> {
    let Some(largest) = largest else { return Ok(()) };
    if largest == u32::MAX {
        return Err(invalid(format!(
            "{layer} id {largest} is out of range: the largest id a graph assigns is {}",
            u32::MAX - 1
        )));
    }
    if next <= largest {
        return Err(invalid(format!(
            "next_{layer}_id is {next} but the file has {layer} id {largest}: the next id must be above \
             every {layer} id, or ids would be handed out twice"
        )));
    }
    Ok(())
}

fn cloud_from_file(id: ObjectId, c: FileCloud) -> Result<PointCloud> {
    if !c.points.len().is_multiple_of(3) {
        return Err(invalid(format!(
            "object {}: cloud has {} coordinates, not a multiple of 3",
            id.0,
            c.points.len()
        )));
    }
    let n = c.points.len() / 3;
    if n != c.num_points {
        return Err(invalid(format!(
            "object {}: num_points is {} but there are {n} points",
            id.0, c.num_points
        )));
    }
    if !c.colors.is_empty() && c.colors.len() != 3 * n {
        return Err(invalid(format!("object {}: {} colour bytes for {n} points", id.0, c.colors.len())));
    }
    Ok(PointCloud {
        points: c.points.chunks_exact(3).map(|p| Point3::new(p[0].0, p[1].0, p[2].0)).collect(),
        colors: c.colors.chunks_exact(3).map(|c| [c[0], c[1], c[2]]).collect(),
    })
}

impl SceneGraph {
    /// Writes the graph as JSON (format `zing3d-scene-graph`, version 1) to `writer`.
    pub fn save_json<W: Write>(&self, writer: W, options: &SaveOptions) -> Result<()> {
        let file = file_from_graph(self, options);
        let mut writer = std::io::BufWriter::new(writer);
        if options.pretty {
            serde_json::to_writer_pretty(&mut writer, &file)?;
        } else {
            serde_json::to_writer(&mut writer, &file)?;
        }
        writer.flush().map_err(GraphError::io("writing scene graph JSON"))
    }

    /// The graph as a JSON string (see [`SceneGraph::save_json`]).
    pub fn to_json_string(&self, options: &SaveOptions) -> Result<String> {
        let file = file_from_graph(self, options);
        Ok(if options.pretty { serde_json::to_string_pretty(&file)? } else { serde_json::to_string(&file)? })
    }

    /// Reads a graph saved by [`SceneGraph::save_json`]. Checks `format` and `version` first, then that
    /// every id reference resolves. The loaded graph has no pending changes.
    pub fn load_json<R: Read>(mut reader: R) -> Result<SceneGraph> {
        let mut text = String::new();
        reader.read_to_string(&mut text).map_err(GraphError::io("reading scene graph JSON"))?;
        Self::from_json_str(&text)
    }

    /// Parses a graph from a JSON string (see [`SceneGraph::load_json`]).
    pub fn from_json_str(text: &str) -> Result<SceneGraph> {
        let value: serde_json::Value = serde_json::from_str(text)?;
        check_header(&value)?;
        let file: FileV1 = serde_json::from_value(value)?;
        graph_from_file(file)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::fixtures::tiny_graph;

    /// One room, two box-only objects, one relation with an unknown closest distance.
    fn snapshot_graph() -> SceneGraph {
        let mut g = SceneGraph::default();
        g.building_mut().name = "flat".into();
        let room = g.insert_room(RoomNode::new("kitchen").with_instance(1));
        let b = |min: [f64; 3], max: [f64; 3]| {
            ObjectGeometry::from_aabb(Aabb::new(Point3::from(min), Point3::from(max)))
        };
        let cup = g.insert_object(
            ObjectNode::new("cup", b([0.0, 0.0, 1.0], [0.1, 0.1, 1.1]))
                .with_category("tableware")
                .with_source(0, 3)
                .with_confidence(0.75),
        );
        let table = g
            .insert_object(ObjectNode::new("table", b([-0.5, -0.5, 0.0], [0.5, 0.5, 1.0])).with_source(0, 1));
        g.set_object_room(cup, Some(room)).expect("known");
        g.add_relation(cup, "on", table, 2).expect("known");
        g.set_relation_distances(cup, table, 0.6, f64::NAN).expect("known");
        g
    }

    /// The saved form of [`snapshot_graph`], pretty-printed (`src/snapshots/tiny_graph.json`).
    const TINY_GRAPH_SNAPSHOT: &str = include_str!("snapshots/tiny_graph.json");

    /// Fails with the first lines where `actual` and `expected` differ, numbered, with context: a
    /// snapshot mismatch reads as a diff, not as two long strings.
    fn assert_same_lines(actual: &str, expected: &str) {
        let (a, e): (Vec<&str>, Vec<&str>) = (actual.lines().collect(), expected.lines().collect());
        let Some(first) = (0..a.len().max(e.len())).find(|&i| a.get(i) != e.get(i)) else { return };
        let mut diff = String::new();
        for i in first.saturating_sub(3)..(first + 4).min(a.len().max(e.len())) {
            match (e.get(i), a.get(i)) {
                (Some(x), Some(y)) if x == y => diff += &format!("  {:4} {x}\n", i + 1),
                (x, y) => {
                    if let Some(x) = x {
                        diff += &format!("- {:4} {x}\n", i + 1);
                    }
                    if let Some(y) = y {
                        diff += &format!("+ {:4} {y}\n", i + 1);
                    }
                }
            }
        }
        panic!("snapshot differs from line {} (- expected, + actual):\n{diff}", first + 1);
    }

    /// JSON text without the whitespace outside strings.
    fn minified(json: &str) -> String {
        let (mut out, mut in_string, mut escaped) = (String::new(), false, false);
        for c in json.chars() {
            if in_string {
                in_string = escaped || c != '"';
                escaped = !escaped && c == '\\';
            } else if c.is_whitespace() {
                continue;
            } else {
                in_string = c == '"';
            }
            out.push(c);
        }
        out
    }

    #[test]
    fn snapshot_of_a_tiny_graph() {
        let g = snapshot_graph();
        let pretty =
            g.to_json_string(&SaveOptions { pretty: true, ..Default::default() }).expect("serializes");
        assert_same_lines(&pretty, TINY_GRAPH_SNAPSHOT.trim_end());
        // The compact form is the same document.
        let compact = g.to_json_string(&SaveOptions::default()).expect("serializes");
        assert_eq!(compact, minified(TINY_GRAPH_SNAPSHOT));
    }

    #[test]
    fn a_snapshot_mismatch_names_the_line() {
        let changed = TINY_GRAPH_SNAPSHOT.replacen("\"kitchen\"", "\"pantry\"", 1);
        let message = std::panic::catch_unwind(|| assert_same_lines(&changed, TINY_GRAPH_SNAPSHOT))
            .expect_err("differs")
            .downcast::<String>()
            .expect("a message");
        assert!(message.contains("- ") && message.contains("\"pantry\""), "{message}");
        assert!(message.contains("snapshot differs from line 24"), "{message}");
        assert_eq!(
            minified("{ \"a b\": [1, 2],\n \"c\\\" d\": \"e\" }"),
            "{\"a b\":[1,2],\"c\\\" d\":\"e\"}"
        );
    }

    #[test]
    fn round_trip_is_exact_including_nan() {
        let (mut g, t) = tiny_graph();
        g.set_relation_distances(t.sofa, t.table, f64::NAN, f64::INFINITY).expect("known");
        g.object_mut(t.lamp).expect("x").confidence = f64::NAN;
        let mut bytes = Vec::new();
        g.save_json(&mut bytes, &SaveOptions::default()).expect("saves");
        let back = SceneGraph::load_json(bytes.as_slice()).expect("loads");
        // Serializing the loaded graph gives the same bytes: every field survived.
        assert_eq!(back.to_json_string(&SaveOptions::default()).expect("x").as_bytes(), bytes.as_slice());
        assert!(back.pending_changes().is_empty());
        let r = back.relation(t.sofa, t.table).expect("edge");
        assert!(r.distance_m.is_nan() && r.closest_distance_m.is_nan(), "non-finite reads back as NaN");
        assert!(back.object(t.lamp).expect("x").confidence.is_nan());
        assert_eq!(back.object(t.lamp).expect("x").label(), "lamp \"A&B\" <tall>");
        for (id, n) in g.objects() {
            let m = back.object(id).expect("same ids");
            assert_eq!(m.cloud(), n.cloud());
            assert_eq!(m.geometry(), n.geometry());
            assert_eq!(m.observations, n.observations);
            assert_eq!(m.room(), n.room());
        }
        let preds = |g: &SceneGraph| g.relation(t.lamp, t.cup).map(|r| r.predicates.clone());
        assert_eq!(preds(&back), preds(&g));
        assert_eq!(back.room_adjacency(t.living, t.bedroom), Some(2));
        assert_eq!(back.room_objects(t.living).collect::<Vec<_>>(), [t.sofa, t.table, t.cup]);
        let cup_box = *back.object(t.cup).expect("x").bbox();
        assert_eq!(back.objects_near(&cup_box, 0.0), g.objects_near(&cup_box, 0.0), "index rebuilt");
        // Pretty output loads too.
        let pretty = g.to_json_string(&SaveOptions { pretty: true, ..Default::default() }).expect("x");
        assert!(pretty.starts_with("{\n  \"format\": \"zing3d-scene-graph\",\n  \"version\": 1,"));
        assert_eq!(SceneGraph::from_json_str(&pretty).expect("loads").num_objects(), 4);
    }

    #[test]
    fn ids_are_not_reused_after_load() {
        let (mut g, t) = tiny_graph();
        g.remove_object(t.lamp);
        let back =
            SceneGraph::from_json_str(&g.to_json_string(&SaveOptions::default()).expect("x")).expect("x");
        let mut back = back;
        let id = back.insert_object(ObjectNode::new(
            "new",
            ObjectGeometry::from_aabb(*g.object(t.cup).expect("x").bbox()),
        ));
        assert_eq!(id, ObjectId(t.lamp.0 + 1));
        assert_eq!(back.insert_room(RoomNode::new("hall")), RoomId(2));
    }

    #[test]
    fn clouds_can_be_left_out() {
        let (g, t) = tiny_graph();
        let json = g.to_json_string(&SaveOptions { include_clouds: false, pretty: false }).expect("x");
        assert!(json.contains("\"cloud\":null"));
        let back = SceneGraph::from_json_str(&json).expect("loads");
        assert!(back.object(t.sofa).expect("x").cloud().is_empty());
        assert_eq!(back.object(t.sofa).expect("x").bbox(), g.object(t.sofa).expect("x").bbox());
    }

    #[test]
    fn load_checks_header_and_references() {
        let good: serde_json::Value =
            serde_json::from_str(&snapshot_graph().to_json_string(&SaveOptions::default()).expect("x"))
                .expect("x");
        let with = |f: &dyn Fn(&mut serde_json::Value)| {
            let mut v = good.clone();
            f(&mut v);
            SceneGraph::from_json_str(&v.to_string())
        };
        assert!(matches!(
            with(&|v| v["format"] = "something-else".into()),
            Err(GraphError::WrongFormat { found: Some(f) }) if f == "something-else"
        ));
        assert!(matches!(SceneGraph::from_json_str("[1, 2]"), Err(GraphError::WrongFormat { found: None })));
        let e = with(&|v| v["version"] = 2.into()).expect_err("future version");
        assert!(matches!(e, GraphError::UnsupportedVersion { found: Some(2), supported: 1 }));
        assert_eq!(
            e.to_string(),
            "unsupported zing3d scene graph version \"2\" (this build reads version 1)"
        );
        assert!(matches!(
            with(&|v| {
                v.as_object_mut().map(|o| o.remove("version"));
            }),
            Err(GraphError::UnsupportedVersion { found: None, .. })
        ));
        assert!(matches!(with(&|v| v["edges"][0]["target"] = 7.into()), Err(GraphError::InvalidFile(_))));
        assert!(matches!(with(&|v| v["edges"][0]["target"] = 0.into()), Err(GraphError::InvalidFile(_))));
        assert!(matches!(with(&|v| v["objects"][1]["id"] = 0.into()), Err(GraphError::InvalidFile(_))));
        assert!(matches!(with(&|v| v["objects"][0]["room_id"] = 5.into()), Err(GraphError::InvalidFile(_))));
        assert!(matches!(
            with(&|v| v["objects"][0]["cloud"] =
                serde_json::json!({"num_points": 1, "points": [1.0, 2.0], "colors": []})),
            Err(GraphError::InvalidFile(_))
        ));
        assert!(matches!(with(&|v| v["objects"][0]["label"] = 3.into()), Err(GraphError::Json(_))));
        assert!(matches!(
            with(&|v| v["config"]["voxel_size_m"] = (-1.0).into()),
            Err(GraphError::InvalidConfig(_))
        ));
        assert!(matches!(SceneGraph::from_json_str("{not json"), Err(GraphError::Json(_))));
    }

    fn snapshot_value() -> serde_json::Value {
        serde_json::from_str(&snapshot_graph().to_json_string(&SaveOptions::default()).expect("x"))
            .expect("x")
    }

    #[test]
    fn next_object_id_at_u32_max_gives_ids_exhausted_instead_of_overflowing() {
        let mut v = snapshot_value();
        v["next_object_id"] = (u32::MAX - 1).into();
        v["next_room_id"] = u32::MAX.into();
        let mut g = SceneGraph::from_json_str(&v.to_string()).expect("ids 0 and 1 are below the counters");
        let node = || ObjectNode::new("late", small_box());
        // The last id is handed out; the one after cannot be.
        assert_eq!(g.try_insert_object(node()).expect("one id left"), ObjectId(u32::MAX - 1));
        g.drain_changes();
        let e = g.try_insert_object(node()).expect_err("no id left");
        assert!(matches!(e, GraphError::IdsExhausted { layer: "object" }), "{e:?}");
        assert_eq!(
            e.to_string(),
            "cannot add another object: every object id up to 4294967294 has been handed out and ids are \
             never reused"
        );
        assert_eq!(g.num_objects(), 3, "a failed insert changes nothing");
        assert!(g.pending_changes().is_empty());
        let e = g.try_insert_room(RoomNode::new("hall")).expect_err("no room id left");
        assert!(matches!(e, GraphError::IdsExhausted { layer: "room" }), "{e:?}");
        assert_eq!(g.num_rooms(), 1);
        // The exhausted counters save and load as they are.
        let back =
            SceneGraph::from_json_str(&g.to_json_string(&SaveOptions::default()).expect("x")).expect("loads");
        assert_eq!(back.next_ids(), (u32::MAX, u32::MAX));
    }

    fn small_box() -> ObjectGeometry {
        ObjectGeometry::from_aabb(Aabb::new(Point3::new(0.0, 0.0, 0.0), Point3::new(0.1, 0.1, 0.1)))
    }

    #[test]
    #[should_panic(expected = "cannot add another object: every object id up to 4294967294")]
    fn insert_object_with_exhausted_ids_panics_with_the_reason_in_every_build() {
        let mut v = snapshot_value();
        v["next_object_id"] = u32::MAX.into();
        let mut g = SceneGraph::from_json_str(&v.to_string()).expect("loads");
        g.insert_object(ObjectNode::new("late", small_box()));
    }

    #[test]
    fn load_rejects_next_ids_not_above_every_id() {
        let with = |f: &dyn Fn(&mut serde_json::Value)| {
            let mut v = snapshot_value();
            f(&mut v);
            SceneGraph::from_json_str(&v.to_string())
        };
        let message = |r: Result<SceneGraph>| match r {
            Err(GraphError::InvalidFile(m)) => m,
            other => panic!("expected InvalidFile, got {other:?}"),
        };
        // Objects 0 and 1: next_object_id 1 would hand out 1 again.
        assert_eq!(
            message(with(&|v| v["next_object_id"] = 1.into())),
            "next_object_id is 1 but the file has object id 1: the next id must be above every object id, \
             or ids would be handed out twice"
        );
        assert!(message(with(&|v| v["next_room_id"] = 0.into())).contains("next_room_id is 0"));
        // An id the graph never assigns.
        let e = message(with(&|v| {
            v["objects"][1]["id"] = u32::MAX.into();
            v["edges"][0]["target"] = u32::MAX.into();
            v["next_object_id"] = u32::MAX.into();
        }));
        assert_eq!(e, "object id 4294967295 is out of range: the largest id a graph assigns is 4294967294");
        assert!(message(with(&|v| v["next_object_id"] = 0.into())).contains("object id 1"));
        // Counters above the ids are fine (removed objects leave gaps), and empty layers take any counter.
        assert!(with(&|v| v["next_object_id"] = 40.into()).is_ok());
        assert!(
            with(&|v| {
                v["rooms"] = serde_json::json!([]);
                v["objects"][0]["room_id"] = serde_json::Value::Null;
                v["next_room_id"] = 0.into();
            })
            .is_ok()
        );
    }

    #[test]
    fn load_of_hostile_numbers_does_not_panic() {
        let mut v = snapshot_value();
        // Unknown (null = NaN) and extreme coordinates, a subnormal index cell, extreme counts.
        v["config"]["spatial_cell_m"] = 5e-324.into();
        v["config"]["max_points_per_object"] = 1.into();
        v["config"]["max_descriptions"] = 0.into();
        v["config"]["max_observations"] = 1.into();
        v["config"]["voxel_size_m"] = 1e-30.into();
        let huge = serde_json::json!([1e308, 1e308, 1e308]);
        let nan = serde_json::json!([null, null, null]);
        v["objects"][0]["centroid"] = nan.clone();
        v["objects"][0]["bbox"] = serde_json::json!({"min": [-1e308, -1e308, -1e308], "max": huge});
        v["objects"][0]["confidence"] = serde_json::Value::Null;
        v["objects"][0]["label_votes"] = serde_json::json!({"cup": u32::MAX, "mug": u32::MAX});
        v["objects"][0]["gravity_box"] = serde_json::json!({
            "center": nan, "half_extents": huge, "yaw_rad": null, "up": [0.0, 0.0, 1.0]});
        v["objects"][0]["cloud"] = serde_json::json!({
            "num_points": 3, "points": [null, 0.0, 0.0, 3e38, -3e38, 1.0, 0.0, 0.0, 0.0], "colors": []});
        v["objects"][1]["bbox"] = serde_json::json!({"min": nan, "max": [1.0, 1.0, 1.0]});
        v["objects"][1]["label_votes"] = serde_json::json!({"cup": u32::MAX});
        v["edges"][0]["predicate_details"][0]["support"] = u32::MAX.into();
        v["edges"][0]["distance_m"] = 1e308.into();
        v["rooms"][0]["extent"] = serde_json::json!({"min": huge, "max": nan});
        v["rooms"][0]["instance"] = u32::MAX.into();
        let mut g = SceneGraph::from_json_str(&v.to_string()).expect("loads");
        let (cup, table) = (ObjectId(0), ObjectId(1));
        assert!(g.object(cup).is_some_and(|n| n.cloud().len() <= 1), "capped at one point");
        let everywhere = Aabb::new(Point3::new(-1e300, -1e300, -1e300), Point3::new(1e300, 1e300, 1e300));
        assert_eq!(g.objects_near(&everywhere, 0.0), [cup], "a NaN box is never near");
        g.refresh_relation_distances(cup).expect("known");
        g.add_relation(cup, "on", table, u32::MAX).expect("saturates");
        assert_eq!(g.relation(cup, table).and_then(|r| r.predicate("on")).map(|p| p.support), Some(u32::MAX));
        g.fit_room_extent(RoomId(0)).expect("known");
        let options = crate::ExportOptions { include_contradicted: true };
        g.write_graphml(&mut Vec::new(), &options).expect("exports");
        g.write_dot(&mut Vec::new(), &options).expect("exports");
        g.write_node_link_json(&mut Vec::new(), &options).expect("exports");
        g.write_ply(&mut Vec::new(), &crate::PlyOptions::default()).expect("exports");
        g.merge_objects(table, cup).expect("merges");
        assert_eq!(g.object(table).map(|n| n.label_votes().count("cup")), Some(u32::MAX), "votes saturate");
        let id = g.try_insert_object(ObjectNode::new("x", small_box())).expect("x");
        assert_eq!(id, ObjectId(2));
        let text = g.to_json_string(&SaveOptions::default()).expect("saves");
        SceneGraph::from_json_str(&text).expect("loads back");
    }
}
