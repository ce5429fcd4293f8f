//! zing3d's build pipeline: a dataset streamed chunk by chunk through a VLM into the 3D scene graph.
//!
//! # Concepts
//! [`build`] opens the dataset, splits its frames (after the read options) into chunks of
//! [`BuildOptions::chunk_size`], asks the VLM for each chunk's 2D scene graph (several calls in flight,
//! results applied in chunk order), applies each to the [`zing3d_mapping::Mapper`], and after every chunk
//! writes a checkpoint atomically (`checkpoint.json`: the graph and the engine state, written to a
//! temporary file, flushed and renamed). The checkpoint records its format version and every option that
//! shapes the result ([`RunIdentity`]); with [`BuildOptions::resume`] a run starts from it only when those
//! match (otherwise it refuses, naming what differs), skips the chunks it applied, retries the chunks
//! whose VLM call failed, and ends with the same graph as an uninterrupted run. A chunk whose VLM call
//! failed is recorded and skipped; nothing already built is lost. A frame that cannot be read stops the
//! run (after the chunks before it are applied and written) unless the dataset is read leniently, when
//! the frame is left out of its chunk with a warning. At the end, and when a run stops early, it writes
//! `graph.json` and `run_report.json` (per-chunk stage timings, VLM usage, warnings, prompt version).
//!
//! # Implementation
//! The VLM runner pulls chunk requests from an iterator that decodes the chunk's frames and parks them
//! (depth and all) in a map until the chunk's answer arrives, so each frame is decoded once.
#![deny(missing_docs)]

mod checkpoint;
mod chunking;
mod error;
mod map;
mod report;
mod select;

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::{Arc, Mutex};
use std::time::Instant;

use serde::{Deserialize, Serialize};
use zing3d_datasets::{DatasetFormat, Frame, ReadOptions, SelectedFrame};
use zing3d_graph::{SaveOptions, SceneGraph};
use zing3d_mapping::{Mapper, MappingConfig};
use zing3d_vlm::{ChunkOutcome, ChunkRequest, ResolvedVlmConfig, VlmBackend, VlmRunner};

pub use checkpoint::{
    CHECKPOINT_FILE, CHECKSUM_KEY, Checkpoint, FrameSelection, RunIdentity, parse_checkpoint,
    parse_checkpoint_at,
};
use checkpoint::{continue_from, load_checkpoint, save_checkpoint};
pub use chunking::{Chunking, NOMINAL_DEPTH_M, cut_chunks, view_overlap};
pub use error::{PipelineError, Result};
use map::write_map;
pub use map::{
    MAP_ROBOT_HEIGHT_M, MAP_STEP_M, MAP_YAML, map_of, map_path_beside, maps_of, read_map, read_map_beside,
    read_maps_beside,
};
pub use report::{
    CHECKPOINT_FORMAT, CHECKPOINT_VERSION, ChunkRecord, RUN_REPORT_FORMAT, RUN_REPORT_VERSION, RunReport,
};
pub use select::{DEFAULT_FRAMES_PER_CALL, FrameSelectConfig, FramesPerCall, select_frames};
use select::{chunk_request_of, frames_per_call_of};

/// Debugging hook for tests: abort the process (no cleanup, like a kill) after this many chunks.
pub const ABORT_AFTER_CHUNKS_ENV: &str = "ZING3D_ABORT_AFTER_CHUNKS";

/// What [`build`] does.
#[derive(Debug, Clone)]
pub struct BuildOptions {
    /// The dataset folder or manifest.
    pub dataset: PathBuf,
    /// Its layout, when detection should be bypassed.
    pub format: Option<DatasetFormat>,
    /// Which frames.
    pub read: ReadOptions,
    /// Frames per chunk (the paper uses 10); with [`Chunking::Motion`], the most.
    pub chunk_size: usize,
    /// Where chunks are cut: every `chunk_size` frames, or when the view has moved on.
    pub chunking: Chunking,
    /// How many of a chunk's frames the VLM is sent, chosen by coverage ([`select_frames`]); the
    /// others still serve the engine. `None`: [`DEFAULT_FRAMES_PER_CALL`], or every frame for a replay
    /// (its answers were recorded for whole chunks; a budget given explicitly reads them as a reduced
    /// request would be answered, boxes on frames not sent dropped).
    pub frames_per_call: Option<FramesPerCall>,
    /// How the frames sent are chosen.
    pub frame_select: FrameSelectConfig,
    /// Output folder.
    pub out_dir: PathBuf,
    /// Continue from `out_dir/checkpoint.json`.
    pub resume: bool,
    /// Continue the graph of an earlier build (its `graph.json`, or its output folder) with this
    /// dataset as the next visit of the same scene, in the same world frame
    /// ([`zing3d_mapping::Mapper::next_visit`]). With that build's `checkpoint.json` beside it, its
    /// engine state (structure model, rooms, evidence) goes on too; otherwise it is learned afresh.
    pub from: Option<PathBuf>,
    /// The engine's settings.
    pub mapping: MappingConfig,
    /// The VLM backend and its settings.
    pub vlm: ResolvedVlmConfig,
    /// A backend built by the caller (the simulated VLM of a synthetic dataset), used instead of the
    /// one `vlm` names; `vlm` still gives the run settings.
    pub backend: Option<Arc<dyn VlmBackend>>,
    /// Also write the viewer page `index.html` beside `graph.json`.
    pub write_viewer: bool,
    /// Set by the caller to stop early (Ctrl-C in Python): no further chunk is decoded or sent, the
    /// chunks in flight are applied, the outputs are written for the chunks done, and the summary says
    /// `cancelled`; a resume goes on from the checkpoint.
    pub cancel: Option<Arc<AtomicBool>>,
}

impl BuildOptions {
    /// Options for building `dataset` into `out_dir` with `vlm`: every frame, chunks of
    /// [`DEFAULT_CHUNK_SIZE`], the default engine, no resume, the backend `vlm` names, a viewer page.
    #[must_use]
    pub fn new(dataset: PathBuf, out_dir: PathBuf, vlm: ResolvedVlmConfig) -> Self {
        Self {
            dataset,
            format: None,
            read: ReadOptions::default(),
            chunk_size: DEFAULT_CHUNK_SIZE,
            chunking: Chunking::Fixed,
            frames_per_call: None,
            frame_select: FrameSelectConfig::default(),
            out_dir,
            resume: false,
            from: None,
            mapping: MappingConfig::default(),
            vlm,
            backend: None,
            write_viewer: true,
            cancel: None,
        }
    }
}

/// Frames per chunk, as in the paper.
pub const DEFAULT_CHUNK_SIZE: usize = 10;

/// Progress events for a progress bar.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Progress {
    /// The run has this many chunks, this many already done (resume).
    Start {
        /// Chunks in the run.
        total: usize,
        /// Chunks already in the checkpoint.
        done: usize,
    },
    /// One more chunk applied (or recorded as failed).
    Chunk {
        /// Chunk index.
        index: usize,
        /// Objects in the graph now.
        objects: usize,
        /// Whether its VLM call failed.
        failed: bool,
    },
}

/// The outcome of a build.
#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct BuildSummary {
    /// Chunks in the run.
    pub chunks: usize,
    /// Chunks applied in this invocation.
    pub chunks_applied: usize,
    /// Chunks whose VLM call failed (this invocation).
    pub chunks_failed: usize,
    /// Chunks applied in all, this invocation and the checkpoint it resumed.
    pub chunks_done: usize,
    /// Why each failed chunk failed (`chunk N: reason`), this invocation.
    pub failures: Vec<String>,
    /// Objects, rooms and relations in the final graph.
    pub objects: usize,
    /// Rooms in the final graph.
    pub rooms: usize,
    /// Relations in the final graph with a predicate not contradicted (what the exports hold).
    pub relations: usize,
    /// Relations whose every predicate the geometric check contradicted (kept in graph.json, left out
    /// of the exports).
    pub relations_contradicted: usize,
    /// Where the graph was written.
    pub graph_path: PathBuf,
    /// Where the run report was written.
    pub report_path: PathBuf,
    /// Where the viewer page was written, if it was.
    pub viewer_path: Option<PathBuf>,
    /// Where the traversability map (`map.yaml` beside `map.pgm`) was written, once a floor was seen.
    pub map_path: Option<PathBuf>,
    /// Why no map was written (also a warning of run_report.json).
    pub no_map: Option<String>,
    /// Wall time, seconds.
    pub wall_time_s: f64,
    /// The caller stopped the run early ([`BuildOptions::cancel`]); chunks not sent are not done.
    #[serde(default)]
    pub cancelled: bool,
}

/// A chunk's decoded frames, waiting for its VLM answer.
#[derive(Debug, Default)]
struct ParkedChunk {
    frames: Vec<Frame>,
    /// Positions (into `frames`) of the frames the VLM was sent.
    sent: Vec<usize>,
    /// Seconds the frames took to load and decode.
    load_s: f64,
    /// What loading them warned about.
    warnings: Vec<String>,
}

/// Writes `bytes` to `path` atomically and durably ([`zing3d_io::write_atomic`]).
///
/// # Errors
/// [`PipelineError::Io`] naming the file.
pub fn write_atomic(path: &Path, bytes: &[u8]) -> Result<()> {
    zing3d_io::write_atomic(path, bytes).map_err(|e| PipelineError::io("write", path, e))
}

/// The VLM request of chunk `chunk_index`: its frames' names and colour images.
pub fn chunk_request(chunk_index: usize, frames: &[Frame]) -> ChunkRequest {
    chunk_request_of(chunk_index, frames, &(0..frames.len()).collect::<Vec<_>>())
}

/// The VLM request of chunk `chunk_index` carrying only the frames at positions `sent` (from
/// [`select_frames`]); spread the answer onto every frame with `ChunkGraph::spread_onto`.
pub fn chunk_request_sent(chunk_index: usize, frames: &[Frame], sent: &[usize]) -> ChunkRequest {
    chunk_request_of(chunk_index, frames, sent)
}

/// Runs a build. `progress` is called from this thread.
///
/// # Errors
/// Bad options, a dataset that does not open, a checkpoint that does not match the options
/// ([`PipelineError::ResumeMismatch`]), a frame that cannot be read when reading strictly
/// ([`PipelineError::Frame`]), an engine error, or a file that cannot be written. Chunks applied before
/// the error are in the checkpoint and, when the run got that far, in `graph.json`.
pub fn build(options: &BuildOptions, progress: &mut dyn FnMut(Progress)) -> Result<BuildSummary> {
    let started = Instant::now();
    if options.chunk_size == 0 {
        return Err(PipelineError::Options("chunk size must be at least 1".into()));
    }
    let dataset = match options.format {
        Some(f) => zing3d_datasets::open_as(&options.dataset, f, &options.read)?,
        None => zing3d_datasets::open(&options.dataset, &options.read)?,
    };
    std::fs::create_dir_all(&options.out_dir)
        .map_err(|e| PipelineError::io("create", &options.out_dir, e))?;
    let runner = match &options.backend {
        Some(backend) => VlmRunner::with_backend(Arc::clone(backend), &options.vlm)?,
        None => VlmRunner::from_config(&options.vlm)?,
    };
    // Run-wide warnings: on stderr now, first among run_report.json's.
    let mut run_warnings: Vec<String> =
        independent_views_warning(dataset.format(), dataset.entries()).into_iter().collect();
    if options.mapping.grounding == zing3d_mapping::GroundingKind::Mask
        && !runner.options().masks
        && !runner.backend().wants_masks()
    {
        run_warnings.push(
            "grounding `mask` without masks: answers' masks are not decoded (`masks = false` in the VLM \
             settings), so every view is grounded on its box"
                .into(),
        );
    }
    for w in &run_warnings {
        tracing::warn!("{w}");
    }
    let run = RunIdentity::new(options, &dataset, &runner)?;
    let checkpoint_path = options.out_dir.join(CHECKPOINT_FILE);
    let (mut mapper, mut records) = if options.resume && checkpoint_path.is_file() {
        let c = load_checkpoint(&checkpoint_path)?;
        let differences = run.differences(&c.run);
        if !differences.is_empty() {
            return Err(PipelineError::ResumeMismatch { path: checkpoint_path, differences });
        }
        tracing::info!(
            "resuming from {} ({} chunks done)",
            checkpoint_path.display(),
            c.state.chunks_done.range(c.state.chunk_offset..).count()
        );
        (Mapper::resume(c.graph, c.state, options.mapping.clone())?, c.chunks)
    } else {
        if options.resume {
            tracing::warn!("--resume: no checkpoint in {}, starting afresh", options.out_dir.display());
        }
        match &options.from {
            Some(from) => (continue_from(from, &options.mapping, &dataset)?, Vec::new()),
            None => {
                let config = options.mapping.graph_config(dataset.world_up());
                (Mapper::new(SceneGraph::new(config)?, options.mapping.clone())?, Vec::new())
            }
        }
    };
    // Chunks cut from the selection, so that a frame skipped while indexing leaves a gap in its
    // chunk rather than moving every later frame into the chunk before.
    let chunks: Vec<Vec<SelectedFrame<'_>>> = cut_chunks(
        &dataset.selection(),
        dataset.entries(),
        dataset.intrinsics(),
        options.chunk_size,
        options.chunking,
    );
    // Chunks not applied yet, failed ones of an earlier invocation included: they are tried again.
    let todo: Vec<usize> = (0..chunks.len()).filter(|c| !mapper.is_done(*c)).collect();
    progress(Progress::Start { total: chunks.len(), done: chunks.len() - todo.len() });

    let parked: Arc<Mutex<BTreeMap<usize, ParkedChunk>>> = Arc::new(Mutex::new(BTreeMap::new()));
    // Set when the run must stop: no further chunk is decoded or sent to the VLM.
    let stop = Arc::new(AtomicBool::new(false));
    let frame_error: Arc<Mutex<Option<PipelineError>>> = Arc::new(Mutex::new(None));
    let requests = {
        let parked = Arc::clone(&parked);
        let stop = Arc::clone(&stop);
        let frame_error = Arc::clone(&frame_error);
        let dataset = &dataset;
        let chunks = &chunks;
        let cancel = options.cancel.clone();
        let (frames_per_call, frame_select) = (frames_per_call_of(options, &runner), options.frame_select);
        todo.clone().into_iter().map_while(move |ci| {
            if stop.load(Ordering::SeqCst) || cancel.as_ref().is_some_and(|c| c.load(Ordering::SeqCst)) {
                return None;
            }
            let t = Instant::now();
            let mut frames = Vec::with_capacity(chunks[ci].len());
            let mut warnings = Vec::new();
            for &slot in &chunks[ci] {
                let i = match slot {
                    SelectedFrame::Indexed(i) => i,
                    SelectedFrame::Skipped(skipped) => {
                        warnings.push(format!("chunk {ci}: frame skipped: {skipped}"));
                        continue;
                    }
                };
                match dataset.load(i) {
                    Ok(f) => frames.push(f),
                    Err(e) if dataset.is_lenient() => {
                        warnings.push(format!("chunk {ci}: frame skipped: {e}"))
                    }
                    Err(e) => {
                        stop.store(true, Ordering::SeqCst);
                        if let Ok(mut slot) = frame_error.lock() {
                            *slot = Some(PipelineError::Frame { chunk: ci, source: e });
                        }
                        return None;
                    }
                }
            }
            // A replay's answers were recorded for whole chunks: it is sent every frame unless a
            // budget was asked for (which then reads the recording as a reduced request would be answered).
            let sent = select_frames(&frames, frames_per_call, &frame_select);
            let request = chunk_request_of(ci, &frames, &sent);
            if let Ok(mut map) = parked.lock() {
                map.insert(ci, ParkedChunk { frames, sent, load_s: t.elapsed().as_secs_f64(), warnings });
            }
            Some(request)
        })
    };
    let abort_after: Option<usize> = std::env::var(ABORT_AFTER_CHUNKS_ENV).ok().and_then(|v| v.parse().ok());
    let mut first_error: Option<PipelineError> = None;
    let (mut applied, mut failed) = (0usize, 0usize);
    let mut failures = Vec::new();
    let vlm_report = runner.run(requests, |outcome: &ChunkOutcome| {
        if first_error.is_some() {
            return;
        }
        let ci = outcome.chunk_index;
        let ParkedChunk { frames, sent, load_s, warnings } =
            parked.lock().ok().and_then(|mut m| m.remove(&ci)).unwrap_or_default();
        let partial = sent.len() < frames.len();
        // An answer for some of the frames is spread onto all of them: the others serve the engine.
        let spread = outcome.result.as_ref().ok().filter(|_| partial).map(|g| {
            let names: Vec<String> = frames.iter().map(|f| f.name.clone()).collect();
            g.spread_onto(&sent, &names)
        });
        let answer = match &spread {
            Some(g) => Ok(g),
            None => outcome.result.as_ref().map_err(|f| f.reason.clone()),
        };
        let record = match apply_chunk(&mut mapper, ci, &frames, answer, &outcome.calls, load_s, warnings) {
            Ok(record) => record,
            Err(e) => {
                first_error = Some(e);
                stop.store(true, Ordering::SeqCst);
                // Frames decoded for chunks that will not be applied are freed now.
                if let Ok(mut map) = parked.lock() {
                    map.clear();
                }
                return;
            }
        };
        applied += usize::from(record.mapping.is_some());
        if let Some(reason) = &record.failed {
            // Not marked done: a resumed run tries the chunk again.
            failed += 1;
            failures.push(format!("chunk {ci}: {reason}"));
        }
        let chunk_failed = record.failed.is_some();
        for w in &record.warnings {
            tracing::warn!("{w}");
        }
        let mut record = record;
        if partial {
            record.frames_sent =
                Some(sent.iter().filter_map(|&i| frames.get(i)).map(|f| f.name.clone()).collect());
        }
        records.retain(|r| r.chunk_index != ci);
        records.push(record);
        if let Err(e) = save_checkpoint(&checkpoint_path, &run, &mapper, &records) {
            first_error = Some(e);
            stop.store(true, Ordering::SeqCst);
            return;
        }
        progress(Progress::Chunk { index: ci, objects: mapper.graph().num_objects(), failed: chunk_failed });
        if abort_after.is_some_and(|n| applied + failed >= n) {
            std::process::abort();
        }
    });
    drop(parked);
    if let Some(e) = first_error {
        return Err(e);
    }
    records.sort_by_key(|r| r.chunk_index);
    // The sequence is mapped: the visit ends (a cancelled run's goes on when it is resumed).
    let mut ended = Vec::new();
    if !options.cancel.as_ref().is_some_and(|c| c.load(Ordering::SeqCst)) {
        mapper.end_visit(&mut ended);
        for w in &ended {
            tracing::warn!("{w}");
        }
    }
    let warnings = (run_warnings, ended);
    let outputs = write_outputs(options, &dataset, &mut mapper, &records, vlm_report, warnings, started)?;
    if let Some(e) = frame_error.lock().ok().and_then(|mut slot| slot.take()) {
        return Err(e);
    }
    let g = mapper.graph();
    Ok(BuildSummary {
        chunks: chunks.len(),
        chunks_applied: applied,
        chunks_failed: failed,
        chunks_done: mapper.chunks_done_this_visit(),
        failures,
        objects: g.num_objects(),
        rooms: g.num_rooms(),
        relations: g.num_live_relations(),
        relations_contradicted: g.num_relations() - g.num_live_relations(),
        graph_path: outputs.graph,
        report_path: outputs.report,
        viewer_path: outputs.viewer,
        map_path: outputs.map,
        no_map: outputs.no_map,
        wall_time_s: started.elapsed().as_secs_f64(),
        cancelled: options.cancel.as_ref().is_some_and(|c| c.load(Ordering::SeqCst)),
    })
}

/// Applies one chunk to the engine and records it as the run report does, for `build` and `zing3d
/// serve` alike: its frames, load time (`load_s`), VLM time and calls, the engine's report or why the
/// chunk failed (`answer` is the parsed answer, or why there is none; an answer the frames do not
/// match fails too), and its warnings (`warnings` from reading the frames, then the answer's, then
/// the engine's).
///
/// # Errors
/// The engine's error; the graph may then hold part of the chunk, and the run must stop.
pub fn apply_chunk(
    mapper: &mut Mapper,
    chunk_index: usize,
    frames: &[Frame],
    answer: std::result::Result<&zing3d_vlm::ChunkGraph, String>,
    calls: &[zing3d_vlm::CallRecord],
    load_s: f64,
    mut warnings: Vec<String>,
) -> Result<ChunkRecord> {
    let mut record = ChunkRecord {
        chunk_index,
        frames: frames.iter().map(|f| f.name.clone()).collect(),
        load_s,
        vlm_s: calls.iter().map(|c| c.latency_ms).sum::<f64>() / 1000.0,
        vlm_calls: calls.len(),
        frames_sent: None,
        failed: None,
        mapping: None,
        warnings: Vec::new(),
    };
    match answer {
        Ok(graph) => match apply_chunk_answer(mapper, graph, frames)? {
            Ok((report, w)) => {
                warnings.extend(w);
                record.mapping = Some(report);
            }
            Err(reason) => record.failed = Some(reason),
        },
        Err(reason) => record.failed = Some(reason),
    }
    record.warnings = warnings;
    Ok(record)
}

/// A chunk's parsed answer applied to the engine: the engine's report and the chunk's warnings (the
/// answer's, then the engine's), or, as `Ok(Err(reason))`, why the answer cannot be applied (no frame
/// was read, or it covers other frames than were read).
fn apply_chunk_answer(
    mapper: &mut Mapper,
    graph: &zing3d_vlm::ChunkGraph,
    frames: &[Frame],
) -> Result<std::result::Result<(zing3d_mapping::ChunkReport, Vec<String>), String>> {
    if frames.is_empty() {
        return Ok(Err("no frame of the chunk could be read".into()));
    }
    if graph.frames.len() != frames.len() {
        return Ok(Err(format!(
            "the answer covers {} frames but {} were loaded",
            graph.frames.len(),
            frames.len()
        )));
    }
    let report = mapper.process_chunk(graph, frames)?;
    let mut warnings = graph.warnings.clone();
    warnings.extend(report.warnings.iter().cloned());
    Ok(Ok((report, warnings)))
}

/// The files a build writes at its end.
struct Outputs {
    graph: PathBuf,
    report: PathBuf,
    viewer: Option<PathBuf>,
    map: Option<PathBuf>,
    no_map: Option<String>,
}

fn write_outputs(
    options: &BuildOptions,
    dataset: &zing3d_datasets::Dataset,
    mapper: &mut Mapper,
    records: &[ChunkRecord],
    vlm_report: zing3d_vlm::RunReport,
    (run_warnings, end_warnings): (Vec<String>, Vec<String>),
    started: Instant,
) -> Result<Outputs> {
    let (map, no_map) = match write_map(mapper, &options.out_dir)? {
        Ok(path) => (Some(path), None),
        Err(why) => (None, Some(why)),
    };
    let graph = options.out_dir.join("graph.json");
    let graph_text = mapper.graph().to_json_string(&SaveOptions { include_clouds: true, pretty: true })?;
    write_atomic(&graph, graph_text.as_bytes())?;
    let viewer = if options.write_viewer {
        let path = options.out_dir.join("index.html");
        let html =
            zing3d_viewer::viewer_html_from_graph(mapper.graph(), &zing3d_viewer::ViewerOptions::default())?;
        write_atomic(&path, html.as_bytes())?;
        Some(path)
    } else {
        None
    };
    let mut report = RunReport::new(options, dataset, records, vlm_report, started.elapsed().as_secs_f64());
    // Run-wide warnings first: they qualify everything the chunks say.
    report.warnings.splice(0..0, run_warnings);
    // The end of the visit's, after the chunks'.
    report.warnings.extend(end_warnings);
    if let Some(why) = &no_map {
        report.warnings.push(format!("no map: {why}"));
    }
    let report_path = options.out_dir.join("run_report.json");
    let report_text = serde_json::to_string_pretty(&report)
        .map_err(|e| PipelineError::Checkpoint { path: report_path.clone(), message: e.to_string() })?;
    write_atomic(&report_path, report_text.as_bytes())?;
    Ok(Outputs { graph, report: report_path, viewer, map, no_map })
}

/// Consecutive cameras (of the frames read) farther apart than this are not one trajectory, metres: a
/// hand-held or robot camera moves at most about 1.5 m/s, so this is two seconds between frames read.
pub const MAX_TRAJECTORY_STEP_M: f64 = 3.0;

/// The warning a build records when its frames cannot be one trajectory, so that fusing them into one
/// graph is fusing unrelated scenes: the layout says its frames are independent views (habitat-sim
/// dumps, each possibly of its own scene), or consecutive cameras are more than
/// [`MAX_TRAJECTORY_STEP_M`] apart. `None` for a plausible trajectory (and for one frame).
pub fn independent_views_warning(
    format: DatasetFormat,
    entries: &[zing3d_datasets::FrameEntry],
) -> Option<String> {
    if entries.len() < 2 {
        return None;
    }
    let mut jumps = 0usize;
    let mut largest: Option<(f64, &str, &str)> = None;
    for w in entries.windows(2) {
        let (Ok(a), Ok(b)) = (&w[0].pose, &w[1].pose) else { continue };
        let step_m = (b.translation.vector - a.translation.vector).norm();
        if step_m > MAX_TRAJECTORY_STEP_M {
            jumps += 1;
            if largest.is_none_or(|(m, _, _)| step_m > m) {
                largest = Some((step_m, &w[0].name, &w[1].name));
            }
        }
    }
    let jumped = largest.map(|(m, a, b)| {
        format!(
            "{jumps} of {} steps between consecutive frames are more than {MAX_TRAJECTORY_STEP_M} m (the \
             largest {m:.1} m, {a} to {b})",
            entries.len() - 1
        )
    });
    let why = match (format, jumped) {
        (DatasetFormat::Habitat, Some(j)) => {
            format!("{format} dumps are independent single views, each possibly of its own scene; {j}")
        }
        (DatasetFormat::Habitat, None) => {
            format!("{format} dumps are independent single views, each possibly of its own scene")
        }
        (_, Some(j)) => j,
        (_, None) => return None,
    };
    Some(format!(
        "the {} frames are not one trajectory ({why}): they are fused into one graph as if they showed one \
         scene",
        entries.len()
    ))
}

#[cfg(test)]
mod tests {
    use super::*;
    use zing3d_datasets::FrameEntry;
    use zing3d_geometry::nalgebra::Isometry3;

    fn entries(positions: &[[f64; 3]]) -> Vec<FrameEntry> {
        positions
            .iter()
            .enumerate()
            .map(|(i, p)| FrameEntry {
                name: format!("{i:05}"),
                source_index: i,
                timestamp_s: None,
                color_path: PathBuf::from(format!("{i}.jpg")),
                depth_path: PathBuf::from(format!("{i}.png")),
                instance_path: None,
                pose: Ok(Isometry3::translation(p[0], p[1], p[2])),
            })
            .collect()
    }

    #[test]
    fn unrelated_single_views_are_not_fused_without_a_warning() {
        // Hardening issue, item 10: four habitat-sim views of four scenes fused into one graph
        // with no word of it.
        let views = entries(&[[0.7, 1.6, -2.9], [-1.4, 5.8, 12.0], [3.9, 1.7, 10.0], [3.2, 1.7, -0.2]]);
        let w = independent_views_warning(DatasetFormat::Habitat, &views).expect("a warning");
        assert!(w.contains("not one trajectory") && w.contains("fused into one graph as if"), "{w}");
        assert!(w.contains("independent single views") && w.contains("3 of 3 steps"), "{w}");
        // The layout alone says so, however close the views.
        let close = entries(&[[0.0, 1.5, 0.0], [0.1, 1.5, 0.0]]);
        assert!(independent_views_warning(DatasetFormat::Habitat, &close).is_some());
        // Any layout: a camera that jumps farther than a trajectory can between frames.
        let jumpy = entries(&[[0.0, 0.0, 0.0], [0.2, 0.0, 0.0], [9.0, 0.0, 0.0], [9.1, 0.0, 0.0]]);
        let w = independent_views_warning(DatasetFormat::SevenScenes, &jumpy).expect("a warning");
        assert!(w.contains("1 of 3 steps") && w.contains("8.8 m, 00001 to 00002"), "{w}");
        // A trajectory, and a single frame, say nothing.
        let walk: Vec<[f64; 3]> = (0..50).map(|i| [0.05 * f64::from(i), 0.0, 0.0]).collect();
        assert_eq!(independent_views_warning(DatasetFormat::SevenScenes, &entries(&walk)), None);
        assert_eq!(independent_views_warning(DatasetFormat::Habitat, &entries(&[[0.0; 3]])), None);
    }
}
