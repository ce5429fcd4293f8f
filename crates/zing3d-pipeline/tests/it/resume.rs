//! Checkpoints that cannot mix runs, failed chunks that are retried, and strict runs that stop at a
//! corrupt frame without losing the chunks before it.

use std::path::{Path, PathBuf};
use std::sync::Arc;
use std::sync::atomic::{AtomicBool, AtomicUsize, Ordering};

use zing3d_datasets::ReadOptions;
use zing3d_pipeline::{BuildOptions, PipelineError};
use zing3d_vlm::{BoxConvention, BoxFuture, ReplayBackend, VlmBackend, VlmCall, VlmReply};

use crate::data_dir;

fn reference() -> PathBuf {
    data_dir().join("icl_livingroom1/reference_2dsg")
}

fn options(dataset: &Path, out: &Path, chunk: usize) -> BuildOptions {
    let overrides = zing3d_vlm::VlmOverrides {
        backend: Some(format!("replay:{}", reference().display())),
        no_cache: true,
        ..Default::default()
    };
    let mut o = BuildOptions::new(
        dataset.to_path_buf(),
        out.to_path_buf(),
        zing3d_vlm::VlmConfig::default().resolve(&overrides).unwrap(),
    );
    o.read = ReadOptions { stride: 5, ..Default::default() };
    o.chunk_size = chunk;
    o.write_viewer = false;
    o
}

/// Replays the reference answers, but fails chunk `fail_chunk` while `failing` is set.
#[derive(Debug)]
struct Flaky {
    inner: ReplayBackend,
    fail_chunk: usize,
    failing: AtomicBool,
    calls: AtomicUsize,
}

impl Flaky {
    /// The reference answers, chunk `fail_chunk` failing until `failing` is cleared.
    fn failing_chunk(fail_chunk: usize) -> Arc<Self> {
        Arc::new(Self {
            inner: ReplayBackend::new(&reference(), BoxConvention::GeminiYxyx1000).unwrap(),
            fail_chunk,
            failing: AtomicBool::new(true),
            calls: AtomicUsize::new(0),
        })
    }
}

impl VlmBackend for Flaky {
    fn name(&self) -> &str {
        "replay"
    }
    fn model(&self) -> &str {
        self.inner.model()
    }
    fn box_convention(&self) -> BoxConvention {
        self.inner.box_convention()
    }
    fn wants_images(&self) -> bool {
        false
    }
    fn cacheable(&self) -> bool {
        false
    }
    fn call<'a>(&'a self, call: &'a VlmCall) -> BoxFuture<'a, zing3d_vlm::Result<VlmReply>> {
        self.calls.fetch_add(1, Ordering::SeqCst);
        if call.chunk_index == self.fail_chunk && self.failing.load(Ordering::SeqCst) {
            return Box::pin(async {
                Err(zing3d_vlm::Error::Config("simulated outage of the model server".into()))
            });
        }
        self.inner.call(call)
    }
}

fn read(path: &Path) -> String {
    std::fs::read_to_string(path).unwrap()
}

#[test]
fn resume_with_other_options_refuses_and_names_them() {
    let dir = tempfile::tempdir().unwrap();
    let icl = data_dir().join("icl_livingroom1");
    zing3d_pipeline::build(&options(&icl, dir.path(), 10), &mut |_| {}).unwrap();
    let checkpoint = read(&dir.path().join("checkpoint.json"));
    for (tweak, expected) in [
        (
            Box::new(|o: &mut BuildOptions| o.chunk_size = 20) as Box<dyn Fn(&mut BuildOptions)>,
            "chunk_size: 10",
        ),
        (Box::new(|o: &mut BuildOptions| o.chunk_size = 5), "chunk_size: 10 in the checkpoint, 5 now"),
        (Box::new(|o: &mut BuildOptions| o.read.stride = 10), "frames_selected.stride: 5"),
        (Box::new(|o: &mut BuildOptions| o.read.start = 5), "frames_selected.start"),
        (Box::new(|o: &mut BuildOptions| o.mapping.association.search_margin_m += 0.5), "mapping."),
    ] {
        let mut o = options(&icl, dir.path(), 10);
        o.resume = true;
        tweak(&mut o);
        let err = zing3d_pipeline::build(&o, &mut |_| {}).unwrap_err();
        assert!(matches!(err, PipelineError::ResumeMismatch { .. }), "{err}");
        assert!(err.to_string().contains(expected), "{err}");
        // Refusing touches nothing.
        assert_eq!(read(&dir.path().join("checkpoint.json")), checkpoint);
    }
    // The same options resume (nothing left to do) and the explain switch, which only records, may differ.
    let mut same = options(&icl, dir.path(), 10);
    same.resume = true;
    same.mapping.explain = true;
    let s = zing3d_pipeline::build(&same, &mut |_| {}).unwrap();
    assert_eq!((s.chunks_applied, s.chunks_done), (0, 5));
}

#[test]
fn a_cancelled_build_stops_sending_chunks_writes_what_it_has_and_resumes_to_the_full_graph() {
    let icl = data_dir().join("icl_livingroom1");
    let full_dir = tempfile::tempdir().unwrap();
    let full = zing3d_pipeline::build(&options(&icl, full_dir.path(), 10), &mut |_| {}).unwrap();
    let dir = tempfile::tempdir().unwrap();
    let cancel = Arc::new(AtomicBool::new(false));
    let mut o = options(&icl, dir.path(), 10);
    // One call in flight, so that the chunks after the first are not sent before it is applied.
    o.vlm.settings.concurrency = 1;
    o.cancel = Some(Arc::clone(&cancel));
    let s = zing3d_pipeline::build(&o, &mut |p| {
        if matches!(p, zing3d_pipeline::Progress::Chunk { .. }) {
            cancel.store(true, Ordering::SeqCst);
        }
    })
    .unwrap();
    assert!(s.cancelled && s.chunks_done >= 1 && s.chunks_done < s.chunks, "{s:?}");
    assert!(s.graph_path.is_file() && dir.path().join("checkpoint.json").is_file());
    let mut again = options(&icl, dir.path(), 10);
    again.resume = true;
    let r = zing3d_pipeline::build(&again, &mut |_| {}).unwrap();
    assert!(!r.cancelled && r.chunks_done == r.chunks && r.chunks == full.chunks, "{r:?}");
    assert_eq!(read(&r.graph_path), read(&full.graph_path));
}

#[test]
fn a_checkpoint_without_a_version_is_refused_with_a_clear_message() {
    let dir = tempfile::tempdir().unwrap();
    let icl = data_dir().join("icl_livingroom1");
    zing3d_pipeline::build(&options(&icl, dir.path(), 10), &mut |_| {}).unwrap();
    let path = dir.path().join("checkpoint.json");
    let mut c: serde_json::Value = serde_json::from_str(&read(&path)).unwrap();
    c.as_object_mut().unwrap().remove("version");
    c.as_object_mut().unwrap().remove("run");
    std::fs::write(&path, c.to_string()).unwrap();
    let mut o = options(&icl, dir.path(), 10);
    o.resume = true;
    let err = zing3d_pipeline::build(&o, &mut |_| {}).unwrap_err().to_string();
    assert!(err.contains("version 1") && err.contains("without --resume"), "{err}");
    // Garbage and truncation are errors, never panics.
    assert!(zing3d_pipeline::parse_checkpoint(b"{\"format\": 3").is_err());
    assert!(zing3d_pipeline::parse_checkpoint(&std::fs::read(&path).unwrap()[..100]).is_err());
}

#[test]
fn a_flipped_bit_in_the_checkpoint_is_refused_not_resumed() {
    // Issue 22, item 20: `chunks_done` [0,1] -> [0,3] resumed silently (chunk 3 skipped, chunk 1
    // applied twice), and a flipped digit of a cloud was accepted.
    let dir = tempfile::tempdir().unwrap();
    let icl = data_dir().join("icl_livingroom1");
    let mut first = options(&icl, dir.path(), 10);
    first.read.max_frames = Some(100);
    zing3d_pipeline::build(&first, &mut |_| {}).unwrap();
    let path = dir.path().join("checkpoint.json");
    let good = std::fs::read(&path).unwrap();
    let text = String::from_utf8(good.clone()).unwrap();
    assert!(text.ends_with("\"}") && text.contains(",\"checksum\":\"crc32:"), "{}", &text[text.len() - 60..]);
    let mut resume = options(&icl, dir.path(), 10);
    resume.read.max_frames = Some(100);
    resume.resume = true;
    let done = text.find("\"chunks_done\":[0,1").expect("chunks_done in the state");
    for (what, damaged) in [
        ("chunks_done", text.replacen("\"chunks_done\":[0,1", "\"chunks_done\":[0,3", 1)),
        ("a digit", {
            let mut b = text.clone().into_bytes();
            let i = (done + 200..b.len()).find(|&i| b[i].is_ascii_digit() && b[i] != b'7').unwrap();
            b[i] = b'7';
            String::from_utf8(b).unwrap()
        }),
    ] {
        std::fs::write(&path, &damaged).unwrap();
        let err = zing3d_pipeline::build(&resume, &mut |_| {}).unwrap_err().to_string();
        assert!(err.contains("checksum does not match") && err.contains("checkpoint.json"), "{what}: {err}");
        assert_eq!(std::fs::read_to_string(&path).unwrap(), damaged, "{what}: nothing written over it");
    }
    // A checkpoint of version 2 (before checksums) still resumes.
    let tail = text.rfind(",\"checksum\":").unwrap();
    let v2 = format!("{}}}", &text[..tail]).replacen("\"version\":3", "\"version\":2", 1);
    std::fs::write(&path, v2).unwrap();
    let s = zing3d_pipeline::build(&resume, &mut |_| {}).unwrap();
    assert_eq!(s.chunks_applied, 0);
    // One without its checksum at version 3 was cut or edited.
    std::fs::write(&path, format!("{}}}", &text[..tail])).unwrap();
    let err = zing3d_pipeline::build(&resume, &mut |_| {}).unwrap_err().to_string();
    assert!(err.contains("no checksum"), "{err}");
}

#[test]
fn failed_chunks_are_not_marked_done_and_are_retried_on_resume() {
    let dir = tempfile::tempdir().unwrap();
    let icl = data_dir().join("icl_livingroom1");
    let flaky = Flaky::failing_chunk(2);
    let mut o = options(&icl, dir.path(), 10);
    o.backend = Some(Arc::clone(&flaky) as Arc<dyn VlmBackend>);
    let first = zing3d_pipeline::build(&o, &mut |_| {}).unwrap();
    assert_eq!((first.chunks_applied, first.chunks_failed, first.chunks_done), (4, 1, 4));
    assert!(
        first.failures[0].starts_with("chunk 2:") && first.failures[0].contains("outage"),
        "{:?}",
        first.failures
    );
    // The model is back: a resume retries chunk 2 only.
    flaky.failing.store(false, Ordering::SeqCst);
    let calls_before = flaky.calls.load(Ordering::SeqCst);
    o.resume = true;
    let second = zing3d_pipeline::build(&o, &mut |_| {}).unwrap();
    assert_eq!((second.chunks_applied, second.chunks_failed, second.chunks_done), (1, 0, 5));
    assert_eq!(flaky.calls.load(Ordering::SeqCst) - calls_before, 1);
    let report: serde_json::Value = serde_json::from_str(&read(&second.report_path)).unwrap();
    assert_eq!(report["failed_chunks"], serde_json::json!([]));
    assert_eq!(report["chunks"].as_array().unwrap().len(), 5);
    // The graph holds what an uninterrupted run finds (5 objects, 1 room).
    assert_eq!((second.objects, second.rooms), (5, 1));
}

#[test]
fn a_strict_build_stops_at_a_corrupt_frame_and_keeps_the_chunks_before_it() {
    let data = tempfile::tempdir().unwrap();
    let icl = data.path().join("icl");
    copy_dir(&data_dir().join("icl_livingroom1"), &icl);
    // Frame 105 belongs to chunk 2 (frames 100..145 at stride 5).
    let depth = icl.join("depth/00105.png");
    let bytes = std::fs::read(&depth).unwrap();
    std::fs::write(&depth, &bytes[..bytes.len() / 2]).unwrap();
    let out = tempfile::tempdir().unwrap();
    let err = zing3d_pipeline::build(&options(&icl, out.path(), 10), &mut |_| {}).unwrap_err();
    assert!(matches!(err, PipelineError::Frame { chunk: 2, .. }), "{err}");
    let text = err.to_string();
    assert!(text.contains("00105.png") && text.contains("--lenient"), "{text}");
    // The chunks before it are applied, checkpointed and written out.
    let c = zing3d_pipeline::parse_checkpoint(&std::fs::read(out.path().join("checkpoint.json")).unwrap())
        .unwrap();
    assert_eq!(c.state.chunks_done.iter().copied().collect::<Vec<_>>(), [0, 1]);
    assert!(out.path().join("graph.json").is_file());
    // Resumed leniently: the frame is left out of its chunk, whose boxes are matched by frame name.
    let mut o = options(&icl, out.path(), 10);
    o.resume = true;
    o.read.lenient = true;
    let s = zing3d_pipeline::build(&o, &mut |_| {}).unwrap();
    assert_eq!((s.chunks_applied, s.chunks_failed, s.chunks_done), (3, 0, 5));
    let report: serde_json::Value = serde_json::from_str(&read(&s.report_path)).unwrap();
    let chunk2 = &report["chunks"][2];
    assert_eq!(chunk2["frames"].as_array().unwrap().len(), 9);
    let warnings = chunk2["warnings"].to_string();
    assert!(warnings.contains("frame skipped") && warnings.contains("matched by frame name"), "{warnings}");
    assert_eq!((s.objects, s.rooms), (5, 1));
}

fn copy_dir(from: &Path, to: &Path) {
    std::fs::create_dir_all(to).unwrap();
    for e in std::fs::read_dir(from).unwrap() {
        let e = e.unwrap();
        let target = to.join(e.file_name());
        if e.file_type().unwrap().is_dir() {
            copy_dir(&e.path(), &target);
        } else {
            std::fs::copy(e.path(), &target).unwrap();
        }
    }
}

#[test]
fn after_a_mapping_error_no_further_chunk_is_sent_to_the_vlm() {
    let dir = tempfile::tempdir().unwrap();
    let icl = data_dir().join("icl_livingroom1");
    let flaky = Flaky::failing_chunk(0);
    // Every frame: 22 chunks. The reference answers (recorded every 5th frame) answer the first 5, read
    // by position as knowingly accepted, chunk 0 fails at first, and the 17 without an answer fail:
    // 18 are left for a resume.
    let with_backend = |resume: bool| {
        let mut o = options(&icl, dir.path(), 10);
        o.read.stride = 1;
        o.vlm.settings.concurrency = 1;
        o.vlm.settings.limits.accept_foreign_frames = true;
        o.resume = resume;
        o.backend = Some(Arc::clone(&flaky) as Arc<dyn VlmBackend>);
        o
    };
    let first = zing3d_pipeline::build(&with_backend(false), &mut |_| {}).unwrap();
    assert_eq!((first.chunks, first.chunks_applied), (22, 4), "{first:?}");
    // The checkpoint's graph is left with no object id to hand out: the engine refuses the first object
    // of chunk 0, the first chunk the resume applies.
    let path = dir.path().join("checkpoint.json");
    let mut c: serde_json::Value = serde_json::from_str(&read(&path)).unwrap();
    c["graph"]["next_object_id"] = serde_json::json!(u32::MAX);
    // An edit on purpose: written as a version 2 checkpoint, which has no checksum to break.
    c["version"] = serde_json::json!(2);
    c.as_object_mut().unwrap().remove("checksum");
    std::fs::write(&path, c.to_string()).unwrap();
    flaky.failing.store(false, Ordering::SeqCst);
    let before = flaky.calls.load(Ordering::SeqCst);
    let err = zing3d_pipeline::build(&with_backend(true), &mut |_| {}).unwrap_err();
    assert!(matches!(err, PipelineError::Mapping(_)), "{err}");
    assert!(err.to_string().contains("ids"), "{err}");
    let sent = flaky.calls.load(Ordering::SeqCst) - before;
    // The chunk that failed and at most the ones already in flight, not the other 17.
    assert!(sent <= 3, "{sent} chunks were sent to the VLM after the engine failed");
}

#[test]
fn a_lenient_skip_while_indexing_leaves_a_gap_in_its_chunk_and_is_reported() {
    let data = tempfile::tempdir().unwrap();
    let icl = data.path().join("icl");
    copy_dir(&data_dir().join("icl_livingroom1"), &icl);
    // Frame 105's depth file is missing: the index pairs it by number and cannot use it. It belongs
    // to chunk 2 (frames 100..145 at stride 5); chunk 3 must still start at frame 150.
    std::fs::remove_file(icl.join("depth/00105.png")).unwrap();
    let out = tempfile::tempdir().unwrap();
    let mut o = options(&icl, out.path(), 10);
    o.read.lenient = true;
    let s = zing3d_pipeline::build(&o, &mut |_| {}).unwrap();
    assert_eq!((s.chunks, s.chunks_applied, s.chunks_failed), (5, 5, 0));
    let report: serde_json::Value = serde_json::from_str(&read(&s.report_path)).unwrap();
    let frames = |c: usize| -> Vec<String> {
        report["chunks"][c]["frames"].as_array().unwrap().iter().map(|f| f.as_str().unwrap().into()).collect()
    };
    let chunk2 = frames(2);
    assert_eq!(chunk2.len(), 9, "{chunk2:?}");
    assert!(!chunk2.contains(&"00105".to_string()) && chunk2[0] == "00100", "{chunk2:?}");
    assert_eq!(frames(2).last().map(String::as_str), Some("00145"));
    assert_eq!(frames(3).first().map(String::as_str), Some("00150"));
    // The skip is a warning of its chunk and of the run.
    let chunk_warnings = report["chunks"][2]["warnings"].to_string();
    assert!(chunk_warnings.contains("frame skipped") && chunk_warnings.contains("00105"), "{chunk_warnings}");
    let run_warnings: Vec<&str> =
        report["warnings"].as_array().unwrap().iter().map(|w| w.as_str().unwrap()).collect();
    assert_eq!(
        run_warnings.iter().filter(|w| w.contains("frame skipped") && w.contains("00105")).count(),
        1,
        "{run_warnings:?}"
    );
}
