//! Bounded repair of JSON written by a model.
//!
//! Written here rather than taken from `jsonrepair` 0.1, which panicked on some short inputs and,
//! on one 12-character input (`",ñ}#`\n{¡''/"`), tried to allocate gigabytes: model output is
//! untrusted, and an allocation failure aborts the process. This repair is one linear scan over the
//! bytes, in memory linear in the input (the open brackets at every cut point are one shared tree,
//! not a copy each), plus at most [`MAX_ATTEMPTS`] parses. It handles what models actually do:
//! - prose or code fences before the JSON (scanning starts at the first `{`, else the first `[`)
//!   and after it (scanning stops when the root value closes);
//! - trailing commas before `}` or `]`;
//! - raw newlines and tabs inside strings;
//! - `NaN`, `Infinity` and numbers too large for a double (`1e999`), which JSON has no value for:
//!   written as `null`, so the field that held one fails validation by name;
//! - escaped lone UTF-16 surrogates (`"\ud800"`), which no string can hold: written as U+FFFD;
//! - truncation: the incomplete last element is dropped and open strings, arrays and objects are
//!   closed (if that does not parse, earlier elements are dropped one by one).
//!
//! Nesting deeper than the limit ([`DEFAULT_MAX_DEPTH`], serde_json's own) is refused during the
//! scan.

use serde_json::Value;

/// Most parse attempts after a truncation.
pub const MAX_ATTEMPTS: usize = 64;

/// Deepest nesting of arrays and objects accepted: serde_json's recursion limit.
pub const DEFAULT_MAX_DEPTH: usize = 128;

/// What a repair had to do, besides closing the value.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct RepairActions {
    /// `NaN`, `Infinity` or out-of-range numbers written as `null`.
    pub non_finite_numbers: usize,
    /// Lone surrogate escapes written as U+FFFD.
    pub lone_surrogates: usize,
    /// The input ended before the root value closed.
    pub truncated: bool,
}

impl RepairActions {
    /// The actions in words, for a warning.
    #[must_use]
    pub fn describe(&self) -> String {
        let mut parts = Vec::new();
        if self.non_finite_numbers > 0 {
            parts.push(format!(
                "{} non-finite number(s) (NaN, Infinity or out of range) read as null",
                self.non_finite_numbers
            ));
        }
        if self.lone_surrogates > 0 {
            parts.push(format!("{} lone surrogate escape(s) read as U+FFFD", self.lone_surrogates));
        }
        if self.truncated {
            parts.push("truncated answer closed, incomplete last element dropped".into());
        }
        if parts.is_empty() { "malformed JSON repaired".into() } else { parts.join("; ") }
    }
}

/// Why nothing could be recovered.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum RepairError {
    /// No `{` or `[` in the text.
    NoJson,
    /// Arrays and objects nest deeper than the limit.
    TooDeep {
        /// The limit.
        max_depth: usize,
    },
    /// Brackets that do not match, or a value that stays invalid after every repair.
    Unrecoverable,
}

impl std::fmt::Display for RepairError {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            Self::NoJson => write!(f, "no JSON object or array in the answer"),
            Self::TooDeep { max_depth } => {
                write!(f, "arrays and objects nest deeper than {max_depth} levels")
            }
            Self::Unrecoverable => write!(f, "no JSON object or array could be recovered from the answer"),
        }
    }
}

/// Repairs `text`; `None` when no JSON object or array can be recovered.
#[must_use]
pub fn repair_json(text: &str) -> Option<Value> {
    repair_json_within(text, DEFAULT_MAX_DEPTH).ok().map(|(v, _)| v)
}

/// Repairs `text`, refusing nesting deeper than `max_depth`; the value and what was done.
///
/// # Errors
/// [`RepairError`] saying why nothing could be recovered.
pub fn repair_json_within(text: &str, max_depth: usize) -> Result<(Value, RepairActions), RepairError> {
    let starts = [text.find('{'), text.find('[')];
    let mut last = RepairError::NoJson;
    for start in starts.into_iter().flatten() {
        match repair_from(&text[start..], max_depth) {
            Ok(v) => return Ok(v),
            Err(e @ RepairError::TooDeep { .. }) => return Err(e),
            Err(e) => last = e,
        }
    }
    Err(last)
}

/// The open brackets as a tree shared by every cut point: node `i` is a bracket and its parent.
#[derive(Debug, Default)]
struct Brackets {
    nodes: Vec<(u8, Option<u32>)>,
}

impl Brackets {
    fn push(&mut self, bracket: u8, parent: Option<u32>) -> Option<u32> {
        let id = u32::try_from(self.nodes.len()).ok()?;
        self.nodes.push((bracket, parent));
        Some(id)
    }

    fn bracket(&self, node: Option<u32>) -> Option<u8> {
        node.and_then(|n| self.nodes.get(n as usize)).map(|&(b, _)| b)
    }

    fn parent(&self, node: Option<u32>) -> Option<u32> {
        node.and_then(|n| self.nodes.get(n as usize)).and_then(|&(_, p)| p)
    }

    /// The closing brackets of the open ones, innermost first.
    fn closers(&self, mut node: Option<u32>) -> String {
        let mut out = String::new();
        while let Some(b) = self.bracket(node) {
            out.push(if b == b'{' { '}' } else { ']' });
            node = self.parent(node);
        }
        out
    }
}

/// A place where the output can be cut and closed: the output length and the innermost open bracket.
#[derive(Debug, Clone, Copy)]
struct CutPoint {
    len: usize,
    top: Option<u32>,
}

fn is_token_byte(b: u8) -> bool {
    b.is_ascii_alphanumeric() || matches!(b, b'+' | b'-' | b'.')
}

/// Writes a bare token found outside strings: `null` for what JSON cannot represent (NaN, Infinity, a
/// number that overflows a double), else the token unchanged.
fn push_token(out: &mut Vec<u8>, token: &[u8], actions: &mut RepairActions) {
    let word = token.strip_prefix(b"-").or_else(|| token.strip_prefix(b"+")).unwrap_or(token);
    let non_finite = [&b"nan"[..], b"infinity", b"inf"].iter().any(|w| word.eq_ignore_ascii_case(w))
        || (token.first().is_some_and(|b| b.is_ascii_digit() || *b == b'-')
            && std::str::from_utf8(token)
                .ok()
                .and_then(|t| t.parse::<f64>().ok())
                .is_some_and(f64::is_infinite));
    if non_finite {
        actions.non_finite_numbers += 1;
        out.extend_from_slice(b"null");
    } else {
        out.extend_from_slice(token);
    }
}

fn hex4(bytes: &[u8], at: usize) -> Option<u16> {
    let s = std::str::from_utf8(bytes.get(at..at + 4)?).ok()?;
    u16::from_str_radix(s, 16).ok()
}

fn repair_from(text: &str, max_depth: usize) -> Result<(Value, RepairActions), RepairError> {
    let bytes = text.as_bytes();
    let mut actions = RepairActions::default();
    let mut out: Vec<u8> = Vec::with_capacity(bytes.len() + 16);
    let mut brackets = Brackets::default();
    let mut top: Option<u32> = None;
    let mut depth = 0usize;
    let mut cuts: Vec<CutPoint> = Vec::new();
    let mut token: Vec<u8> = Vec::new();
    let mut in_string = false;
    let mut closed = false;
    let mut i = 0;
    while i < bytes.len() {
        let b = bytes[i];
        if in_string {
            match b {
                b'\\' => {
                    let next = bytes.get(i + 1).copied();
                    if next == Some(b'u') {
                        match hex4(bytes, i + 2) {
                            Some(hi @ 0xD800..=0xDBFF) => {
                                let lo = (bytes.get(i + 6..i + 8) == Some(b"\\u"))
                                    .then(|| hex4(bytes, i + 8))
                                    .flatten();
                                if lo.is_some_and(|lo| (0xDC00..=0xDFFF).contains(&lo)) {
                                    out.extend_from_slice(&bytes[i..i + 12]);
                                    i += 12;
                                } else {
                                    let _ = hi;
                                    actions.lone_surrogates += 1;
                                    out.extend_from_slice(b"\\uFFFD");
                                    i += 6;
                                }
                                continue;
                            }
                            Some(0xDC00..=0xDFFF) => {
                                actions.lone_surrogates += 1;
                                out.extend_from_slice(b"\\uFFFD");
                                i += 6;
                                continue;
                            }
                            _ => {}
                        }
                    }
                    out.push(b);
                    if let Some(n) = next {
                        out.push(n);
                        i += 1;
                    }
                }
                b'"' => {
                    in_string = false;
                    out.push(b);
                }
                b'\n' => out.extend_from_slice(b"\\n"),
                b'\r' => out.extend_from_slice(b"\\r"),
                b'\t' => out.extend_from_slice(b"\\t"),
                b if b < 0x20 => {}
                b => out.push(b),
            }
            i += 1;
            continue;
        }
        if is_token_byte(b) {
            token.push(b);
            i += 1;
            continue;
        }
        if !token.is_empty() {
            push_token(&mut out, &token, &mut actions);
            token.clear();
        }
        match b {
            b'"' => {
                in_string = true;
                out.push(b);
            }
            b'{' | b'[' => {
                depth += 1;
                if depth > max_depth {
                    return Err(RepairError::TooDeep { max_depth });
                }
                top = Some(brackets.push(b, top).ok_or(RepairError::Unrecoverable)?);
                out.push(b);
                cuts.push(CutPoint { len: out.len(), top });
            }
            b'}' | b']' => {
                let open = if b == b'}' { b'{' } else { b'[' };
                if brackets.bracket(top) != Some(open) {
                    return Err(RepairError::Unrecoverable);
                }
                // Drop a trailing comma.
                while out.last().is_some_and(u8::is_ascii_whitespace) {
                    out.pop();
                }
                if out.last() == Some(&b',') {
                    out.pop();
                }
                top = brackets.parent(top);
                depth -= 1;
                out.push(b);
                if top.is_none() {
                    closed = true;
                    break;
                }
            }
            b',' => {
                let len = out.len() - out.iter().rev().take_while(|c| c.is_ascii_whitespace()).count();
                cuts.push(CutPoint { len, top });
                out.push(b);
            }
            b => out.push(b),
        }
        i += 1;
    }
    let as_text = |v: Vec<u8>| String::from_utf8(v).map_err(|_| RepairError::Unrecoverable);
    if closed {
        let out = as_text(out)?;
        return serde_json::from_str(&out).map(|v| (v, actions)).map_err(|_| RepairError::Unrecoverable);
    }
    // Truncated. A bare token at the very end may be cut short (`3` of `35`): it is dropped with the
    // incomplete element. First try closing as is when the last token looks complete.
    actions.truncated = true;
    let out = as_text(out)?;
    let last = out.trim_end().chars().last();
    if !in_string && token.is_empty() && matches!(last, Some('}' | ']' | '"')) {
        let mut attempt = out.trim_end().to_owned();
        attempt.push_str(&brackets.closers(top));
        if let Ok(v) = serde_json::from_str::<Value>(&attempt) {
            return Ok((v, actions));
        }
    }
    for cut in cuts.iter().rev().take(MAX_ATTEMPTS) {
        let mut attempt = out.get(..cut.len).ok_or(RepairError::Unrecoverable)?.trim_end().to_owned();
        if attempt.ends_with(',') {
            attempt.pop();
        }
        attempt.push_str(&brackets.closers(cut.top));
        if let Ok(v) = serde_json::from_str::<Value>(&attempt) {
            return Ok((v, actions));
        }
    }
    Err(RepairError::Unrecoverable)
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

    #[test]
    fn deep_nesting_is_refused_in_linear_memory() {
        // 100,000 open brackets once took the repair to 4.9 GB (a copy of the bracket stack per cut).
        let deep = "[".repeat(100_000);
        assert_eq!(
            repair_json_within(&deep, DEFAULT_MAX_DEPTH),
            Err(RepairError::TooDeep { max_depth: 128 })
        );
        // Under the limit, a deep truncated value still closes.
        let ok = format!("{}[1], 2", "[".repeat(100));
        let (v, actions) = repair_json_within(&ok, DEFAULT_MAX_DEPTH).unwrap();
        assert!(actions.truncated);
        let mut inner = &v;
        for _ in 0..99 {
            inner = &inner[0];
        }
        assert_eq!(inner, &json!([[1]]));
        // Many cut points at a shallow depth: memory stays linear (the cut points share one tree).
        let wide = format!("[{}", "[1],".repeat(200_000));
        let (v, _) = repair_json_within(&wide, DEFAULT_MAX_DEPTH).unwrap();
        assert_eq!(v.as_array().map(Vec::len), Some(200_000));
    }

    #[test]
    fn non_finite_numbers_and_lone_surrogates_are_named() {
        let (v, a) =
            repair_json_within(r#"{"a": NaN, "b": [Infinity, -Infinity, 1e999, 2.5]}"#, 128).unwrap();
        assert_eq!(v, json!({"a": null, "b": [null, null, null, 2.5]}));
        assert_eq!(a.non_finite_numbers, 4);
        assert!(a.describe().contains("non-finite"));
        let (v, a) =
            repair_json_within(r#"{"label": "cup\ud800", "ok": "\ud83d\ude00", "lo": "\udc00x"}"#, 128)
                .unwrap();
        assert_eq!(v, json!({"label": "cup\u{FFFD}", "ok": "😀", "lo": "\u{FFFD}x"}));
        assert_eq!(a.lone_surrogates, 2);
        assert!(a.describe().contains("surrogate"));
        // Words inside strings are left alone.
        let (v, a) = repair_json_within(r#"{"label": "NaN Infinity", "n": 1,}"#, 128).unwrap();
        assert_eq!(v, json!({"label": "NaN Infinity", "n": 1}));
        assert_eq!(a, RepairActions::default());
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
