//! Chunk answers of the VLM: lenient JSON reading (`repair_json`, `parse_json_lenient`) and the
//! strict validation of `parse_chunk_answer`, on arbitrary text.
//!
//! The context is fixed (default `AnswerLimits`): a chunk of 3 frames of 640x480, the second one sent to the model
//! downscaled to 320x240. An optional first byte 0x01..=0x04 picks the box convention (and is not
//! part of the text); any other input is parsed with the Gemini convention.
#![no_main]

use libfuzzer_sys::fuzz_target;
use zing3d_vlm::{AnswerLimits, BoxConvention, ImageSizes, ModelResize, ParseContext};

zing3d_fuzz::limited_alloc!();

fuzz_target!(init: zing3d_fuzz::init(), |data: &[u8]| {
    let (convention, data) = match data.first() {
        Some(1) => (BoxConvention::GeminiYxyx1000, &data[1..]),
        Some(2) => (BoxConvention::Xyxy1000, &data[1..]),
        Some(3) => (BoxConvention::XyxyAbsolute { resize: ModelResize::None }, &data[1..]),
        Some(4) => (BoxConvention::XyxyAbsolute { resize: ModelResize::QWEN25_DEFAULT }, &data[1..]),
        _ => (BoxConvention::GeminiYxyx1000, data),
    };
    let text = zing3d_fuzz::text(data);

    let repaired = zing3d_vlm::repair_json(&text);
    zing3d_fuzz::report("repair_json", &repaired.ok_or("nothing recovered"));
    zing3d_fuzz::report("parse_json_lenient", &zing3d_vlm::parse_json_lenient(&text));

    let frame_names: Vec<String> = (0..3).map(|i| format!("{i:05}")).collect();
    let sizes = [
        ImageSizes::unscaled(640, 480),
        ImageSizes { original_width_px: 640, original_height_px: 480, sent_width_px: 320, sent_height_px: 240 },
        ImageSizes::unscaled(640, 480),
    ];
    let limits = AnswerLimits::default();
    // Masks decoded: the parser's widest path.
    let ctx =
        ParseContext { chunk_index: 0, frame_names: &frame_names, sizes: &sizes, convention, limits, masks: true };
    let parsed = zing3d_vlm::parse_chunk_answer(&text, &ctx);
    zing3d_fuzz::report("parse_chunk_answer", &parsed);
    if let Ok(graph) = parsed {
        // What the documentation promises: the answer's limits hold, every kept view is in the
        // chunk and its box is in the frame.
        assert!(graph.objects.len() <= limits.max_objects, "{} objects kept", graph.objects.len());
        assert!(graph.relations.len() <= limits.max_relations, "{} relations kept", graph.relations.len());
        for object in &graph.objects {
            assert!(object.label.chars().count() <= limits.max_label_chars, "label {:?} kept", object.label);
            assert!(!object.views.is_empty(), "object {} kept without views", object.id);
            for view in &object.views {
                assert!(view.frame < sizes.len(), "view of frame {} kept", view.frame);
                let s = sizes[view.frame];
                let b = view.box_px;
                assert!(
                    b.x_min >= 0.0
                        && b.y_min >= 0.0
                        && b.x_max <= f64::from(s.original_width_px)
                        && b.y_max <= f64::from(s.original_height_px)
                        && b.x_min <= b.x_max
                        && b.y_min <= b.y_max,
                    "box {b:?} outside the {}x{} frame",
                    s.original_width_px,
                    s.original_height_px
                );
            }
        }
    }
});
