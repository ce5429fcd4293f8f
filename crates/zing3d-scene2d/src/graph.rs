//! The 2D scene graph: what one chunk call returns.
//!
//! Two layers:
//! - [`SceneGraph2d`] is the answer format, exactly as a VLM writes it and as the recorded reference
//!   answers (`chunk_NN.json`) store it. Box coordinates are kept as the model gave them.
//! - [`ChunkGraph`] is the parsed, validated, normalised result: every box in pixels of the original
//!   frame, masks decoded into full-frame maps, unknown relation ids dropped, warnings listed.

use image::GrayImage;
use schemars::JsonSchema;
use serde::{Deserialize, Serialize};

/// Name of the answer format, recorded in documentation and run reports.
pub const SCENE_GRAPH_2D_FORMAT: &str = "zing3d.scene_graph_2d";
/// Version of the answer format.
pub const SCENE_GRAPH_2D_VERSION: u32 = 1;

/// Object categories the prompt asks for. Other strings are accepted (open vocabulary) but the
/// prompt steers models to these.
pub const CATEGORIES: [&str; 11] = [
    "furniture",
    "appliance",
    "electronics",
    "container",
    "decor",
    "textile",
    "tableware",
    "stationery",
    "plant",
    "fixture",
    "other",
];

/// A chunk's 2D scene graph as the VLM returns it (and as `chunk_NN.json` reference files hold it).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, JsonSchema)]
#[schemars(title = "SceneGraph2d")]
pub struct SceneGraph2d {
    /// The chunk's frames, in order (frame file stems). Box `frame` indices point into this list.
    #[serde(default)]
    pub frames: Vec<String>,
    /// Room type the chunk shows, e.g. "living room".
    pub room_type: String,
    /// Objects seen in the chunk, each once, with one box per frame in which it is visible.
    pub objects: Vec<Object2d>,
    /// Relations between objects of this chunk, by object id.
    #[serde(default)]
    pub relations: Vec<Relation2d>,
}

/// One physical object seen in a chunk.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, JsonSchema)]
pub struct Object2d {
    /// Integer id, unique within the chunk only.
    pub id: u32,
    /// Short open-vocabulary name, e.g. "wooden chair".
    pub label: String,
    /// One sentence: colour, material, shape, state.
    #[serde(default)]
    pub description: String,
    /// One of [`CATEGORIES`] (other strings are kept).
    #[serde(default)]
    pub category: String,
    /// Room this object belongs to.
    #[serde(default)]
    pub room_type: String,
    /// One box per frame in which the object is visible.
    pub boxes: Vec<FrameBox>,
}

/// The box (and optional mask) of one object in one frame, in the model's box convention.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, JsonSchema)]
pub struct FrameBox {
    /// Frame index within the chunk (0-based, into [`SceneGraph2d::frames`]).
    pub frame: usize,
    /// Four box coordinates in the model's convention (see `BoxConvention`); for Gemini and the
    /// reference files `[ymin, xmin, ymax, xmax]` on 0..1000.
    pub box_2d: [f64; 4],
    /// Optional segmentation mask: a base64 PNG probability map of the box area (Gemini 2.5),
    /// with or without a `data:image/png;base64,` prefix.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub mask: Option<String>,
}

/// A directed relation `(subject, predicate, object)` between two objects of a chunk.
#[derive(Debug, Clone, PartialEq, Eq, Serialize, Deserialize, JsonSchema)]
pub struct Relation2d {
    /// Id of the subject object.
    pub subject: u32,
    /// Spatial ("on top of", "next to", ...) or semantic ("used with", ...) predicate.
    pub predicate: String,
    /// Id of the object object.
    pub object: u32,
}

/// An axis-aligned box in pixels of the original (not resized) frame.
///
/// Pixel coordinates are continuous: `x_min = 0` is the left edge of the first column and
/// `x_max = width` the right edge of the last one. Always `0 <= x_min < x_max <= width` and
/// likewise for y once validated.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct PixelBox {
    /// Left edge, in pixels.
    pub x_min: f64,
    /// Top edge, in pixels.
    pub y_min: f64,
    /// Right edge, in pixels.
    pub x_max: f64,
    /// Bottom edge, in pixels.
    pub y_max: f64,
}

impl PixelBox {
    /// Width in pixels.
    #[must_use]
    pub fn width_px(&self) -> f64 {
        self.x_max - self.x_min
    }

    /// Height in pixels.
    #[must_use]
    pub fn height_px(&self) -> f64 {
        self.y_max - self.y_min
    }

    /// Area in square pixels.
    #[must_use]
    pub fn area_px2(&self) -> f64 {
        self.width_px().max(0.0) * self.height_px().max(0.0)
    }

    /// The whole pixels the box touches, `[x0, x1) x [y0, y1)` as `(x0, y0, x1, y1)`: its edges rounded
    /// outwards (`floor` of the minimum, `ceil` of the maximum), never below 0. A view's mask covers
    /// exactly these pixels.
    #[must_use]
    #[allow(clippy::cast_possible_truncation, clippy::cast_sign_loss)]
    pub fn covering_pixels(&self) -> (u32, u32, u32, u32) {
        // `as` saturates: NaN gives 0, a huge edge u32::MAX.
        let lo = |v: f64| v.floor().max(0.0) as u32;
        let hi = |v: f64| v.ceil().max(0.0) as u32;
        let (x0, y0) = (lo(self.x_min), lo(self.y_min));
        (x0, y0, hi(self.x_max).max(x0), hi(self.y_max).max(y0))
    }
}

/// Probability (0..255) above which a mask pixel belongs to the object (Gemini's cookbook uses 127).
pub const MASK_THRESHOLD: u8 = 127;

/// One object's view in one frame after parsing.
#[derive(Debug, Clone, PartialEq)]
pub struct ObjectView {
    /// Frame index within the chunk.
    pub frame: usize,
    /// Box as the model gave it (its convention).
    pub box_2d: [f64; 4],
    /// Box in pixels of the original frame, clipped to the image.
    pub box_px: PixelBox,
    /// The model's mask, when it gave one and masks are used: a probability map (0..255) of the box's
    /// pixels only ([`PixelBox::covering_pixels`] of `box_px`: as wide and high as they are, its
    /// top-left pixel at their top-left corner), so it costs the box's area, not the frame's. Read it
    /// through [`ObjectView::mask_at`].
    pub mask: Option<GrayImage>,
}

impl ObjectView {
    /// The mask's probability (0..255) at frame pixel `(u, v)`: 0 outside the box, or without a mask.
    /// A mask of another size than the box's pixels is read as a full-frame map (as answers stored
    /// before masks were kept at their box's size hold them).
    #[must_use]
    pub fn mask_at(&self, u: u32, v: u32) -> u8 {
        let Some(m) = &self.mask else { return 0 };
        let (x0, y0, x1, y1) = self.box_px.covering_pixels();
        let (x, y) = if m.dimensions() == (x1 - x0, y1 - y0) {
            if u < x0 || v < y0 {
                return 0;
            }
            (u - x0, v - y0)
        } else {
            (u, v)
        };
        m.get_pixel_checked(x, y).map_or(0, |p| p.0[0])
    }
}

/// An object of a parsed chunk.
#[derive(Debug, Clone, PartialEq)]
pub struct ChunkObject {
    /// Id, unique within the chunk (duplicates were renumbered).
    pub id: u32,
    /// Open-vocabulary label.
    pub label: String,
    /// One-sentence description.
    pub description: String,
    /// Category.
    pub category: String,
    /// Room type of the object.
    pub room_type: String,
    /// Views, sorted by frame, at most one per frame.
    pub views: Vec<ObjectView>,
}

/// A parsed, validated and normalised chunk answer.
#[derive(Debug, Clone, PartialEq)]
pub struct ChunkGraph {
    /// Chunk index in the run.
    pub chunk_index: usize,
    /// Frame names of the chunk (from the request, not from the answer).
    pub frames: Vec<String>,
    /// Room type of the chunk.
    pub room_type: String,
    /// Objects (structural classes such as walls and floors removed).
    pub objects: Vec<ChunkObject>,
    /// Relations whose subject and object both exist.
    pub relations: Vec<Relation2d>,
    /// What validation changed or dropped, one line each.
    pub warnings: Vec<String>,
}

impl ChunkGraph {
    /// The object with this id, if any.
    #[must_use]
    pub fn object(&self, id: u32) -> Option<&ChunkObject> {
        self.objects.iter().find(|o| o.id == id)
    }

    /// The graph of a request that carried only some of a chunk's frames, spread onto all of them:
    /// `sent[i]` is the position in `all` of the request's frame `i`. Views move to their frame's
    /// position in `all` (a view on a frame the request did not have is dropped); frames that were not
    /// sent have no views. Objects, relations and warnings are kept.
    #[must_use]
    pub fn spread_onto(&self, sent: &[usize], all: &[String]) -> Self {
        let mut g = self.clone();
        g.frames = all.to_vec();
        for o in &mut g.objects {
            o.views.retain_mut(|v| match sent.get(v.frame).copied().filter(|&to| to < all.len()) {
                Some(to) => {
                    v.frame = to;
                    true
                }
                None => false,
            });
            o.views.sort_by_key(|v| v.frame);
        }
        g
    }
}

/// JSON Schema (draft 2020-12) of [`SceneGraph2d`], as committed in `docs/schema/`.
#[must_use]
pub fn scene_graph_2d_schema() -> serde_json::Value {
    let mut value =
        serde_json::to_value(schemars::schema_for!(SceneGraph2d)).unwrap_or(serde_json::Value::Null);
    if let Some(map) = value.as_object_mut() {
        map.insert(
            "$comment".into(),
            serde_json::Value::String(format!(
                "{SCENE_GRAPH_2D_FORMAT} v{SCENE_GRAPH_2D_VERSION}; generated from the Rust types \
                 in crates/zing3d-scene2d (tests/it/main.rs regenerates it)"
            )),
        );
    }
    value
}

/// The schema sent to models as structured output: [`scene_graph_2d_schema`] with `$ref`s inlined,
/// `$schema`, `format` and titles removed (Gemini accepts an OpenAPI-like subset), every property
/// required and no additional properties (OpenAI strict mode), and the optional `mask` property
/// kept only when `masks` is true.
#[must_use]
pub fn response_schema(masks: bool) -> serde_json::Value {
    let full = serde_json::to_value(schemars::schema_for!(SceneGraph2d)).unwrap_or_default();
    let defs = full.get("$defs").cloned().unwrap_or_default();
    simplify_schema(&full, &defs, SchemaForm { masks, compact: false }, 0)
}

/// [`response_schema`] for the compact prompt: the fields' descriptions left out (the prompt says what
/// each field is) and no `frames` echo; about a third of the size.
#[must_use]
pub fn compact_response_schema(masks: bool) -> serde_json::Value {
    let full = serde_json::to_value(schemars::schema_for!(SceneGraph2d)).unwrap_or_default();
    let defs = full.get("$defs").cloned().unwrap_or_default();
    let mut schema = simplify_schema(&full, &defs, SchemaForm { masks, compact: true }, 0);
    if let Some(props) = schema.get_mut("properties").and_then(serde_json::Value::as_object_mut) {
        props.remove("frames");
    }
    if let Some(required) = schema.get_mut("required").and_then(serde_json::Value::as_array_mut) {
        required.retain(|r| r.as_str() != Some("frames"));
    }
    schema
}

#[derive(Clone, Copy)]
struct SchemaForm {
    masks: bool,
    compact: bool,
}

fn simplify_schema(
    node: &serde_json::Value,
    defs: &serde_json::Value,
    form: SchemaForm,
    depth: usize,
) -> serde_json::Value {
    let masks = form.masks;
    use serde_json::{Map, Value};
    const MAX_DEPTH: usize = 32;
    match node {
        Value::Object(map) if depth < MAX_DEPTH => {
            if let Some(Value::String(r)) = map.get("$ref") {
                let name = r.rsplit('/').next().unwrap_or_default();
                return defs.get(name).map_or(Value::Null, |d| simplify_schema(d, defs, form, depth + 1));
            }
            let mut out = Map::new();
            for (k, v) in map {
                match k.as_str() {
                    "$schema" | "$defs" | "$comment" | "format" | "title" => {}
                    "type" => {
                        let t = match v {
                            Value::Array(types) => types
                                .iter()
                                .find(|t| t.as_str() != Some("null"))
                                .cloned()
                                .unwrap_or(Value::Null),
                            other => other.clone(),
                        };
                        out.insert(k.clone(), t);
                    }
                    "properties" => {
                        let mut props = Map::new();
                        if let Value::Object(p) = v {
                            for (name, schema) in p {
                                if name == "mask" && !masks {
                                    continue;
                                }
                                props.insert(name.clone(), simplify_schema(schema, defs, form, depth + 1));
                            }
                        }
                        let required: Vec<Value> = props
                            .keys()
                            .filter(|k| k.as_str() != "mask")
                            .map(|k| Value::String(k.clone()))
                            .collect();
                        out.insert("required".into(), Value::Array(required));
                        out.insert("additionalProperties".into(), Value::Bool(false));
                        out.insert(k.clone(), Value::Object(props));
                    }
                    "required" | "additionalProperties" | "default" => {}
                    // A field's documentation (a property named `description` is in `properties`).
                    "description" if form.compact && v.is_string() => {}
                    _ => {
                        out.insert(k.clone(), simplify_schema(v, defs, form, depth + 1));
                    }
                }
            }
            Value::Object(out)
        }
        Value::Array(items) if depth < MAX_DEPTH => {
            Value::Array(items.iter().map(|i| simplify_schema(i, defs, form, depth + 1)).collect())
        }
        other => other.clone(),
    }
}

#[cfg(test)]
#[allow(clippy::unwrap_used)]
mod tests {
    use super::*;

    #[test]
    fn minimal_answer_deserializes_with_defaults() {
        let json = r#"{"room_type":"kitchen","objects":[{"id":1,"label":"cup","boxes":[{"frame":0,"box_2d":[1,2,3,4]}]}]}"#;
        let graph: SceneGraph2d = serde_json::from_str(json).unwrap();
        assert!(graph.frames.is_empty());
        assert!(graph.relations.is_empty());
        assert_eq!(graph.objects[0].boxes[0].box_2d, [1.0, 2.0, 3.0, 4.0]);
        assert_eq!(graph.objects[0].boxes[0].mask, None);
    }

    #[test]
    fn schema_names_the_required_fields() {
        let schema = scene_graph_2d_schema();
        let text = schema.to_string();
        for field in ["room_type", "objects", "box_2d", "predicate"] {
            assert!(text.contains(field), "schema lacks {field}");
        }
    }

    #[test]
    fn response_schema_is_self_contained_and_strict() {
        let schema = response_schema(false);
        let text = schema.to_string();
        assert!(!text.contains("$ref") && !text.contains("$defs") && !text.contains("format"), "{text}");
        let box_schema = &schema["properties"]["objects"]["items"]["properties"]["boxes"]["items"];
        assert!(box_schema["properties"].get("mask").is_none());
        let mut required: Vec<&str> =
            box_schema["required"].as_array().unwrap().iter().filter_map(|v| v.as_str()).collect();
        required.sort_unstable();
        assert_eq!(required, vec!["box_2d", "frame"]);
        assert_eq!(box_schema["additionalProperties"], false);
        assert_eq!(box_schema["properties"]["box_2d"]["minItems"], 4);
        let with_masks = response_schema(true);
        let mask = &with_masks["properties"]["objects"]["items"]["properties"]["boxes"]["items"]["properties"]
            ["mask"];
        assert_eq!(mask["type"], "string");
    }

    #[test]
    fn the_compact_schema_is_the_same_shape_without_documentation() {
        let full = response_schema(false);
        let compact = compact_response_schema(false);
        let (f, c) = (full.to_string(), compact.to_string());
        assert!(c.len() * 2 < f.len(), "{} vs {}", c.len(), f.len());
        let obj = &compact["properties"]["objects"]["items"];
        assert_eq!(obj["properties"]["description"]["type"], "string", "the description field stays");
        assert!(obj.get("description").is_none());
        assert!(compact["properties"].get("frames").is_none());
        assert!(!compact["required"].as_array().unwrap().iter().any(|r| r == "frames"));
        assert_eq!(obj["required"], full["properties"]["objects"]["items"]["required"]);
    }

    #[test]
    fn pixel_box_measures() {
        let b = PixelBox { x_min: 10.0, y_min: 20.0, x_max: 30.0, y_max: 60.0 };
        assert_eq!(b.width_px(), 20.0);
        assert_eq!(b.height_px(), 40.0);
        assert_eq!(b.area_px2(), 800.0);
    }

    #[test]
    fn a_partial_answer_spreads_onto_the_whole_chunk() {
        let b = PixelBox { x_min: 1.0, y_min: 2.0, x_max: 3.0, y_max: 4.0 };
        let view = |frame| ObjectView { frame, box_2d: [0.0; 4], box_px: b, mask: None };
        let g = ChunkGraph {
            chunk_index: 3,
            frames: vec!["b".into(), "d".into()],
            room_type: "kitchen".into(),
            objects: vec![ChunkObject {
                id: 1,
                label: "cup".into(),
                description: String::new(),
                category: String::new(),
                room_type: String::new(),
                views: vec![view(0), view(1), view(7)],
            }],
            relations: Vec::new(),
            warnings: vec!["w".into()],
        };
        let all: Vec<String> = ["a", "b", "c", "d"].iter().map(|s| (*s).to_string()).collect();
        let spread = g.spread_onto(&[1, 3], &all);
        assert_eq!(spread.frames, all);
        let frames: Vec<usize> = spread.objects[0].views.iter().map(|v| v.frame).collect();
        assert_eq!(frames, vec![1, 3], "views follow their frames; one on no sent frame is dropped");
        assert_eq!((spread.chunk_index, spread.warnings.len()), (3, 1));
    }
}
