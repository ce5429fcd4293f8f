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

use serde::{Deserialize, Serialize};
use serde_json::Value;

use crate::error::{Error, Result};
use crate::mask::{decode_mask_png, fit_mask_to_box};
use crate::repair::{DEFAULT_MAX_DEPTH, RepairError, repair_json_within};
use zing3d_scene2d::{BoxConvention, BoxOutcome, ImageSizes, pixel_box_from_model, unclipped_pixel_box};
use zing3d_scene2d::{ChunkGraph, ChunkObject, Object2d, ObjectView, Relation2d, is_structural_label};

/// Bounds on what one answer may hold: model output is untrusted, and these keep a hostile or runaway
/// answer from taking the process's memory. Over a bound, an answer is refused (bytes, depth) or
/// cut with a warning (objects, relations, text).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct AnswerLimits {
    /// Longest answer text, bytes.
    pub max_answer_bytes: usize,
    /// Deepest nesting of arrays and objects (serde_json's own limit).
    pub max_json_depth: usize,
    /// Most objects kept from one chunk answer (the rest are dropped with a warning).
    pub max_objects: usize,
    /// Most relations kept from one chunk answer.
    pub max_relations: usize,
    /// Longest label, characters (longer ones are cut).
    pub max_label_chars: usize,
    /// Longest description, category or room type, characters (longer ones are cut).
    pub max_text_chars: usize,
    /// Read the boxes of a replayed answer that names none of the request's frames by position (with
    /// a warning). Off by default: such an answer was recorded for other frames (a replay of another
    /// sequence, or of other frames of this one), and is refused. A live model's answers are always
    /// read by position when their frame names do not match ([`crate::VlmBackend::replays_recordings`]).
    pub accept_foreign_frames: bool,
}

impl Default for AnswerLimits {
    /// Far above real answers (10 frames of a cluttered room give about 60 objects and 150 relations
    /// in 30 KB), far below what would strain memory.
    fn default() -> Self {
        Self {
            max_answer_bytes: 4 << 20,
            max_json_depth: DEFAULT_MAX_DEPTH,
            max_objects: 300,
            max_relations: 2000,
            max_label_chars: 120,
            max_text_chars: 1000,
            accept_foreign_frames: false,
        }
    }
}

impl AnswerLimits {
    /// Checks that every bound is at least 1.
    ///
    /// # Errors
    /// [`Error::Config`] naming the bad key.
    pub fn validate(&self) -> Result<()> {
        for (name, v) in [
            ("max_answer_bytes", self.max_answer_bytes),
            ("max_json_depth", self.max_json_depth),
            ("max_objects", self.max_objects),
            ("max_relations", self.max_relations),
            ("max_label_chars", self.max_label_chars),
            ("max_text_chars", self.max_text_chars),
        ] {
            if v == 0 {
                return Err(Error::Config(format!("limits.{name} must be at least 1")));
            }
        }
        Ok(())
    }
}

/// A JSON value read from a model answer, and whether it needed repair.
#[derive(Debug, Clone, PartialEq)]
pub struct LenientJson {
    /// The value.
    pub value: Value,
    /// What had to be done to read it (`None` when it parsed as is).
    pub repair: Option<String>,
}

/// Reads JSON from model output leniently (see the module docs), with the default [`AnswerLimits`].
///
/// # Errors
/// [`Error::AnswerNotJson`] when nothing JSON-like can be recovered.
pub fn parse_json_lenient(text: &str) -> Result<LenientJson> {
    parse_json_lenient_within(text, &AnswerLimits::default())
}

/// Reads JSON from model output leniently, within `limits` (answer bytes, nesting depth).
///
/// # Errors
/// [`Error::AnswerNotJson`] when the answer is over a limit or nothing JSON-like can be recovered; the
/// message says which, and where the strict parse failed.
pub fn parse_json_lenient_within(text: &str, limits: &AnswerLimits) -> Result<LenientJson> {
    if text.len() > limits.max_answer_bytes {
        return Err(Error::AnswerNotJson(format!(
            "the answer is {} bytes, over the limit of {} (limits.max_answer_bytes)",
            text.len(),
            limits.max_answer_bytes
        )));
    }
    let strict = match serde_json::from_str::<Value>(text) {
        Ok(value) if depth_within(&value, limits.max_json_depth) => {
            return Ok(LenientJson { value, repair: None });
        }
        Ok(_) => String::from("too deep"),
        Err(e) => e.to_string(),
    };
    let trimmed = strip_to_json(text);
    if let Ok(value) = serde_json::from_str::<Value>(trimmed)
        && depth_within(&value, limits.max_json_depth)
    {
        return Ok(LenientJson {
            value,
            repair: Some("removed code fences or prose around the JSON".into()),
        });
    }
    match repair_json_within(text, limits.max_json_depth) {
        Ok((value, actions)) => Ok(LenientJson { value, repair: Some(actions.describe()) }),
        Err(e @ RepairError::TooDeep { .. }) => {
            Err(Error::AnswerNotJson(format!("{e} (limits.max_json_depth)")))
        }
        Err(e) => Err(Error::AnswerNotJson(format!("{e}; strict parse: {strict}"))),
    }
}

/// True when `value` nests at most `max` arrays and objects deep (serde_json stops at 128 on its own;
/// a smaller configured limit is checked here).
fn depth_within(value: &Value, max: usize) -> bool {
    if max >= DEFAULT_MAX_DEPTH {
        return true;
    }
    let mut stack = vec![(value, 1usize)];
    while let Some((v, d)) = stack.pop() {
        let children: Box<dyn Iterator<Item = &Value>> = match v {
            Value::Array(a) => Box::new(a.iter()),
            Value::Object(o) => Box::new(o.values()),
            _ => continue,
        };
        if d > max {
            return false;
        }
        stack.extend(children.map(|c| (c, d + 1)));
    }
    true
}

/// `text` cut to at most `max` characters, and whether it was cut.
fn cut_chars(text: &str, max: usize) -> (String, bool) {
    match text.char_indices().nth(max) {
        Some((at, _)) => (text[..at].to_owned(), true),
        None => (text.to_owned(), false),
    }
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
    /// Bounds on the answer.
    pub limits: AnswerLimits,
    /// Decode the masks an answer carries (masks are used: the configuration's `masks`, or a backend
    /// that asks for them). Otherwise a mask is skipped undecoded, with one warning per chunk, and
    /// costs no memory.
    pub masks: bool,
}

/// Parses and validates a chunk answer into a [`ChunkGraph`] (see the module docs).
///
/// # Errors
/// [`Error::AnswerNotJson`] or [`Error::AnswerInvalid`]; their messages are written to be fed back
/// to the model in the validation retry.
pub fn parse_chunk_answer(text: &str, ctx: &ParseContext<'_>) -> Result<ChunkGraph> {
    let LenientJson { mut value, repair } = parse_json_lenient_within(text, &ctx.limits)?;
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
    // Box frame indices point into the answer's own frame list. When it names the frames and they differ
    // from the request's (a frame was dropped from the chunk since the answer was recorded), boxes are
    // moved to the request's frame of the same name, and boxes on frames the request lacks are dropped.
    let mut frame_map: Option<Vec<Option<usize>>> = None;
    if let Some(Value::Array(frames)) = top.get("frames") {
        let given: Vec<&str> = frames.iter().filter_map(Value::as_str).collect();
        if !given.is_empty() && given != ctx.frame_names.iter().map(String::as_str).collect::<Vec<_>>() {
            let map: Vec<Option<usize>> =
                given.iter().map(|g| ctx.frame_names.iter().position(|n| n == g)).collect();
            if map.iter().any(Option::is_some) {
                let missing: Vec<&str> =
                    given.iter().zip(&map).filter(|(_, m)| m.is_none()).map(|(g, _)| *g).collect();
                warnings.push(format!(
                    "answer lists frames {given:?}, request had {:?}; boxes matched by frame name{}",
                    ctx.frame_names,
                    if missing.is_empty() {
                        String::new()
                    } else {
                        format!(", boxes on {missing:?} dropped")
                    }
                ));
                frame_map = Some(map);
            } else if ctx.limits.accept_foreign_frames {
                warnings.push(format!(
                    "answer lists frames {given:?}, none of which the request had ({:?}); boxes read by position",
                    ctx.frame_names
                ));
            } else {
                return Err(Error::AnswerInvalid(format!(
                    "the answer is for frames {given:?}, none of which this chunk has ({:?}): an answer recorded for other frames is refused (`--accept-foreign-answers`, or `limits.accept_foreign_frames`, reads its boxes by position)",
                    ctx.frame_names
                )));
            }
        }
    }

    let mut raw_objects = raw_objects;
    if raw_objects.len() > ctx.limits.max_objects {
        warnings.push(format!(
            "the answer has {} objects; kept the first {} (limits.max_objects)",
            raw_objects.len(),
            ctx.limits.max_objects
        ));
        raw_objects.truncate(ctx.limits.max_objects);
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
            Ok(mut obj) => {
                max_id = max_id.max(obj.id);
                if let Some(map) = &frame_map {
                    remap_frames(&mut obj, map, &mut warnings);
                }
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

    let parsed_masks: Vec<usize> =
        parsed.iter().map(|o| o.boxes.iter().filter(|b| b.mask.is_some()).count()).collect();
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
            // A fresh id: one above the largest, or (when that overflows) the smallest unused one.
            let fresh = max_id.checked_add(1).or_else(|| (0..=u32::MAX).find(|i| !kept_ids.contains(i)));
            let Some(fresh) = fresh else {
                warnings.push(format!("dropped object {id} ({}): duplicate id and no id left", obj.label));
                continue;
            };
            max_id = max_id.max(fresh);
            warnings.push(format!("object id {id} ({}) is a duplicate; renumbered to {fresh}", obj.label));
            id = fresh;
        }
        let views = views_of(&obj, id, ctx, &mut warnings);
        if views.is_empty() {
            warnings.push(format!("dropped object {id} ({}): no usable box", obj.label));
            continue;
        }
        kept_ids.insert(id);
        let mut cut = Vec::new();
        let mut text = |name: &'static str, value: &str, max: usize| {
            let (t, was_cut) = cut_chars(value.trim(), max);
            if was_cut {
                cut.push(name);
            }
            t
        };
        let label = text("label", &obj.label, ctx.limits.max_label_chars);
        let description = text("description", &obj.description, ctx.limits.max_text_chars);
        let category = text("category", &obj.category, ctx.limits.max_text_chars);
        let object_room = text("room_type", &obj.room_type, ctx.limits.max_text_chars);
        if !cut.is_empty() {
            warnings.push(format!(
                "object {id}: {} cut to the length limit (limits.max_label_chars, limits.max_text_chars)",
                cut.join(", ")
            ));
        }
        objects.push(ChunkObject {
            id,
            label,
            description,
            category,
            room_type: if object_room.is_empty() { room_type.clone() } else { object_room },
            views,
        });
    }

    let skipped_masks: usize = if ctx.masks { 0 } else { parsed_masks.iter().sum() };
    if skipped_masks > 0 {
        warnings.push(format!(
            "{skipped_masks} mask(s) in the answer not decoded: masks are not used (`masks = false`); \
             their boxes stand in"
        ));
    }
    let relations = relations_of(top.remove("relations"), &kept_ids, &ctx.limits, &mut warnings);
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
        let mask = fb.mask.as_deref().filter(|_| ctx.masks).and_then(|text| {
            let unclipped = unclipped_pixel_box(fb.box_2d, ctx.convention, sizes)?;
            match decode_mask_png(text) {
                Ok(m) => {
                    let fitted = fit_mask_to_box(
                        &m,
                        unclipped,
                        box_px,
                        sizes.original_width_px,
                        sizes.original_height_px,
                    );
                    if fitted.is_none() {
                        warnings.push(format!("object {id} frame {}: mask covers no pixel", fb.frame));
                    }
                    fitted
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

/// Moves an object's boxes from the answer's frame indices to the request's (see `frame_map` above).
fn remap_frames(obj: &mut Object2d, map: &[Option<usize>], warnings: &mut Vec<String>) {
    let before = obj.boxes.len();
    obj.boxes.retain_mut(|b| match map.get(b.frame).copied().flatten() {
        Some(to) => {
            b.frame = to;
            true
        }
        None => false,
    });
    if obj.boxes.len() < before {
        warnings.push(format!(
            "object {}: dropped {} box(es) on frames the request does not have",
            obj.id,
            before - obj.boxes.len()
        ));
    }
}

fn relations_of(
    raw: Option<Value>,
    ids: &std::collections::BTreeSet<u32>,
    limits: &AnswerLimits,
    warnings: &mut Vec<String>,
) -> Vec<Relation2d> {
    let mut items = match raw {
        None | Some(Value::Null) => return Vec::new(),
        Some(Value::Array(items)) => items,
        Some(other) => {
            warnings.push(format!("relations: expected an array, got {}; ignored", short_json(&other)));
            return Vec::new();
        }
    };
    if items.len() > limits.max_relations {
        warnings.push(format!(
            "the answer has {} relations; kept the first {} (limits.max_relations)",
            items.len(),
            limits.max_relations
        ));
        items.truncate(limits.max_relations);
    }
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
        let (predicate, predicate_cut) = cut_chars(rel.predicate.trim(), limits.max_label_chars);
        if predicate_cut {
            warnings.push(format!("relation {i}: predicate cut to {} characters", limits.max_label_chars));
        }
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
                limits: AnswerLimits::default(),
                masks: true,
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
        assert!(g.warnings.iter().any(|w| w.contains("truncated answer closed")), "{:?}", g.warnings);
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
    fn masks_are_pasted_and_bad_masks_only_lose_the_mask() {
        let mask = crate::mask::encode_mask_png(&image::GrayImage::from_pixel(4, 4, image::Luma([255])));
        let text = format!(
            r#"{{"room_type":"k","objects":[{{"id":1,"label":"cup","boxes":[
                {{"frame":0,"box_2d":[0,0,500,500],"mask":"{mask}"}},
                {{"frame":1,"box_2d":[0,0,500,500],"mask":"garbage"}}]}}]}}"#
        );
        let g = parse(&text).unwrap();
        let m = g.objects[0].views[0].mask.as_ref().unwrap();
        assert_eq!(m.dimensions(), (320, 240), "the box's size");
        assert_eq!(crate::mask::mask_area_px(m), 320 * 240);
        assert!(g.objects[0].views[1].mask.is_none());
        assert!(g.warnings.iter().any(|w| w.contains("mask dropped")));
    }

    #[test]
    fn masks_are_not_decoded_when_masks_are_not_used() {
        // Hardening issue, item 19: with `masks = false` every mask of an answer was still decoded
        // into a full-frame map (2.4 GB for 300 objects x 10 boxes on 1920x1080 frames).
        let mask = crate::mask::encode_mask_png(&image::GrayImage::from_pixel(1, 1, image::Luma([255])));
        let boxes: Vec<String> =
            (0..3).map(|f| format!(r#"{{"frame":{f},"box_2d":[0,0,500,500],"mask":"{mask}"}}"#)).collect();
        let text = format!(
            r#"{{"room_type":"k","objects":[{{"id":1,"label":"cup","boxes":[{}]}}]}}"#,
            boxes.join(",")
        );
        let frames = names(3);
        let sizes = vec![ImageSizes::unscaled(1920, 1080); 3];
        let ctx = ParseContext {
            chunk_index: 0,
            frame_names: &frames,
            sizes: &sizes,
            convention: BoxConvention::GeminiYxyx1000,
            limits: AnswerLimits::default(),
            masks: false,
        };
        let g = parse_chunk_answer(&text, &ctx).unwrap();
        assert_eq!(g.objects[0].views.len(), 3, "the boxes stay");
        assert!(g.objects[0].views.iter().all(|v| v.mask.is_none()), "no mask decoded");
        assert!(
            g.warnings.iter().any(|w| w.contains("3 mask(s) in the answer not decoded")),
            "{:?}",
            g.warnings
        );
        // Used, each is kept at its box's size (960 x 540), not the frame's.
        let g = parse_chunk_answer(&text, &ParseContext { masks: true, ..ctx }).unwrap();
        assert!(g.objects[0].views.iter().all(|v| v.mask.as_ref().unwrap().dimensions() == (960, 540)));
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

    fn parse_with(text: &str, frames: &[String], limits: AnswerLimits) -> Result<ChunkGraph> {
        let sizes = vec![ImageSizes::unscaled(640, 480); frames.len()];
        parse_chunk_answer(
            text,
            &ParseContext {
                chunk_index: 0,
                frame_names: frames,
                sizes: &sizes,
                convention: BoxConvention::GeminiYxyx1000,
                limits,
                masks: true,
            },
        )
    }

    fn object(id: u64, label: &str, frame: usize) -> String {
        format!(
            r#"{{"id":{id},"label":"{label}","description":"d","category":"furniture","room_type":"kitchen",
               "boxes":[{{"frame":{frame},"box_2d":[100,100,500,500]}}]}}"#
        )
    }

    #[test]
    fn deeply_nested_answer_is_refused_with_the_depth_limit() {
        let deep = format!(r#"{{"room_type":"kitchen","objects":[],"x":{}"#, "[".repeat(100_000));
        let err = parse(&deep).unwrap_err().to_string();
        assert!(err.contains("deeper than 128") && err.contains("max_json_depth"), "{err}");
        let shallow_limit = AnswerLimits { max_json_depth: 3, ..AnswerLimits::default() };
        let err = parse_with(r#"{"room_type":"k","objects":[],"x":[[[1]]]}"#, &names(3), shallow_limit)
            .unwrap_err()
            .to_string();
        assert!(err.contains("deeper than 3"), "{err}");
    }

    #[test]
    fn answer_over_the_byte_limit_is_refused() {
        let limits = AnswerLimits { max_answer_bytes: 100, ..AnswerLimits::default() };
        let err = parse_with(GOOD, &names(3), limits).unwrap_err().to_string();
        assert!(err.contains("over the limit of 100") && err.contains("max_answer_bytes"), "{err}");
    }

    #[test]
    fn non_finite_numbers_and_lone_surrogates_give_a_clear_message() {
        // NaN in a box: read as null, so the object fails on the field that held it.
        let nan = GOOD.replacen("[100,100,500,500]", "[NaN,100,500,500]", 1);
        let g = parse(&nan).unwrap();
        assert!(g.warnings.iter().any(|w| w.contains("non-finite")), "{:?}", g.warnings);
        assert!(g.warnings.iter().any(|w| w.contains("objects[0].boxes[0].box_2d")), "{:?}", g.warnings);
        assert_eq!(g.objects.len(), 1);
        let huge = GOOD.replacen("[400,0,900,1000]", "[400,0,900,1e999]", 1);
        let g = parse(&huge).unwrap();
        assert!(g.warnings.iter().any(|w| w.contains("non-finite")), "{:?}", g.warnings);
        let inf = GOOD.replace("\"id\":2", "\"id\":Infinity");
        let g = parse(&inf).unwrap();
        assert!(g.warnings.iter().any(|w| w.contains("objects[1].id")), "{:?}", g.warnings);
        let surrogate = GOOD.replacen("a chair", "a chair \\ud800", 1);
        let g = parse(&surrogate).unwrap();
        assert_eq!(g.objects[0].description, "a chair \u{FFFD}");
        assert!(g.warnings.iter().any(|w| w.contains("surrogate")), "{:?}", g.warnings);
    }

    #[test]
    fn boxes_follow_frame_names_when_a_frame_was_dropped() {
        // Recorded for frames 00000..00002; frame 00001 failed to load, so the request has two frames.
        let request = vec!["00000".to_string(), "00002".to_string()];
        let g = parse_with(GOOD, &request, AnswerLimits::default()).unwrap();
        let chair = g.objects.iter().find(|o| o.label == "chair").unwrap();
        // The chair's box on answer frame 2 (00002) lands on request frame 1 (00002), not dropped.
        assert_eq!(chair.views.iter().map(|v| v.frame).collect::<Vec<_>>(), [0, 1]);
        assert_eq!(chair.views[1].box_2d, [100.0, 200.0, 500.0, 600.0]);
        // The table was only on 00001: no box left, dropped.
        assert!(g.objects.iter().all(|o| o.label != "table"));
        assert!(g.warnings.iter().any(|w| w.contains("matched by frame name")), "{:?}", g.warnings);
    }

    #[test]
    fn answers_recorded_for_other_frames_are_an_error_unless_accepted() {
        // Issue 22, items 6 and 18: answers of another sequence (or of chunk 0 replayed on frames 100
        // on) were read by position with one warning among many, and the build exited 0.
        let request = vec!["00100".to_string(), "00101".to_string(), "00102".to_string()];
        let e = parse_with(GOOD, &request, AnswerLimits::default()).unwrap_err();
        let text = e.to_string();
        assert!(text.contains("recorded for other frames") && text.contains("00100"), "{text}");
        let accepted = AnswerLimits { accept_foreign_frames: true, ..AnswerLimits::default() };
        let g = parse_with(GOOD, &request, accepted).unwrap();
        assert!(!g.objects.is_empty());
        assert!(g.warnings.iter().any(|w| w.contains("by position")), "{:?}", g.warnings);
    }

    #[test]
    fn duplicate_id_at_u32_max_does_not_overflow() {
        let max = u64::from(u32::MAX);
        let text = format!(
            r#"{{"room_type":"kitchen","objects":[{},{}],"relations":[]}}"#,
            object(max, "chair", 0),
            object(max, "table", 1)
        );
        let g = parse(&text).unwrap();
        let ids: Vec<u32> = g.objects.iter().map(|o| o.id).collect();
        assert_eq!(ids, [u32::MAX, 0]);
        assert!(g.warnings.iter().any(|w| w.contains("renumbered to 0")), "{:?}", g.warnings);
    }

    #[test]
    fn objects_relations_and_text_over_the_limits_are_cut() {
        let objects: Vec<String> = (1..=50).map(|i| object(i, "cup", 0)).collect();
        let relations: Vec<String> =
            (2..=50).map(|i| format!(r#"{{"subject":1,"predicate":"next to","object":{i}}}"#)).collect();
        let text = format!(
            r#"{{"room_type":"kitchen","objects":[{}],"relations":[{}]}}"#,
            objects.join(","),
            relations.join(",")
        );
        let limits = AnswerLimits { max_objects: 10, max_relations: 5, ..AnswerLimits::default() };
        let g = parse_with(&text, &names(3), limits).unwrap();
        assert_eq!(g.objects.len(), 10);
        assert_eq!(g.relations.len(), 5);
        assert!(g.warnings.iter().any(|w| w.contains("max_objects")));
        assert!(g.warnings.iter().any(|w| w.contains("max_relations")));
        let long = GOOD.replacen("a chair", &"very ".repeat(1000), 1);
        let g = parse(&long).unwrap();
        assert_eq!(g.objects[0].description.chars().count(), AnswerLimits::default().max_text_chars);
        assert!(g.warnings.iter().any(|w| w.contains("description cut")), "{:?}", g.warnings);
    }
}
