//! The view model: the compact, display-ready data the page embeds (format `zing3d-viewer-model`,
//! version 1). It keeps what the page shows and drops the rest of the graph file (label-vote maps are
//! kept, per-observation pixel boxes are not).
//!
//! Geometry is pre-computed here so the page needs no geometry code of its own: every box is eight
//! world corners (bottom four, then top four with respect to the world's up), whatever the up axis; a
//! room's region is its outline with its centroid, and a doorway the two ends of a bar across it.
//! Coordinates are rounded to 0.1 mm; non-finite numbers become `null` and the page skips them.

use base64::Engine as _;
use nalgebra::{Point3, Vector3};
use serde::Serialize;
use zing3d_geometry::{Aabb, WorldUp};
use zing3d_graph::{CheckStatus, Doorway, ObjectNode, Relation, RoomId, RoomRegion, SceneGraph};

/// The `format` field of the embedded view model.
pub const VIEW_MODEL_FORMAT: &str = "zing3d-viewer-model";
/// The `version` field of the embedded view model.
pub const VIEW_MODEL_VERSION: u32 = 1;
/// Most observations (frames) listed per object; the rest are only counted.
pub const MAX_LISTED_OBSERVATIONS: usize = 64;

/// Room colours, in room order (Tableau 10, which stays distinct on a dark background); rooms past the
/// tenth get golden-ratio hue steps.
const ROOM_PALETTE: [[u8; 3]; 10] = [
    [0x4e, 0x79, 0xa7],
    [0xf2, 0x8e, 0x2b],
    [0xe1, 0x57, 0x59],
    [0x76, 0xb7, 0xb2],
    [0x59, 0xa1, 0x4f],
    [0xed, 0xc9, 0x48],
    [0xb0, 0x7a, 0xa1],
    [0xff, 0x9d, 0xa7],
    [0x9c, 0x75, 0x5f],
    [0xba, 0xb0, 0xac],
];
/// Colour of objects in no room.
const UNASSIGNED_COLOR: [u8; 3] = [0x8a, 0x8f, 0x98];
/// Coordinates and sizes are rounded to `1 / COORD_STEPS_PER_M` metres (0.1 mm).
const COORD_STEPS_PER_M: f64 = 1e4;

/// What [`build_view_model`] is asked to include.
#[derive(Debug, Clone, Copy)]
pub(crate) struct ModelOptions {
    /// Include a subsampled fused cloud of the object clouds.
    pub include_clouds: bool,
    /// Most cloud points to include.
    pub max_cloud_points: usize,
}

#[derive(Debug, Serialize)]
pub(crate) struct ViewModel {
    pub format: &'static str,
    pub version: u32,
    pub building: String,
    /// Unit up vector of the world.
    pub world_up: [f64; 3],
    pub unassigned_color: String,
    pub stats: Stats,
    pub rooms: Vec<ViewRoom>,
    /// Doorways between rooms, in the order of their room pairs.
    pub doorways: Vec<ViewDoorway>,
    /// Stairs between storeys.
    #[serde(skip_serializing_if = "Vec::is_empty")]
    pub stairs: Vec<ViewStair>,
    pub objects: Vec<ViewObject>,
    pub relations: Vec<ViewRelation>,
    pub cloud: Option<ViewCloud>,
    /// A query result to highlight (set by the page builder).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub query: Option<serde_json::Value>,
}

#[derive(Debug, Serialize)]
pub(crate) struct Stats {
    pub objects: usize,
    pub rooms: usize,
    pub doorways: usize,
    pub relations: usize,
    /// Relations with at least one predicate that is not contradicted.
    pub live_relations: usize,
    /// Points in all object clouds of the graph (0 when the file was saved without clouds).
    pub cloud_points_total: usize,
    /// Points embedded in the page.
    pub cloud_points_shown: usize,
}

/// Which box an object is drawn with.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
#[serde(rename_all = "snake_case")]
pub(crate) enum BoxKind {
    /// The gravity-aligned (upright, yawed) box.
    Gravity,
    /// The axis-aligned box (no gravity box was fitted).
    Aabb,
}

#[derive(Debug, Serialize)]
pub(crate) struct ViewRoom {
    pub id: u32,
    pub name: String,
    pub room_type: String,
    pub instance: Option<u32>,
    pub color: String,
    /// Where the extent comes from: `graph` (the room's own extent), `objects` (the union of its objects'
    /// boxes, when the room has no extent) or `null` (neither).
    pub extent_source: Option<&'static str>,
    pub corners: Option<Vec<[f64; 3]>>,
    /// Footprint sides and height, metres.
    pub size: Option<[f64; 3]>,
    /// The room's region of floor (from the map's floor plan), when the graph has one; the page draws
    /// it instead of the extent's footprint.
    pub region: Option<ViewRegion>,
    /// The storey the room is on, when the graph has a floor layer (the page's floor selector).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub floor: Option<u32>,
    pub objects: Vec<u32>,
    /// `[room id, traversals]`.
    pub adjacent: Vec<[u32; 2]>,
}

/// A room's region of floor.
#[derive(Debug, Serialize)]
pub(crate) struct ViewRegion {
    /// The outline, world frame, at floor height, counter-clockwise seen from above, first point not
    /// repeated (at least three points).
    pub polygon: Vec<[f64; 3]>,
    /// Floor area, square metres.
    pub area_m2: Option<f64>,
    /// The outline's centroid (where the room's name goes).
    pub centroid: [f64; 3],
}

/// A flight of stairs between two storeys.
#[derive(Debug, Serialize)]
pub(crate) struct ViewStair {
    /// The lower and the upper storey.
    pub floors: [u32; 2],
    /// Its foot, on the lower floor, world frame.
    pub bottom: [f64; 3],
    /// Its head, on the upper floor, world frame.
    pub top: [f64; 3],
    /// What the page shows, e.g. "stairs: floor 0 - floor 1".
    pub label: String,
}

/// A doorway between two rooms.
#[derive(Debug, Serialize)]
pub(crate) struct ViewDoorway {
    /// The two rooms, smaller id first.
    pub rooms: [u32; 2],
    /// The middle of the opening, world frame, at floor height.
    pub position: [f64; 3],
    /// Width of the opening, metres.
    pub width_m: f64,
    /// The two ends of a bar across the opening: horizontal, `width_m` apart, centred on `position`.
    pub ends: [[f64; 3]; 2],
    /// What the page and the markers show, e.g. "doorway 0.8 m: kitchen #1 - hallway #1".
    pub label: String,
}

#[derive(Debug, Serialize)]
pub(crate) struct ViewObject {
    pub id: u32,
    pub label: String,
    pub category: String,
    pub room: Option<u32>,
    pub color: String,
    pub centroid: Option<[f64; 3]>,
    pub box_kind: BoxKind,
    pub corners: Option<Vec<[f64; 3]>>,
    /// Box sides along its own axes (two horizontal, then vertical), metres.
    pub size: Option<[f64; 3]>,
    /// Yaw of the gravity box about up, degrees (`null` for axis-aligned boxes).
    pub yaw_deg: Option<f64>,
    pub confidence: Option<f64>,
    /// `[label, votes]`, most votes first.
    pub votes: Vec<(String, u32)>,
    pub descriptions: Vec<String>,
    /// `[chunk, object id in the chunk]`.
    pub sources: Vec<[u32; 2]>,
    pub observations: ViewObservations,
    /// Points in the object's stored cloud.
    pub cloud_points: usize,
    /// `[visit, frame]` of its first and last sightings, when known.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub first_seen: Option<[u32; 2]>,
    #[serde(skip_serializing_if = "Option::is_none")]
    pub last_seen: Option<[u32; 2]>,
    /// `[visit, frame]` of the view that saw through it, when it is marked removed (drawn as a ghost).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub removed: Option<[u32; 2]>,
    /// The node of the same object at its new place, when it moved away (drawn as an arrow there).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub moved_to: Option<u32>,
    /// The node of the same object at its old place, when it moved here.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub moved_from: Option<u32>,
    /// `[visit, frame]` of the view that found it new where an earlier visit saw free floor.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub added: Option<[u32; 2]>,
}

#[derive(Debug, Serialize)]
pub(crate) struct ViewObservations {
    pub count: usize,
    /// Distinct chunks the object was seen in.
    pub chunks: usize,
    /// `[chunk, frame index, frame name]`, the first [`MAX_LISTED_OBSERVATIONS`].
    pub frames: Vec<(u32, u32, String)>,
}

#[derive(Debug, Serialize)]
pub(crate) struct ViewRelation {
    pub source: u32,
    pub target: u32,
    /// The edge's summary status: `consistent` if any live predicate is, else `unchecked`, else
    /// `indeterminate`; `contradicted` when every predicate is.
    pub status: &'static str,
    /// `[predicate, support, status]`, contradicted ones included.
    pub predicates: Vec<(String, u32, &'static str)>,
    pub distance_m: Option<f64>,
    pub closest_m: Option<f64>,
}

/// The fused, subsampled cloud: little-endian `f32` xyz and `u8` rgb, base64; objects in id order, each
/// a contiguous range.
#[derive(Debug, Serialize)]
pub(crate) struct ViewCloud {
    pub num_points: usize,
    pub positions_f32_b64: String,
    pub colors_u8_b64: String,
    /// `[object id, first point, point count]`.
    pub ranges: Vec<[u32; 3]>,
    /// Whether a point's colour is the sensor colour (else the object's room colour), per range.
    pub original_colors: Vec<bool>,
}

fn hex(rgb: [u8; 3]) -> String {
    format!("#{:02x}{:02x}{:02x}", rgb[0], rgb[1], rgb[2])
}

/// The colour of the `index`-th room (in id order).
pub(crate) fn room_color(index: usize) -> [u8; 3] {
    if let Some(c) = ROOM_PALETTE.get(index) {
        return *c;
    }
    zing3d_graph::golden_ratio_color(index as u64, 0.55, 0.9)
}

fn round(v: f64) -> Option<f64> {
    // `+ 0.0` turns -0.0 into 0.0 so the page never shows "-0.000".
    v.is_finite().then(|| (v * COORD_STEPS_PER_M).round() / COORD_STEPS_PER_M + 0.0)
}

fn round3(v: [f64; 3]) -> Option<[f64; 3]> {
    Some([round(v[0])?, round(v[1])?, round(v[2])?])
}

fn corners_of(points: &[Point3<f64>; 8]) -> Option<Vec<[f64; 3]>> {
    points.iter().map(|p| round3([p.x, p.y, p.z])).collect()
}

/// The eight corners of an axis-aligned box, bottom four then top four with respect to `up`: the world
/// axis most aligned with `up` is taken as vertical (its far side along `up` is the top). The footprint
/// runs counter-clockwise seen from above for a right-handed world.
pub(crate) fn aabb_corners(b: &Aabb, up: &WorldUp) -> [Point3<f64>; 8] {
    let u = up.up();
    let vertical = (0..3).max_by(|&i, &j| u[i].abs().total_cmp(&u[j].abs())).unwrap_or(2);
    let (h1, h2) = ((vertical + 1) % 3, (vertical + 2) % 3);
    let (bottom, top) = if u[vertical] >= 0.0 { (b.min, b.max) } else { (b.max, b.min) };
    // Swapping the footprint's order when up points down keeps it counter-clockwise seen from above.
    let footprint: [(f64, f64); 4] = if u[vertical] >= 0.0 {
        [(b.min[h1], b.min[h2]), (b.max[h1], b.min[h2]), (b.max[h1], b.max[h2]), (b.min[h1], b.max[h2])]
    } else {
        [(b.min[h1], b.min[h2]), (b.min[h1], b.max[h2]), (b.max[h1], b.max[h2]), (b.max[h1], b.min[h2])]
    };
    let mut out = [Point3::origin(); 8];
    for (i, &(a, c)) in footprint.iter().enumerate() {
        for (level, z) in [(0, bottom[vertical]), (4, top[vertical])] {
            let mut p = Point3::origin();
            p[h1] = a;
            p[h2] = c;
            p[vertical] = z;
            out[i + level] = p;
        }
    }
    out
}

/// Side lengths of an axis-aligned box in the order of [`aabb_corners`]: two horizontal, then vertical.
fn aabb_size(b: &Aabb, up: &WorldUp) -> [f64; 3] {
    let c = aabb_corners(b, up);
    [(c[1] - c[0]).norm(), (c[3] - c[0]).norm(), (c[4] - c[0]).norm()]
}

fn relation_status(r: &Relation) -> &'static str {
    let live: Vec<CheckStatus> = r.live_predicates().map(|(_, s)| s.status).collect();
    if live.is_empty() {
        CheckStatus::Contradicted.as_str()
    } else if live.contains(&CheckStatus::Consistent) {
        CheckStatus::Consistent.as_str()
    } else if live.contains(&CheckStatus::Unchecked) {
        CheckStatus::Unchecked.as_str()
    } else {
        CheckStatus::Indeterminate.as_str()
    }
}

/// Indices of the points kept when subsampling `total` points to at most `max`: all of them when they
/// fit, else `floor(k * total / max)` for `k` in `0..max`, evenly spread and the same on every run.
pub(crate) fn subsample_indices(total: usize, max: usize) -> impl Iterator<Item = usize> {
    let kept = total.min(max);
    (0..kept)
        .map(move |k| if total <= max { k } else { ((k as u128 * total as u128) / max as u128) as usize })
}

fn view_object(node: &ObjectNode, id: u32, color: [u8; 3], up: &WorldUp) -> ViewObject {
    let (box_kind, corners, size, yaw_deg) = match node.gravity_box() {
        Some(g) => (
            BoxKind::Gravity,
            corners_of(&g.corners()),
            round3([2.0 * g.half_extents.x, 2.0 * g.half_extents.y, 2.0 * g.half_extents.z]),
            g.yaw_rad.is_finite().then(|| (g.yaw_rad.to_degrees() * 10.0).round() / 10.0),
        ),
        None => {
            let b = node.bbox();
            (BoxKind::Aabb, corners_of(&aabb_corners(b, up)), round3(aabb_size(b, up)), None)
        }
    };
    let mut votes: Vec<(String, u32)> = node.label_votes().iter().map(|(l, c)| (l.to_owned(), c)).collect();
    votes.sort_by(|a, b| b.1.cmp(&a.1).then_with(|| a.0.cmp(&b.0)));
    let c = node.centroid();
    let chunks: std::collections::BTreeSet<u32> = node.observations.iter().map(|o| o.chunk).collect();
    ViewObject {
        id,
        label: node.label().to_owned(),
        category: node.category.clone(),
        room: node.room().map(|r| r.0),
        color: hex(color),
        centroid: round3([c.x, c.y, c.z]),
        box_kind,
        corners,
        size,
        yaw_deg,
        confidence: node.confidence.is_finite().then_some(node.confidence),
        votes,
        descriptions: node.descriptions.clone(),
        sources: node.sources.iter().map(|s| [s.chunk, s.chunk_object]).collect(),
        observations: ViewObservations {
            count: node.observations.len(),
            chunks: chunks.len(),
            frames: node
                .observations
                .iter()
                .take(MAX_LISTED_OBSERVATIONS)
                .map(|o| (o.chunk, o.frame_index, o.frame_name.clone()))
                .collect(),
        },
        cloud_points: node.cloud().len(),
        first_seen: node.first_seen.map(|v| [v.visit, v.frame_index]),
        last_seen: node.last_seen.map(|v| [v.visit, v.frame_index]),
        removed: node.removed.map(|v| [v.visit, v.frame_index]),
        moved_to: node.moved_to.map(|id| id.0),
        moved_from: node.moved_from.map(|id| id.0),
        added: node.added.map(|v| [v.visit, v.frame_index]),
    }
}

/// The component of `v` across `up` (its horizontal part).
fn horizontal(v: Vector3<f64>, up: &Vector3<f64>) -> Vector3<f64> {
    v - up * v.dot(up)
}

/// The area centroid of a planar polygon (its triangles from the first point, weighted by their area
/// seen along `up`); the mean of the points when the area is nil.
fn polygon_centroid(points: &[Point3<f64>], up: &Vector3<f64>) -> Point3<f64> {
    let mean = points.iter().fold(Vector3::zeros(), |a, p| a + p.coords) / points.len().max(1) as f64;
    let (mut weighted, mut total) = (Vector3::zeros(), 0.0);
    for w in points.windows(2).skip(1) {
        let (a, b, c) = (points[0], w[0], w[1]);
        let area = (b - a).cross(&(c - a)).dot(up) / 2.0;
        weighted += (a.coords + b.coords + c.coords) / 3.0 * area;
        total += area;
    }
    if total.abs() > 1e-9 { Point3::from(weighted / total) } else { Point3::from(mean) }
}

/// The view of a region; `None` when it has fewer than three points or a non-finite one (the page then
/// draws the extent).
fn view_region(region: &RoomRegion, up: &Vector3<f64>) -> Option<ViewRegion> {
    let points = &region.polygon_in_world;
    if points.len() < 3 || !points.iter().all(|p| p.iter().all(|v| v.is_finite())) {
        return None;
    }
    let polygon = points.iter().map(|p| round3([p.x, p.y, p.z])).collect::<Option<Vec<_>>>()?;
    let c = polygon_centroid(points, up);
    Some(ViewRegion { polygon, area_m2: round(region.area_m2), centroid: round3([c.x, c.y, c.z])? })
}

/// Distance from `p` to the segment `a`-`b`, across `up`.
fn distance_to_segment(p: &Point3<f64>, a: &Point3<f64>, b: &Point3<f64>, up: &Vector3<f64>) -> f64 {
    let (ab, ap) = (horizontal(b - a, up), horizontal(p - a, up));
    let t = if ab.norm_squared() > 0.0 { (ap.dot(&ab) / ab.norm_squared()).clamp(0.0, 1.0) } else { 0.0 };
    (ap - ab * t).norm()
}

/// The horizontal direction across a doorway (along its width). The room segmentation cuts the floor
/// at the doorway, so the rooms' outlines run across the opening there: the outline edge nearest the
/// doorway, when it passes within a quarter of the width (nearer than the passage's sides), gives the
/// direction. Otherwise the direction is across the line between the rooms' centres, else any
/// horizontal one.
fn across_doorway(
    d: &Doorway,
    outlines: [Option<&[Point3<f64>]>; 2],
    centres: [Option<Point3<f64>>; 2],
    up: &Vector3<f64>,
) -> Vector3<f64> {
    let p = &d.position_in_world;
    let mut nearest: Option<(f64, Vector3<f64>)> = None;
    for outline in outlines.into_iter().flatten() {
        for (i, a) in outline.iter().enumerate() {
            let b = &outline[(i + 1) % outline.len()];
            let Some(dir) = horizontal(b - a, up).try_normalize(1e-9) else { continue };
            let dist = distance_to_segment(p, a, b, up);
            if nearest.is_none_or(|(best, _)| dist < best) {
                nearest = Some((dist, dir));
            }
        }
    }
    if let Some((dist, dir)) = nearest
        && dist <= d.width_m / 4.0
    {
        return dir;
    }
    if let [Some(a), Some(b)] = centres
        && let Some(dir) = up.cross(&horizontal(b - a, up)).try_normalize(1e-9)
    {
        return dir;
    }
    let reference = if up.x.abs() < 0.9 { Vector3::x() } else { Vector3::y() };
    horizontal(reference, up).try_normalize(1e-9).unwrap_or_else(Vector3::x)
}

/// `v` in metres for a label: at most two decimals, trailing zeros dropped ("0.8 m").
fn metres_label(v: f64) -> String {
    let s = format!("{v:.2}");
    let s = if s.contains('.') { s.trim_end_matches('0').trim_end_matches('.') } else { &s };
    format!("{s} m")
}

/// The doorways of `graph` as the page and the markers draw them; doorways with a non-finite position
/// or width are left out.
fn view_doorways(graph: &SceneGraph, up: &Vector3<f64>) -> Vec<ViewDoorway> {
    let outline =
        |id: RoomId| graph.room(id).and_then(|r| r.region.as_ref()).map(|g| g.polygon_in_world.as_slice());
    let centre = |id: RoomId| {
        let room = graph.room(id)?;
        match &room.region {
            Some(g) if !g.polygon_in_world.is_empty() => Some(polygon_centroid(&g.polygon_in_world, up)),
            _ => room_extent(graph, id).map(|(e, _)| e.center()),
        }
        .filter(|c| c.iter().all(|v| v.is_finite()))
    };
    let name = |id: RoomId| graph.room(id).map_or_else(|| format!("room {}", id.0), |r| r.name());
    graph
        .doorways()
        .filter_map(|((a, b), d)| {
            let p = d.position_in_world;
            if !p.iter().all(|v| v.is_finite()) || !d.width_m.is_finite() || d.width_m < 0.0 {
                return None;
            }
            let across = across_doorway(d, [outline(a), outline(b)], [centre(a), centre(b)], up);
            let half = across * (d.width_m / 2.0);
            let (e0, e1) = (p - half, p + half);
            Some(ViewDoorway {
                rooms: [a.0, b.0],
                position: round3([p.x, p.y, p.z])?,
                width_m: round(d.width_m)?,
                ends: [round3([e0.x, e0.y, e0.z])?, round3([e1.x, e1.y, e1.z])?],
                label: format!("doorway {}: {} - {}", metres_label(d.width_m), name(a), name(b)),
            })
        })
        .collect()
}

/// The room extent to draw: the room's own, else the union of its objects' boxes.
fn room_extent(graph: &SceneGraph, id: RoomId) -> Option<(Aabb, &'static str)> {
    if let Some(e) = graph.room(id).and_then(|r| r.extent) {
        return Some((e, "graph"));
    }
    let boxes: Vec<Aabb> = graph
        .room_objects(id)
        .filter_map(|o| graph.object(o))
        .map(|n| *n.bbox())
        .filter(|b| b.min.iter().chain(b.max.iter()).all(|v| v.is_finite()))
        .collect();
    let first = *boxes.first()?;
    let union =
        boxes.iter().fold(first, |acc, b| Aabb { min: acc.min.inf(&b.min), max: acc.max.sup(&b.max) });
    Some((union, "objects"))
}

fn fused_cloud(graph: &SceneGraph, colors: &dyn Fn(Option<RoomId>) -> [u8; 3], max: usize) -> ViewCloud {
    let total: usize = graph.objects().map(|(_, n)| n.cloud().len()).sum();
    let mut picks = subsample_indices(total, max).peekable();
    let kept = total.min(max);
    let mut positions = Vec::with_capacity(kept * 12);
    let mut rgb = Vec::with_capacity(kept * 3);
    let (mut ranges, mut original_colors) = (Vec::new(), Vec::new());
    let (mut offset, mut written) = (0usize, 0usize);
    for (id, node) in graph.objects() {
        let cloud = node.cloud();
        let start = written;
        let fallback = colors(node.room());
        while let Some(&g) = picks.peek() {
            if g >= offset + cloud.len() {
                break;
            }
            picks.next();
            let i = g - offset;
            let p = cloud.points[i];
            if !p.iter().all(|v| v.is_finite()) {
                continue;
            }
            for v in [p.x, p.y, p.z] {
                positions.extend_from_slice(&v.to_le_bytes());
            }
            rgb.extend_from_slice(cloud.colors.get(i).unwrap_or(&fallback));
            written += 1;
        }
        if written > start {
            ranges.push([id.0, start as u32, (written - start) as u32]);
            original_colors.push(cloud.has_colors());
        }
        offset += cloud.len();
    }
    let b64 = base64::engine::general_purpose::STANDARD;
    ViewCloud {
        num_points: written,
        positions_f32_b64: b64.encode(&positions),
        colors_u8_b64: b64.encode(&rgb),
        ranges,
        original_colors,
    }
}

/// The view model of `graph`.
pub(crate) fn build_view_model(graph: &SceneGraph, options: &ModelOptions) -> ViewModel {
    let up = graph.config().world_up;
    let room_index: std::collections::BTreeMap<RoomId, usize> =
        graph.rooms().enumerate().map(|(i, (id, _))| (id, i)).collect();
    let color_of = |room: Option<RoomId>| {
        room.and_then(|r| room_index.get(&r)).map_or(UNASSIGNED_COLOR, |&i| room_color(i))
    };
    let mut adjacent: std::collections::BTreeMap<RoomId, Vec<[u32; 2]>> = Default::default();
    for ((a, b), traversals) in graph.room_adjacencies() {
        adjacent.entry(a).or_default().push([b.0, traversals]);
        adjacent.entry(b).or_default().push([a.0, traversals]);
    }
    let up_vector: Vector3<f64> = up.up().into_inner();
    let rooms = graph
        .rooms()
        .map(|(id, r)| {
            let extent = room_extent(graph, id);
            ViewRoom {
                id: id.0,
                name: r.name(),
                room_type: r.room_type.clone(),
                instance: r.instance,
                color: hex(color_of(Some(id))),
                extent_source: extent.map(|(_, s)| s),
                corners: extent.and_then(|(e, _)| corners_of(&aabb_corners(&e, &up))),
                size: extent.and_then(|(e, _)| round3(aabb_size(&e, &up))),
                region: r.region.as_ref().and_then(|g| view_region(g, &up_vector)),
                floor: r.floor,
                objects: graph.room_objects(id).map(|o| o.0).collect(),
                adjacent: adjacent.remove(&id).unwrap_or_default(),
            }
        })
        .collect();
    let objects = graph.objects().map(|(id, n)| view_object(n, id.0, color_of(n.room()), &up)).collect();
    let relations: Vec<ViewRelation> = graph
        .relations()
        .map(|((s, t), r)| ViewRelation {
            source: s.0,
            target: t.0,
            status: relation_status(r),
            predicates: r.predicates().map(|(p, s)| (p.to_owned(), s.support, s.status.as_str())).collect(),
            distance_m: round(r.distance_m),
            closest_m: round(r.closest_distance_m),
        })
        .collect();
    let cloud = (options.include_clouds && options.max_cloud_points > 0)
        .then(|| fused_cloud(graph, &color_of, options.max_cloud_points))
        .filter(|c| c.num_points > 0);
    let doorways = view_doorways(graph, &up_vector);
    let stairs = graph
        .stairs()
        .iter()
        .filter(|s| s.bottom_in_world.iter().chain(s.top_in_world.iter()).all(|v| v.is_finite()))
        .map(|s| ViewStair {
            floors: [s.lower, s.upper],
            bottom: [s.bottom_in_world.x, s.bottom_in_world.y, s.bottom_in_world.z]
                .map(|v| round(v).unwrap_or_default()),
            top: [s.top_in_world.x, s.top_in_world.y, s.top_in_world.z].map(|v| round(v).unwrap_or_default()),
            label: format!("stairs: floor {} - floor {}", s.lower, s.upper),
        })
        .collect();
    let u = up_vector;
    ViewModel {
        format: VIEW_MODEL_FORMAT,
        version: VIEW_MODEL_VERSION,
        building: graph.building().name.clone(),
        world_up: [u.x, u.y, u.z],
        unassigned_color: hex(UNASSIGNED_COLOR),
        stats: Stats {
            objects: graph.num_objects(),
            rooms: graph.num_rooms(),
            doorways: doorways.len(),
            relations: relations.len(),
            live_relations: relations.iter().filter(|r| r.status != "contradicted").count(),
            cloud_points_total: graph.objects().map(|(_, n)| n.cloud().len()).sum(),
            cloud_points_shown: cloud.as_ref().map_or(0, |c| c.num_points),
        },
        rooms,
        doorways,
        stairs,
        objects,
        relations,
        cloud,
        query: None,
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::fixtures::{fixture_graph, grid_cloud};
    use zing3d_graph::{GraphConfig, ObjectGeometry, RoomNode};

    fn options(max: usize) -> ModelOptions {
        ModelOptions { include_clouds: true, max_cloud_points: max }
    }

    #[test]
    fn subsampling_is_even_and_deterministic() {
        assert_eq!(subsample_indices(5, 10).collect::<Vec<_>>(), [0, 1, 2, 3, 4]);
        assert_eq!(subsample_indices(10, 4).collect::<Vec<_>>(), [0, 2, 5, 7]);
        assert_eq!(subsample_indices(10, 0).count(), 0);
        let a: Vec<usize> = subsample_indices(1_000_003, 1000).collect();
        assert_eq!(a, subsample_indices(1_000_003, 1000).collect::<Vec<_>>());
        assert_eq!(a.len(), 1000);
        assert!(a.windows(2).all(|w| w[0] < w[1] && w[1] - w[0] >= 1000 && w[1] - w[0] <= 1001));
        assert!(*a.last().expect("non-empty") < 1_000_003);
        // No overflow on huge counts.
        assert_eq!(subsample_indices(usize::MAX, 2).last(), Some(usize::MAX / 2));
    }

    #[test]
    fn fused_cloud_is_capped_and_keeps_objects_contiguous() {
        let g = fixture_graph();
        let total: usize = g.objects().map(|(_, n)| n.cloud().len()).sum();
        assert!(total > 300, "fixture has clouds ({total} points)");
        let m = build_view_model(&g, &options(300));
        let cloud = m.cloud.as_ref().expect("cloud included");
        assert_eq!(cloud.num_points, 300);
        assert_eq!(m.stats.cloud_points_total, total);
        assert_eq!(m.stats.cloud_points_shown, 300);
        let b64 = base64::engine::general_purpose::STANDARD;
        assert_eq!(b64.decode(&cloud.positions_f32_b64).expect("base64").len(), 300 * 12);
        assert_eq!(b64.decode(&cloud.colors_u8_b64).expect("base64").len(), 300 * 3);
        let mut next = 0;
        for r in &cloud.ranges {
            assert_eq!(r[1], next, "ranges are contiguous, in object order");
            next += r[2];
        }
        assert_eq!(next, 300);
        assert_eq!(cloud.ranges.len(), cloud.original_colors.len());
        // Same input, same bytes.
        let again = build_view_model(&g, &options(300));
        assert_eq!(again.cloud.expect("cloud").positions_f32_b64, cloud.positions_f32_b64);
        // Everything when it fits; nothing when left out.
        assert_eq!(build_view_model(&g, &options(usize::MAX)).stats.cloud_points_shown, total);
        let none = build_view_model(&g, &ModelOptions { include_clouds: false, max_cloud_points: 10 });
        assert!(none.cloud.is_none());
        assert_eq!(none.stats.cloud_points_shown, 0);
    }

    #[test]
    fn model_lists_every_object_room_and_relation() {
        let g = fixture_graph();
        let m = build_view_model(&g, &options(1000));
        assert_eq!(m.objects.len(), g.num_objects());
        assert_eq!(m.stats.objects, g.num_objects());
        assert_eq!(m.rooms.len(), 2);
        assert_eq!(m.relations.len(), g.num_relations());
        assert_eq!(m.stats.live_relations, m.relations.iter().filter(|r| r.status != "contradicted").count());
        assert!(m.relations.iter().any(|r| r.status == "contradicted"), "fixture has a contradicted edge");
        assert!(m.relations.iter().any(|r| r.status == "consistent"));
        for o in &m.objects {
            assert_eq!(o.corners.as_ref().map(Vec::len), Some(8), "object {} has a box", o.id);
            let room_color = o.room.and_then(|r| m.rooms.iter().find(|x| x.id == r)).map(|r| r.color.clone());
            assert_eq!(
                o.color,
                room_color.unwrap_or_else(|| hex(UNASSIGNED_COLOR)),
                "objects take their room's colour"
            );
        }
        assert_eq!(m.rooms[0].color, hex(ROOM_PALETTE[0]));
        assert_ne!(m.rooms[0].color, m.rooms[1].color);
        assert_eq!(m.rooms[0].adjacent, [[m.rooms[1].id, 1]]);
        assert!(m.objects.iter().any(|o| o.box_kind == BoxKind::Gravity));
        assert!(m.objects.iter().any(|o| o.box_kind == BoxKind::Aabb));
    }

    #[test]
    fn rooms_carry_their_regions_and_the_doorways_their_bars() {
        let g = fixture_graph();
        let m = build_view_model(&g, &options(10));
        let kitchen = &m.rooms[0];
        let region = kitchen.region.as_ref().expect("the kitchen has a region");
        assert_eq!(region.polygon.len(), 6);
        assert_eq!(region.polygon[3], [1.0, 3.0, 0.0]);
        assert_eq!(region.area_m2, Some(8.0));
        // The L's centroid: the 3 x 3 square's less the 1 x 1 notch's, by area.
        assert_eq!(region.centroid, [1.625, 1.375, 0.0]);
        assert_eq!(kitchen.extent_source, Some("graph"), "the extent stays beside the region");
        assert!(m.rooms[1].region.is_none(), "the living room has no region: the page draws its extent");
        assert_eq!(m.stats.doorways, 1);
        let d = &m.doorways[0];
        assert_eq!(d.rooms, [kitchen.id, m.rooms[1].id]);
        assert_eq!((d.position, d.width_m), ([3.0, 1.0, 0.0], 0.9));
        // Across the opening: along the kitchen's east side, which the doorway sits on.
        assert_eq!(d.ends, [[3.0, 0.55, 0.0], [3.0, 1.45, 0.0]]);
        assert_eq!(d.label, "doorway 0.9 m: kitchen #1 - living room");
        let json = serde_json::to_value(&m).expect("serializes");
        assert_eq!(json["rooms"][0]["region"]["polygon"][1], serde_json::json!([3.0, 0.0, 0.0]));
        assert!(json["rooms"][1]["region"].is_null());
        assert_eq!(json["doorways"][0]["width_m"], 0.9);
    }

    #[test]
    fn a_doorway_far_from_any_outline_lies_across_the_line_between_the_rooms() {
        // Y-up: the floor is the x-z plane. Two rooms known only by their extents, side by side along x.
        let config = GraphConfig { world_up: WorldUp::y_up(), ..GraphConfig::default() };
        let mut g = SceneGraph::new(config).expect("valid config");
        let extent = |x: f64| Aabb::new(Point3::new(x, 0.0, 0.0), Point3::new(x + 2.0, 2.5, 3.0));
        let a = g.insert_room(RoomNode::new("hall").with_extent(extent(0.0)));
        let b = g.insert_room(RoomNode::new("study").with_extent(extent(2.0)));
        let doorway = Doorway { position_in_world: Point3::new(2.0, 0.0, 1.5), width_m: 0.8 };
        g.set_room_edge(a, b, 0, Some(doorway)).expect("known rooms");
        let m = build_view_model(&g, &options(0));
        let d = &m.doorways[0];
        assert_eq!(d.ends.map(|e| e[1]), [0.0, 0.0], "horizontal: no change along up");
        assert!((d.ends[0][0] - 2.0).abs() < 1e-9 && (d.ends[1][0] - 2.0).abs() < 1e-9, "{:?}", d.ends);
        assert!(((d.ends[0][2] - d.ends[1][2]).abs() - 0.8).abs() < 1e-9, "width apart: {:?}", d.ends);
        assert_eq!(d.label, "doorway 0.8 m: hall - study");
        // A region that is not a polygon is left out, and the extent is drawn instead.
        let bad =
            RoomRegion { polygon_in_world: vec![Point3::origin(), Point3::new(1.0, 0.0, 0.0)], area_m2: 1.0 };
        assert!(view_region(&bad, &Vector3::y()).is_none());
        let nan = RoomRegion {
            polygon_in_world: vec![
                Point3::origin(),
                Point3::new(f64::NAN, 0.0, 0.0),
                Point3::new(0.0, 0.0, 1.0),
            ],
            area_m2: 1.0,
        };
        assert!(view_region(&nan, &Vector3::y()).is_none());
        assert_eq!(metres_label(0.6000000000000001), "0.6 m");
        assert_eq!(metres_label(1.0), "1 m");
        assert_eq!(metres_label(0.866), "0.87 m");
    }

    #[test]
    fn aabb_corners_follow_the_up_axis() {
        let b = Aabb::new(Point3::new(0.0, 0.0, 0.0), Point3::new(1.0, 2.0, 3.0));
        let z = aabb_corners(&b, &WorldUp::z_up());
        assert!(z[..4].iter().all(|p| p.z == 0.0) && z[4..].iter().all(|p| p.z == 3.0));
        assert_eq!(aabb_size(&b, &WorldUp::z_up()), [1.0, 2.0, 3.0]);
        let y = aabb_corners(&b, &WorldUp::y_up());
        assert!(y[..4].iter().all(|p| p.y == 0.0) && y[4..].iter().all(|p| p.y == 2.0));
        let my = aabb_corners(&b, &WorldUp::minus_y_up());
        assert!(
            my[..4].iter().all(|p| p.y == 2.0) && my[4..].iter().all(|p| p.y == 0.0),
            "-Y up: bottom is max y"
        );
        // Footprint counter-clockwise seen from above: (c1 - c0) x (c3 - c0) points up.
        for up in [WorldUp::z_up(), WorldUp::y_up(), WorldUp::minus_y_up()] {
            let c = aabb_corners(&b, &up);
            let n = (c[1] - c[0]).cross(&(c[3] - c[0]));
            assert!(n.dot(&up.up()) > 0.0, "{up:?}");
        }
    }

    #[test]
    fn y_up_graphs_and_missing_geometry() {
        let config = GraphConfig { world_up: WorldUp::y_up(), ..GraphConfig::default() };
        let mut g = SceneGraph::new(config).expect("valid config");
        let room = g.insert_room(RoomNode::new("hall"));
        let up = g.config().world_up;
        let a = g.insert_object(
            ObjectNode::from_cloud("chair", grid_cloud([0.0, 0.0, 0.0], 3, None), up).expect("x"),
        );
        let nan = Aabb { min: Point3::new(f64::NAN, 0.0, 0.0), max: Point3::new(1.0, 1.0, 1.0) };
        let b = g.insert_object(
            ObjectNode::new("ghost", ObjectGeometry::from_aabb(nan)).with_confidence(f64::NAN),
        );
        g.set_object_room(a, Some(room)).expect("known");
        g.set_object_room(b, Some(room)).expect("known");
        let m = build_view_model(&g, &options(10));
        assert_eq!(m.world_up, [0.0, 1.0, 0.0]);
        let ghost = m.objects.iter().find(|o| o.id == b.0).expect("listed");
        assert!(ghost.corners.is_none() && ghost.centroid.is_none() && ghost.confidence.is_none());
        // The room has no extent of its own: it is the union of its finite object boxes.
        assert_eq!(m.rooms[0].extent_source, Some("objects"));
        let corners = m.rooms[0].corners.as_ref().expect("extent from objects");
        assert!(corners[..4].iter().all(|p| (p[1] - 0.01).abs() < 1e-9), "bottom at min y: {corners:?}");
        // Uncoloured cloud points take the room colour.
        let cloud = m.cloud.expect("cloud");
        assert_eq!(cloud.original_colors, [false]);
        let rgb = base64::engine::general_purpose::STANDARD.decode(cloud.colors_u8_b64).expect("b64");
        assert_eq!(rgb[..3], ROOM_PALETTE[0]);
    }

    #[test]
    fn palette_beyond_ten_rooms_stays_distinct() {
        let colors: std::collections::BTreeSet<[u8; 3]> = (0..40).map(room_color).collect();
        assert_eq!(colors.len(), 40);
        assert_eq!(round(-0.00001), Some(0.0));
        assert_eq!(round(1.23456), Some(1.2346));
        assert_eq!(round(f64::INFINITY), None);
    }
}
