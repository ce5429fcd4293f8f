//! A chunk's parsed answer as the store keeps it: [`zing3d_vlm::ChunkGraph`] in JSON (masks as PNG), so a
//! restarted server applies exactly what the VLM answered before it was killed, without asking again.

use base64::Engine as _;
use serde::{Deserialize, Serialize};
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
}

#[derive(Debug, Clone, Serialize, Deserialize)]
pub(crate) struct StoredGraph {
    chunk_index: usize,
    frames: Vec<String>,
    room_type: String,
    objects: Vec<StoredObject>,
    relations: Vec<Relation2d>,
    warnings: Vec<String>,
}

#[derive(Debug, Clone, Serialize, Deserialize)]
struct StoredObject {
    id: u32,
    label: String,
    description: String,
    category: String,
    room_type: String,
    views: Vec<StoredView>,
}

#[derive(Debug, Clone, Serialize, Deserialize)]
struct StoredView {
    frame: usize,
    box_2d: [f64; 4],
    box_px: PixelBox,
    /// The mask as a base64 PNG.
    mask_png: Option<String>,
}

impl StoredGraph {
    pub(crate) fn from_graph(g: &ChunkGraph) -> Result<Self, String> {
        let objects = g
            .objects
            .iter()
            .map(|o| {
                let views = o
                    .views
                    .iter()
                    .map(|v| {
                        let mask_png = match &v.mask {
                            None => None,
                            Some(m) => {
                                let mut png = Vec::new();
                                m.write_to(&mut std::io::Cursor::new(&mut png), image::ImageFormat::Png)
                                    .map_err(|e| format!("cannot encode a mask: {e}"))?;
                                Some(base64::engine::general_purpose::STANDARD.encode(png))
                            }
                        };
                        Ok(StoredView { frame: v.frame, box_2d: v.box_2d, box_px: v.box_px, mask_png })
                    })
                    .collect::<Result<Vec<_>, String>>()?;
                Ok(StoredObject {
                    id: o.id,
                    label: o.label.clone(),
                    description: o.description.clone(),
                    category: o.category.clone(),
                    room_type: o.room_type.clone(),
                    views,
                })
            })
            .collect::<Result<Vec<_>, String>>()?;
        Ok(Self {
            chunk_index: g.chunk_index,
            frames: g.frames.clone(),
            room_type: g.room_type.clone(),
            objects,
            relations: g.relations.clone(),
            warnings: g.warnings.clone(),
        })
    }

    pub(crate) fn to_graph(&self) -> Result<ChunkGraph, String> {
        let objects = self
            .objects
            .iter()
            .map(|o| {
                let views = o
                    .views
                    .iter()
                    .map(|v| {
                        let mask = match &v.mask_png {
                            None => None,
                            Some(b64) => {
                                let png = base64::engine::general_purpose::STANDARD
                                    .decode(b64)
                                    .map_err(|e| format!("stored mask: {e}"))?;
                                let img = image::load_from_memory_with_format(&png, image::ImageFormat::Png)
                                    .map_err(|e| format!("stored mask: {e}"))?;
                                Some(img.to_luma8())
                            }
                        };
                        Ok(ObjectView { frame: v.frame, box_2d: v.box_2d, box_px: v.box_px, mask })
                    })
                    .collect::<Result<Vec<_>, String>>()?;
                Ok(ChunkObject {
                    id: o.id,
                    label: o.label.clone(),
                    description: o.description.clone(),
                    category: o.category.clone(),
                    room_type: o.room_type.clone(),
                    views,
                })
            })
            .collect::<Result<Vec<_>, String>>()?;
        Ok(ChunkGraph {
            chunk_index: self.chunk_index,
            frames: self.frames.clone(),
            room_type: self.room_type.clone(),
            objects,
            relations: self.relations.clone(),
            warnings: self.warnings.clone(),
        })
    }
}

#[cfg(test)]
mod tests {
    #![allow(clippy::unwrap_used)]
    use super::*;

    #[test]
    fn a_chunk_graph_with_a_mask_round_trips() {
        let mut mask = image::GrayImage::new(4, 3);
        mask.put_pixel(1, 1, image::Luma([200]));
        let g = ChunkGraph {
            chunk_index: 3,
            frames: vec!["a".into(), "b".into()],
            room_type: "kitchen".into(),
            objects: vec![ChunkObject {
                id: 7,
                label: "mug".into(),
                description: "a red mug".into(),
                category: "kitchenware".into(),
                room_type: "kitchen".into(),
                views: vec![ObjectView {
                    frame: 1,
                    box_2d: [1.0, 2.0, 3.0, 4.0],
                    box_px: PixelBox { x_min: 0.5, y_min: 1.0, x_max: 2.0, y_max: 3.0 },
                    mask: Some(mask),
                }],
            }],
            relations: vec![Relation2d { subject: 7, predicate: "on top of".into(), object: 7 }],
            warnings: vec!["w".into()],
        };
        let text = serde_json::to_string(&StoredGraph::from_graph(&g).unwrap()).unwrap();
        let back: StoredGraph = serde_json::from_str(&text).unwrap();
        assert_eq!(back.to_graph().unwrap(), g);
    }
}
