//! Label similarity for association: open-vocabulary labels compared by their head noun (with synonyms)
//! and their modifiers.
//!
//! A label is lower-cased, split into words (spaces, hyphens, punctuation), stripped of articles and
//! plural endings ([`singular`]: suffix rules, irregular plurals, words that only look plural), and each word is mapped to a canonical synonym (`couch` -> `sofa`, `television` ->
//! `tv`). The head noun is the last word. Two labels with the same head noun are similar (1.0, less when
//! their colours disagree). Multi-word concept names at the end of a label count as one head
//! ("bedside table" is a nightstand), and a small hypernym table relates a kind to its general kind
//! ("office chair" and "chair": strong) and two kinds of one general kind ("armchair" and "stool":
//! related only). Otherwise only shared words count, at half weight. A text-embedding similarity can
//! replace [`LabelSimilarity`]; no such model ships in a package on the registries reachable here.

use std::collections::BTreeSet;

/// Groups of interchangeable nouns; the first word of each group is the canonical form.
const SYNONYMS: &[&[&str]] = &[
    &["sofa", "couch", "settee", "loveseat"],
    &["tv", "television", "telly"],
    &["cabinet", "cupboard", "sideboard", "credenza", "dresser", "console", "buffet"],
    &["curtain", "drape", "drapery"],
    &["rug", "carpet", "mat"],
    &["picture", "painting", "artwork", "poster", "print", "photo", "photograph", "frame"],
    &["plant", "houseplant"],
    &["lamp", "light"],
    &["refrigerator", "fridge"],
    &["bin", "trashcan", "wastebasket", "dustbin"],
    &["bed", "mattress"],
    &["shelf", "bookshelf", "bookcase", "shelving"],
    &["table"],
    &["chair", "seat"],
    &["monitor", "screen", "display"],
    &["laptop", "notebook"],
    &["pillow", "cushion"],
    &["vase", "urn"],
    &["stool", "ottoman", "pouf"],
    &["counter", "countertop", "worktop"],
    &["stove", "cooker", "range", "hob", "cooktop"],
    &["wardrobe", "closet", "armoire"],
    &["nightstand", "nighttable"],
    &["sink", "washbasin", "basin"],
    &["bathtub", "tub", "bath"],
    &["cup", "tumbler"],
    &["clock", "timepiece"],
    &["computer", "pc", "tower"],
    &["grey", "gray"],
];

/// Multi-word names of one concept: a label ending in one of these phrases is that concept (its last
/// word is replaced by the canonical word), so "bedside table" is a nightstand, not a table.
const PHRASES: &[(&[&str], &str)] = &[
    (&["bedside", "table"], "nightstand"),
    (&["night", "table"], "nightstand"),
    (&["night", "stand"], "nightstand"),
    (&["trash", "can"], "bin"),
    (&["garbage", "can"], "bin"),
    (&["waste", "bin"], "bin"),
    (&["tv", "stand"], "tvstand"),
    (&["tv", "cabinet"], "tvstand"),
    (&["tv", "unit"], "tvstand"),
    (&["media", "console"], "tvstand"),
    (&["computer", "case"], "computer"),
    (&["computer", "tower"], "computer"),
    (&["desktop", "computer"], "computer"),
    (&["kitchen", "cabinet"], "counter"),
    (&["kitchen", "unit"], "counter"),
    (&["coat", "rack"], "coatrack"),
    (&["coat", "stand"], "coatrack"),
    (&["coat", "hanger"], "coatrack"),
    (&["shoe", "rack"], "shoerack"),
    (&["shoe", "shelf"], "shoerack"),
    (&["drawer", "unit"], "cabinet"),
    (&["chest", "drawer"], "cabinet"),
    (&["microwave", "oven"], "microwave"),
    (&["toilet", "bowl"], "toilet"),
    (&["shelving", "unit"], "shelf"),
    (&["remote", "control"], "remote"),
    (&["alarm", "clock"], "clock"),
    (&["hat", "stand"], "coatrack"),
    (&["hat", "rack"], "coatrack"),
    (&["picture", "frame"], "picture"),
    (&["photo", "frame"], "picture"),
    (&["bed", "frame"], "bed"),
    (&["door", "frame"], "door"),
    (&["window", "frame"], "window"),
    (&["coffee", "table"], "coffeetable"),
    (&["side", "table"], "sidetable"),
    (&["end", "table"], "sidetable"),
    (&["dining", "table"], "diningtable"),
    (&["kitchen", "table"], "diningtable"),
    (&["writing", "desk"], "desk"),
    (&["office", "desk"], "desk"),
];

/// Kinds of a more general kind (hyponym, hypernym), on canonical words: an "office chair" is a
/// chair, so the two labels are related more strongly than two different kinds of chair.
pub const HYPERNYMS: &[(&str, &str)] = &[
    ("armchair", "chair"),
    ("nightstand", "table"),
    ("coffeetable", "table"),
    ("sidetable", "table"),
    ("diningtable", "table"),
    ("desk", "table"),
    ("nightstand", "cabinet"),
    ("tvstand", "cabinet"),
    ("tvstand", "table"),
    ("counter", "cabinet"),
    ("wardrobe", "cabinet"),
    ("shoerack", "shelf"),
    ("stool", "chair"),
    ("bench", "chair"),
    ("microwave", "oven"),
    ("stove", "oven"),
    ("monitor", "computer"),
    ("bowl", "dish"),
    ("plate", "dish"),
    ("mug", "cup"),
];

/// Colour words: two labels naming different colours for the same head noun are less similar.
const COLOURS: &[&str] = &[
    "white", "black", "grey", "gray", "red", "green", "blue", "yellow", "brown", "beige", "orange", "pink",
    "purple", "silver", "gold", "dark", "light",
];

const STOPWORDS: &[&str] = &["a", "an", "the", "of", "with", "and", "on", "in", "small", "large", "big"];

/// A label as compared: lower case, `_` read as a space, punctuation around words dropped, single
/// spaces, a leading article ("a", "an", "the") dropped. `"The  Dining_Chair."` -> `"dining chair"`.
pub fn normalize_label(label: &str) -> String {
    let lower = label.to_lowercase().replace('_', " ");
    let words: Vec<&str> = lower
        .split_whitespace()
        .map(|w| w.trim_matches(|c: char| !c.is_alphanumeric()))
        .filter(|w| !w.is_empty())
        .collect();
    let skip = usize::from(words.len() > 1 && matches!(words[0], "a" | "an" | "the"));
    words[skip..].join(" ")
}

/// Plurals that the suffix rules of [`singular`] get wrong.
const IRREGULAR_PLURALS: [(&str, &str); 34] = [
    ("people", "person"),
    ("children", "child"),
    ("men", "man"),
    ("women", "woman"),
    ("feet", "foot"),
    ("teeth", "tooth"),
    ("mice", "mouse"),
    ("shelves", "shelf"),
    ("bookshelves", "bookshelf"),
    ("knives", "knife"),
    ("leaves", "leaf"),
    ("halves", "half"),
    ("loaves", "loaf"),
    ("wolves", "wolf"),
    ("scarves", "scarf"),
    ("calves", "calf"),
    ("lives", "life"),
    ("wives", "wife"),
    ("thieves", "thief"),
    ("potatoes", "potato"),
    ("tomatoes", "tomato"),
    ("heroes", "hero"),
    ("echoes", "echo"),
    ("cookies", "cookie"),
    ("movies", "movie"),
    ("ties", "tie"),
    ("pies", "pie"),
    ("hoodies", "hoodie"),
    ("niches", "niche"),
    ("caches", "cache"),
    ("skis", "ski"),
    ("taxis", "taxi"),
    ("kiwis", "kiwi"),
    ("radii", "radius"),
];

/// Words ending in "s" that are not plurals (or have no singular).
const INVARIANT_WORDS: [&str; 12] = [
    "series", "species", "news", "gas", "lens", "canvas", "chess", "scissors", "jeans", "trousers", "pants",
    "shorts",
];

/// The singular of one lower-case English word: irregular plurals from a table, then "-ies" -> "-y",
/// "-sses"/"-ches"/"-shes"/"-xes"/"-zzes" -> drop "es", other "-s" -> drop "s" (not "-ss", "-us",
/// "-is"). `chairs` -> `chair`, `shelves` -> `shelf`, `boxes` -> `box`, `glasses` -> `glass`.
pub fn singular(word: &str) -> String {
    if let Some(&(_, s)) = IRREGULAR_PLURALS.iter().find(|(p, _)| *p == word) {
        return s.to_owned();
    }
    if word.len() <= 2 || INVARIANT_WORDS.contains(&word) {
        return word.to_owned();
    }
    if word.ends_with("ss") || word.ends_with("us") || word.ends_with("is") {
        return word.to_owned();
    }
    if let Some(stem) = word.strip_suffix("ies")
        && stem.len() >= 2
    {
        return format!("{stem}y");
    }
    for suffix in ["sses", "ches", "shes", "xes", "zzes"] {
        if word.ends_with(suffix) {
            return word[..word.len() - 2].to_owned();
        }
    }
    word.strip_suffix('s').unwrap_or(word).to_owned()
}

/// The head noun of a label: the last word of [`normalize_label`], singularised with [`singular`].
/// `"wooden dining chairs"` -> `"chair"`. Empty for an empty label.
pub fn head_noun(label: &str) -> String {
    normalize_label(label).rsplit(' ').next().map(singular).unwrap_or_default()
}

fn canonical(word: &str) -> String {
    for group in SYNONYMS {
        if group.contains(&word) {
            return group[0].to_string();
        }
    }
    word.to_string()
}

fn is_a(specific: &str, general: &str) -> bool {
    HYPERNYMS.iter().any(|&(s, g)| s == specific && g == general)
}

fn parents(word: &str) -> impl Iterator<Item = &'static str> + '_ {
    HYPERNYMS.iter().filter(move |(s, _)| *s == word).map(|(_, g)| *g)
}

/// A label analysed for comparison.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct LabelWords {
    /// Canonical words, in order; a multi-word concept name at the end is one word.
    pub words: Vec<String>,
}

impl LabelWords {
    /// Analyses a label.
    pub fn new(label: &str) -> Self {
        Self::with_stopwords(label, STOPWORDS)
    }

    fn with_stopwords(text: &str, stopwords: &[&str]) -> Self {
        let mut words: Vec<String> = text
            .to_lowercase()
            .split(|c: char| !c.is_alphanumeric())
            .filter(|w| !w.is_empty() && !stopwords.contains(w))
            .map(singular)
            .collect();
        if words.len() >= 2 {
            let n = words.len();
            let tail = [words[n - 2].as_str(), words[n - 1].as_str()];
            if let Some((_, concept)) = PHRASES.iter().find(|(p, _)| p[..] == tail[..]) {
                words.truncate(n - 2);
                words.push((*concept).to_string());
            }
        }
        Self { words: words.iter().map(|w| canonical(w)).collect() }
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

/// Same head noun: at least this (more when the modifiers agree too).
pub const SAME_HEAD: f64 = 0.85;
/// One head is a kind of the other ("office chair", "chair"): at least this, enough for a merge with
/// some geometric overlap. The engine's "same kind" threshold (`AssociationConfig::strong_label`) must
/// stay at or below it (its tests check that it does).
pub const HYPERNYM: f64 = 0.82;
/// Two kinds of one general kind ("armchair", "stool"): related, not the same.
const SIBLINGS: f64 = 0.45;
/// Same or related head with clashing colour words ("red chair", "blue chair").
const COLOUR_CLASH: f64 = 0.6;

impl LabelSimilarity for HeadNounSimilarity {
    fn similarity(&self, a: &str, b: &str) -> f64 {
        let (la, lb) = (LabelWords::new(a), LabelWords::new(b));
        let (sa, sb) = (la.set(), lb.set());
        let (Some(ha), Some(hb)) = (la.head(), lb.head()) else { return 0.0 };
        let jaccard = sa.intersection(&sb).count() as f64 / sa.union(&sb).count() as f64;
        let (ca, cb) = (la.colours(), lb.colours());
        let colour_clash = !ca.is_empty() && !cb.is_empty() && ca.is_disjoint(&cb);
        if ha == hb {
            if colour_clash { COLOUR_CLASH } else { SAME_HEAD + (1.0 - SAME_HEAD) * jaccard }
        } else if is_a(ha, hb) || is_a(hb, ha) {
            if colour_clash { COLOUR_CLASH.min(HYPERNYM) } else { HYPERNYM + 0.12 * jaccard }
        } else if parents(ha).any(|p| parents(hb).any(|q| q == p)) {
            SIBLINGS.max(0.5 * jaccard)
        } else {
            0.5 * jaccard
        }
    }
}

/// Words that carry no content in a one-sentence description.
const DESCRIPTION_STOPWORDS: &[&str] = &[
    "a", "an", "the", "of", "with", "and", "on", "in", "at", "to", "is", "are", "it", "its", "this", "that",
    "near", "next", "by", "from", "for", "or", "some", "one", "two", "three", "which", "has", "have",
    "there", "their", "side", "top", "front", "back", "left", "right", "object", "room",
];

/// Similarity of two one-sentence descriptions in `[0, 1]`: the Jaccard index of their content words
/// (canonical, singular). Two descriptions of one object share its material, colour and parts; it is
/// weak evidence, used to rank and to explain, never alone to merge.
pub fn description_similarity(a: &str, b: &str) -> f64 {
    let (la, lb) = (
        LabelWords::with_stopwords(a, DESCRIPTION_STOPWORDS),
        LabelWords::with_stopwords(b, DESCRIPTION_STOPWORDS),
    );
    let (sa, sb) = (la.set(), lb.set());
    if sa.is_empty() || sb.is_empty() {
        return 0.0;
    }
    sa.intersection(&sb).count() as f64 / sa.union(&sb).count() as f64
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
        // Plurals reduce to the word the singular names, so the two compare as one.
        for (plural, one) in [("boxes", "box"), ("glasses", "glass"), ("knives", "knife"), ("dishes", "dish")]
        {
            assert_eq!(s.similarity(plural, one), 1.0, "{plural}");
        }
    }

    #[test]
    fn singular_and_head_nouns() {
        for (plural, one) in [
            ("chairs", "chair"),
            ("shelves", "shelf"),
            ("bookshelves", "bookshelf"),
            ("boxes", "box"),
            ("glasses", "glass"),
            ("benches", "bench"),
            ("knives", "knife"),
            ("mice", "mouse"),
            ("dishes", "dish"),
            ("leaves", "leaf"),
            ("series", "series"),
            ("batteries", "battery"),
            ("cookies", "cookie"),
            ("stoves", "stove"),
            ("shoes", "shoe"),
            ("people", "person"),
            ("niches", "niche"),
            ("skis", "ski"),
            ("glass", "glass"),
            ("cactus", "cactus"),
            ("lens", "lens"),
            ("chair", "chair"),
            ("tv", "tv"),
        ] {
            assert_eq!(singular(plural), one, "{plural}");
        }
        assert_eq!(normalize_label("  The  Dining_Chair. "), "dining chair");
        assert_eq!(head_noun("Wooden dining CHAIRS"), "chair");
        assert_eq!(head_noun(""), "");
        // The label words of the engine and the head noun of the evaluation agree.
        assert_eq!(
            LabelWords::new("two wooden benches").head(),
            Some(head_noun("two wooden benches").as_str())
        );
    }

    #[test]
    fn phrases_and_hypernyms() {
        let s = HeadNounSimilarity;
        // Multi-word names: a bedside table is a nightstand, not a table; a countertop is a counter.
        assert_eq!(LabelWords::new("wooden bedside table").head(), Some("nightstand"));
        assert!(s.similarity("bedside table", "nightstand") > 0.85);
        assert!(s.similarity("kitchen counter", "countertop") > 0.85);
        assert!(s.similarity("grey computer tower", "desktop computer") > 0.85);
        assert!(s.similarity("wardrobe", "closet") > 0.85);
        // A kind and its general kind: strong; two kinds of one kind: related only.
        assert!(s.similarity("office chair", "chair") > 0.8);
        assert!(s.similarity("armchair", "chair") > 0.8);
        assert!(s.similarity("armchair", "stool") < 0.5);
        assert!(s.similarity("armchair", "stool") > 0.4);
        assert!(s.similarity("mug", "cup") > 0.8 && s.similarity("mug", "cup") < 0.85);
        assert!(s.similarity("coffee table", "bedside table") < 0.5);
        assert!(s.similarity("table lamp", "lamp") > 0.85);
    }

    #[test]
    fn descriptions_share_content_words() {
        let a = "A wooden chair with a slatted back next to the table.";
        let b = "Slatted wooden chair at the dining table";
        let c = "A white ceramic mug on the counter.";
        assert!(description_similarity(a, b) > 0.5);
        assert!(description_similarity(a, c) < 0.1);
        assert_eq!(description_similarity("", b), 0.0);
    }
}
