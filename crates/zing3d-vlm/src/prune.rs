//! The answer format of task-guided pruning ([`crate::TASK_PRUNE_PROMPT`]) and its validation.

use schemars::JsonSchema;
use serde::{Deserialize, Serialize};

use crate::error::{Error, Result};
use crate::parse::parse_json_lenient;
use crate::prompt::MAX_RELEVANT_OBJECTS;

/// One relevant object chosen by the pruning call.
#[derive(Debug, Clone, PartialEq, Eq, Serialize, Deserialize, JsonSchema)]
pub struct RelevantObject {
    /// Object id in the graph that was sent.
    pub id: u64,
    /// Why it matters for the task.
    pub reason: String,
}

/// What the pruning call returns: the goal and at most [`MAX_RELEVANT_OBJECTS`] relevant objects.
#[derive(Debug, Clone, PartialEq, Eq, Serialize, Deserialize, JsonSchema)]
pub struct PruneAnswer {
    /// Id of the object the task is about.
    pub goal_object: u64,
    /// Other relevant objects, most relevant first.
    #[serde(default)]
    pub relevant: Vec<RelevantObject>,
}

/// The JSON Schema of a pruning answer, sent as the call's structured output (Gemini's
/// `responseJsonSchema`, OpenAI's `response_format` named by its `title`): strict-mode ready (every
/// property required, no others).
#[must_use]
pub fn prune_response_schema() -> serde_json::Value {
    serde_json::json!({
        "title": "task_prune",
        "type": "object",
        "properties": {
            "goal_object": {"type": "integer", "description": "id of the object the task is about"},
            "relevant": {
                "type": "array",
                "maxItems": MAX_RELEVANT_OBJECTS,
                "items": {
                    "type": "object",
                    "properties": {
                        "id": {"type": "integer"},
                        "reason": {"type": "string"}
                    },
                    "required": ["id", "reason"],
                    "additionalProperties": false
                }
            }
        },
        "required": ["goal_object", "relevant"],
        "additionalProperties": false
    })
}

/// Parses a pruning answer leniently, then keeps only ids in `known_ids`, drops duplicates and
/// the goal from `relevant`, and truncates to [`MAX_RELEVANT_OBJECTS`]. Returns warnings.
///
/// # Errors
/// [`Error::AnswerNotJson`], or [`Error::AnswerInvalid`] when the shape is wrong or the goal id is
/// unknown.
pub fn parse_prune_answer(text: &str, known_ids: &[u64]) -> Result<(PruneAnswer, Vec<String>)> {
    let json = parse_json_lenient(text)?;
    let answer: PruneAnswer = serde_path_to_error::deserialize(json.value)
        .map_err(|e| Error::AnswerInvalid(format!("{}: {}", e.path(), e.inner())))?;
    if !known_ids.contains(&answer.goal_object) {
        return Err(Error::AnswerInvalid(format!(
            "goal_object {} is not an id of the graph",
            answer.goal_object
        )));
    }
    let mut warnings = Vec::new();
    let mut relevant: Vec<RelevantObject> = Vec::new();
    for r in answer.relevant {
        if !known_ids.contains(&r.id) {
            warnings.push(format!("dropped relevant object {}: unknown id", r.id));
        } else if r.id == answer.goal_object || relevant.iter().any(|k| k.id == r.id) {
            warnings.push(format!("dropped relevant object {}: repeated", r.id));
        } else if relevant.len() == MAX_RELEVANT_OBJECTS {
            warnings.push(format!("dropped relevant object {}: more than {MAX_RELEVANT_OBJECTS}", r.id));
        } else {
            relevant.push(r);
        }
    }
    Ok((PruneAnswer { goal_object: answer.goal_object, relevant }, warnings))
}

#[cfg(test)]
#[allow(clippy::unwrap_used)]
mod tests {
    use super::*;

    #[test]
    fn the_prune_schema_requires_the_goal_and_accepts_a_valid_answer_shape() {
        let schema = prune_response_schema();
        assert_eq!(schema["title"], "task_prune");
        assert_eq!(schema["required"], serde_json::json!(["goal_object", "relevant"]));
        assert_eq!(schema["additionalProperties"], false);
        assert_eq!(schema["properties"]["relevant"]["maxItems"], MAX_RELEVANT_OBJECTS);
        let (a, _) = parse_prune_answer(
            r#"{"goal_object": 1, "relevant": [{"id": 2, "reason": "beside it"}]}"#,
            &[1, 2],
        )
        .unwrap();
        assert_eq!((a.goal_object, a.relevant.len()), (1, 1));
    }

    #[test]
    fn prune_answer_is_validated() {
        let ids: Vec<u64> = (1..=20).collect();
        let rel: Vec<String> = (1..=12).map(|i| format!(r#"{{"id":{i},"reason":"r"}}"#)).collect();
        let text = format!(
            "```json\n{{\"goal_object\":3,\"relevant\":[{},{{\"id\":99,\"reason\":\"x\"}}]}}\n```",
            rel.join(",")
        );
        let (a, w) = parse_prune_answer(&text, &ids).unwrap();
        assert_eq!(a.goal_object, 3);
        assert_eq!(a.relevant.len(), MAX_RELEVANT_OBJECTS);
        assert!(a.relevant.iter().all(|r| r.id != 3));
        assert!(w.iter().any(|w| w.contains("unknown id")));
        assert!(w.iter().any(|w| w.contains("repeated")));
        assert!(parse_prune_answer(r#"{"goal_object":42}"#, &ids).is_err());
        assert!(parse_prune_answer(r#"{"goal":1}"#, &ids).is_err());
    }
}
