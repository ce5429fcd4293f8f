//! The `zing3d` binary end to end on the real sample data.
#![allow(clippy::unwrap_used)] // a test or bench fails loudly on a broken fixture

use std::path::Path;
use std::process::{Command, Output};

mod serve;
mod serve_client;
mod serve_revisit;

use zing3d_testdata::data_dir;

fn zing3d(args: &[&str], envs: &[(&str, &str)]) -> Output {
    let mut c = Command::new(env!("CARGO_BIN_EXE_zing3d"));
    c.args(args)
        .env_remove("GEMINI_API_KEY")
        .env_remove("OPENAI_API_KEY")
        .env("ZING3D_CACHE_DIR", std::env::temp_dir().join("zing3d-test-cache"));
    for (k, v) in envs {
        c.env(k, v);
    }
    c.output().expect("run zing3d")
}

fn ok(out: &Output) -> String {
    assert!(
        out.status.success(),
        "zing3d failed: {}\n{}",
        String::from_utf8_lossy(&out.stdout),
        String::from_utf8_lossy(&out.stderr)
    );
    String::from_utf8_lossy(&out.stdout).into_owned()
}

#[test]
fn inspect_json_has_the_documented_fields() {
    let icl = data_dir().join("icl_livingroom1");
    let v: serde_json::Value =
        serde_json::from_str(&ok(&zing3d(&["inspect", icl.to_str().unwrap(), "--json"], &[]))).unwrap();
    assert_eq!(v["format"], "open3d");
    assert_eq!(v["frames"], 211);
    assert_eq!((v["width"].as_u64(), v["height"].as_u64()), (Some(640), Some(480)));
    assert_eq!(
        (v["fx"].as_f64(), v["fy"].as_f64(), v["cx"].as_f64(), v["cy"].as_f64()),
        (Some(525.0), Some(525.0), Some(319.5), Some(239.5))
    );
    let text = ok(&zing3d(&["inspect", data_dir().join("replica_office0").to_str().unwrap()], &[]));
    assert!(text.contains("replica") && text.contains("1200x680"), "{text}");
    let bad = zing3d(&["inspect", "/nonexistent/dataset"], &[]);
    assert!(!bad.status.success() && String::from_utf8_lossy(&bad.stderr).contains("/nonexistent/dataset"));
}

#[test]
fn output_into_a_closed_pipe_ends_quietly_not_in_a_panic() {
    // Issue 22, item 7: `zing3d eval ... | head -1` panicked ("failed printing to stdout: Broken
    // pipe", exit 101). The reading end is closed before the command writes anything.
    let icl = data_dir().join("icl_livingroom1");
    let mut child = Command::new(env!("CARGO_BIN_EXE_zing3d"))
        .args(["inspect", icl.to_str().unwrap(), "--json"])
        .stdout(std::process::Stdio::piped())
        .stderr(std::process::Stdio::piped())
        .spawn()
        .unwrap();
    drop(child.stdout.take());
    let out = child.wait_with_output().unwrap();
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert!(!stderr.contains("panicked") && !stderr.contains("Broken pipe"), "{stderr}");
    assert_ne!(out.status.code(), Some(101), "{stderr}");
    #[cfg(unix)]
    {
        use std::os::unix::process::ExitStatusExt;
        // Ended by the pipe's signal, as `cat` would be (or done before it noticed).
        assert!(out.status.success() || out.status.signal() == Some(13), "{:?}: {stderr}", out.status);
    }
}

#[test]
fn replayed_answers_for_other_frames_are_an_error_unless_accepted() {
    // Issue 22, items 6 and 18: `--start 100` replayed chunk 0's answer (recorded for frames 0 on) on
    // other frames by position and exited 0.
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("out");
    let run = |extra: &[&str]| {
        let mut args = vec!["--start", "100", "--end", "149"];
        args.extend_from_slice(extra);
        build(&out, &args, &[])
    };
    let refused = run(&[]);
    let stderr = String::from_utf8_lossy(&refused.stderr);
    assert_eq!(refused.status.code(), Some(1), "{stderr}");
    assert!(stderr.contains("recorded for other frames"), "{stderr}");
    let _ = std::fs::remove_dir_all(&out);
    let accepted = run(&["--accept-foreign-answers"]);
    ok(&accepted);
}

#[test]
fn a_build_without_a_floor_says_why_there_is_no_map_and_query_repeats_it() {
    // Issue 22, item 8: a build that saw no floor wrote no map and said nothing; query answered
    // "target: none (no map, or no free cell near the goal)".
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("out");
    let built = build(&out, &["--start", "100", "--end", "149", "--accept-foreign-answers"], &[]);
    ok(&built);
    let stderr = String::from_utf8_lossy(&built.stderr);
    assert!(!out.join("map.yaml").exists(), "this stretch of the living room shows no floor");
    assert!(stderr.contains("map: none: no floor was seen"), "{stderr}");
    let report = std::fs::read_to_string(out.join("run_report.json")).unwrap();
    assert!(report.contains("no map: no floor was seen"), "the reason is in run_report.json");
    let graph = out.join("graph.json");
    let g: serde_json::Value = serde_json::from_str(&std::fs::read_to_string(&graph).unwrap()).unwrap();
    let label = g["objects"][0]["label"].as_str().expect("an object").to_owned();
    let answer = ok(&zing3d(&["query", graph.to_str().unwrap(), &format!("the {label}")], &[]));
    assert!(
        answer.contains("no map: no navigation target") && !answer.contains("no free cell near"),
        "{answer}"
    );
}

#[test]
fn a_malformed_pose_is_a_usage_error_exit_2() {
    // Issue 22, item 11: `query --pose 1,2` exited 1, as a failure of the query, not of its usage.
    for pose in ["1,2", "1,2,x", "1,2,3,4,5", "nan,0,0"] {
        let out = zing3d(&["query", "/nonexistent/graph.json", "go near the sofa", "--pose", pose], &[]);
        let stderr = String::from_utf8_lossy(&out.stderr);
        assert_eq!(out.status.code(), Some(2), "{pose}: {stderr}");
        assert!(stderr.contains("--pose"), "{pose}: {stderr}");
    }
}

#[test]
fn fuse_writes_a_ply_that_reads_back() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("cloud.ply");
    let replica = data_dir().join("replica_office0");
    ok(&zing3d(&["fuse", replica.to_str().unwrap(), "--out", out.to_str().unwrap()], &[]));
    let cloud =
        zing3d_geometry::read_ply(std::io::BufReader::new(std::fs::File::open(&out).unwrap())).unwrap();
    assert!(cloud.len() > 10_000 && cloud.has_colors(), "{} points", cloud.len());
    // The office is a few metres across.
    let b = zing3d_geometry::Aabb::from_points(&cloud.points).unwrap();
    assert!(b.extent().max() < 15.0 && b.extent().min() > 0.5, "{:?}", b.extent());
}

fn build(out: &Path, extra: &[&str], envs: &[(&str, &str)]) -> Output {
    let icl = data_dir().join("icl_livingroom1");
    let replay = format!("replay:{}", icl.join("reference_2dsg").display());
    let mut args = vec![
        "build",
        icl.to_str().unwrap(),
        "--stride",
        "5",
        "--vlm",
        replay.as_str(),
        "--out",
        out.to_str().unwrap(),
    ];
    args.extend_from_slice(extra);
    zing3d(&args, envs)
}

#[test]
fn a_killed_build_resumes_to_the_same_graph() {
    let dir = tempfile::tempdir().unwrap();
    let (full, killed) = (dir.path().join("full"), dir.path().join("killed"));
    ok(&build(&full, &[], &[]));
    // Abort (no cleanup, like a kill) after two chunks: the checkpoint holds them, graph.json does not exist.
    let aborted = build(&killed, &[], &[(zing3d_pipeline::ABORT_AFTER_CHUNKS_ENV, "2")]);
    assert!(!aborted.status.success());
    assert!(killed.join("checkpoint.json").is_file() && !killed.join("graph.json").exists());
    ok(&build(&killed, &["--resume"], &[]));
    let a = std::fs::read_to_string(full.join("graph.json")).unwrap();
    let b = std::fs::read_to_string(killed.join("graph.json")).unwrap();
    assert_same_text(&a, &b, "the resumed graph differs from the uninterrupted one");
    let g: serde_json::Value = serde_json::from_str(&a).unwrap();
    assert_eq!(g["format"], "zing3d-scene-graph");
    assert_eq!(g["objects"].as_array().unwrap().len(), 5);
    let report: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(killed.join("run_report.json")).unwrap()).unwrap();
    assert_eq!(
        report["chunks"].as_array().unwrap().len(),
        5,
        "the report covers the chunks of both invocations"
    );
    assert_eq!(report["prompt_version"], "chunk_2dsg.v2");
}

#[test]
fn a_failed_chunk_is_recorded_and_the_run_goes_on() {
    let dir = tempfile::tempdir().unwrap();
    // A replay folder where chunk 2's answer is truncated garbage and chunk 3's is missing.
    let replay = dir.path().join("answers");
    std::fs::create_dir_all(&replay).unwrap();
    let src = data_dir().join("icl_livingroom1/reference_2dsg");
    for i in [0, 1, 4] {
        let name = format!("chunk_{i:02}.json");
        std::fs::copy(src.join(&name), replay.join(&name)).unwrap();
    }
    std::fs::write(replay.join("chunk_02.json"), "{\"room_type\": \"living room\", \"objects\": [{\"id\": ")
        .unwrap();
    let out = dir.path().join("out");
    let icl = data_dir().join("icl_livingroom1");
    let vlm = format!("replay:{}", replay.display());
    let args =
        ["build", icl.to_str().unwrap(), "--stride", "5", "--vlm", &vlm, "--out", out.to_str().unwrap()];
    // Some chunks failed: the graph of the others is written and the exit code (3) says so.
    let partial = zing3d(&args, &[]);
    assert_eq!(partial.status.code(), Some(3), "{partial:?}");
    let stderr = String::from_utf8_lossy(&partial.stderr);
    assert!(stderr.contains("2 of 5 chunks failed") && stderr.contains("chunk 3:"), "{stderr}");
    let report: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(out.join("run_report.json")).unwrap()).unwrap();
    let failed: Vec<u64> =
        report["failed_chunks"].as_array().unwrap().iter().filter_map(|v| v.as_u64()).collect();
    assert!(failed.contains(&3), "missing answer recorded: {failed:?}");
    let g: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(out.join("graph.json")).unwrap()).unwrap();
    assert!(g["objects"].as_array().unwrap().len() >= 4, "chunks 0, 1 and 4 still build the room");
    // Failed chunks are not marked done: a resume tries them again (still failing here), and
    // --allow-failed-chunks accepts that.
    let mut resumed = args.to_vec();
    resumed.extend(["--resume", "--allow-failed-chunks"]);
    let again = zing3d(&resumed, &[]);
    assert_eq!(again.status.code(), Some(0), "{again:?}");
    let report: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(out.join("run_report.json")).unwrap()).unwrap();
    assert_eq!(report["vlm"]["chunks"], 2, "only the two failed chunks are tried again: {}", report["vlm"]);
}

#[test]
fn a_build_where_every_chunk_fails_exits_non_zero() {
    let dir = tempfile::tempdir().unwrap();
    let empty = dir.path().join("no-answers");
    std::fs::create_dir_all(&empty).unwrap();
    let icl = data_dir().join("icl_livingroom1");
    let vlm = format!("replay:{}", empty.display());
    let out = dir.path().join("out");
    let r = zing3d(
        &["build", icl.to_str().unwrap(), "--stride", "5", "--vlm", &vlm, "--out", out.to_str().unwrap()],
        &[],
    );
    assert_eq!(r.status.code(), Some(1), "{r:?}");
    let stderr = String::from_utf8_lossy(&r.stderr);
    assert!(stderr.contains("no chunk could be applied (5 of 5 failed)"), "{stderr}");
    // Allowing failed chunks does not make an empty graph a success.
    let r = zing3d(
        &[
            "build",
            icl.to_str().unwrap(),
            "--stride",
            "5",
            "--vlm",
            &vlm,
            "--out",
            out.to_str().unwrap(),
            "--allow-failed-chunks",
        ],
        &[],
    );
    assert_eq!(r.status.code(), Some(1), "{r:?}");
}

#[test]
fn resume_with_another_chunk_size_refuses_and_names_it() {
    let dir = tempfile::tempdir().unwrap();
    let killed = dir.path().join("killed");
    let aborted = build(&killed, &["--chunk", "10"], &[(zing3d_pipeline::ABORT_AFTER_CHUNKS_ENV, "2")]);
    assert!(!aborted.status.success());
    for (flags, named) in [
        (&["--resume", "--chunk", "20"][..], "chunk_size: 10 in the checkpoint, 20 now"),
        (&["--resume", "--chunk", "5"][..], "chunk_size: 10 in the checkpoint, 5 now"),
        (
            &["--resume", "--chunk", "10", "--start", "5"][..],
            "frames_selected.start: 0 in the checkpoint, 5 now",
        ),
    ] {
        let r = build(&killed, flags, &[]);
        assert_eq!(r.status.code(), Some(1), "{r:?}");
        let stderr = String::from_utf8_lossy(&r.stderr);
        assert!(stderr.contains(named) && stderr.contains("without --resume"), "{stderr}");
        assert!(!killed.join("graph.json").exists(), "a refused resume wrote a graph");
    }
    ok(&build(&killed, &["--resume", "--chunk", "10"], &[]));
}

#[test]
fn stderr_has_no_colour_codes_when_redirected() {
    let dir = tempfile::tempdir().unwrap();
    // --resume without a checkpoint logs a warning: it must reach stderr without escape codes.
    let r = build(&dir.path().join("out"), &["--resume", "--max-frames", "10"], &[]);
    ok(&r);
    let stderr = String::from_utf8_lossy(&r.stderr);
    assert!(stderr.contains("WARN") && stderr.contains("starting afresh"), "{stderr}");
    assert!(!stderr.contains('\u{1b}'), "escape codes in redirected stderr: {stderr:?}");
}

#[test]
fn grounding_flag_does_not_override_the_config_file_unless_given() {
    let dir = tempfile::tempdir().unwrap();
    let config = dir.path().join("engine.toml");
    std::fs::write(&config, "grounding = \"mask\"\n").unwrap();
    let c = config.to_str().unwrap();
    let out = ok(&build(&dir.path().join("o"), &["--mapping-config", c, "--print-config"], &[]));
    assert!(out.contains("grounding = \"mask\""), "{out}");
    let out = ok(&build(
        &dir.path().join("o"),
        &["--mapping-config", c, "--grounding", "instance", "--print-config"],
        &[],
    ));
    assert!(out.contains("grounding = \"instance\""), "{out}");
}

#[test]
fn flags_with_a_fixed_set_of_values_list_them_and_suggest_on_a_typo() {
    let icl = data_dir().join("icl_livingroom1");
    // A typo is a usage error (exit 2) with clap's suggestion; nothing is read or written.
    let typo = zing3d(&["export", "graph.json", "--to", "graphm", "--out", "x.graphml"], &[]);
    let stderr = String::from_utf8_lossy(&typo.stderr);
    assert_eq!(typo.status.code(), Some(2), "{stderr}");
    assert!(stderr.contains("graphml") && stderr.contains("similar"), "{stderr}");
    let typo = zing3d(&["inspect", icl.to_str().unwrap(), "--format", "open3"], &[]);
    let stderr = String::from_utf8_lossy(&typo.stderr);
    assert_eq!(typo.status.code(), Some(2), "{stderr}");
    assert!(stderr.contains("open3d"), "{stderr}");
    // The readers' aliases and any case are accepted.
    let v: serde_json::Value = serde_json::from_str(&ok(&zing3d(
        &["inspect", icl.to_str().unwrap(), "--format", "ICL-NUIM", "--json"],
        &[],
    )))
    .unwrap();
    assert_eq!(v["format"], "open3d");
    let dir = tempfile::tempdir().unwrap();
    let out = ok(&build(&dir.path().join("o"), &["--grounding", "box", "--print-config"], &[]));
    assert!(out.contains("grounding = \"box-depth\""), "{out}");
    let help = ok(&zing3d(&["build", "--help"], &[]));
    for value in ["box-depth", "mask", "instance", "replica", "7scenes", "habitat"] {
        assert!(help.contains(value), "--help does not list {value}:\n{help}");
    }
}

/// Asserts two texts are equal, showing the first lines where they differ.
fn assert_same_text(a: &str, b: &str, what: &str) {
    if a == b {
        return;
    }
    let (la, lb): (Vec<&str>, Vec<&str>) = (a.lines().collect(), b.lines().collect());
    let first = la.iter().zip(&lb).position(|(x, y)| x != y).unwrap_or(la.len().min(lb.len()));
    let from = first.saturating_sub(3);
    let show = |lines: &[&str]| {
        lines
            .iter()
            .enumerate()
            .skip(from)
            .take(8)
            .map(|(i, l)| format!("{:>6} {l}\n", i + 1))
            .collect::<String>()
    };
    panic!(
        "{what}: first difference at line {} ({} vs {} lines)\n--- expected\n{}--- actual\n{}",
        first + 1,
        la.len(),
        lb.len(),
        show(&la),
        show(&lb)
    );
}

#[test]
fn vlm_check_diagnoses_a_missing_key() {
    let out = zing3d(&["vlm-check", "--vlm", "gemini"], &[]);
    assert!(!out.status.success());
    assert!(String::from_utf8_lossy(&out.stderr).contains("GEMINI_API_KEY"));
}

#[test]
fn synth_build_with_sim_eval_and_view_work_end_to_end() {
    let tmp = tempfile::tempdir().unwrap();
    let data = tmp.path().join("scene");
    let d = data.to_str().unwrap();
    ok(&zing3d(
        &["synth", "--seed", "2", "--rooms", "2", "--frames", "30", "--size", "160x120", "--out", d],
        &[],
    ));
    assert!(data.join("truth.json").is_file() && data.join("zing3d.toml").is_file());
    let out = tmp.path().join("out");
    let o = out.to_str().unwrap();
    ok(&zing3d(&["build", d, "--vlm", "sim", "--sim-seed", "3", "--out", o, "--explain"], &[]));
    for f in ["graph.json", "run_report.json", "sim_report.json", "index.html", "explain.txt"] {
        assert!(out.join(f).is_file(), "{f} missing");
    }
    // Every association decision is explained: each chunk object either became a new object or was
    // merged, and each candidate carries its verdict and evidence.
    let explain = std::fs::read_to_string(out.join("explain.txt")).unwrap();
    assert!(explain.contains("== chunk 0"), "{explain}");
    assert!(explain.contains(": new object"), "{explain}");
    let with_candidates =
        explain.lines().filter(|l| l.contains("ACCEPTED:") || l.contains("refused:")).count();
    assert!(with_candidates > 0 && explain.contains("label ") && explain.contains("tolerance "), "{explain}");
    let report: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(out.join("run_report.json")).unwrap()).unwrap();
    assert_eq!(report["vlm"]["backend"], "sim", "{report}");
    let graph = out.join("graph.json");
    let g = graph.to_str().unwrap();
    let m: serde_json::Value = serde_json::from_str(&ok(&zing3d(
        &["eval", g, "--truth", data.join("truth.json").to_str().unwrap(), "--json"],
        &[],
    )))
    .unwrap();
    for key in [
        "node_precision",
        "recall",
        "duplicates",
        "wrong_merges",
        "object_count_ratio",
        "room_precision",
        "edge_precision",
        "centroid_error_median_m",
        "centroid_error_p90_m",
    ] {
        assert!(m.get(key).is_some(), "metrics lack {key}: {m}");
    }
    assert!(m["nodes"].as_u64().unwrap() > 0);
    assert!(m["recall"].as_f64().unwrap() > 0.5, "{}", m["recall"]);
    assert!(m["sim_chunk_precision"].as_f64().is_some(), "sim_report.json beside the graph is read");
    // A navigation query over the build: the goal by the offline ranker, the map written beside the
    // graph, the documented keys, and never more than --max kept objects.
    assert!(out.join("map.yaml").is_file() && out.join("map.pgm").is_file(), "no traversability map");
    let gj: serde_json::Value = serde_json::from_str(&std::fs::read_to_string(&graph).unwrap()).unwrap();
    let label = gj["objects"][0]["label"].as_str().unwrap().to_string();
    let q: serde_json::Value = serde_json::from_str(&ok(&zing3d(
        &["query", g, &format!("go near the {label}"), "--max", "3", "--json"],
        &[],
    )))
    .unwrap();
    for key in ["goal", "target", "kept", "relations", "path_length_m"] {
        assert!(q.get(key).is_some(), "query result lacks {key}: {q}");
    }
    assert!(q["kept"].as_array().unwrap().len() <= 3, "{q}");
    assert_eq!(q["ranker"], "offline");
    // The simulated VLM answers from the scene's truth (the dataset named by the run report).
    let q: serde_json::Value = serde_json::from_str(&ok(&zing3d(
        &["query", g, &format!("go near the {label}"), "--vlm", "sim", "--sim-noise", "0", "--json"],
        &[],
    )))
    .unwrap();
    assert_eq!(q["ranker"], "sim", "{q}");
    assert!(q["goal"]["label"].as_str().unwrap().contains(label.split_whitespace().last().unwrap()), "{q}");
    assert!(q["prompt_tokens"].as_u64().unwrap() > 0, "{q}");
    // A VLM that cannot be reached: the offline ranker answers, and says so.
    let q: serde_json::Value = serde_json::from_str(&ok(&zing3d(
        &[
            "query",
            g,
            &format!("go near the {label}"),
            "--vlm",
            "openai",
            "--base-url",
            "http://127.0.0.1:9/v1",
            "--model",
            "qwen2.5-vl",
            "--json",
        ],
        &[("OPENAI_API_KEY", "sk-test")],
    )))
    .unwrap();
    assert_eq!(q["ranker"], "offline", "{q}");
    assert!(q["warnings"].to_string().contains("offline ranker"), "{q}");
    assert!(!q.to_string().contains("sk-test"), "the key leaked into the result");
    let bad = zing3d(&["query", g, "go near the sofa", "--pose", "1,2"], &[]);
    assert!(!bad.status.success() && String::from_utf8_lossy(&bad.stderr).contains("--pose"), "{bad:?}");
    let page = tmp.path().join("page.html");
    ok(&zing3d(&["view", g, "--out", page.to_str().unwrap()], &[]));
    let html = std::fs::read_to_string(&page).unwrap();
    assert!(html.contains("object-count") && html.contains("three.js"), "not the viewer page");
    // The sim refuses a dataset without truth.
    let icl = data_dir().join("icl_livingroom1");
    let bad = zing3d(
        &["build", icl.to_str().unwrap(), "--vlm", "sim", "--out", tmp.path().join("x").to_str().unwrap()],
        &[],
    );
    assert!(!bad.status.success());
    assert!(String::from_utf8_lossy(&bad.stderr).contains("truth.json"));
}

#[test]
fn answer_limit_flags_reach_the_parser() {
    let dir = tempfile::tempdir().unwrap();
    let r = build(&dir.path().join("tiny"), &["--max-frames", "10", "--max-answer-bytes", "100"], &[]);
    assert_eq!(r.status.code(), Some(1), "{r:?}");
    let stderr = String::from_utf8_lossy(&r.stderr);
    assert!(stderr.contains("over the limit of 100 (limits.max_answer_bytes)"), "{stderr}");
    let out = dir.path().join("one");
    ok(&build(&out, &["--max-frames", "10", "--max-objects-per-chunk", "1"], &[]));
    let report = std::fs::read_to_string(out.join("run_report.json")).unwrap();
    assert!(report.contains("limits.max_objects"), "no warning about the cut objects");
    let g: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(out.join("graph.json")).unwrap()).unwrap();
    assert_eq!(g["objects"].as_array().unwrap().len(), 1);
    let bad = build(&dir.path().join("zero"), &["--max-objects-per-chunk", "0"], &[]);
    assert!(
        String::from_utf8_lossy(&bad.stderr).contains("limits.max_objects must be at least 1"),
        "{bad:?}"
    );
}

#[test]
fn unrelated_single_views_fused_into_one_graph_are_warned_about() {
    // Hardening issue, item 10: the four habitat views (four scenes) built into one graph with no
    // warning at all.
    let dir = tempfile::tempdir().unwrap();
    let views = data_dir().join("habitat_views");
    let answers = dir.path().join("answers");
    std::fs::create_dir_all(&answers).unwrap();
    let answer = serde_json::json!({
        "frames": ["17DRP5sb8fy", "1LXtFkjw3qL", "skokloster-castle", "van-gogh-room"],
        "room_type": "living room",
        "objects": [{
            "id": 1, "label": "chair", "description": "a chair", "category": "furniture",
            "room_type": "living room", "boxes": [{"frame": 0, "box_2d": [400, 400, 700, 600]}]
        }],
        "relations": []
    });
    std::fs::write(answers.join("chunk_00.json"), answer.to_string()).unwrap();
    let out = dir.path().join("out");
    let replay = format!("replay:{}", answers.display());
    let built = zing3d(
        &["build", views.to_str().unwrap(), "--vlm", &replay, "--out", out.to_str().unwrap(), "--no-viewer"],
        &[],
    );
    ok(&built);
    let stderr = String::from_utf8_lossy(&built.stderr);
    let says = |text: &str| {
        text.contains("the 4 frames are not one trajectory")
            && text.contains("independent single views")
            && text.contains("fused into one graph as if they showed one scene")
    };
    assert!(says(&stderr), "{stderr}");
    let report: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(out.join("run_report.json")).unwrap()).unwrap();
    let warnings: Vec<&str> =
        report["warnings"].as_array().unwrap().iter().filter_map(|w| w.as_str()).collect();
    assert!(warnings.first().is_some_and(|w| says(w)), "{warnings:?}");
    // A trajectory (the living room's) says nothing of the kind.
    let trajectory = build(&dir.path().join("icl"), &["--max-frames", "10"], &[]);
    ok(&trajectory);
    assert!(!String::from_utf8_lossy(&trajectory.stderr).contains("not one trajectory"));
}

#[test]
fn synth_draws_door_widths_and_an_open_plan_into_the_truth_and_refuses_bad_widths() {
    let tmp = tempfile::tempdir().unwrap();
    let data = tmp.path().join("open");
    let d = data.to_str().unwrap();
    let args = ["synth", "--seed", "3", "--rooms", "4", "--frames", "2", "--size", "64x48"];
    ok(&zing3d(&[&args[..], &["--door-widths", "0.8-1.0", "--open-plan", "--out", d]].concat(), &[]));
    let truth: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(data.join("truth.json")).unwrap()).unwrap();
    let doorways = truth["doorways"].as_array().unwrap();
    let open: Vec<&serde_json::Value> = doorways.iter().filter(|d| d["open"] == true).collect();
    assert_eq!(open.len(), 1, "one open plan on one storey: {doorways:?}");
    assert!(open[0]["width_m"].as_f64().unwrap() > 3.0, "{open:?}");
    for door in doorways.iter().filter(|d| d.get("open").is_none()) {
        let w = door["width_m"].as_f64().unwrap();
        assert!((0.8..=1.0).contains(&w), "{door}");
    }
    for bad in ["1.0-0.8", "0.2", "wide"] {
        let out = zing3d(&[&args[..], &["--door-widths", bad, "--out", d]].concat(), &[]);
        assert_eq!(out.status.code(), Some(2), "--door-widths {bad}");
        assert!(String::from_utf8_lossy(&out.stderr).contains("door widths"), "{out:?}");
    }
}

#[test]
fn synth_revisit_writes_two_visits_and_says_what_changed() {
    let tmp = tempfile::tempdir().unwrap();
    let data = tmp.path().join("house");
    let d = data.to_str().unwrap();
    let args =
        ["synth", "--seed", "4", "--rooms", "3", "--frames", "20", "--size", "160x120", "--revisit", "4"];
    let out = zing3d(&[&args[..], &["--out", d]].concat(), &[]);
    ok(&out);
    let said = String::from_utf8_lossy(&out.stderr);
    for word in ["visit1", "visit2", "moved", "removed", "added", "cardboard box"] {
        assert!(said.contains(word), "{word}: {said}");
    }
    let truth: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(data.join("visit2").join("truth.json")).unwrap())
            .unwrap();
    assert_eq!(truth["visit"], 2);
    assert_eq!(truth["changes"].as_array().unwrap().len(), 4, "{}", truth["changes"]);
    assert!(data.join("visit1").join("zing3d.toml").is_file());
    // The second visit continues the first's graph; a graph that is not there is named.
    let (o1, o2) = (tmp.path().join("out1"), tmp.path().join("out2"));
    let visit = |k: &str| data.join(k).to_str().unwrap().to_owned();
    let build = |dataset: &str, out: &std::path::Path, from: &[&str]| {
        let base = ["build", dataset, "--vlm", "sim", "--no-viewer", "--out", out.to_str().unwrap()];
        zing3d(&[&base[..], from].concat(), &[])
    };
    ok(&build(&visit("visit1"), &o1, &[]));
    ok(&build(&visit("visit2"), &o2, &["--from", o1.to_str().unwrap()]));
    let graph: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(o2.join("graph.json")).unwrap()).unwrap();
    let visits: Vec<u64> = graph["objects"]
        .as_array()
        .unwrap()
        .iter()
        .filter_map(|o| o["last_seen"]["visit"].as_u64())
        .collect();
    assert!(visits.contains(&2), "{visits:?}");
    let missing = tmp.path().join("nothing-here");
    let out = build(&visit("visit2"), &tmp.path().join("out3"), &["--from", missing.to_str().unwrap()]);
    assert!(!out.status.success());
    assert!(String::from_utf8_lossy(&out.stderr).contains("nothing-here"), "{out:?}");
    // A revisit of a two-storey house, or with answers for one visit, is refused with a reason.
    for extra in [&["--floors", "2"][..], &["--answers", d]] {
        let out = zing3d(&[&args[..], extra, &["--out", d]].concat(), &[]);
        assert!(!out.status.success(), "{extra:?}");
        let err = String::from_utf8_lossy(&out.stderr);
        assert!(err.contains("one-storey") || err.contains("--answers"), "{err}");
    }
}

#[test]
fn build_sends_a_frame_budget_at_a_smaller_side_and_reports_the_tokens() {
    let tmp = tempfile::tempdir().unwrap();
    let data = tmp.path().join("scene");
    let d = data.to_str().unwrap();
    ok(&zing3d(
        &["synth", "--seed", "2", "--rooms", "2", "--frames", "20", "--size", "160x120", "--out", d],
        &[],
    ));
    let out = tmp.path().join("out");
    let o = out.to_str().unwrap();
    let built = zing3d(
        &[
            "build",
            d,
            "--vlm",
            "sim",
            "--frames-per-call",
            "3",
            "--max-image-side",
            "128",
            "--no-viewer",
            "--out",
            o,
        ],
        &[],
    );
    ok(&built);
    let report: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(out.join("run_report.json")).unwrap()).unwrap();
    for chunk in report["chunks"].as_array().unwrap() {
        let sent = chunk["frames_sent"].as_array().unwrap();
        assert!((1..=3).contains(&sent.len()) && chunk["frames"].as_array().unwrap().len() == 10, "{chunk}");
    }
    let totals = &report["vlm"]["totals"];
    let images = totals["images"].as_u64().unwrap();
    assert!(images <= 6, "{totals}");
    // 128 x 96 is one Gemini tile (258 tokens) per image, estimated for the simulator.
    assert_eq!(totals["input_image_tokens"].as_u64().unwrap(), 258 * images);
    assert!(
        totals["input_text_tokens"].as_u64().unwrap() > 0 && totals["output_tokens"].as_u64().unwrap() > 0
    );
    assert_eq!(totals["tokens_estimated"], true);
    assert_eq!(report["vlm"]["image_token_rule"], "gemini-tiles");
    for (flag, bad) in [("--frames-per-call", "0"), ("--frames-per-call", "some"), ("--max-image-side", "12")]
    {
        let refused = zing3d(&["build", d, "--vlm", "sim", flag, bad, "--out", o], &[]);
        assert_eq!(refused.status.code(), Some(2), "{flag} {bad}");
    }
}
