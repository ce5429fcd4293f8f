//! Bounded repair of JSON written by a model.
//!
//! Written here rather than taken from `jsonrepair` 0.1, which panicked on some short inputs and,
//! on one 12-character input (`",ñ}#`\n{¡''/"`), tried to allocate gigabytes: model output is
//! untrusted, and an allocation failure aborts the process. This repair is one linear scan plus at
//! most [`MAX_ATTEMPTS`] parses, and handles what models actually do:
//! - prose or code fences before the JSON (scanning starts at the first `{`, else the first `[`)
//!   and after it (scanning stops when the root value closes);
//! - trailing commas before `}` or `]`;
//! - raw newlines and tabs inside strings;
//! - truncation: the incomplete last element is dropped and open strings, arrays and objects are
//!   closed (if that does not parse, earlier elements are dropped one by one).

use serde_json::Value;

/// Most parse attempts after a truncation.
pub const MAX_ATTEMPTS: usize = 64;

/// A place where the output can be cut and closed: the output length and the open brackets.
#[derive(Debug, Clone)]
struct CutPoint {
    len: usize,
    stack: Vec<u8>,
}

/// Repairs `text`; `None` when no JSON object or array can be recovered.
#[must_use]
pub fn repair_json(text: &str) -> Option<Value> {
    let starts = [text.find('{'), text.find('[')];
    starts.into_iter().flatten().find_map(|start| repair_from(&text[start..]))
}

fn closers(stack: &[u8]) -> String {
    stack.iter().rev().map(|&b| if b == b'{' { '}' } else { ']' }).collect()
}

fn repair_from(text: &str) -> Option<Value> {
    let mut out = String::with_capacity(text.len() + 16);
    let mut stack: Vec<u8> = Vec::new();
    let mut cuts: Vec<CutPoint> = Vec::new();
    let mut in_string = false;
    let mut escaped = false;
    let mut closed = false;
    for c in text.chars() {
        if in_string {
            match c {
                _ if escaped => {
                    escaped = false;
                    out.push(c);
                }
                '\\' => {
                    escaped = true;
                    out.push(c);
                }
                '"' => {
                    in_string = false;
                    out.push(c);
                }
                '\n' => out.push_str("\\n"),
                '\r' => out.push_str("\\r"),
                '\t' => out.push_str("\\t"),
                c if u32::from(c) < 0x20 => {}
                c => out.push(c),
            }
            continue;
        }
        match c {
            '"' => {
                in_string = true;
                out.push(c);
            }
            '{' | '[' => {
                stack.push(c as u8);
                out.push(c);
                cuts.push(CutPoint { len: out.len(), stack: stack.clone() });
            }
            '}' | ']' => {
                let open = if c == '}' { b'{' } else { b'[' };
                if stack.last() != Some(&open) {
                    return None;
                }
                // Drop a trailing comma.
                let trimmed = out.trim_end().len();
                out.truncate(trimmed);
                if out.ends_with(',') {
                    out.pop();
                }
                stack.pop();
                out.push(c);
                if stack.is_empty() {
                    closed = true;
                    break;
                }
            }
            ',' => {
                cuts.push(CutPoint { len: out.trim_end().len(), stack: stack.clone() });
                out.push(c);
            }
            c => out.push(c),
        }
    }
    if closed {
        return serde_json::from_str(&out).ok();
    }
    // Truncated. First try closing as is when the last token looks complete.
    let last = out.trim_end().chars().last();
    if !in_string && matches!(last, Some('}' | ']' | '"')) {
        let mut attempt = out.trim_end().to_owned();
        attempt.push_str(&closers(&stack));
        if let Ok(v) = serde_json::from_str::<Value>(&attempt) {
            return Some(v);
        }
    }
    for cut in cuts.iter().rev().take(MAX_ATTEMPTS) {
        let mut attempt = out.get(..cut.len)?.trim_end().to_owned();
        if attempt.ends_with(',') {
            attempt.pop();
        }
        attempt.push_str(&closers(&cut.stack));
        if let Ok(v) = serde_json::from_str::<Value>(&attempt) {
            return Some(v);
        }
    }
    None
}

#[cfg(test)]
#[allow(clippy::unwrap_used)]
mod tests {
    use super::*;
    use serde_json::json;

    #[test]
    fn prose_fences_and_trailing_commas() {
        assert_eq!(repair_json("Sure:\n```json\n{\"a\": [1, 2,], }\n```\nDone."), Some(json!({"a": [1, 2]})));
        assert_eq!(repair_json("[1, 2, 3,]"), Some(json!([1, 2, 3])));
    }

    #[test]
    fn raw_newlines_in_strings() {
        assert_eq!(repair_json("{\"a\": \"x\ny\"}"), Some(json!({"a": "x\ny"})));
    }

    #[test]
    fn truncation_drops_the_incomplete_element() {
        assert_eq!(
            repair_json(r#"{"objects": [{"id": 1, "label": "cup"}, {"id": 2, "lab"#),
            Some(json!({"objects": [{"id": 1, "label": "cup"}, {"id": 2}]}))
        );
        assert_eq!(repair_json(r#"{"a": [1, 2, 3"#), Some(json!({"a": [1, 2]})));
        assert_eq!(repair_json(r#"{"a": [1, 2], "b": "tex"#), Some(json!({"a": [1, 2]})));
        assert_eq!(repair_json(r#"{"a": [{"b": 1}]"#), Some(json!({"a": [{"b": 1}]})));
        assert_eq!(repair_json(r#"{"a": "#), Some(json!({})));
    }

    #[test]
    fn hopeless_inputs_give_none() {
        assert_eq!(repair_json("no json at all"), None);
        assert_eq!(repair_json("{]"), None);
        // The input that made jsonrepair 0.1 allocate gigabytes: here a bounded, empty result.
        assert_eq!(repair_json(",ñ}#`\n{¡''/"), Some(json!({})));
    }

    proptest::proptest! {
        #[test]
        fn never_panics_and_stays_small(text in "[{}\\[\\]\",:'a1 \\n\\\\]{0,64}") {
            if let Some(v) = repair_json(&text) {
                proptest::prop_assert!(v.to_string().len() <= 4 * text.len() + 8);
            }
        }
    }
}
