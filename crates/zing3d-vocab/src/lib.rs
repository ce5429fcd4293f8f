//! The one vocabulary of zing3d: every stage that reads a label, a predicate or a room type reads it
//! through this crate, so the engine's merges, the queries' goals, the evaluation's judgements and the
//! simulator's statements cannot disagree about what a word means.
//!
//! # Concepts
//! - **Labels** ([`labels`]): open-vocabulary object names, normalised ([`normalize_label`]), reduced
//!   to singular words ([`singular`]) and canonical synonyms, with multi-word concept names ("bedside
//!   table" is a nightstand), hypernyms ("office chair" is a chair) and colour words. Two labels are
//!   compared by [`LabelSimilarity`]; [`HeadNounSimilarity`] is the rule-based default.
//! - **Structural classes** (walls, floors, ceilings, bare windows) are not objects
//!   ([`is_structural_label`]).
//! - **Predicates** ([`predicates`]): open text, stored normalised, whose meaning is one of the
//!   [`PredicateKind`]s, with synonyms and converses written once.
//! - **Room types** are normalised like predicates ([`normalize_room_type`]).
//!
//! # Implementation
//! Word tables are `const` arrays beside the functions that read them; nothing is loaded at run time
//! and the crate has no dependencies, so the graph data structure and the leaf crates take it for free.
#![deny(missing_docs)]

pub mod labels;
pub mod predicates;

pub use labels::{
    HeadNounSimilarity, LabelSimilarity, LabelWords, description_similarity, head_noun, normalize_label,
    singular,
};
pub use predicates::{
    PredicateKind, STRUCTURAL_HEAD_NOUNS, STRUCTURAL_LABELS, SYMMETRIC_SEMANTIC_PREDICATES,
    converse_predicate, is_structural_label, normalize_phrase, normalize_predicate, normalize_room_type,
};
