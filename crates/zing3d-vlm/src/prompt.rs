//! Versioned prompt templates and their rendering.
//!
//! Templates live in `prompts/<name>.v<N>.txt` at the repository root and are embedded at build
//! time. A template is never edited in place once released: a change gets a new file and version,
//! and the version is recorded in every run report and cache key. Placeholders are written
//! `{{name}}`; rendering fails on a placeholder without a value and on a value without a
//! placeholder, so templates and code cannot drift apart silently.

use crate::error::{Error, Result};
use zing3d_scene2d::BoxConvention;
use zing3d_scene2d::CATEGORIES;

/// A versioned prompt template.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct PromptTemplate {
    /// Version string, `<name>.v<N>`, recorded in run reports and cache keys.
    pub version: &'static str,
    /// Template text with `{{name}}` placeholders.
    pub text: &'static str,
}

/// The first chunk prompt: full sentences, every field for every object, the frames echoed, an answer
/// of any layout (sent with the response schema and its field descriptions).
pub const CHUNK_2DSG_PROMPT_V1: PromptTemplate =
    PromptTemplate { version: "chunk_2dsg.v1", text: include_str!("../../../prompts/chunk_2dsg.v1.txt") };

/// The chunk 2D scene graph prompt (also tells the model to leave out structural classes): the
/// compact one, asking for what the engine keeps and no more (descriptions of at most 8 words, an
/// object's room type only where it differs from the chunk's, no frame list echoed, compact JSON), and
/// sent with the schema's field descriptions left out ([`crate::compact_response_schema`]).
pub const CHUNK_2DSG_PROMPT: PromptTemplate =
    PromptTemplate { version: "chunk_2dsg.v2", text: include_str!("../../../prompts/chunk_2dsg.v2.txt") };

/// Words of the compact prompt that a simulated model reads as "answer compactly".
pub const COMPACT_ANSWER_RULE: &str = "Write compact JSON";

/// The chunk prompt of a version (`chunk_2dsg.v1`, `chunk_2dsg.v2`; `v1`, `v2` for short).
///
/// # Errors
/// [`Error::Config`] for an unknown version.
pub fn chunk_prompt_template(version: &str) -> Result<PromptTemplate> {
    match version.trim() {
        "chunk_2dsg.v1" | "v1" => Ok(CHUNK_2DSG_PROMPT_V1),
        "chunk_2dsg.v2" | "v2" => Ok(CHUNK_2DSG_PROMPT),
        other => {
            Err(Error::Config(format!("chunk_prompt must be chunk_2dsg.v1 or chunk_2dsg.v2, got `{other}`")))
        }
    }
}

/// Whether a chunk prompt asks for compact answers (and goes with the compact schema).
#[must_use]
pub fn is_compact(template: &PromptTemplate) -> bool {
    template.text.contains(COMPACT_ANSWER_RULE)
}

/// Sent after an invalid answer, with the validation error.
pub const RETRY_FEEDBACK_PROMPT: PromptTemplate = PromptTemplate {
    version: "retry_feedback.v1",
    text: include_str!("../../../prompts/retry_feedback.v1.txt"),
};

/// Task-guided pruning: a query, the robot pose and a compact graph in; the goal object and at
/// most [`MAX_RELEVANT_OBJECTS`] relevant objects with reasons out (see [`crate::PruneAnswer`]).
pub const TASK_PRUNE_PROMPT: PromptTemplate =
    PromptTemplate { version: "task_prune.v1", text: include_str!("../../../prompts/task_prune.v1.txt") };

/// Most relevant objects a pruning answer may list besides the goal.
pub const MAX_RELEVANT_OBJECTS: usize = 8;

impl PromptTemplate {
    /// Substitutes every `{{name}}` by its value.
    ///
    /// # Errors
    /// [`Error::Prompt`] when a placeholder has no value, a value has no placeholder, or a `{{`
    /// is not closed.
    pub fn render(&self, vars: &[(&str, &str)]) -> Result<String> {
        let err = |detail: String| Error::Prompt { version: self.version.to_owned(), detail };
        let mut out = String::with_capacity(self.text.len() + 256);
        let mut used = vec![false; vars.len()];
        let mut rest = self.text;
        while let Some(start) = rest.find("{{") {
            out.push_str(&rest[..start]);
            let after = &rest[start + 2..];
            let end = after.find("}}").ok_or_else(|| err("unclosed `{{`".into()))?;
            let name = after[..end].trim();
            let idx = vars
                .iter()
                .position(|(k, _)| *k == name)
                .ok_or_else(|| err(format!("no value for placeholder `{name}`")))?;
            used[idx] = true;
            out.push_str(vars[idx].1);
            rest = &after[end + 2..];
        }
        out.push_str(rest);
        if let Some(i) = used.iter().position(|u| !u) {
            return Err(err(format!("value `{}` has no placeholder", vars[i].0)));
        }
        Ok(out)
    }
}

/// Renders the chunk prompt for these frames, the model's box convention and the size the images
/// are sent at (needed for absolute-pixel conventions).
///
/// # Errors
/// [`Error::Prompt`] if the template and the code disagree (a bug, caught by the tests).
pub fn chunk_prompt(
    frame_names: &[String],
    convention: BoxConvention,
    sent_size_px: (u32, u32),
    masks: bool,
) -> Result<String> {
    chunk_prompt_with(&CHUNK_2DSG_PROMPT, frame_names, convention, sent_size_px, masks)
}

/// [`chunk_prompt`] of a given template ([`chunk_prompt_template`]).
///
/// # Errors
/// [`Error::Prompt`] if the template and the code disagree (a bug, caught by the tests).
pub fn chunk_prompt_with(
    template: &PromptTemplate,
    frame_names: &[String],
    convention: BoxConvention,
    sent_size_px: (u32, u32),
    masks: bool,
) -> Result<String> {
    let n = frame_names.len();
    let frame_list = frame_names
        .iter()
        .enumerate()
        .map(|(i, name)| format!("{i} = {name}"))
        .collect::<Vec<_>>()
        .join(", ");
    let frame_names_json = frame_names
        .iter()
        .map(|f| serde_json::Value::String(f.clone()).to_string())
        .collect::<Vec<_>>()
        .join(", ");
    let categories = CATEGORIES.join(", ");
    let mask_instruction = if masks {
        " Also give \"mask\" in each box entry: the segmentation mask of the object inside box_2d, \
         as a base64 PNG probability map of the box area (\"data:image/png;base64,...\")."
    } else {
        ""
    };
    let n_text = n.to_string();
    let last = n.saturating_sub(1).to_string();
    let box_format = convention.prompt_description(sent_size_px.0, sent_size_px.1);
    let mut vars: Vec<(&str, &str)> = vec![
        ("num_frames", &n_text),
        ("frame_list", &frame_list),
        ("last_frame", &last),
        ("categories", &categories),
        ("box_format", &box_format),
        ("mask_instruction", mask_instruction),
    ];
    // The compact prompt does not ask for the frames to be echoed.
    if !is_compact(template) {
        vars.push(("frame_names_json", &frame_names_json));
    }
    template.render(&vars)
}

/// Renders the feedback sent with the validation retry.
///
/// # Errors
/// [`Error::Prompt`] on a template bug.
pub fn retry_feedback_prompt(error: &str) -> Result<String> {
    RETRY_FEEDBACK_PROMPT.render(&[("error", error)])
}

/// Renders the task-guided pruning prompt. `graph_text` is the compact text form of the graph
/// described in the template; `robot_pose` is free text such as `(1.20, 3.40, 0.00), heading 90 deg`.
///
/// # Errors
/// [`Error::Prompt`] on a template bug.
pub fn task_prune_prompt(query: &str, robot_pose: &str, graph_text: &str) -> Result<String> {
    TASK_PRUNE_PROMPT.render(&[
        ("query", query),
        ("robot_pose", robot_pose),
        ("graph", graph_text),
        ("max_relevant", &MAX_RELEVANT_OBJECTS.to_string()),
    ])
}

#[cfg(test)]
#[allow(clippy::unwrap_used)]
mod tests {
    use super::*;

    #[test]
    fn render_checks_both_directions() {
        let t = PromptTemplate { version: "t.v1", text: "a {{x}} b {{ y }}" };
        assert_eq!(t.render(&[("x", "1"), ("y", "2")]).unwrap(), "a 1 b 2");
        assert!(t.render(&[("x", "1")]).is_err());
        assert!(t.render(&[("x", "1"), ("y", "2"), ("z", "3")]).is_err());
        let broken = PromptTemplate { version: "t.v1", text: "a {{x" };
        assert!(broken.render(&[("x", "1")]).is_err());
    }

    #[test]
    fn chunk_prompt_names_frames_and_convention() {
        let frames: Vec<String> = vec!["00000".into(), "00005".into()];
        let p = chunk_prompt_with(
            &CHUNK_2DSG_PROMPT_V1,
            &frames,
            BoxConvention::GeminiYxyx1000,
            (640, 480),
            false,
        )
        .unwrap();
        assert!(p.contains("0 = 00000, 1 = 00005"));
        assert!(p.contains("[ymin, xmin, ymax, xmax]"));
        assert!(p.contains("\"00000\", \"00005\""), "v1 asks for the frames to be echoed");
        assert!(!p.contains("{{"));
        assert!(!p.contains("segmentation mask"));
        let p = chunk_prompt(&frames, BoxConvention::default_for_model("qwen2.5-vl-7b"), (640, 480), true)
            .unwrap();
        assert!(p.contains("644x476"), "{p}");
        assert!(p.contains("segmentation mask"));
    }

    #[test]
    fn both_chunk_prompts_render_and_only_v2_is_compact() {
        let frames: Vec<String> = vec!["00000".into(), "00005".into()];
        let v1 = chunk_prompt_template("v1").unwrap();
        let v2 = chunk_prompt_template("chunk_2dsg.v2").unwrap();
        assert_eq!(v2, CHUNK_2DSG_PROMPT);
        assert!(!is_compact(&v1) && is_compact(&v2));
        let long = chunk_prompt_with(&v1, &frames, BoxConvention::GeminiYxyx1000, (640, 480), false).unwrap();
        let short =
            chunk_prompt_with(&v2, &frames, BoxConvention::GeminiYxyx1000, (640, 480), false).unwrap();
        for p in [&long, &short] {
            assert!(p.contains("0 = 00000, 1 = 00005") && p.contains("[ymin, xmin, ymax, xmax]"), "{p}");
            assert!(!p.contains("{{"));
        }
        assert!(
            short.len() * 4 < long.len() * 3,
            "v2 is at least a quarter shorter: {} vs {}",
            short.len(),
            long.len()
        );
        assert!(short.contains("when it is the chunk's") && !short.contains("\"00000\", \"00005\""));
        assert!(chunk_prompt_template("v3").is_err());
    }

    #[test]
    fn other_prompts_render() {
        assert!(retry_feedback_prompt("objects[0].label: bad").unwrap().contains("objects[0].label: bad"));
        let p = task_prune_prompt(
            "bring me a cup",
            "(0, 0, 0), heading 0 deg",
            "1 | cup | kitchen | (1, 2, 0) | red",
        )
        .unwrap();
        assert!(p.contains("bring me a cup") && p.contains("at most 8"));
    }
}
