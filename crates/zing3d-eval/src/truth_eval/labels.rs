//! Which names fit a truth object: labels compared by normalised form and head noun.
//!
//! Normalising, singularising and head nouns are the shared vocabulary's
//! ([`zing3d_vocab::labels`]), re-exported here as the evaluation has always offered them;
//! the rule that two labels are compatible, and which of a node's votes count, are the evaluation's.

use serde::{Deserialize, Serialize};
use zing3d_graph::ObjectNode;

use crate::truth::TruthObject;

pub use zing3d_vocab::{head_noun, normalize_label, singular};

/// Which of a node's label votes decide whether its label fits a truth object.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum LabelRule {
    /// Only the winning label (what exports and queries show). The default.
    #[default]
    Winner,
    /// Any label the node was ever given (lenient: credits a right name that lost the vote).
    AnyVote,
}

/// Whether two labels name the same kind of object: both non-empty and, after [`normalize_label`],
/// equal or with the same [`head_noun`]. `"chair"`, `"wooden chair"` and `"dining chairs"` are
/// compatible with `"dining chair"`; `"armchair"` and `"mug"` / `"cup"` are not.
pub fn labels_compatible(a: &str, b: &str) -> bool {
    let (na, nb) = (normalize_label(a), normalize_label(b));
    !na.is_empty() && !nb.is_empty() && (na == nb || head_noun(&na) == head_noun(&nb))
}

/// Whether the truth object accepts the node's label under `rule`.
pub(super) fn node_accepts(node: &ObjectNode, truth: &TruthObject, rule: LabelRule) -> bool {
    match rule {
        LabelRule::Winner => truth.accepts_label(node.label()),
        LabelRule::AnyVote => node.label_votes().iter().any(|(l, _)| truth.accepts_label(l)),
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::fixtures::object;

    /// The definitions `docs/eval.md` gives ("Labels"): the vocabulary's functions must keep them, or
    /// the evaluation's figures change.
    #[test]
    fn label_compatibility_by_head_noun_name_and_synonyms() {
        let t = object(1, "dining chair", &["seat", "kitchen stool"], [0.0; 3], [0.1; 3]);
        for ok in ["chair", "wooden chair", "Dining  Chairs", "dining chair", "seat", "stools", "a chair"] {
            assert!(t.accepts_label(ok), "{ok}");
        }
        for bad in ["armchair", "table", "", "chair cushion"] {
            assert!(!t.accepts_label(bad), "{bad}");
        }
        let mug = object(2, "mug", &[], [0.0; 3], [0.1; 3]);
        assert!(!mug.accepts_label("cup"));
        assert!(labels_compatible("coffee mugs", "mug"));
    }
}
