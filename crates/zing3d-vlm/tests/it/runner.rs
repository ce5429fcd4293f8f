//! Concurrency, ordering and caching of the runner.

use std::time::{Duration, Instant};

use zing3d_vlm::{AnswerCache, CallStatus, RunOptions};

use crate::server::{Api, MockReply, MockServer, ServerSpec};
use crate::{answer, resolve, runner, synthetic_chunk};

const KEY: &str = "AIzaRUNNER-secret-key-42";

fn chunk_of(r: &crate::server::Recorded) -> usize {
    r.frame_names[0][1..3].parse().unwrap()
}

#[test]
fn k_calls_in_flight_and_results_in_chunk_order() {
    const N: usize = 12;
    const K: usize = 3;
    // Within chunks 1-4, 5-8 and 9-11 earlier chunks answer later (130, 100, 70, then 40 ms), so calls
    // finish out of order; the runner hands outcomes over in input order all the same (here input order
    // is chunk order).
    let server = MockServer::start(ServerSpec::gemini(KEY), |r| {
        let c = chunk_of(r);
        MockReply::ok(Api::Gemini, &answer(r.frame_names.len(), &format!("c{c}")))
            .delayed(Duration::from_millis(40 + 30 * ((N - c) % 4) as u64))
    });
    let cfg = resolve("gemini", &server.base_url, None, &[("GEMINI_API_KEY", KEY)], |_| {});
    let run = runner(&cfg, RunOptions { concurrency: K, ..RunOptions::default() });
    let mut order = Vec::new();
    let report = run.run((0..N).map(|i| synthetic_chunk(i, 2, 32, 32)), |o| {
        let label = &o.result.as_ref().unwrap().objects[0].label;
        assert_eq!(label, &format!("chair c{}", o.chunk_index), "outcome matches its chunk");
        order.push(o.chunk_index);
    });
    server.assert_no_violations();
    assert_eq!(order, (0..N).collect::<Vec<_>>());
    assert_eq!(server.max_in_flight(), K);
    assert_eq!(report.chunks_ok, N);
    // Every chunk reached the server exactly once.
    let mut served: Vec<usize> = server.requests().iter().map(chunk_of).collect();
    served.sort_unstable();
    assert_eq!(served, (0..N).collect::<Vec<_>>());
}

#[test]
fn results_come_in_input_order_not_chunk_index_order() {
    // Chunk indices out of order in the input, the first answering last: outcomes follow the input.
    let input = [5usize, 2, 9, 0];
    let server = MockServer::start(ServerSpec::gemini(KEY), |r| {
        let c = chunk_of(r);
        let delay = match c {
            5 => 150,
            2 => 100,
            9 => 50,
            _ => 0,
        };
        MockReply::ok(Api::Gemini, &answer(r.frame_names.len(), &format!("c{c}")))
            .delayed(Duration::from_millis(delay))
    });
    let cfg = resolve("gemini", &server.base_url, None, &[("GEMINI_API_KEY", KEY)], |_| {});
    let run = runner(&cfg, RunOptions { concurrency: 4, ..RunOptions::default() });
    let mut order = Vec::new();
    run.run(input.iter().map(|&i| synthetic_chunk(i, 1, 16, 16)), |o| {
        assert_eq!(o.result.as_ref().unwrap().objects[0].label, format!("chair c{}", o.chunk_index));
        order.push(o.chunk_index);
    });
    assert_eq!(order, input);
}

#[test]
fn concurrency_one_is_sequential() {
    let server = MockServer::start(ServerSpec::gemini(KEY), |r| {
        MockReply::ok(Api::Gemini, &answer(r.frame_names.len(), "s")).delayed(Duration::from_millis(20))
    });
    let cfg = resolve("gemini", &server.base_url, None, &[("GEMINI_API_KEY", KEY)], |_| {});
    let run = runner(&cfg, RunOptions { concurrency: 1, ..RunOptions::default() });
    let (outcomes, _) = run.run_collect((0..4).map(|i| synthetic_chunk(i, 1, 16, 16)));
    assert_eq!(outcomes.len(), 4);
    assert_eq!(server.max_in_flight(), 1);
}

#[test]
fn requests_per_minute_limit_spaces_calls() {
    let server = MockServer::start(ServerSpec::gemini(KEY), |r| {
        MockReply::ok(Api::Gemini, &answer(r.frame_names.len(), "rpm"))
    });
    let cfg = resolve("gemini", &server.base_url, None, &[("GEMINI_API_KEY", KEY)], |c| {
        c.transport.requests_per_minute = 600; // one per 100 ms
    });
    let run = runner(&cfg, RunOptions { concurrency: 4, ..RunOptions::default() });
    let start = Instant::now();
    let (outcomes, _) = run.run_collect((0..4).map(|i| synthetic_chunk(i, 1, 16, 16)));
    assert!(outcomes.iter().all(|o| o.result.is_ok()));
    assert!(start.elapsed() >= Duration::from_millis(300), "{:?}", start.elapsed());
}

#[test]
fn cache_hit_makes_no_request_and_gives_the_same_graph() {
    let dir = tempfile::tempdir().unwrap();
    let server = MockServer::start(ServerSpec::gemini(KEY), |r| {
        MockReply::ok(Api::Gemini, &answer(r.frame_names.len(), &format!("n{}", r.seq)))
    });
    let cfg = resolve("gemini", &server.base_url, None, &[("GEMINI_API_KEY", KEY)], |_| {});
    let opts = || RunOptions { cache: Some(AnswerCache::open(dir.path()).unwrap()), ..RunOptions::default() };
    let chunks = || (0..3).map(|i| synthetic_chunk(i, 2, 32, 32));
    let (first, r1) = runner(&cfg, opts()).run_collect(chunks());
    assert_eq!(server.num_requests(), 3);
    assert_eq!(r1.totals.cached_calls, 0);
    let (second, r2) = runner(&cfg, opts()).run_collect(chunks());
    assert_eq!(server.num_requests(), 3, "a cache hit makes no request");
    assert_eq!(r2.totals.cached_calls, 3);
    assert_eq!(r2.totals.calls, 0);
    assert_eq!(r2.totals.input_tokens, 0, "cached calls cost nothing");
    for (a, b) in first.iter().zip(&second) {
        assert_eq!(a.result.as_ref().unwrap(), b.result.as_ref().unwrap());
        assert_eq!(b.calls[0].status, CallStatus::Cached);
    }
    // A different image is a miss.
    let (_, _) = runner(&cfg, opts()).run_collect(vec![synthetic_chunk(7, 2, 32, 32)]);
    assert_eq!(server.num_requests(), 4);
    // No cache (`--no-cache`): requests again.
    let (_, _) = runner(&cfg, RunOptions::default()).run_collect(chunks());
    assert_eq!(server.num_requests(), 7);
    // Keys never reach cache files.
    let mut files = 0;
    for entry in walk(dir.path()) {
        let text = std::fs::read_to_string(&entry).unwrap();
        assert!(!text.contains(KEY), "key in {}", entry.display());
        assert!(text.contains("zing3d.vlm_cache"));
        files += 1;
    }
    assert_eq!(files, 4);
}

#[test]
fn failed_chunks_are_not_cached() {
    let dir = tempfile::tempdir().unwrap();
    let server = MockServer::start(ServerSpec::gemini(KEY), |_| MockReply::ok(Api::Gemini, "no json here"));
    let cfg = resolve("gemini", &server.base_url, None, &[("GEMINI_API_KEY", KEY)], |_| {});
    let opts = RunOptions { cache: Some(AnswerCache::open(dir.path()).unwrap()), ..RunOptions::default() };
    let (outcomes, _) = runner(&cfg, opts).run_collect(vec![synthetic_chunk(0, 1, 16, 16)]);
    assert!(outcomes[0].result.is_err());
    assert_eq!(walk(dir.path()).len(), 0);
}

#[test]
fn from_config_uses_the_cache_dir_and_no_cache_bypasses_it() {
    let dir = tempfile::tempdir().unwrap();
    let server = MockServer::start(ServerSpec::gemini(KEY), |r| {
        MockReply::ok(Api::Gemini, &answer(r.frame_names.len(), "cfg"))
    });
    let with_cache = resolve("gemini", &server.base_url, None, &[("GEMINI_API_KEY", KEY)], |c| {
        c.cache = true;
        c.cache_dir = Some(dir.path().to_owned());
    });
    let run = zing3d_vlm::VlmRunner::from_config(&with_cache).unwrap();
    run.run_collect(vec![synthetic_chunk(0, 1, 16, 16)]);
    run.run_collect(vec![synthetic_chunk(0, 1, 16, 16)]);
    assert_eq!(server.num_requests(), 1);
    let mut no_cache = with_cache.clone();
    no_cache.cache_dir = None;
    zing3d_vlm::VlmRunner::from_config(&no_cache).unwrap().run_collect(vec![synthetic_chunk(0, 1, 16, 16)]);
    assert_eq!(server.num_requests(), 2);
}

fn walk(dir: &std::path::Path) -> Vec<std::path::PathBuf> {
    let mut out = Vec::new();
    for e in std::fs::read_dir(dir).unwrap() {
        let p = e.unwrap().path();
        if p.is_dir() {
            out.extend(walk(&p));
        } else {
            out.push(p);
        }
    }
    out
}
