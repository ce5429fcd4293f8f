//! The query language: a navigation query taken apart into what it asks for (an object phrase, a
//! function, or a room), how it was put (a command, a "where" question, a wish, an existence
//! question), and the constraints the answer must meet (a room, a relation to another object, either
//! negated).
//!
//! The reading, step by step:
//! 1. Words: lower case, punctuation dropped, contractions opened ("where's" -> "where is", "isn't"
//!    -> "is not"), possessives dropped.
//! 2. Scaffolding stripped from the front, repeatedly ([`SCAFFOLDS`]: "where can I", "I want to",
//!    "somewhere to", "is there", "find me", "take me to", "go near", articles, "nearest"), and from
//!    the end ("please", "nearby", "near me", "in the house").
//! 3. Constraint clauses split off at relation words ([`MARKERS`]: "next to", "on", "in", ...), each
//!    negated when a negation comes before it ("not", "except", "other than", "outside", "away from";
//!    "not the one in the bedroom"). "in the ROOM" is a room constraint when the phrase names a room
//!    (one of the graph's room types or a room word of [`ROOM_WORDS`]), a relation ("inside") otherwise.
//! 4. The head (before the first clause): a function when it starts with one of [`FUNCTIONS`]' verbs
//!    and no article ("sit", "sleep", "cook", "wash my hands"); a room goal when it names a room and
//!    nothing else ("the kitchen"); an object phrase otherwise.

mod words;

use words::{ARTICLES, FILLERS, NEGATIONS, TRAILING};
pub use words::{FUNCTIONS, MARKERS, ROOM_WORDS, SCAFFOLDS};

/// How a query was put.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum Form {
    /// An order or a bare phrase: "go to the sofa", "the sofa".
    #[default]
    Command,
    /// A "where" question: "where is the sofa", "where can I sit".
    Where,
    /// A wish or a need: "I want to sit", "somewhere to sit", "I'm looking for a mug".
    Want,
    /// An existence question: "is there a sofa", "do you see a mug".
    Exists,
}

/// What a relation constraint asks of the goal and its anchor object.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum RelationKind {
    /// Close to the anchor: "next to", "near", "beside", "by", "at" (within [`crate::constraint::NEAR_M`]
    /// closest distance).
    Near,
    /// Resting on the anchor: "on", "on top of".
    On,
    /// Beneath the anchor: "under", "below".
    Under,
    /// Inside the anchor: "in", "inside" (an anchor that is no room).
    Inside,
}

impl RelationKind {
    /// The words the constraint is shown with.
    pub fn words(self) -> &'static str {
        match self {
            Self::Near => "next to",
            Self::On => "on",
            Self::Under => "under",
            Self::Inside => "inside",
        }
    }
}

/// What a relation word starts.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Marker {
    /// A relation to an object.
    Rel(RelationKind),
    /// "in": a room, or inside an object.
    In,
    /// "at": a room, or near an object.
    At,
    /// "outside": not in a room, or not inside an object.
    Outside,
    /// "away from": not near an object.
    AwayFrom,
}

/// A room as a query names it: a room type and, when given ("bedroom 2"), an instance number.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct RoomRef {
    /// The room type: the graph's own type when one matches, else the canonical room word.
    pub room_type: String,
    /// The instance number named, if any.
    pub instance: Option<u32>,
}

impl RoomRef {
    /// The room as named: `"kitchen"`, `"bedroom #2"`.
    pub fn name(&self) -> String {
        match self.instance {
            Some(i) => format!("{} #{i}", self.room_type),
            None => self.room_type.clone(),
        }
    }

    /// Whether a graph room of `room_type` and `instance` is this room: the same canonical type (or a
    /// type ending in it: a "master bedroom" is a bedroom), and the same instance when one is named.
    pub fn matches(&self, room_type: &str, instance: Option<u32>) -> bool {
        let (a, b) = (canonical_room(room_type), canonical_room(&self.room_type));
        let same = a == b || a.ends_with(&format!(" {b}"));
        same && (self.instance.is_none() || self.instance == instance)
    }
}

/// What the goal must be or not be.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum Constraint {
    /// In a room ("in the kitchen"), or not in it ("not the one in the bedroom", "outside the kitchen").
    InRoom {
        /// The room.
        room: RoomRef,
        /// Not in it.
        negated: bool,
    },
    /// In a relation to an object matching the anchor phrase ("next to the sofa", "on the table").
    Relation {
        /// The relation.
        kind: RelationKind,
        /// The anchor's phrase ("sofa").
        anchor: String,
        /// Not in that relation ("away from the window", "not on the table").
        negated: bool,
    },
}

impl Constraint {
    /// The constraint in words: `"in the kitchen"`, `"not next to the sofa"`.
    pub fn phrase(&self) -> String {
        let (neg, body) = match self {
            Self::InRoom { room, negated } => (*negated, format!("in the {}", room.name())),
            Self::Relation { kind, anchor, negated } => (*negated, format!("{} the {anchor}", kind.words())),
        };
        if neg { format!("not {body}") } else { body }
    }

    /// Whether the constraint is negated.
    pub fn negated(&self) -> bool {
        match self {
            Self::InRoom { negated, .. } | Self::Relation { negated, .. } => *negated,
        }
    }
}

/// A query taken apart.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct ParsedQuery {
    /// The object phrase ("red mug"), empty for a room goal and for a bare function.
    pub object: String,
    /// The function asked for, as a noun phrase ("a place to sit"), when the query names one.
    pub function: Option<&'static str>,
    /// Kinds that serve the function.
    pub function_kinds: Vec<&'static str>,
    /// "nearest" / "closest" / "near me".
    pub nearest: bool,
    /// The constraints on the goal, in the query's order.
    pub constraints: Vec<Constraint>,
    /// The room the query asks to go to, when it names a room and no object ("go to the kitchen").
    pub room_goal: Option<RoomRef>,
    /// How the query was put.
    pub form: Form,
}

impl ParsedQuery {
    /// The first room the goal must be in, if any.
    pub fn room(&self) -> Option<&RoomRef> {
        self.constraints.iter().find_map(|c| match c {
            Constraint::InRoom { room, negated: false } => Some(room),
            _ => None,
        })
    }

    /// The anchors of the relation constraints that are not negated, with their relation words.
    pub fn anchors(&self) -> impl Iterator<Item = (&str, RelationKind)> {
        self.constraints.iter().filter_map(|c| match c {
            Constraint::Relation { kind, anchor, negated: false } => Some((anchor.as_str(), *kind)),
            _ => None,
        })
    }

    /// What is asked for, for sentences: the function's noun phrase, or the object phrase.
    pub fn subject(&self) -> String {
        match (self.function, self.object.is_empty()) {
            (Some(f), _) => f.to_string(),
            (None, false) => self.object.clone(),
            (None, true) => "an object".to_string(),
        }
    }
}

/// Takes a query apart, knowing the graph's room types.
pub fn parse(query: &str, room_types: &[String]) -> ParsedQuery {
    let mut out = ParsedQuery::default();
    let words = words_of(query);
    let mut w: Vec<&str> = words.iter().map(String::as_str).collect();
    let mut form: Option<Form> = None;
    // Scaffolding at the front, repeatedly; "nearest" and articles go with it. `article`: the last word
    // stripped was an article, so what follows is a noun phrase ("find the watch"), not a verb.
    let mut article = false;
    loop {
        if w.len() > 1 && ARTICLES.contains(&w[0]) {
            w.remove(0);
            article = true;
            continue;
        }
        if let Some(first) = w.first()
            && ["nearest", "closest"].contains(first)
        {
            out.nearest = true;
            w.remove(0);
            continue;
        }
        let Some((len, f)) = SCAFFOLDS
            .iter()
            .filter(|(s, _)| starts_with(&w, s))
            .map(|(s, f)| (s.split(' ').count(), *f))
            .max_by_key(|(len, _)| *len)
        else {
            break;
        };
        // A scaffold stays when it is all that is left ("go" is no query, "find" may be an object).
        if len >= w.len() {
            break;
        }
        w.drain(..len);
        article = false;
        if form.is_none() {
            form = f;
        }
    }
    out.form = form.unwrap_or_default();
    // Scaffolding at the end; "near me" anywhere asks for the nearest.
    while let Some((len, nearest)) = TRAILING
        .iter()
        .filter(|(s, _)| ends_with(&w, s))
        .map(|(s, n)| (s.split(' ').count(), *n))
        .max_by_key(|(len, _)| *len)
        .filter(|(len, _)| *len < w.len())
    {
        w.truncate(w.len() - len);
        out.nearest |= nearest;
    }
    for (s, nearest) in TRAILING.iter().filter(|(_, n)| *n) {
        if let Some(at) = find_seq(&w, s).filter(|&at| at > 0) {
            w.drain(at..at + s.split(' ').count());
            out.nearest |= *nearest;
        }
    }
    for word in ["nearest", "closest"] {
        if let Some(at) = w.iter().position(|x| *x == word) {
            w.remove(at);
            out.nearest = true;
        }
    }

    // Constraint clauses.
    let (head, clauses) = split_clauses(&w);
    for (marker, negated, anchor) in clauses {
        let room = room_phrase(&anchor, room_types);
        let c = match (marker, room) {
            (Marker::In | Marker::At, Some(room)) => Constraint::InRoom { room, negated },
            (Marker::Outside, Some(room)) => Constraint::InRoom { room, negated: !negated },
            (m, _) => {
                let (kind, flip) = match m {
                    Marker::Rel(k) => (k, false),
                    Marker::In => (RelationKind::Inside, false),
                    Marker::At => (RelationKind::Near, false),
                    Marker::Outside => (RelationKind::Inside, true),
                    Marker::AwayFrom => (RelationKind::Near, true),
                };
                Constraint::Relation {
                    kind,
                    anchor: join(&strip_articles(&anchor)),
                    negated: negated != flip,
                }
            }
        };
        out.constraints.push(c);
    }

    // The head: a room, a function, or an object phrase.
    let content = strip_articles(&head);
    let bare = !article && head.first().is_some_and(|h| !ARTICLES.contains(h));
    let room = room_phrase(&head, room_types);
    let room_first = out.form == Form::Command || !bare;
    if let Some(room) = room.clone().filter(|_| room_first) {
        out.room_goal = Some(room);
        return out;
    }
    // A verb of a function, bare after its scaffolding ("where can I sit", "I want to cook"); a
    // command's verb uninflected ("sit", but "washing machine" is an object).
    let inflect = matches!(out.form, Form::Where | Form::Want);
    if let Some((k, used)) = function_of(&content, inflect).filter(|_| bare) {
        let rest: Vec<&str> =
            content.iter().enumerate().filter(|(i, _)| !used.contains(i)).map(|(_, x)| *x).collect();
        let rest = strip_particles(&rest);
        // "sit on the sofa", "sleep in the bed": the anchor is the goal.
        let on_anchor = rest.is_empty()
            && matches!(
                out.constraints.first(),
                Some(Constraint::Relation {
                    kind: RelationKind::On | RelationKind::Inside,
                    negated: false,
                    ..
                })
            );
        if on_anchor {
            if let Constraint::Relation { anchor, .. } = out.constraints.remove(0) {
                out.object = anchor;
            }
            return out;
        }
        let (_, kinds, noun) = FUNCTIONS[k];
        out.function = Some(noun);
        out.function_kinds = kinds.to_vec();
        out.object = join(&rest);
        return out;
    }
    if let Some(room) = room {
        out.room_goal = Some(room);
        return out;
    }
    out.object = join(&content);
    out
}

/// The query's words: lower case, punctuation dropped, contractions opened, possessives dropped.
fn words_of(query: &str) -> Vec<String> {
    let lower: String = query
        .to_lowercase()
        .replace(['\u{2019}', '\u{2018}'], "'")
        .chars()
        .map(|c| if c.is_alphanumeric() || c == '\'' || c == '-' { c } else { ' ' })
        .collect();
    let mut out = Vec::new();
    for word in lower.split_whitespace() {
        let word = word.trim_matches(|c| c == '\'' || c == '-');
        let opened: &[&str] = match word {
            "where's" | "wheres" => &["where", "is"],
            "what's" => &["what", "is"],
            "there's" => &["there", "is"],
            "it's" => &["it", "is"],
            "that's" => &["that", "is"],
            "i'm" | "im" => &["i", "am"],
            "i'd" => &["i", "would"],
            "i'll" => &["i", "will"],
            "i've" => &["i", "have"],
            "let's" => &["let", "us"],
            "isn't" | "isnt" => &["is", "not"],
            "aren't" | "arent" => &["are", "not"],
            "don't" | "dont" => &["do", "not"],
            "doesn't" | "doesnt" => &["does", "not"],
            "can't" | "cant" => &["can", "not"],
            "wanna" => &["want", "to"],
            _ => &[],
        };
        if opened.is_empty() {
            let w = word.strip_suffix("'s").unwrap_or(word).replace('\'', "");
            if !w.is_empty() {
                out.push(w);
            }
        } else {
            out.extend(opened.iter().map(|s| s.to_string()));
        }
    }
    out
}

fn starts_with(w: &[&str], phrase: &str) -> bool {
    let p: Vec<&str> = phrase.split(' ').collect();
    w.len() >= p.len() && w[..p.len()] == p[..]
}

fn ends_with(w: &[&str], phrase: &str) -> bool {
    let p: Vec<&str> = phrase.split(' ').collect();
    w.len() >= p.len() && w[w.len() - p.len()..] == p[..]
}

fn find_seq(w: &[&str], phrase: &str) -> Option<usize> {
    let p: Vec<&str> = phrase.split(' ').collect();
    (0..=w.len().saturating_sub(p.len())).find(|&i| w.len() >= i + p.len() && w[i..i + p.len()] == p[..])
}

fn join(w: &[&str]) -> String {
    w.join(" ")
}

fn strip_articles<'a>(w: &[&'a str]) -> Vec<&'a str> {
    w.iter().copied().filter(|x| !ARTICLES.contains(x) && *x != "please").collect()
}

/// A function's left-over words without the particles of its verb ("down", "from", "on").
fn strip_particles<'a>(w: &[&'a str]) -> Vec<&'a str> {
    const PARTICLES: &[&str] = &["down", "from", "on", "up", "in", "at", "to", "for", "with", "while", "out"];
    w.iter().copied().filter(|x| !PARTICLES.contains(x)).collect()
}

/// The relation word (and its length) starting at `w[i]`, longest first.
fn marker_at(w: &[&str], i: usize) -> Option<(usize, Marker)> {
    MARKERS
        .iter()
        .filter(|(m, _)| starts_with(&w[i..], m))
        .map(|(m, k)| (m.split(' ').count(), *k))
        .max_by_key(|(len, _)| *len)
}

/// The negation (and its length) starting at `w[i]`.
fn negation_at(w: &[&str], i: usize) -> Option<usize> {
    NEGATIONS.iter().filter(|n| starts_with(&w[i..], n)).map(|n| n.split(' ').count()).max()
}

/// A constraint clause as written: its relation word, whether a negation came before it, its anchor's
/// words.
type Clause<'a> = (Marker, bool, Vec<&'a str>);

/// The head (the words before the first clause, fillers trimmed) and the clauses.
fn split_clauses<'a>(w: &[&'a str]) -> (Vec<&'a str>, Vec<Clause<'a>>) {
    // Clause starts: (start of the clause's words, marker, marker end, negated).
    let mut starts: Vec<(usize, Marker, usize, bool)> = Vec::new();
    let mut i = 1;
    while i < w.len() {
        let neg = negation_at(w, i);
        let mut j = i + neg.unwrap_or(0);
        // Fillers between a negation or the head and the relation word ("not the one in").
        let mut k = j;
        while k < w.len() && FILLERS.contains(&w[k]) {
            k += 1;
        }
        match marker_at(w, k) {
            Some((len, m)) if k + len < w.len() => {
                starts.push((i, m, k + len, neg.is_some()));
                j = k + len;
                i = j + 1;
            }
            _ => i += 1,
        }
    }
    let head_end = starts.first().map_or(w.len(), |s| s.0);
    let mut head: Vec<&str> = w[..head_end].to_vec();
    while head.len() > 1 && head.last().is_some_and(|x| FILLERS.contains(x) || *x == "not") {
        head.pop();
    }
    let mut clauses = Vec::new();
    for (n, &(_, m, body, negated)) in starts.iter().enumerate() {
        let end = starts.get(n + 1).map_or(w.len(), |s| s.0);
        let mut anchor: Vec<&str> = w[body..end].to_vec();
        while anchor.last().is_some_and(|x| FILLERS.contains(x) || *x == "not" || *x == "but") {
            anchor.pop();
        }
        if !anchor.is_empty() {
            clauses.push((m, negated, anchor));
        }
    }
    (head, clauses)
}

/// Whether `word` is `verb` inflected: "sits", "sitting", "sat" aside (irregular forms are not read).
fn inflected(word: &str, verb: &str) -> bool {
    if word == verb {
        return true;
    }
    let Some(rest) = word.strip_prefix(verb) else {
        let stem = verb.strip_suffix('e').unwrap_or(verb);
        return stem != verb && word.strip_prefix(stem).is_some_and(|r| ["ing", "ed"].contains(&r));
    };
    let doubled = verb.chars().last().map(|c| format!("{c}ing")).unwrap_or_default();
    ["s", "es", "ing", "ed", "ding"].contains(&rest) || rest == doubled
}

/// The function the head's words name (its index in [`FUNCTIONS`]) and the words its verb took: the
/// longest verb phrase matched at the head's start, inflected ("sitting") when `inflect`.
fn function_of(content: &[&str], inflect: bool) -> Option<(usize, Vec<usize>)> {
    let mut best: Option<(usize, usize, Vec<usize>)> = None;
    for (k, (verbs, _, _)) in FUNCTIONS.iter().enumerate() {
        for v in *verbs {
            let v: Vec<&str> = v.split(' ').filter(|x| !ARTICLES.contains(x)).collect();
            let same = |word: &str, verb: &str| if inflect { inflected(word, verb) } else { word == verb };
            if v.len() <= content.len() && v.iter().enumerate().all(|(n, x)| same(content[n], x)) {
                let used: Vec<usize> = (0..v.len()).collect();
                if best.as_ref().is_none_or(|b| v.len() > b.0) {
                    best = Some((v.len(), k, used));
                }
            }
        }
    }
    best.map(|(_, k, used)| (k, used))
}

/// The canonical room word of a room phrase: the first name of its group in [`ROOM_WORDS`], or the
/// phrase itself.
pub fn canonical_room(phrase: &str) -> String {
    let p = zing3d_vocab::normalize_room_type(phrase);
    ROOM_WORDS.iter().find(|g| g.contains(&p.as_str())).map_or(p, |g| g[0].to_string())
}

/// The room a phrase names, if it names one: one of the graph's room types (or a type ending in it,
/// "master bedroom" for "bedroom"), else a room word of [`ROOM_WORDS`] the graph may not have; a
/// trailing number is the instance ("bedroom 2").
pub fn room_phrase(words: &[&str], room_types: &[String]) -> Option<RoomRef> {
    let mut w = strip_articles(words);
    let mut instance = None;
    if w.len() >= 2
        && let Some(n) = w.last().and_then(|x| x.parse::<u32>().ok())
    {
        instance = Some(n);
        w.pop();
    }
    if w.is_empty() {
        return None;
    }
    let phrase = join(&w);
    let canonical = canonical_room(&phrase);
    let probe = RoomRef { room_type: canonical.clone(), instance: None };
    let mut types: Vec<&String> = room_types.iter().collect();
    types.sort();
    types.dedup();
    if let Some(t) = types.iter().find(|t| zing3d_vocab::normalize_room_type(t) == phrase) {
        return Some(RoomRef { room_type: (*t).clone(), instance });
    }
    if types.iter().any(|t| probe.matches(t, None)) || ROOM_WORDS.iter().any(|g| g[0] == canonical) {
        return Some(RoomRef { room_type: canonical, instance });
    }
    phrase.ends_with(" room").then_some(RoomRef { room_type: phrase, instance })
}

#[cfg(test)]
mod tests {
    use super::*;

    fn rooms() -> Vec<String> {
        ["kitchen", "living room", "bedroom", "bathroom"].iter().map(|s| s.to_string()).collect()
    }

    fn room(t: &str) -> RoomRef {
        RoomRef { room_type: t.into(), instance: None }
    }

    #[test]
    fn commands_come_apart_as_before() {
        let r = rooms();
        let p = parse("Go to the mug on the kitchen table", &r);
        assert_eq!(p.object, "mug");
        assert_eq!(
            p.constraints,
            vec![Constraint::Relation {
                kind: RelationKind::On,
                anchor: "kitchen table".into(),
                negated: false
            }]
        );
        let p = parse("the lamp in the bedroom", &r);
        assert_eq!((p.object.as_str(), p.room()), ("lamp", Some(&room("bedroom"))));
        let p = parse("go near the nearest sink!", &r);
        assert!(p.nearest && p.object == "sink" && p.constraints.is_empty(), "{p:?}");
        let p = parse("somewhere to sit near the TV", &r);
        assert!(p.function_kinds.contains(&"chair"), "{p:?}");
        assert_eq!(p.anchors().map(|a| a.0).collect::<Vec<_>>(), vec!["tv"]);
        let p = parse("find the red chair in the living room", &r);
        assert_eq!((p.object.as_str(), p.room()), ("red chair", Some(&room("living room"))));
        let p = parse("where to sit", &r);
        assert!(p.function_kinds.contains(&"sofa"), "{p:?}");
    }

    #[test]
    fn where_can_i_and_i_want_to_name_a_function_not_an_object() {
        // Issue 25: "where can I sit?" read "can" as the object.
        let r = rooms();
        for (q, kind) in [
            ("where can I sit?", "chair"),
            ("Where can I sleep", "bed"),
            ("I want to cook something", "stove"),
            ("I'd like to wash my hands", "sink"),
            ("where could I watch tv", "tv"),
            ("i need to sit down", "sofa"),
            ("I'm tired", "bed"),
            ("let me sleep in the bedroom", "bed"),
            ("somewhere to eat", "dining table"),
            ("the nearest place to sit", "chair"),
            ("sit", "chair"),
        ] {
            let p = parse(q, &r);
            assert!(p.function_kinds.contains(&kind), "{q}: {p:?}");
            assert!(p.room_goal.is_none(), "{q}: {p:?}");
        }
        let p = parse("where can I sit in the kitchen", &r);
        assert_eq!((p.form, p.room()), (Form::Where, Some(&room("kitchen"))));
        assert_eq!(parse("let me sleep in the bedroom", &r).room(), Some(&room("bedroom")));
        assert!(parse("the nearest place to sit", &r).nearest);
        // A noun is no verb: "the watch" is an object.
        let p = parse("find the watch", &r);
        assert!(p.function.is_none() && p.object == "watch", "{p:?}");
    }

    #[test]
    fn questions_and_requests_strip_their_scaffolding() {
        let r = rooms();
        for (q, object, form) in [
            ("is there a fridge?", "fridge", Form::Exists),
            ("Are there any mugs", "mugs", Form::Exists),
            ("find me a plant", "plant", Form::Command),
            ("where's the remote control?", "remote control", Form::Where),
            ("Where is the TV", "tv", Form::Where),
            ("can you take me to the sofa please", "sofa", Form::Command),
            ("I'm looking for my keys", "keys", Form::Want),
            ("where can I find a mug", "mug", Form::Where),
            ("do you see a bookshelf", "bookshelf", Form::Exists),
        ] {
            let p = parse(q, &r);
            assert_eq!((p.object.as_str(), p.form), (object, form), "{q}: {p:?}");
            assert!(p.function.is_none() && p.constraints.is_empty() && p.room_goal.is_none(), "{q}: {p:?}");
        }
        assert!(parse("is there a chair near me", &r).nearest);
        assert!(parse("a mug nearby", &r).nearest);
    }

    #[test]
    fn a_room_alone_is_a_room_goal_and_a_kitchen_table_is_not() {
        let r = rooms();
        for (q, t) in [
            ("go to the kitchen", "kitchen"),
            ("take me to the living room", "living room"),
            ("where is the bathroom?", "bathroom"),
            ("the lounge", "living room"),
            ("go to the garage", "garage"),
            ("enter the bedroom", "bedroom"),
        ] {
            let p = parse(q, &r);
            assert_eq!(p.room_goal.as_ref().map(|x| x.room_type.as_str()), Some(t), "{q}: {p:?}");
            assert!(p.object.is_empty(), "{q}: {p:?}");
        }
        let p = parse("go to bedroom 2", &r);
        assert_eq!(p.room_goal, Some(RoomRef { room_type: "bedroom".into(), instance: Some(2) }));
        for q in ["go to the kitchen table", "the kitchen counter", "the bed"] {
            assert!(parse(q, &r).room_goal.is_none(), "{q}");
        }
        // A graph's own room type, even one no word list knows.
        let p = parse("go to the music room", &["music room".to_string()]);
        assert_eq!(p.room_goal.map(|x| x.room_type), Some("music room".into()));
    }

    #[test]
    fn constraints_and_negations_come_apart() {
        let r = rooms();
        let p = parse("the plant next to the sofa", &r);
        assert_eq!(p.object, "plant");
        assert_eq!(
            p.constraints,
            vec![Constraint::Relation { kind: RelationKind::Near, anchor: "sofa".into(), negated: false }]
        );
        let p = parse("go near the tv in the kitchen", &r);
        assert_eq!((p.object.as_str(), p.room()), ("tv", Some(&room("kitchen"))));
        let p = parse("the lamp, not the one in the bedroom", &r);
        assert_eq!(p.object, "lamp");
        assert_eq!(p.constraints, vec![Constraint::InRoom { room: room("bedroom"), negated: true }]);
        for q in [
            "a chair that isn't in the kitchen",
            "a chair outside the kitchen",
            "a chair except in the kitchen",
        ] {
            let p = parse(q, &r);
            assert_eq!(p.object, "chair", "{q}");
            assert_eq!(
                p.constraints,
                vec![Constraint::InRoom { room: room("kitchen"), negated: true }],
                "{q}"
            );
        }
        let p = parse("the mug on the table in the kitchen", &r);
        assert_eq!(p.object, "mug");
        assert_eq!(p.constraints.len(), 2, "{p:?}");
        assert_eq!(p.room(), Some(&room("kitchen")));
        let p = parse("a chair away from the window", &r);
        assert_eq!(
            p.constraints,
            vec![Constraint::Relation { kind: RelationKind::Near, anchor: "window".into(), negated: true }]
        );
        let p = parse("the book inside the cabinet", &r);
        assert_eq!(
            p.constraints,
            vec![Constraint::Relation {
                kind: RelationKind::Inside,
                anchor: "cabinet".into(),
                negated: false
            }]
        );
        let p = parse("the chair in front of the tv", &r);
        assert_eq!(p.anchors().collect::<Vec<_>>(), vec![("tv", RelationKind::Near)]);
        // A room the graph lacks is still a room ("the tv in the garage" is unsatisfiable, not an anchor).
        let p = parse("the tv in the garage", &r);
        assert_eq!(p.room(), Some(&room("garage")));
        assert_eq!(p.constraints[0].phrase(), "in the garage");
        assert_eq!(parse("a lamp not near the bed", &r).constraints[0].phrase(), "not next to the bed");
    }

    #[test]
    fn odd_queries_come_apart_without_a_panic() {
        let r = rooms();
        for q in [
            "",
            "   ",
            "the",
            "not",
            "in the",
            "near near near",
            "'s",
            "where",
            "where can i",
            "go to",
            "is there a",
            "not the one in",
            "the kitchen in the kitchen",
            "on on on the the",
            "sit on",
            "ÄÖÜ straße ?!",
            "bedroom 99999999999",
        ] {
            let p = parse(q, &r);
            assert!(p.constraints.iter().all(|c| !c.phrase().is_empty()), "{q:?}: {p:?}");
        }
        // Scaffolding alone is kept as the phrase rather than leaving nothing.
        assert_eq!(parse("find", &r).object, "find");
    }

    #[test]
    fn verbs_inflect() {
        assert!(inflected("sitting", "sit") && inflected("sits", "sit") && inflected("sleeping", "sleep"));
        assert!(inflected("writing", "write") && inflected("napping", "nap"));
        assert!(!inflected("site", "sit") && !inflected("sitcom", "sit"));
    }
}
