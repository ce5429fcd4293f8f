//! The simulated VLM for task-pruning queries (`zing3d query --vlm sim`): it reads the query and the
//! graph text of the `task_prune.v1` prompt, finds the object the query means in the scene's truth
//! (label or synonym, colour, room, a room not wanted after "not", an anchor it rests on or stands
//! next to, the functions of `FUNCTIONS`, "nearest" from the robot pose), answers with the graph
//! object nearest that truth object, and the objects near it as relevant. With seeded noise it
//! sometimes picks another object, as a real model sometimes does. Asked for what the scene does not
//! have ("the tv in the garage"), it answers the best it finds, as a model would; the query layer
//! warns that the answer misses the constraint.

use std::path::Path;

use zing3d_eval::{SceneTruth, TruthObject};
use zing3d_vlm::{BoxConvention, BoxFuture, TokenUsage, VlmBackend, VlmCall, VlmReply};

use crate::error::Result;
use crate::rng::Rng;

/// Probability of a wrong goal at noise 1.
const WRONG_GOAL: f64 = 0.05;
/// Graph objects within this of the goal are answered as relevant, metres.
const RELEVANT_M: f64 = 1.5;
/// A graph object stands for a truth object within this of its centroid, metres.
const MATCH_M: f64 = 1.0;
/// "next to": the boxes' gap is at most this, metres.
const NEXT_TO_M: f64 = 1.5;

/// The function words the simulator understands and the truth labels that serve them.
const FUNCTIONS: &[(&str, &[&str])] = &[
    ("sit", &["sofa", "armchair", "dining chair", "office chair", "bench", "stool"]),
    ("drink", &["mug", "cup"]),
    ("sleep", &["bed"]),
    ("cook", &["stove"]),
    ("wash", &["sink", "bathroom sink"]),
    ("watch", &["tv"]),
    ("throw", &["trash can"]),
];

/// The simulated task-pruning VLM.
#[derive(Debug)]
pub struct SimQueryVlm {
    truth: SceneTruth,
    noise: f64,
    seed: u64,
}

/// A graph object as listed in the prompt.
struct Listed {
    id: u64,
    label: String,
    position: [f64; 3],
}

impl SimQueryVlm {
    /// The simulator over a synthetic dataset's truth.
    ///
    /// # Errors
    /// [`SynthError::NotSynthetic`] without `truth.json`; its load errors.
    pub fn open(dir: &Path, noise: f64, seed: u64) -> Result<Self> {
        Ok(Self { truth: crate::sim::load_truth(dir)?, noise: noise.max(0.0), seed })
    }

    /// The answer text for a prompt.
    pub fn answer(&self, prompt: &str) -> String {
        let query = prompt.lines().find_map(|l| l.strip_prefix("Task: ")).unwrap_or("").to_lowercase();
        let pose: Option<[f64; 3]> = prompt
            .lines()
            .find(|l| l.starts_with("Robot pose"))
            .and_then(|l| l.rsplit_once(": "))
            .and_then(|(_, v)| numbers(v.trim_matches(|c| c == '(' || c == ')')));
        let listed: Vec<Listed> = prompt
            .lines()
            .filter_map(|l| {
                let f: Vec<&str> = l.split(" | ").collect();
                if f.len() < 4 {
                    return None;
                }
                Some(Listed {
                    id: f[0].trim().parse().ok()?,
                    label: f[1].trim().to_lowercase(),
                    position: numbers(f[3])?,
                })
            })
            .collect();
        let mut rng = Rng::derive(self.seed, "query", fnv(&query));
        // The listed object standing for the truth object: the nearest one whose label shares a word
        // with the truth's names, else the nearest one.
        let goal = self.truth_goal(&query, pose).and_then(|t| {
            let words: Vec<String> = std::iter::once(&t.label)
                .chain(&t.synonyms)
                .flat_map(|n| n.to_lowercase().split_whitespace().map(String::from).collect::<Vec<_>>())
                .collect();
            let named: Vec<&Listed> = listed
                .iter()
                .filter(|l| l.label.split_whitespace().any(|w| words.iter().any(|x| x == w)))
                .collect();
            let pick = |set: &[&Listed]| {
                set.iter()
                    .map(|l| (l.id, dist(&l.position, &t.centroid)))
                    .filter(|(_, d)| *d <= MATCH_M)
                    .min_by(|a, b| a.1.total_cmp(&b.1))
                    .map(|(id, _)| id)
            };
            pick(&named).or_else(|| pick(&listed.iter().collect::<Vec<_>>()))
        });
        let goal = match goal {
            Some(g) if !rng.chance((WRONG_GOAL * self.noise).min(1.0)) => g,
            _ if !listed.is_empty() => listed[rng.below(listed.len())].id,
            _ => 0,
        };
        let at = listed.iter().find(|l| l.id == goal).map(|l| l.position);
        let relevant: Vec<String> = match at {
            Some(p) => listed
                .iter()
                .filter(|l| l.id != goal && dist(&l.position, &p) <= RELEVANT_M)
                .take(zing3d_vlm::MAX_RELEVANT_OBJECTS)
                .map(|l| format!(r#"{{"id": {}, "reason": "near the goal"}}"#, l.id))
                .collect(),
            None => Vec::new(),
        };
        format!(r#"{{"goal_object": {goal}, "relevant": [{}]}}"#, relevant.join(", "))
    }

    /// The truth object the query means, if any: names matched before a relation word ("the mug on
    /// the table": the mug), an object resting on something the anchor names preferred.
    fn truth_goal(&self, query: &str, pose: Option<[f64; 3]>) -> Option<&TruthObject> {
        // "go near the sofa" asks for the sofa: the verb's own "near" is no relation.
        let mut query = query.trim();
        for verb in ["go near ", "go next to ", "go to ", "take me to ", "navigate to ", "find ", "go "] {
            if let Some(rest) = query.strip_prefix(verb) {
                query = rest;
                break;
            }
        }
        // "the lamp, not the one in the bedroom": the rooms after "not" are not wanted.
        let (query, unwanted) = query.split_once(" not ").map_or((query, ""), |(q, n)| (q, n));
        let (head, anchor, near) =
            [" on top of ", " next to ", " on ", " near ", " by ", " beside ", " under "]
                .iter()
                .find_map(|r| {
                    query
                        .split_once(r)
                        .map(|(h, a)| (h, a, *r != " on " && *r != " on top of " && *r != " under "))
                })
                .map_or((query, "", false), |x| x);
        let query = head;
        let kinds: &[&str] = FUNCTIONS
            .iter()
            .find(|(verb, _)| query.split(|c: char| !c.is_alphanumeric()).any(|w| w.starts_with(verb)))
            .map_or(&[], |(_, kinds)| kinds);
        let rooms: Vec<(u32, &str)> = self.truth.rooms.iter().map(|r| (r.id, r.room_type.as_str())).collect();
        let anchors: Vec<&TruthObject> = if anchor.is_empty() {
            Vec::new()
        } else {
            self.truth.objects.iter().filter(|x| x.names().any(|n| contains_words(anchor, n))).collect()
        };
        let score = |o: &TruthObject| -> f64 {
            let names = std::iter::once(o.label.as_str()).chain(o.synonyms.iter().map(String::as_str));
            let mut s =
                names.filter(|n| contains_words(query, n)).map(|n| n.len() as f64).fold(0.0, f64::max);
            if kinds.contains(&o.label.as_str()) {
                s = s.max(10.0);
            }
            if s == 0.0 {
                return 0.0;
            }
            if !o.colour.is_empty() && contains_words(query, &o.colour) {
                s += 5.0;
            }
            if rooms.iter().any(|(id, t)| *id == o.room && contains_words(query, t)) {
                s += 5.0;
            }
            if rooms.iter().any(|(id, t)| *id == o.room && contains_words(unwanted, t)) {
                s *= 0.5;
            }
            let support = o.resting_on.and_then(|r| self.truth.objects.iter().find(|x| x.id == r));
            if support.is_some_and(|x| !anchor.is_empty() && contains_words(anchor, &x.label)) {
                s += 5.0;
            }
            if near && anchors.iter().any(|a| a.id != o.id && a.box_gap_m(o) <= NEXT_TO_M) {
                s += 5.0;
            }
            s
        };
        let best = self.truth.objects.iter().map(score).fold(0.0, f64::max);
        if best == 0.0 {
            return None;
        }
        let top = self.truth.objects.iter().filter(|o| score(o) == best);
        match pose {
            Some(p) if query.contains("nearest") || query.contains("closest") => {
                top.min_by(|a, b| dist(&a.centroid, &p).total_cmp(&dist(&b.centroid, &p)))
            }
            _ => top.min_by_key(|o| o.id),
        }
    }
}

impl VlmBackend for SimQueryVlm {
    fn name(&self) -> &str {
        "sim"
    }
    fn model(&self) -> &str {
        "sim-query"
    }
    fn box_convention(&self) -> BoxConvention {
        BoxConvention::GeminiYxyx1000
    }
    fn wants_images(&self) -> bool {
        false
    }
    fn cacheable(&self) -> bool {
        false
    }
    fn call<'a>(&'a self, call: &'a VlmCall) -> BoxFuture<'a, zing3d_vlm::Result<VlmReply>> {
        let text = self.answer(&call.prompt);
        let reply = VlmReply {
            tokens: TokenUsage {
                input_tokens: zing3d_vlm::text_tokens(&call.prompt),
                input_text_tokens: zing3d_vlm::text_tokens(&call.prompt),
                output_tokens: zing3d_vlm::text_tokens(&text),
                estimated: true,
                ..TokenUsage::default()
            },
            text,
            http_requests: 0,
            request_bytes: 0,
        };
        Box::pin(std::future::ready(Ok(reply)))
    }
}

fn numbers(s: &str) -> Option<[f64; 3]> {
    let v: Vec<f64> = s.split(',').filter_map(|x| x.trim().parse().ok()).collect();
    (v.len() >= 3).then(|| [v[0], v[1], v[2]])
}

fn dist(a: &[f64; 3], b: &[f64; 3]) -> f64 {
    ((a[0] - b[0]).powi(2) + (a[1] - b[1]).powi(2) + (a[2] - b[2]).powi(2)).sqrt()
}

/// Whether `text` holds `phrase` as whole words.
fn contains_words(text: &str, phrase: &str) -> bool {
    let phrase = phrase.to_lowercase();
    let t = format!(" {} ", text.split(|c: char| !c.is_alphanumeric()).collect::<Vec<_>>().join(" "));
    !phrase.trim().is_empty() && t.contains(&format!(" {} ", phrase.trim()))
}

/// FNV-1a of a string: the query's stream of noise.
fn fnv(s: &str) -> u64 {
    s.bytes().fold(0xcbf2_9ce4_8422_2325u64, |h, b| (h ^ u64::from(b)).wrapping_mul(0x0100_0000_01b3))
}
