//! Label similarity for association: open-vocabulary labels compared by their head noun (with synonyms)
//! and their modifiers.
//!
//! A label is lower-cased, split into words (spaces, hyphens, punctuation), stripped of articles and
//! plural endings, and each word is mapped to a canonical synonym (`couch` -> `sofa`, `television` ->
//! `tv`). The head noun is the last word. Two labels with the same head noun are similar (1.0, less when
//! their colours disagree); otherwise only their shared words count, at half weight. A text-embedding
//! similarity can replace [`LabelSimilarity`] later.

use std::collections::BTreeSet;

/// Groups of interchangeable nouns; the first word of each group is the canonical form.
const SYNONYMS: &[&[&str]] = &[
    &["sofa", "couch", "settee", "loveseat"],
    &["tv", "television", "telly"],
    &["cabinet", "cupboard", "sideboard", "credenza", "dresser", "console"],
    &["curtain", "drape", "drapery"],
    &["rug", "carpet", "mat"],
    &["picture", "painting", "artwork", "poster", "print", "photo", "photograph"],
    &["plant", "houseplant"],
    &["lamp", "light"],
    &["refrigerator", "fridge"],
    &["bin", "trashcan", "wastebasket", "dustbin"],
    &["bed", "mattress"],
    &["shelf", "bookshelf", "bookcase", "shelving"],
    &["table", "desk"],
    &["chair", "armchair", "seat"],
    &["monitor", "screen", "display"],
    &["laptop", "notebook"],
    &["pillow", "cushion"],
    &["vase", "urn"],
    &["stool", "ottoman", "pouf"],
    &["grey", "gray"],
];

/// Colour words: two labels naming different colours for the same head noun are less similar.
const COLOURS: &[&str] = &[
    "white", "black", "grey", "gray", "red", "green", "blue", "yellow", "brown", "beige", "orange", "pink",
    "purple", "silver", "gold", "dark", "light",
];

const STOPWORDS: &[&str] = &["a", "an", "the", "of", "with", "and", "on", "in", "small", "large", "big"];

fn singular(word: &str) -> String {
    if word.len() > 5 && word.ends_with("lves") {
        format!("{}f", &word[..word.len() - 3])
    } else if word.len() > 4 && word.ends_with("ies") {
        format!("{}y", &word[..word.len() - 3])
    } else if word.len() > 3 && word.ends_with('s') && !word.ends_with("ss") && !word.ends_with("us") {
        word[..word.len() - 1].to_string()
    } else {
        word.to_string()
    }
}

fn canonical(word: &str) -> String {
    let w = singular(word);
    for group in SYNONYMS {
        if group.contains(&w.as_str()) {
            return group[0].to_string();
        }
    }
    w
}

/// A label analysed for comparison.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct LabelWords {
    /// Canonical words, in order.
    pub words: Vec<String>,
}

impl LabelWords {
    /// Analyses a label.
    pub fn new(label: &str) -> Self {
        let words = label
            .to_lowercase()
            .split(|c: char| !c.is_alphanumeric())
            .filter(|w| !w.is_empty() && !STOPWORDS.contains(w))
            .map(canonical)
            .collect();
        Self { words }
    }

    /// The head noun (last word), if any.
    pub fn head(&self) -> Option<&str> {
        self.words.last().map(String::as_str)
    }

    fn set(&self) -> BTreeSet<&str> {
        self.words.iter().map(String::as_str).collect()
    }

    fn colours(&self) -> BTreeSet<&str> {
        self.words.iter().map(String::as_str).filter(|w| COLOURS.contains(w)).collect()
    }
}

/// Similarity of two labels in `[0, 1]`.
pub trait LabelSimilarity: Send + Sync {
    /// How likely the two labels name the same kind of object.
    fn similarity(&self, a: &str, b: &str) -> f64;
}

/// The rule-based similarity described in the module docs.
#[derive(Debug, Clone, Copy, Default)]
pub struct HeadNounSimilarity;

impl LabelSimilarity for HeadNounSimilarity {
    fn similarity(&self, a: &str, b: &str) -> f64 {
        let (la, lb) = (LabelWords::new(a), LabelWords::new(b));
        let (sa, sb) = (la.set(), lb.set());
        if sa.is_empty() || sb.is_empty() {
            return 0.0;
        }
        let jaccard = sa.intersection(&sb).count() as f64 / sa.union(&sb).count() as f64;
        if la.head().is_some() && la.head() == lb.head() {
            let (ca, cb) = (la.colours(), lb.colours());
            let colour_clash = !ca.is_empty() && !cb.is_empty() && ca.is_disjoint(&cb);
            if colour_clash { 0.6 } else { 0.85 + 0.15 * jaccard }
        } else {
            0.5 * jaccard
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn head_nouns_and_synonyms() {
        let s = HeadNounSimilarity;
        assert!(s.similarity("dark wooden TV cabinet", "dark wooden cabinet") > 0.85);
        assert!(s.similarity("grey couch", "gray sofa") > 0.85);
        assert!(s.similarity("flat-screen television", "flat-screen TV") > 0.99);
        assert!(s.similarity("flat-screen TV", "dark wooden TV cabinet") < 0.2);
        assert!(s.similarity("white vase", "white lounge chair") < 0.3);
        assert!(s.similarity("red chair", "blue chair") < s.similarity("red chair", "red chair"));
        assert_eq!(s.similarity("", "chair"), 0.0);
        assert_eq!(LabelWords::new("Two Shelves").head(), Some("shelf"));
        assert_eq!(LabelWords::new("glass").head(), Some("glass"));
    }
}
