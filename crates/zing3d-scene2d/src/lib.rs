//! The 2D scene graph of zing3d: what a VLM says about one chunk of frames, and the words every
//! stage uses for it.
//!
//! The VLM layer produces these types, the engine grounds them, the simulator writes them and the
//! evaluation scores against them. They depend on nothing heavier than `serde`, `schemars` and
//! `image`, so a crate that only reads a 2D scene graph compiles no HTTP stack.
//!
//! - [`SceneGraph2d`] is the answer format as a model writes it (boxes in the model's convention);
//!   [`scene_graph_2d_schema`] is its JSON Schema, [`response_schema`] the structured-output form.
//! - [`ChunkGraph`] is a parsed, validated answer: boxes as [`PixelBox`]es of the original frames,
//!   masks as full-frame maps ([`MASK_THRESHOLD`]).
//! - [`BoxConvention`] and [`pixel_box_from_model`] turn a model's box into pixels.
//! - [`vocab`]: structural labels, predicate kinds, synonyms and converses, room types.
//!
//! ```
//! use zing3d_scene2d::{BoxConvention, BoxOutcome, ImageSizes, PredicateKind, pixel_box_from_model};
//! let outcome = pixel_box_from_model([0.0, 0.0, 500.0, 250.0], BoxConvention::GeminiYxyx1000, ImageSizes::unscaled(640, 480));
//! let BoxOutcome::Inside(b) = outcome else { panic!("inside the frame") };
//! assert_eq!((b.x_max, b.y_max), (160.0, 240.0));
//! assert_eq!(PredicateKind::of("sitting on").converse(), Some(PredicateKind::Under));
//! ```

#![deny(missing_docs)]

mod boxes;
mod graph;

pub use boxes::{
    BoxConvention, BoxOutcome, ImageSizes, ModelResize, QWEN_FACTOR, QWEN25_MAX_PIXELS, QWEN25_MIN_PIXELS,
    pixel_box_from_model, qwen_smart_resize, unclipped_pixel_box,
};
pub use graph::{
    CATEGORIES, ChunkGraph, ChunkObject, FrameBox, MASK_THRESHOLD, Object2d, ObjectView, PixelBox,
    Relation2d, SCENE_GRAPH_2D_FORMAT, SCENE_GRAPH_2D_VERSION, SceneGraph2d, compact_response_schema,
    response_schema, scene_graph_2d_schema,
};
/// The one vocabulary (structural labels, predicates, room types, labels), from `zing3d-vocab`.
pub use zing3d_vocab as vocab;
pub use zing3d_vocab::{
    PredicateKind, converse_predicate, is_structural_label, normalize_predicate, normalize_room_type,
};
