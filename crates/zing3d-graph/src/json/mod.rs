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
use crate::object::{ChunkSource, LabelVotes, ObjectGeometry, ObjectNode, Observation, Sighting};
use crate::relation::{CheckStatus, PredicateSupport, Relation};
use crate::room::{BuildingNode, Doorway, FloorNode, RoomNode, RoomRegion, Stair};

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
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    floors: Vec<FileFloor>,
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    stairs: Vec<FileStair>,
}

#[derive(Debug, Serialize, Deserialize)]
struct FileFloor {
    index: u32,
    name: String,
    height_m: F64,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    ceiling_m: Option<F64>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    map: Option<String>,
    #[serde(default)]
    rooms: Vec<RoomId>,
}

#[derive(Debug, Serialize, Deserialize)]
struct FileStair {
    floors: [u32; 2],
    bottom: [F64; 3],
    top: [F64; 3],
    traversals: u32,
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
    #[serde(default, skip_serializing_if = "Option::is_none")]
    floor: Option<u32>,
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
    #[serde(default, skip_serializing_if = "Option::is_none")]
    first_seen: Option<Sighting>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    last_seen: Option<Sighting>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    removed: Option<Sighting>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    moved_from: Option<ObjectId>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    moved_to: Option<ObjectId>,
    /// The first node of its chain of moves; written for moved objects, derived again on reading.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    identity: Option<ObjectId>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    added: Option<Sighting>,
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
            floor: r.floor,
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
            first_seen: n.first_seen,
            last_seen: n.last_seen,
            removed: n.removed,
            moved_from: n.moved_from,
            moved_to: n.moved_to,
            identity: (n.moved_from.is_some() || n.moved_to.is_some()).then(|| g.identity(id)),
            added: n.added,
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
        floors: g
            .building()
            .floors
            .iter()
            .map(|f| FileFloor {
                index: f.index,
                name: f.name(),
                height_m: F64(f.height_m),
                ceiling_m: f.ceiling_m.map(F64),
                map: f.map.clone(),
                rooms: g.rooms().filter(|(_, r)| r.floor == Some(f.index)).map(|(id, _)| id).collect(),
            })
            .collect(),
        stairs: g
            .building()
            .stairs
            .iter()
            .map(|s| FileStair {
                floors: [s.lower, s.upper],
                bottom: xyz(&s.bottom_in_world),
                top: xyz(&s.top_in_world),
                traversals: s.traversals,
            })
            .collect(),
    }
}

fn invalid(msg: String) -> GraphError {
    GraphError::InvalidFile(msg)
}

/// Moves link two existing, distinct nodes both ways.
fn check_moves(objects: &BTreeMap<ObjectId, ObjectNode>) -> Result<()> {
    for (id, n) in objects {
        if let Some(to) = n.moved_to
            && objects.get(&to).and_then(|m| m.moved_from) != Some(*id)
        {
            return Err(invalid(format!(
                "object {} moved_to {}, which does not name it as moved_from",
                id.0, to.0
            )));
        }
        if let Some(from) = n.moved_from
            && objects.get(&from).and_then(|m| m.moved_to) != Some(*id)
        {
            return Err(invalid(format!(
                "object {} moved_from {}, which does not name it as moved_to",
                id.0, from.0
            )));
        }
    }
    Ok(())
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
            floor: r.floor,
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
        node.first_seen = o.first_seen;
        node.last_seen = o.last_seen;
        node.removed = o.removed;
        (node.moved_from, node.moved_to, node.added) = (o.moved_from, o.moved_to, o.added);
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
    check_moves(&objects)?;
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
    let (floors, stairs) = floors_from_file(f.floors, f.stairs, &rooms)?;
    check_next_id("object", objects.keys().next_back().map(|id| id.0), f.next_object_id)?;
    check_next_id("room", rooms.keys().next_back().map(|id| id.0), f.next_room_id)?;
    Ok(SceneGraph::from_parts(GraphParts {
        config,
        building: BuildingNode { name: f.building.name, map: f.building.map, floors, stairs },
        next_object: f.next_object_id,
        next_room: f.next_room_id,
        rooms,
        objects,
        relations,
        room_adjacency,
        doorways,
    }))
}

/// The storeys and stairs from their file form: storeys numbered 0, 1, ... in order with finite
/// heights rising, rooms naming listed storeys, stairs joining listed storeys at finite points.
fn floors_from_file(
    files: Vec<FileFloor>,
    stairs: Vec<FileStair>,
    rooms: &BTreeMap<RoomId, RoomNode>,
) -> Result<(Vec<FloorNode>, Vec<Stair>)> {
    let mut floors: Vec<FloorNode> = Vec::with_capacity(files.len());
    for f in files {
        if f.index as usize != floors.len() {
            return Err(invalid(format!("floor {} listed where floor {} belongs", f.index, floors.len())));
        }
        let finite = f.height_m.0.is_finite() && f.ceiling_m.is_none_or(|c| c.0.is_finite());
        if !finite || floors.last().is_some_and(|p| p.height_m >= f.height_m.0) {
            return Err(invalid(format!(
                "floor {}: heights must be finite and rise floor by floor",
                f.index
            )));
        }
        floors.push(FloorNode {
            index: f.index,
            height_m: f.height_m.0,
            ceiling_m: f.ceiling_m.map(|c| c.0),
            map: f.map,
        });
    }
    for (id, r) in rooms {
        if let Some(k) = r.floor
            && k as usize >= floors.len()
        {
            return Err(invalid(format!("room {} names floor {k}, which is not listed", id.0)));
        }
    }
    let stairs = stairs
        .into_iter()
        .map(|s| {
            let [lower, upper] = s.floors;
            let (bottom_in_world, top_in_world) = (point(&s.bottom), point(&s.top));
            let finite = bottom_in_world.iter().chain(top_in_world.iter()).all(|v| v.is_finite());
            if lower >= upper || upper as usize >= floors.len() || !finite {
                return Err(invalid(format!(
                    "stairs {lower} - {upper}: need two listed floors, the lower first, and finite ends"
                )));
            }
            Ok(Stair { lower, upper, bottom_in_world, top_in_world, traversals: s.traversals })
        })
        .collect::<Result<Vec<_>>>()?;
    Ok((floors, stairs))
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
mod tests;
