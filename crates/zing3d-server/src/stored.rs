//! A chunk's parsed answer as the store keeps it: [`ChunkGraph`] in JSON, masks as base64 PNG, so a
//! restarted server applies exactly what the VLM answered before it was killed, without asking again.
//!
//! [`ChunkGraph`] (from `zing3d-scene2d`) is not serializable: its masks are decoded images, and that
//! crate stays free of an image codec's text form. So the stored form is declared here with serde's
//! remote derive: the `*Def` structs name the fields of the real types, and the compiler checks that they
//! match them field for field (a field added to [`ChunkGraph`] fails this build instead of being lost),
//! with no hand-written conversion. The JSON is the one stores have always held.

use base64::Engine as _;
use image::GrayImage;
use serde::{Deserialize, Deserializer, Serialize, Serializer};
use zing3d_vlm::{ChunkGraph, ChunkObject, ObjectView, PixelBox, Relation2d};

/// A chunk's VLM outcome: its graph, or why there is none, and the calls it took.
#[derive(Debug, Clone, Serialize, Deserialize)]
pub(crate) struct StoredOutcome {
    /// The parsed answer, when there is one.
    pub graph: Option<StoredGraph>,
    /// Why there is none.
    pub failed: Option<String>,
    /// Calls made.
    pub calls: Vec<zing3d_vlm::CallRecord>,
    /// The frames sent when a budget left some out (the answer is spread onto all of them).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub frames_sent: Option<Vec<String>>,
}

impl StoredOutcome {
    /// An outcome without an answer.
    pub(crate) fn failed(reason: impl Into<String>) -> Self {
        Self { graph: None, failed: Some(reason.into()), calls: Vec::new(), frames_sent: None }
    }
}

/// A [`ChunkGraph`] in its stored form.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(transparent)]
pub(crate) struct StoredGraph(#[serde(with = "ChunkGraphDef")] pub ChunkGraph);

#[derive(Serialize, Deserialize)]
#[serde(remote = "ChunkGraph")]
struct ChunkGraphDef {
    chunk_index: usize,
    frames: Vec<String>,
    room_type: String,
    #[serde(with = "objects")]
    objects: Vec<ChunkObject>,
    relations: Vec<Relation2d>,
    warnings: Vec<String>,
}

#[derive(Serialize, Deserialize)]
#[serde(remote = "ChunkObject")]
struct ChunkObjectDef {
    id: u32,
    label: String,
    description: String,
    category: String,
    room_type: String,
    #[serde(with = "views")]
    views: Vec<ObjectView>,
}

#[derive(Serialize, Deserialize)]
#[serde(remote = "ObjectView")]
struct ObjectViewDef {
    frame: usize,
    box_2d: [f64; 4],
    box_px: PixelBox,
    /// The mask as a base64 PNG.
    #[serde(rename = "mask_png", with = "mask_png")]
    mask: Option<GrayImage>,
}

// `Vec`s of remote types go through these wrappers (serde's remote derive covers single values).
mod objects {
    use super::*;

    #[derive(Serialize)]
    struct Ref<'a>(#[serde(with = "ChunkObjectDef")] &'a ChunkObject);

    #[derive(Deserialize)]
    struct Owned(#[serde(with = "ChunkObjectDef")] ChunkObject);

    pub(super) fn serialize<S: Serializer>(v: &[ChunkObject], s: S) -> Result<S::Ok, S::Error> {
        s.collect_seq(v.iter().map(Ref))
    }

    pub(super) fn deserialize<'de, D: Deserializer<'de>>(d: D) -> Result<Vec<ChunkObject>, D::Error> {
        Ok(Vec::<Owned>::deserialize(d)?.into_iter().map(|o| o.0).collect())
    }
}

mod views {
    use super::*;

    #[derive(Serialize)]
    struct Ref<'a>(#[serde(with = "ObjectViewDef")] &'a ObjectView);

    #[derive(Deserialize)]
    struct Owned(#[serde(with = "ObjectViewDef")] ObjectView);

    pub(super) fn serialize<S: Serializer>(v: &[ObjectView], s: S) -> Result<S::Ok, S::Error> {
        s.collect_seq(v.iter().map(Ref))
    }

    pub(super) fn deserialize<'de, D: Deserializer<'de>>(d: D) -> Result<Vec<ObjectView>, D::Error> {
        Ok(Vec::<Owned>::deserialize(d)?.into_iter().map(|o| o.0).collect())
    }
}

/// A mask as a base64 PNG (`null` without one).
mod mask_png {
    use super::*;

    pub(super) fn serialize<S: Serializer>(mask: &Option<GrayImage>, s: S) -> Result<S::Ok, S::Error> {
        let Some(m) = mask else { return s.serialize_none() };
        let mut png = Vec::new();
        m.write_to(&mut std::io::Cursor::new(&mut png), image::ImageFormat::Png)
            .map_err(|e| serde::ser::Error::custom(format!("cannot encode a mask: {e}")))?;
        s.serialize_some(&base64::engine::general_purpose::STANDARD.encode(png))
    }

    pub(super) fn deserialize<'de, D: Deserializer<'de>>(d: D) -> Result<Option<GrayImage>, D::Error> {
        let Some(b64) = Option::<String>::deserialize(d)? else { return Ok(None) };
        let bad = |e: String| serde::de::Error::custom(format!("stored mask: {e}"));
        let png = base64::engine::general_purpose::STANDARD.decode(b64).map_err(|e| bad(e.to_string()))?;
        let img = image::load_from_memory_with_format(&png, image::ImageFormat::Png)
            .map_err(|e| bad(e.to_string()))?;
        Ok(Some(img.to_luma8()))
    }
}

#[cfg(test)]
mod tests {
    #![allow(clippy::unwrap_used)]
    use super::*;

    fn chunk_graph() -> ChunkGraph {
        let mut mask = image::GrayImage::new(4, 3);
        mask.put_pixel(1, 1, image::Luma([200]));
        ChunkGraph {
            chunk_index: 3,
            frames: vec!["a".into(), "b".into()],
            room_type: "kitchen".into(),
            objects: vec![ChunkObject {
                id: 7,
                label: "mug".into(),
                description: "a red mug".into(),
                category: "kitchenware".into(),
                room_type: "kitchen".into(),
                views: vec![
                    ObjectView {
                        frame: 1,
                        box_2d: [1.0, 2.0, 3.0, 4.0],
                        box_px: PixelBox { x_min: 0.5, y_min: 1.0, x_max: 2.0, y_max: 3.0 },
                        mask: Some(mask),
                    },
                    ObjectView {
                        frame: 0,
                        box_2d: [5.0, 6.0, 7.0, 8.0],
                        box_px: PixelBox { x_min: 0.0, y_min: 0.0, x_max: 1.0, y_max: 1.0 },
                        mask: None,
                    },
                ],
            }],
            relations: vec![Relation2d { subject: 7, predicate: "on top of".into(), object: 7 }],
            warnings: vec!["w".into()],
        }
    }

    #[test]
    fn a_chunk_graph_with_a_mask_round_trips() {
        let g = chunk_graph();
        let text = serde_json::to_string(&StoredGraph(g.clone())).unwrap();
        let back: StoredGraph = serde_json::from_str(&text).unwrap();
        assert_eq!(back.0, g);
    }

    #[test]
    fn the_stored_form_is_the_one_stores_hold() {
        // Written by the server before the remote derive (fields in this order, the mask as PNG).
        let mut png = Vec::new();
        chunk_graph().objects[0].views[0]
            .mask
            .as_ref()
            .unwrap()
            .write_to(&mut std::io::Cursor::new(&mut png), image::ImageFormat::Png)
            .unwrap();
        let b64 = base64::engine::general_purpose::STANDARD.encode(png);
        let old = format!(
            r#"{{"graph":{{"chunk_index":3,"frames":["a","b"],"room_type":"kitchen","objects":[{{"id":7,"label":"mug","description":"a red mug","category":"kitchenware","room_type":"kitchen","views":[{{"frame":1,"box_2d":[1.0,2.0,3.0,4.0],"box_px":{{"x_min":0.5,"y_min":1.0,"x_max":2.0,"y_max":3.0}},"mask_png":"{b64}"}},{{"frame":0,"box_2d":[5.0,6.0,7.0,8.0],"box_px":{{"x_min":0.0,"y_min":0.0,"x_max":1.0,"y_max":1.0}},"mask_png":null}}]}}],"relations":[{{"subject":7,"predicate":"on top of","object":7}}],"warnings":["w"]}},"failed":null,"calls":[]}}"#
        );
        let outcome: StoredOutcome = serde_json::from_str(&old).unwrap();
        assert_eq!(outcome.graph.as_ref().unwrap().0, chunk_graph());
        assert_eq!(serde_json::to_string(&outcome).unwrap(), old, "written as before");
    }
}
