//! Lenient JSON reading, then strict validation of a chunk answer.
//!
//! Reading: the answer text is tried as JSON; if that fails, code fences and prose around the
//! outermost `{...}` are removed, and if that still fails [`repair_json`] drops trailing commas,
//! escapes raw newlines in strings and closes truncated ends (dropping the incomplete element).
//!
//! Validation, on the repaired value:
//! - the top level must be an object with `room_type` (string) and `objects` (array); otherwise
//!   the answer is invalid ([`Error::AnswerInvalid`]) and the runner retries with the message;
//! - each object must deserialize as [`Object2d`]; a malformed one (typically the last one of a
//!   truncated answer) is dropped with a warning, but if every object is malformed the answer is
//!   invalid;
//! - numeric strings in `id`, `frame`, `subject`, `object` are read as numbers;
//! - structural classes (walls, floors, ceilings, bare windows) are dropped ([`is_structural_label`]);
//! - duplicate ids are renumbered (max id + 1), a second box for the same frame is dropped;
//! - boxes are normalised to pixels of the original frame ([`pixel_box_from_model`]), clipped to
//!   the image or dropped with a warning; an object left without boxes is dropped;
//! - masks are decoded and pasted into the frame; a bad mask only loses the mask;
//! - relations naming unknown (or dropped) ids, self-relations and empty predicates are dropped.

use serde_json::Value;

use crate::boxes::{BoxConvention, BoxOutcome, ImageSizes, pixel_box_from_model, unclipped_pixel_box};
use crate::error::{Error, Result};
use crate::mask::{decode_mask_png, paste_mask_into_frame};
use crate::repair::repair_json;
use crate::scene_graph_2d::{ChunkGraph, ChunkObject, Object2d, ObjectView, Relation2d};

/// Head nouns of structural classes that are not objects (compared with the label's last word).
pub const STRUCTURAL_HEAD_NOUNS: [&str; 12] = [
    "wall",
    "walls",
    "floor",
    "floors",
    "flooring",
    "ceiling",
    "ceilings",
    "baseboard",
    "skirting",
    "room",
    "doorway",
    "opening",
];

/// Whole labels that are structural even though their head noun is not in
/// [`STRUCTURAL_HEAD_NOUNS`].
pub const STRUCTURAL_LABELS: [&str; 5] = ["window", "windows", "skirting board", "door frame", "ground"];

/// True for walls, floors, ceilings and similar structural classes, which the 2D scene graph
/// excludes (the prompt says so; this catches what the model still returns).
#[must_use]
pub fn is_structural_label(label: &str) -> bool {
    let lower = label.trim().to_ascii_lowercase();
    if STRUCTURAL_LABELS.contains(&lower.as_str()) {
        return true;
    }
    lower.split_whitespace().last().is_some_and(|head| STRUCTURAL_HEAD_NOUNS.contains(&head))
}

/// A JSON value read from a model answer, and whether it needed repair.
#[derive(Debug, Clone, PartialEq)]
pub struct LenientJson {
    /// The value.
    pub value: Value,
    /// What had to be done to read it (`None` when it parsed as is).
    pub repair: Option<&'static str>,
}

/// Reads JSON from model output leniently (see the module docs).
///
/// # Errors
/// [`Error::AnswerNotJson`] when nothing JSON-like can be recovered.
pub fn parse_json_lenient(text: &str) -> Result<LenientJson> {
    if let Ok(value) = serde_json::from_str::<Value>(text) {
        return Ok(LenientJson { value, repair: None });
    }
    let trimmed = strip_to_json(text);
    if let Ok(value) = serde_json::from_str::<Value>(trimmed) {
        return Ok(LenientJson { value, repair: Some("removed code fences or prose around the JSON") });
    }
    let value = repair_json(text).ok_or_else(|| {
        Error::AnswerNotJson("no JSON object or array could be recovered from the answer".into())
    })?;
    Ok(LenientJson { value, repair: Some("repaired malformed or truncated JSON") })
}

/// Cuts code fences and prose: from the first `{` (or `[` if earlier) to the matching last
/// closing bracket.
fn strip_to_json(text: &str) -> &str {
    let start = match (text.find('{'), text.find('[')) {
        (Some(a), Some(b)) => a.min(b),
        (Some(a), None) => a,
        (None, Some(b)) => b,
        (None, None) => return text.trim(),
    };
    let rest = &text[start..];
    let close = if rest.starts_with('{') { '}' } else { ']' };
    rest.rfind(close).map_or(rest, |end| &rest[..=end])
}

/// What the parser needs to know about the chunk to validate an answer.
#[derive(Debug, Clone, Copy)]
pub struct ParseContext<'a> {
    /// Chunk index in the run.
    pub chunk_index: usize,
    /// Frame names of the request, in order.
    pub frame_names: &'a [String],
    /// Size of each frame (original and as sent), same order.
    pub sizes: &'a [ImageSizes],
    /// Box convention of the model that answered.
    pub convention: BoxConvention,
}

/// Parses and validates a chunk answer into a [`ChunkGraph`] (see the module docs).
///
/// # Errors
/// [`Error::AnswerNotJson`] or [`Error::AnswerInvalid`]; their messages are written to be fed back
/// to the model in the validation retry.
pub fn parse_chunk_answer(text: &str, ctx: &ParseContext<'_>) -> Result<ChunkGraph> {
    let LenientJson { mut value, repair } = parse_json_lenient(text)?;
    let mut warnings = Vec::new();
    if let Some(what) = repair {
        warnings.push(format!("answer JSON: {what}"));
    }
    let Some(top) = value.as_object_mut() else {
        return Err(Error::AnswerInvalid(
            "the answer must be one JSON object with keys frames, room_type, objects, relations".into(),
        ));
    };
    let room_type = match top.get("room_type") {
        Some(Value::String(s)) if !s.trim().is_empty() => s.trim().to_owned(),
        Some(other) => {
            return Err(Error::AnswerInvalid(format!(
                "room_type: expected a non-empty string, got {}",
                short_json(other)
            )));
        }
        None => return Err(Error::AnswerInvalid("missing key room_type".into())),
    };
    let raw_objects = match top.remove("objects") {
        Some(Value::Array(items)) => items,
        Some(other) => {
            return Err(Error::AnswerInvalid(format!(
                "objects: expected an array, got {}",
                short_json(&other)
            )));
        }
        None => return Err(Error::AnswerInvalid("missing key objects".into())),
    };
    if let Some(Value::Array(frames)) = top.get("frames") {
        let given: Vec<&str> = frames.iter().filter_map(Value::as_str).collect();
        if !given.is_empty() && given != ctx.frame_names.iter().map(String::as_str).collect::<Vec<_>>() {
            warnings.push(format!(
                "answer lists frames {given:?}, request had {:?}; using the request's",
                ctx.frame_names
            ));
        }
    }

    let total = raw_objects.len();
    let mut malformed = Vec::new();
    let mut objects: Vec<ChunkObject> = Vec::new();
    let mut kept_ids = std::collections::BTreeSet::new();
    let mut max_id = 0u32;
    let mut parsed = Vec::new();
    for (i, mut raw) in raw_objects.into_iter().enumerate() {
        coerce_numeric_strings(&mut raw, &["id"]);
        if let Some(Value::Array(boxes)) = raw.get_mut("boxes") {
            for b in boxes {
                coerce_numeric_strings(b, &["frame"]);
            }
        }
        match serde_path_to_error::deserialize::<_, Object2d>(raw) {
            Ok(obj) => {
                max_id = max_id.max(obj.id);
                parsed.push(obj);
            }
            Err(e) => malformed.push(format!("objects[{i}].{}: {}", e.path(), e.inner())),
        }
    }
    if total > 0 && parsed.is_empty() {
        return Err(Error::AnswerInvalid(format!("no object follows the format: {}", malformed.join("; "))));
    }
    for m in malformed {
        warnings.push(format!("dropped malformed object {m}"));
    }

    for obj in parsed {
        if obj.label.trim().is_empty() {
            warnings.push(format!("dropped object {}: empty label", obj.id));
            continue;
        }
        if is_structural_label(&obj.label) {
            warnings.push(format!("dropped object {} ({}): structural class", obj.id, obj.label));
            continue;
        }
        let mut id = obj.id;
        if kept_ids.contains(&id) {
            max_id += 1;
            warnings.push(format!("object id {id} ({}) is a duplicate; renumbered to {max_id}", obj.label));
            id = max_id;
        }
        let views = views_of(&obj, id, ctx, &mut warnings);
        if views.is_empty() {
            warnings.push(format!("dropped object {id} ({}): no usable box", obj.label));
            continue;
        }
        kept_ids.insert(id);
        objects.push(ChunkObject {
            id,
            label: obj.label.trim().to_owned(),
            description: obj.description.trim().to_owned(),
            category: obj.category.trim().to_owned(),
            room_type: if obj.room_type.trim().is_empty() {
                room_type.clone()
            } else {
                obj.room_type.trim().to_owned()
            },
            views,
        });
    }

    let relations = relations_of(top.remove("relations"), &kept_ids, &mut warnings);
    Ok(ChunkGraph {
        chunk_index: ctx.chunk_index,
        frames: ctx.frame_names.to_vec(),
        room_type,
        objects,
        relations,
        warnings,
    })
}

fn views_of(obj: &Object2d, id: u32, ctx: &ParseContext<'_>, warnings: &mut Vec<String>) -> Vec<ObjectView> {
    let mut views: Vec<ObjectView> = Vec::new();
    for fb in &obj.boxes {
        let Some(&sizes) = ctx.sizes.get(fb.frame) else {
            warnings.push(format!(
                "object {id}: dropped box for frame {} (chunk has {} frames)",
                fb.frame,
                ctx.sizes.len()
            ));
            continue;
        };
        if views.iter().any(|v| v.frame == fb.frame) {
            warnings.push(format!("object {id}: dropped second box for frame {}", fb.frame));
            continue;
        }
        let box_px = match pixel_box_from_model(fb.box_2d, ctx.convention, sizes) {
            BoxOutcome::Inside(b) => b,
            BoxOutcome::Clipped(b) => {
                warnings.push(format!(
                    "object {id} frame {}: box {:?} clipped to the image",
                    fb.frame, fb.box_2d
                ));
                b
            }
            BoxOutcome::Dropped(why) => {
                warnings.push(format!("object {id} frame {}: dropped box {:?}: {why}", fb.frame, fb.box_2d));
                continue;
            }
        };
        let mask = fb.mask.as_deref().and_then(|text| {
            let unclipped = unclipped_pixel_box(fb.box_2d, ctx.convention, sizes)?;
            match decode_mask_png(text) {
                Ok(m) => {
                    let pasted = paste_mask_into_frame(
                        &m,
                        unclipped,
                        sizes.original_width_px,
                        sizes.original_height_px,
                    );
                    if pasted.is_none() {
                        warnings.push(format!("object {id} frame {}: mask covers no pixel", fb.frame));
                    }
                    pasted
                }
                Err(e) => {
                    warnings.push(format!("object {id} frame {}: mask dropped: {e}", fb.frame));
                    None
                }
            }
        });
        views.push(ObjectView { frame: fb.frame, box_2d: fb.box_2d, box_px, mask });
    }
    views.sort_by_key(|v| v.frame);
    views
}

fn relations_of(
    raw: Option<Value>,
    ids: &std::collections::BTreeSet<u32>,
    warnings: &mut Vec<String>,
) -> Vec<Relation2d> {
    let items = match raw {
        None | Some(Value::Null) => return Vec::new(),
        Some(Value::Array(items)) => items,
        Some(other) => {
            warnings.push(format!("relations: expected an array, got {}; ignored", short_json(&other)));
            return Vec::new();
        }
    };
    let mut out: Vec<Relation2d> = Vec::new();
    for (i, mut item) in items.into_iter().enumerate() {
        coerce_numeric_strings(&mut item, &["subject", "object"]);
        let rel = match serde_path_to_error::deserialize::<_, Relation2d>(item) {
            Ok(r) => r,
            Err(e) => {
                warnings.push(format!(
                    "dropped malformed relation relations[{i}].{}: {}",
                    e.path(),
                    e.inner()
                ));
                continue;
            }
        };
        let predicate = rel.predicate.trim().to_owned();
        if predicate.is_empty() {
            warnings.push(format!("dropped relation {i}: empty predicate"));
        } else if !ids.contains(&rel.subject) || !ids.contains(&rel.object) {
            warnings.push(format!(
                "dropped relation ({}, {predicate}, {}): unknown object id",
                rel.subject, rel.object
            ));
        } else if rel.subject == rel.object {
            warnings.push(format!(
                "dropped relation ({}, {predicate}, {}): subject is object",
                rel.subject, rel.object
            ));
        } else {
            let rel = Relation2d { predicate, ..rel };
            if out.contains(&rel) {
                warnings.push(format!("dropped duplicate relation {i}"));
            } else {
                out.push(rel);
            }
        }
    }
    out
}

/// Replaces string values like `"3"` of the named keys by numbers.
fn coerce_numeric_strings(value: &mut Value, keys: &[&str]) {
    if let Value::Object(map) = value {
        for key in keys {
            if let Some(v) = map.get_mut(*key)
                && let Some(n) = v.as_str().and_then(|s| s.trim().parse::<u64>().ok())
            {
                *v = Value::from(n);
            }
        }
    }
}

fn short_json(v: &Value) -> String {
    let s = v.to_string();
    if s.len() > 80 {
        let cut = (0..=80).rev().find(|&i| s.is_char_boundary(i)).unwrap_or(0);
        format!("{}...", &s[..cut])
    } else {
        s
    }
}

#[cfg(test)]
#[allow(clippy::unwrap_used)]
mod tests {
    use super::*;

    fn names(n: usize) -> Vec<String> {
        (0..n).map(|i| format!("{i:05}")).collect()
    }

    fn parse(text: &str) -> Result<ChunkGraph> {
        let frames = names(3);
        let sizes = vec![ImageSizes::unscaled(640, 480); 3];
        parse_chunk_answer(
            text,
            &ParseContext {
                chunk_index: 0,
                frame_names: &frames,
                sizes: &sizes,
                convention: BoxConvention::GeminiYxyx1000,
            },
        )
    }

    const GOOD: &str = r#"{"frames":["00000","00001","00002"],"room_type":"kitchen","objects":[
        {"id":1,"label":"chair","description":"a chair","category":"furniture","room_type":"kitchen",
         "boxes":[{"frame":0,"box_2d":[100,100,500,500]},{"frame":2,"box_2d":[100,200,500,600]}]},
        {"id":2,"label":"table","description":"a table","category":"furniture","room_type":"kitchen",
         "boxes":[{"frame":1,"box_2d":[400,0,900,1000]}]}],
        "relations":[{"subject":1,"predicate":"next to","object":2}]}"#;

    #[test]
    fn clean_answer_parses_without_warnings() {
        let g = parse(GOOD).unwrap();
        assert_eq!(g.objects.len(), 2);
        assert_eq!(g.relations.len(), 1);
        assert!(g.warnings.is_empty(), "{:?}", g.warnings);
        let v = &g.objects[0].views[1];
        assert_eq!(v.frame, 2);
        assert!((v.box_px.x_min - 128.0).abs() < 1e-9);
        assert!((v.box_px.y_max - 240.0).abs() < 1e-9);
    }

    #[test]
    fn code_fences_and_prose_are_removed() {
        let text = format!("Here is the scene graph you asked for:\n```json\n{GOOD}\n```\nHope it helps.");
        let g = parse(&text).unwrap();
        assert_eq!(g.objects.len(), 2);
        assert!(g.warnings[0].contains("code fences"));
    }

    #[test]
    fn trailing_commas_are_repaired() {
        let text = GOOD.replace("\"next to\",\"object\":2}]", "\"next to\",\"object\":2},],");
        let g = parse(&text).unwrap();
        assert_eq!(g.relations.len(), 1);
        assert!(g.warnings[0].contains("repaired"));
    }

    #[test]
    fn truncated_answer_keeps_complete_objects() {
        let cut = GOOD.find("{\"frame\":1").unwrap() + 14;
        let g = parse(&GOOD[..cut]).unwrap();
        assert_eq!(g.objects.len(), 1, "{:?}", g.warnings);
        assert_eq!(g.objects[0].label, "chair");
        // The cut object is closed without its boxes and dropped by validation.
        assert!(g.warnings.iter().any(|w| w.contains("repaired")), "{:?}", g.warnings);
    }

    #[test]
    fn truncated_array_end_is_closed() {
        let text = r#"{"room_type":"kitchen","objects":[{"id":1,"label":"cup","boxes":[{"frame":0,"box_2d":[1,2,300,400]}]}"#;
        let g = parse(text).unwrap();
        assert_eq!(g.objects.len(), 1);
    }

    #[test]
    fn schema_violation_is_invalid_with_a_path() {
        let err =
            parse(r#"{"room_type":"kitchen","objects":[{"id":"one","label":5,"boxes":[]}]}"#).unwrap_err();
        let msg = err.to_string();
        assert!(matches!(err, Error::AnswerInvalid(_)));
        assert!(msg.contains("objects[0]"), "{msg}");
        assert!(parse(r#"{"objects":[]}"#).is_err());
        assert!(parse(r#"[1,2,3]"#).is_err());
        assert!(matches!(parse("I cannot help with that."), Err(Error::AnswerNotJson(_))));
    }

    #[test]
    fn unknown_ids_duplicates_and_structure_are_resolved() {
        let text = r#"{"room_type":"office","objects":[
            {"id":1,"label":"desk","boxes":[{"frame":0,"box_2d":[0,0,500,500]}]},
            {"id":1,"label":"monitor","boxes":[{"frame":0,"box_2d":[0,0,100,100]},{"frame":0,"box_2d":[0,0,200,200]}]},
            {"id":3,"label":"white wall","boxes":[{"frame":0,"box_2d":[0,0,1000,1000]}]},
            {"id":4,"label":"wall clock","boxes":[{"frame":1,"box_2d":[0,0,100,100]},{"frame":7,"box_2d":[0,0,100,100]}]},
            {"id":5,"label":"lamp","boxes":[{"frame":0,"box_2d":[600,600,500,700]}]}],
          "relations":[{"subject":1,"predicate":"under","object":2},{"subject":1,"predicate":"left of","object":3},
                       {"subject":"4","predicate":"above","object":"1"},{"subject":4,"predicate":"","object":1},
                       {"subject":4,"predicate":"above","object":4}]}"#;
        let g = parse(text).unwrap();
        let labels: Vec<_> = g.objects.iter().map(|o| (o.id, o.label.as_str())).collect();
        assert_eq!(labels, vec![(1, "desk"), (6, "monitor"), (4, "wall clock")]);
        assert_eq!(g.objects[1].views.len(), 1);
        assert_eq!(g.objects[2].views.len(), 1);
        assert_eq!(g.relations, vec![Relation2d { subject: 4, predicate: "above".into(), object: 1 }]);
        for needle in
            ["duplicate", "structural", "frame 7", "unknown object id", "no usable box", "subject is object"]
        {
            assert!(
                g.warnings.iter().any(|w| w.contains(needle)),
                "no warning with {needle}: {:?}",
                g.warnings
            );
        }
        // Room type defaults to the chunk's.
        assert_eq!(g.objects[0].room_type, "office");
    }

    #[test]
    fn structural_labels() {
        for l in ["wall", "White Wall", "wooden floor", "ceiling", "window", "skirting board"] {
            assert!(is_structural_label(l), "{l}");
        }
        for l in ["wall clock", "floor lamp", "window blinds", "ceiling fan", "chair"] {
            assert!(!is_structural_label(l), "{l}");
        }
    }

    #[test]
    fn masks_are_pasted_and_bad_masks_only_lose_the_mask() {
        let mask = crate::mask::encode_mask_png(&image::GrayImage::from_pixel(4, 4, image::Luma([255])));
        let text = format!(
            r#"{{"room_type":"k","objects":[{{"id":1,"label":"cup","boxes":[
                {{"frame":0,"box_2d":[0,0,500,500],"mask":"{mask}"}},
                {{"frame":1,"box_2d":[0,0,500,500],"mask":"garbage"}}]}}]}}"#
        );
        let g = parse(&text).unwrap();
        let m = g.objects[0].views[0].mask.as_ref().unwrap();
        assert_eq!(m.dimensions(), (640, 480));
        assert_eq!(crate::mask::mask_area_px(m), 320 * 240);
        assert!(g.objects[0].views[1].mask.is_none());
        assert!(g.warnings.iter().any(|w| w.contains("mask dropped")));
    }

    proptest::proptest! {
        #[test]
        fn never_panics_on_any_text(text in ".{0,300}") {
            let _ = parse(&text);
        }

        #[test]
        fn never_panics_on_any_prefix_of_a_good_answer(cut in 0usize..700) {
            let cut = cut.min(GOOD.len());
            let _ = parse(&GOOD[..cut]);
        }
    }
}
