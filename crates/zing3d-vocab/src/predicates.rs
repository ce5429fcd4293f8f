//! The vocabulary every stage shares: which labels are structure, what a predicate means, how a
//! room type is written.
//!
//! - **Structural labels** (walls, floors, ceilings, bare windows) are not objects; the VLM parser
//!   drops them ([`is_structural_label`]).
//! - **Predicates** are open text, stored normalised ([`normalize_predicate`]). Their meaning is one
//!   of the [`PredicateKind`]s: the engine checks each kind against the geometry, the evaluation
//!   judges each kind against the truth, the simulator states them. Every synonym a kind accepts
//!   is listed once, in [`PredicateKind::of`].
//! - **Converses**: `a on top of b` states what `b under a` states. [`PredicateKind::converse`]
//!   gives the kind, [`converse_predicate`] the text.
//! - **Room types** are normalised like predicates, and an empty one is `"unknown"`
//!   ([`normalize_room_type`]).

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

/// A phrase as stored: trimmed, lower-case, inner whitespace collapsed to single spaces
/// (`"  Next  To "` -> `"next to"`).
#[must_use]
pub fn normalize_phrase(text: &str) -> String {
    text.split_whitespace().map(str::to_lowercase).collect::<Vec<_>>().join(" ")
}

/// A predicate as stored: [`normalize_phrase`].
#[must_use]
pub fn normalize_predicate(predicate: &str) -> String {
    normalize_phrase(predicate)
}

/// A room type as stored: [`normalize_phrase`], and `"unknown"` when nothing is left.
#[must_use]
pub fn normalize_room_type(room_type: &str) -> String {
    let t = normalize_phrase(room_type);
    if t.is_empty() { "unknown".into() } else { t }
}

/// What a predicate claims. Every spatial kind has a geometric test in the engine and a judgement
/// against the truth in the evaluation; [`PredicateKind::Semantic`] is everything else.
#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord, Hash)]
pub enum PredicateKind {
    /// Subject rests on object ("on top of", "on", "sitting on", "supported by", ...).
    OnTopOf,
    /// Subject is beneath object ("under", "beneath", "supports", ...).
    Under,
    /// Subject is higher than object ("above", "over", ...).
    Above,
    /// Subject is lower than object ("below").
    Below,
    /// Subject is inside object ("inside", "in", "within", ...).
    Inside,
    /// Object is inside subject ("contains").
    Contains,
    /// The two are close ("next to", "beside", "near", ...).
    Near,
    /// The two touch ("touching", "leaning against", "attached to", ...).
    Contact,
    /// Subject is left of object, seen from the camera.
    LeftOf,
    /// Subject is right of object, seen from the camera.
    RightOf,
    /// Subject is nearer the camera than object.
    InFrontOf,
    /// Subject is farther from the camera than object.
    Behind,
    /// Not geometric ("used with", "part of", ...).
    Semantic,
}

/// Predicates without geometry that hold in both directions (`a used with b` iff `b used with a`).
pub const SYMMETRIC_SEMANTIC_PREDICATES: [&str; 2] = ["used with", "belongs to set with"];

impl PredicateKind {
    /// Every kind, in declaration order.
    pub const ALL: [Self; 13] = [
        Self::OnTopOf,
        Self::Under,
        Self::Above,
        Self::Below,
        Self::Inside,
        Self::Contains,
        Self::Near,
        Self::Contact,
        Self::LeftOf,
        Self::RightOf,
        Self::InFrontOf,
        Self::Behind,
        Self::Semantic,
    ];

    /// Classifies a predicate (normalised here; a leading "is " is ignored).
    #[must_use]
    pub fn of(predicate: &str) -> Self {
        let p = normalize_predicate(predicate);
        let p = p.strip_prefix("is ").unwrap_or(&p);
        match p {
            "on top of" | "on" | "on top" | "on the" | "atop" | "upon" | "sitting on" | "resting on"
            | "placed on" | "standing on" | "lying on" | "supported by" => Self::OnTopOf,
            "under" | "beneath" | "underneath" | "supports" | "supporting" => Self::Under,
            "above" | "over" | "hanging above" | "mounted above" => Self::Above,
            "below" => Self::Below,
            "inside" | "in" | "within" | "inside of" | "contained in" => Self::Inside,
            "contains" | "containing" => Self::Contains,
            "next to" | "beside" | "near" | "adjacent to" | "by" | "close to" | "alongside" | "near to"
            | "nearby" => Self::Near,
            "touching" | "leaning against" | "leaning on" | "attached to" | "against" | "mounted on"
            | "hanging on" | "in contact with" => Self::Contact,
            "left of" | "to the left of" | "on the left of" => Self::LeftOf,
            "right of" | "to the right of" | "on the right of" => Self::RightOf,
            "in front of" => Self::InFrontOf,
            "behind" | "in back of" => Self::Behind,
            _ => Self::Semantic,
        }
    }

    /// The canonical predicate of the kind, as reports and the simulator write it; `None` for
    /// [`PredicateKind::Semantic`], whose text is its own.
    #[must_use]
    pub fn canonical(self) -> Option<&'static str> {
        Some(match self {
            Self::OnTopOf => "on top of",
            Self::Under => "under",
            Self::Above => "above",
            Self::Below => "below",
            Self::Inside => "inside",
            Self::Contains => "contains",
            Self::Near => "next to",
            Self::Contact => "touching",
            Self::LeftOf => "left of",
            Self::RightOf => "right of",
            Self::InFrontOf => "in front of",
            Self::Behind => "behind",
            Self::Semantic => return None,
        })
    }

    /// The kind that states the same fact with subject and object swapped. Near and contact are
    /// their own converse; a semantic predicate has no known one.
    #[must_use]
    pub fn converse(self) -> Option<Self> {
        Some(match self {
            Self::OnTopOf => Self::Under,
            Self::Under => Self::OnTopOf,
            Self::Above => Self::Below,
            Self::Below => Self::Above,
            Self::Inside => Self::Contains,
            Self::Contains => Self::Inside,
            Self::Near => Self::Near,
            Self::Contact => Self::Contact,
            Self::LeftOf => Self::RightOf,
            Self::RightOf => Self::LeftOf,
            Self::InFrontOf => Self::Behind,
            Self::Behind => Self::InFrontOf,
            Self::Semantic => return None,
        })
    }

    /// Whether the predicate depends on the viewpoint (left/right of, in front of, behind).
    #[must_use]
    pub fn is_directional(self) -> bool {
        matches!(self, Self::LeftOf | Self::RightOf | Self::InFrontOf | Self::Behind)
    }
}

/// The predicate text that states the same fact with subject and object swapped, normalised.
///
/// - A predicate that holds both ways is its own converse: every "near" synonym ("beside" ->
///   "beside"), "touching", "in contact with", and [`SYMMETRIC_SEMANTIC_PREDICATES`].
/// - A predicate of a kind with a converse gives that kind's canonical text ("left of" ->
///   "right of", "sitting on" -> "under").
/// - Contact other than touching ("leaning against") and other semantic predicates have none.
#[must_use]
pub fn converse_predicate(predicate: &str) -> Option<String> {
    let p = normalize_predicate(predicate);
    let kind = PredicateKind::of(&p);
    let symmetric = kind == PredicateKind::Near
        || matches!(p.as_str(), "touching" | "in contact with")
        || SYMMETRIC_SEMANTIC_PREDICATES.contains(&p.as_str());
    if symmetric {
        return Some(p);
    }
    match kind {
        PredicateKind::Contact | PredicateKind::Semantic => None,
        k => k.converse().and_then(PredicateKind::canonical).map(str::to_owned),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn structural_labels_are_recognised_by_head_noun_or_whole_label() {
        for l in ["wall", "White Wall", "wooden floor", "ceiling", "window", "door frame"] {
            assert!(is_structural_label(l), "{l}");
        }
        for l in ["window blind", "floor lamp", "wall clock", "door", "roomba vacuum"] {
            assert!(!is_structural_label(l), "{l}");
        }
    }

    #[test]
    fn phrases_predicates_and_rooms_normalise_alike() {
        assert_eq!(normalize_predicate("  Next \t To "), "next to");
        assert_eq!(normalize_room_type("  Living   ROOM "), "living room");
        assert_eq!(normalize_room_type(" \t "), "unknown");
    }

    #[test]
    fn synonyms_share_a_kind_and_a_leading_is_is_ignored() {
        for p in ["on", "Sitting On", "is on top of", "supported by", "atop"] {
            assert_eq!(PredicateKind::of(p), PredicateKind::OnTopOf, "{p}");
        }
        assert_eq!(PredicateKind::of("to the left of"), PredicateKind::LeftOf);
        assert_eq!(PredicateKind::of("contains"), PredicateKind::Contains);
        assert_eq!(PredicateKind::of("used with"), PredicateKind::Semantic);
    }

    #[test]
    fn every_canonical_predicate_classifies_as_its_kind_and_converse_is_an_involution() {
        for k in PredicateKind::ALL {
            if let Some(c) = k.canonical() {
                assert_eq!(PredicateKind::of(c), k, "{c}");
            }
            if let Some(c) = k.converse() {
                assert_eq!(c.converse(), Some(k), "{k:?}");
            }
            assert_eq!(k.is_directional(), k.converse().is_some_and(PredicateKind::is_directional));
        }
    }

    #[test]
    fn converse_text_of_pairs_symmetric_and_one_way_predicates() {
        assert_eq!(converse_predicate("Left Of").as_deref(), Some("right of"));
        assert_eq!(converse_predicate("sitting on").as_deref(), Some("under"));
        assert_eq!(converse_predicate("inside").as_deref(), Some("contains"));
        assert_eq!(converse_predicate("beside").as_deref(), Some("beside"));
        assert_eq!(converse_predicate("used with").as_deref(), Some("used with"));
        assert_eq!(converse_predicate("leaning against"), None);
        assert_eq!(converse_predicate("part of"), None);
        for (a, b) in
            [("left of", "right of"), ("above", "below"), ("on top of", "under"), ("in front of", "behind")]
        {
            assert_eq!(converse_predicate(a).as_deref(), Some(b));
            assert_eq!(converse_predicate(b).as_deref(), Some(a));
        }
    }
}
