//! The goal chosen by a VLM (the paper's task-guided pruning): the graph as compact text, the
//! `task_prune.v1` prompt, one text call, the answer parsed and checked; the offline ranker when the
//! call or its answer fails.
//!
//! Large graphs are pre-selected first: the objects the offline ranker scores highest (up to
//! `max_prompt_objects`) and those related to them, so the prompt stays within a token budget. The
//! prompt's tokens, as the backend counts them, are reported.

use std::collections::BTreeSet;
use std::fmt::Write as _;

use zing3d_geometry::nalgebra::Point3;
use zing3d_graph::{ObjectId, SceneGraph};
use zing3d_vlm::VlmBackend;

use crate::{Chosen, FloorMaps, QueryOptions, QueryResult, Result, VlmUsage, answer_inner, rank};

/// The graph as the prompt's text: one object per line `id | label | room | x, y, z | description`,
/// then the relations among them as `subject predicate object`.
pub fn graph_text(graph: &SceneGraph, objects: &[ObjectId]) -> String {
    let mut s = String::new();
    let set: BTreeSet<ObjectId> = objects.iter().copied().collect();
    for id in &set {
        let Some(o) = graph.object(*id) else { continue };
        let room = o.room().and_then(|r| graph.room(r)).map(|r| r.name()).unwrap_or_default();
        let c = o.centroid();
        let desc = o.descriptions.last().map(String::as_str).unwrap_or("").replace(['\n', '|'], " ");
        let _ =
            writeln!(s, "{} | {} | {room} | {:.2}, {:.2}, {:.2} | {desc}", id.0, o.label(), c.x, c.y, c.z);
    }
    for ((a, b), rel) in graph.relations() {
        if set.contains(&a) && set.contains(&b) {
            for (p, sup) in rel.predicates() {
                if sup.status != zing3d_graph::CheckStatus::Contradicted {
                    let _ = writeln!(s, "{} {p} {}", a.0, b.0);
                }
            }
        }
    }
    s
}

/// The objects sent to the VLM: the ranker's best `max` and the objects related to them.
fn preselect(graph: &SceneGraph, query: &str, max: usize) -> Vec<ObjectId> {
    if graph.num_objects() <= max {
        return graph.object_ids().collect();
    }
    let ranked = rank::rank(graph, &rank::parse(query, &crate::room_types(graph)));
    let mut out: BTreeSet<ObjectId> = ranked.iter().take(max).map(|s| s.id).collect();
    let top: Vec<ObjectId> = out.iter().copied().collect();
    for id in top {
        for (a, b) in graph.relation_keys_of(id) {
            if out.len() >= 2 * max {
                break;
            }
            out.insert(if a == id { b } else { a });
        }
    }
    out.into_iter().collect()
}

/// Answers a query with a VLM choosing the goal and its relevant objects; the offline ranker (with a
/// warning saying why) when the call or its answer fails.
pub fn answer_with_vlm<'m>(
    graph: &SceneGraph,
    map: impl Into<FloorMaps<'m>>,
    query: &str,
    pose: Option<&Point3<f64>>,
    options: &QueryOptions,
    backend: &dyn VlmBackend,
) -> Result<QueryResult> {
    answer_with_vlm_cached(graph, map, query, pose, options, backend, None)
}

/// [`answer_with_vlm`] with the VLM layer's on-disk answer cache: a valid answer to the same prompt
/// from the same backend and model is reused (its tokens are reported as the original call's).
pub fn answer_with_vlm_cached<'m>(
    graph: &SceneGraph,
    map: impl Into<FloorMaps<'m>>,
    query: &str,
    pose: Option<&Point3<f64>>,
    options: &QueryOptions,
    backend: &dyn VlmBackend,
    cache: Option<&zing3d_vlm::AnswerCache>,
) -> Result<QueryResult> {
    let present = crate::without_removed(graph);
    let graph = present.as_ref().map_or(graph, |(g, _)| g);
    let mut r = answer_present(graph, map.into(), query, pose, options, backend, cache)?;
    crate::note_removed(&mut r, present.as_ref());
    Ok(r)
}

/// [`answer_with_vlm_cached`] over a graph of present objects.
fn answer_present(
    graph: &SceneGraph,
    map: FloorMaps<'_>,
    query: &str,
    pose: Option<&Point3<f64>>,
    options: &QueryOptions,
    backend: &dyn VlmBackend,
    cache: Option<&zing3d_vlm::AnswerCache>,
) -> Result<QueryResult> {
    let map = &map;
    if crate::parse::parse(query, &crate::room_types(graph)).room_goal.is_some() {
        // A room is the goal: the prompt chooses objects, so the room is found without it.
        let mut r = answer_inner(graph, map, query, pose, options, None)?;
        r.warnings.push(format!("the query names a room: the VLM ({}) was not asked", backend.name()));
        return Ok(r);
    }
    let objects = preselect(graph, query, options.max_prompt_objects);
    if objects.is_empty() {
        // Nothing to choose from: no call (and no tokens) for an answer that can only be "none".
        let mut r = answer_inner(graph, map, query, pose, options, None)?;
        r.warnings.push(format!(
            "the graph has no objects to choose from: the VLM ({}) was not asked",
            backend.name()
        ));
        return Ok(r);
    }
    let text = graph_text(graph, &objects);
    let pose_text =
        pose.map_or_else(|| "unknown".to_string(), |p| format!("({:.2}, {:.2}, {:.2})", p.x, p.y, p.z));
    let ids: Vec<u64> = objects.iter().map(|id| u64::from(id.0)).collect();
    let version = zing3d_vlm::TASK_PRUNE_PROMPT.version;
    let mut usage = VlmUsage {
        backend: backend.name().into(),
        model: backend.model().into(),
        prompt_version: version.into(),
        tokens: zing3d_vlm::TokenUsage::default(),
        latency_ms: 0.0,
        http_requests: 0,
        request_bytes: 0,
        cached: false,
        error: None,
    };
    // Structured output: a JSON answer of the pruning schema (strict servers refuse a free-form call).
    let schema = zing3d_vlm::prune_response_schema();
    let attempt = zing3d_vlm::task_prune_prompt(query, &pose_text, &text).and_then(|prompt| {
        let key = cache
            .filter(|_| backend.cacheable())
            .map(|_| zing3d_vlm::text_call_key(backend, version, &prompt, Some(&schema)));
        if let (Some(c), Some(k)) = (cache, &key)
            && let Some(hit) = c.get(k)
            && let Ok((parsed, mut warnings)) = zing3d_vlm::parse_prune_answer(&hit.answer, &ids)
        {
            warnings.push("answer from the cache".into());
            (usage.tokens, usage.cached) = (hit.tokens, true);
            return Ok((parsed, warnings, hit.tokens.input_tokens));
        }
        let (reply, ms) = zing3d_vlm::call_text(backend, &prompt, Some(&schema)).inspect_err(|e| {
            // A failed call still made its requests (retries included).
            usage.http_requests = e.http_requests();
        })?;
        usage.tokens = reply.tokens;
        usage.latency_ms = ms;
        usage.http_requests = reply.http_requests;
        usage.request_bytes = reply.request_bytes;
        let (parsed, warnings) = zing3d_vlm::parse_prune_answer(&reply.text, &ids)?;
        if let (Some(c), Some(k)) = (cache, &key) {
            let entry = zing3d_vlm::CacheEntry {
                format: zing3d_vlm::CACHE_FORMAT.into(),
                version: zing3d_vlm::CACHE_VERSION,
                backend: backend.name().into(),
                model: backend.model().into(),
                prompt_version: version.into(),
                answer: reply.text.clone(),
                tokens: reply.tokens,
            };
            // A cache that cannot be written costs a call next time, nothing else.
            let _ = c.put(k, &entry);
        }
        Ok((parsed, warnings, reply.tokens.input_tokens))
    });
    match attempt {
        Ok((parsed, warnings, tokens)) => {
            let chosen = Chosen {
                goal: ObjectId(parsed.goal_object as u32),
                relevant: parsed
                    .relevant
                    .iter()
                    .map(|r| (ObjectId(r.id as u32), cut_reason(&r.reason)))
                    .collect(),
                ranker: backend.name().to_string(),
            };
            let mut r = answer_inner(graph, map, query, pose, options, Some(chosen))?;
            r.prompt_tokens = tokens;
            r.vlm = Some(usage);
            r.warnings.extend(warnings);
            Ok(r)
        }
        Err(e) => {
            let mut r = answer_inner(graph, map, query, pose, options, None)?;
            usage.error = Some(e.to_string());
            r.vlm = Some(usage);
            r.warnings
                .push(format!("the VLM ({}) could not choose: {e}; the offline ranker did", backend.name()));
            Ok(r)
        }
    }
}

/// The longest reason kept from a VLM's answer, characters (a runaway answer's reason is cut).
pub const MAX_REASON_CHARS: usize = 200;

fn cut_reason(reason: &str) -> String {
    if reason.chars().count() <= MAX_REASON_CHARS {
        return reason.to_owned();
    }
    let mut cut: String = reason.chars().take(MAX_REASON_CHARS).collect();
    cut.push_str("...");
    cut
}

#[cfg(test)]
mod tests {
    use super::*;
    use zing3d_vlm::{BoxConvention, VlmCall, VlmReply};

    /// A backend that answers every call with fixed text and remembers the prompt.
    #[derive(Debug)]
    struct Canned(String, std::sync::Mutex<String>);

    impl VlmBackend for Canned {
        fn name(&self) -> &str {
            "canned"
        }
        fn model(&self) -> &str {
            "canned-1"
        }
        fn box_convention(&self) -> BoxConvention {
            BoxConvention::GeminiYxyx1000
        }
        fn call<'a>(&'a self, call: &'a VlmCall) -> zing3d_vlm::BoxFuture<'a, zing3d_vlm::Result<VlmReply>> {
            *self.1.lock().unwrap() = call.prompt.clone();
            let text = self.0.clone();
            Box::pin(async move {
                Ok(VlmReply {
                    text,
                    tokens: zing3d_vlm::TokenUsage { input_tokens: 321, ..Default::default() },
                    http_requests: 0,
                    request_bytes: 0,
                })
            })
        }
    }

    fn graph() -> SceneGraph {
        let mut g = SceneGraph::new(zing3d_graph::GraphConfig::default()).unwrap();
        for (label, x) in [("sofa", 0.0), ("tv", 3.0), ("lamp", 1.0)] {
            let b = zing3d_geometry::Aabb::new(Point3::new(x, 0.0, 0.0), Point3::new(x + 0.5, 0.5, 0.8));
            g.insert_object(zing3d_graph::ObjectNode::new(label, zing3d_graph::ObjectGeometry::from_aabb(b)));
        }
        g
    }

    /// A backend whose every call fails after `requests` HTTP requests.
    #[derive(Debug)]
    struct Failing(u32, std::sync::atomic::AtomicUsize);

    impl VlmBackend for Failing {
        fn name(&self) -> &str {
            "failing"
        }
        fn model(&self) -> &str {
            "failing-1"
        }
        fn box_convention(&self) -> BoxConvention {
            BoxConvention::GeminiYxyx1000
        }
        fn call<'a>(&'a self, _: &'a VlmCall) -> zing3d_vlm::BoxFuture<'a, zing3d_vlm::Result<VlmReply>> {
            self.1.fetch_add(1, std::sync::atomic::Ordering::SeqCst);
            let requests = self.0;
            Box::pin(async move {
                Err(zing3d_vlm::Error::Http {
                    backend: "failing".into(),
                    status: 503,
                    body: "down".into(),
                    requests,
                })
            })
        }
    }

    #[test]
    fn a_failed_call_counts_its_requests_a_long_reason_is_cut_and_an_empty_graph_asks_nothing() {
        // Issue 22, item 21: a failed VLM call reported `http_requests: 0`; a 3 MB reason was printed
        // whole; the VLM was called on an empty graph.
        let g = graph();
        let down = Failing(3, Default::default());
        let r = answer_with_vlm(&g, None, "the lamp", None, &QueryOptions::default(), &down).unwrap();
        let usage = r.vlm.as_ref().expect("usage");
        assert_eq!(usage.http_requests, 3);
        assert!(usage.error.as_deref().is_some_and(|e| e.contains("503")), "{usage:?}");
        let long = "x".repeat(3 << 20);
        let vlm = Canned(
            format!(r#"{{"goal_object": 1, "relevant": [{{"id": 2, "reason": "{long}"}}]}}"#),
            Default::default(),
        );
        let r = answer_with_vlm(&g, None, "the tv", None, &QueryOptions::default(), &vlm).unwrap();
        assert_eq!(r.kept[0].id, 2);
        assert!(
            r.kept[0].reason.chars().count() <= MAX_REASON_CHARS + 100,
            "{} chars",
            r.kept[0].reason.len()
        );
        let empty = SceneGraph::new(zing3d_graph::GraphConfig::default()).unwrap();
        let counted = Failing(1, Default::default());
        let e =
            answer_with_vlm(&empty, None, "the lamp", None, &QueryOptions::default(), &counted).unwrap_err();
        assert!(matches!(e, crate::QueryError::NoGoal(_)), "{e}");
        assert_eq!(counted.1.load(std::sync::atomic::Ordering::SeqCst), 0, "no call");
    }

    #[test]
    fn a_vlm_goal_that_misses_the_query_s_constraints_is_warned() {
        // The sofa at x 0-0.5, the TV at x 3-3.5: 2.5 m apart.
        let g = graph();
        let vlm = Canned(r#"{"goal_object": 1, "relevant": []}"#.into(), Default::default());
        let r = answer_with_vlm(&g, None, "the tv next to the sofa", None, &QueryOptions::default(), &vlm)
            .unwrap();
        assert_eq!((r.goal.id, r.ranker.as_str()), (1, "canned"));
        assert!(
            r.warnings
                .iter()
                .any(|w| w.contains("canned's goal #1 does not meet \"next to the sofa\": 2.50 m")),
            "{:?}",
            r.warnings
        );
        assert!(!r.constraints[0].met);
        // A room is no object: the VLM is not asked.
        let mut g = graph();
        g.insert_room(zing3d_graph::RoomNode::new("kitchen"));
        let vlm = Canned(r#"{"goal_object": 1, "relevant": []}"#.into(), Default::default());
        let r = answer_with_vlm(&g, None, "go to the kitchen", None, &QueryOptions::default(), &vlm).unwrap();
        assert_eq!((r.goal.kind, r.ranker.as_str()), (crate::GoalKind::Room, "offline"));
        assert!(vlm.1.lock().unwrap().is_empty(), "no call");
    }

    #[test]
    fn a_valid_answer_is_cached_and_reused() {
        let g = graph();
        let dir = tempfile::tempdir().unwrap();
        let cache = zing3d_vlm::AnswerCache::open(dir.path()).unwrap();
        let good = Canned(r#"{"goal_object": 2, "relevant": []}"#.into(), Default::default());
        let o = QueryOptions::default();
        let r = answer_with_vlm_cached(&g, None, "the lamp", None, &o, &good, Some(&cache)).unwrap();
        assert_eq!(r.goal.id, 2);
        // The same prompt again: the cache answers, even though the backend now talks nonsense.
        let bad = Canned("nonsense".into(), Default::default());
        let r = answer_with_vlm_cached(&g, None, "the lamp", None, &o, &bad, Some(&cache)).unwrap();
        assert_eq!((r.goal.id, r.ranker.as_str(), r.prompt_tokens), (2, "canned", 321));
        assert!(r.vlm.as_ref().is_some_and(|u| u.cached && u.model == "canned-1"), "{:?}", r.vlm);
        assert!(r.warnings.iter().any(|w| w.contains("cache")), "{:?}", r.warnings);
        assert!(bad.1.lock().unwrap().is_empty(), "the backend was not called");
    }

    #[test]
    fn the_vlm_chooses_and_a_bad_answer_falls_back_to_the_ranker() {
        let g = graph();
        let vlm = Canned(
            r#"{"goal_object": 1, "relevant": [{"id": 2, "reason": "lights the way"}]}"#.into(),
            Default::default(),
        );
        let r =
            answer_with_vlm(&g, None, "somewhere to watch the news", None, &QueryOptions::default(), &vlm)
                .unwrap();
        assert_eq!((r.goal.id, r.ranker.as_str(), r.prompt_tokens), (1, "canned", 321));
        assert_eq!(r.kept[0].id, 2);
        assert!(r.kept[0].reason.contains("lights the way"), "{:?}", r.kept);
        let prompt = vlm.1.lock().unwrap().clone();
        assert!(prompt.contains("1 | tv |") && prompt.contains("somewhere to watch the news"), "{prompt}");
        // An id the graph does not have, or no JSON: the ranker answers, with a warning.
        for bad in [r#"{"goal_object": 99}"#, "I think the sofa."] {
            let vlm = Canned(bad.into(), Default::default());
            let r =
                answer_with_vlm(&g, None, "go to the sofa", None, &QueryOptions::default(), &vlm).unwrap();
            assert_eq!((r.goal.id, r.ranker.as_str()), (0, "offline"));
            assert!(r.warnings.iter().any(|w| w.contains("offline ranker did")), "{:?}", r.warnings);
            assert!(r.vlm.as_ref().is_some_and(|u| u.error.is_some()), "the failed call is accounted for");
        }
    }
}
