//! zing3d's build pipeline: a dataset streamed chunk by chunk through a VLM into the 3D scene graph.
//!
//! # Concepts
//! [`build`] opens the dataset, splits its frames (after the read options) into chunks of
//! [`BuildOptions::chunk_size`], asks the VLM for each chunk's 2D scene graph (several calls in flight,
//! results applied in chunk order), applies each to the [`zing3d_mapping::Mapper`], and after every chunk
//! writes a checkpoint atomically (`checkpoint.json`: the graph and the engine state, written to a
//! temporary file and renamed). With [`BuildOptions::resume`] a run starts from the checkpoint, skips the
//! chunks it holds and ends with the same graph as an uninterrupted run. A chunk whose VLM call failed is
//! recorded and skipped; nothing already built is lost. At the end it writes `graph.json` and
//! `run_report.json` (per-chunk stage timings, VLM usage, warnings, prompt version).
//!
//! # Implementation
//! The VLM runner pulls chunk requests from an iterator that decodes the chunk's frames and parks them
//! (depth and all) in a map until the chunk's answer arrives, so each frame is decoded once.
#![deny(missing_docs)]

mod error;
mod report;

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};
use std::sync::{Arc, Mutex};
use std::time::Instant;

use serde::{Deserialize, Serialize};
use zing3d_datasets::{DatasetFormat, Frame, ReadOptions};
use zing3d_graph::{GraphConfig, SaveOptions, SceneGraph};
use zing3d_mapping::{Mapper, MapperState, MappingConfig};
use zing3d_vlm::{ChunkFrame, ChunkOutcome, ChunkRequest, ResolvedVlmConfig, VlmBackend, VlmRunner};

pub use error::{PipelineError, Result};
pub use report::{CHECKPOINT_FORMAT, ChunkRecord, RUN_REPORT_FORMAT, RUN_REPORT_VERSION, RunReport};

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
    /// Frames per chunk (the paper uses 10).
    pub chunk_size: usize,
    /// Output folder.
    pub out_dir: PathBuf,
    /// Continue from `out_dir/checkpoint.json`.
    pub resume: bool,
    /// The engine's settings.
    pub mapping: MappingConfig,
    /// The VLM backend and its settings.
    pub vlm: ResolvedVlmConfig,
    /// A backend built by the caller (the simulated VLM of a synthetic dataset), used instead of the
    /// one `vlm` names; `vlm` still gives the run settings.
    pub backend: Option<Arc<dyn VlmBackend>>,
    /// Also write the viewer page `index.html` beside `graph.json`.
    pub write_viewer: bool,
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
            out_dir,
            resume: false,
            mapping: MappingConfig::default(),
            vlm,
            backend: None,
            write_viewer: true,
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
    /// Objects, rooms and relations in the final graph.
    pub objects: usize,
    /// Rooms in the final graph.
    pub rooms: usize,
    /// Relations in the final graph.
    pub relations: usize,
    /// Where the graph was written.
    pub graph_path: PathBuf,
    /// Where the run report was written.
    pub report_path: PathBuf,
    /// Where the viewer page was written, if it was.
    pub viewer_path: Option<PathBuf>,
    /// Where the traversability map (`map.yaml` beside `map.pgm`) was written, once a floor was seen.
    pub map_path: Option<PathBuf>,
    /// Wall time, seconds.
    pub wall_time_s: f64,
}

/// The checkpoint file: the graph and the engine state, one atomic write.
#[derive(Debug, Serialize, Deserialize)]
struct Checkpoint {
    format: String,
    state: MapperState,
    chunks: Vec<ChunkRecord>,
    graph: serde_json::Value,
}

/// A chunk's decoded frames, decode time (seconds) and load warnings, waiting for its VLM answer.
type ParkedChunk = (Vec<Frame>, f64, Vec<String>);

/// Writes `bytes` to `path` atomically (temporary file in the same folder, then rename).
pub fn write_atomic(path: &Path, bytes: &[u8]) -> Result<()> {
    let tmp = path.with_extension("tmp");
    std::fs::write(&tmp, bytes).map_err(|e| PipelineError::io("write", &tmp, e))?;
    std::fs::rename(&tmp, path).map_err(|e| PipelineError::io("rename", &tmp, e))?;
    Ok(())
}

fn load_checkpoint(path: &Path) -> Result<(SceneGraph, MapperState, Vec<ChunkRecord>)> {
    let text = std::fs::read_to_string(path).map_err(|e| PipelineError::io("read", path, e))?;
    let c: Checkpoint = serde_json::from_str(&text)
        .map_err(|e| PipelineError::Checkpoint { path: path.to_path_buf(), message: e.to_string() })?;
    if c.format != CHECKPOINT_FORMAT {
        return Err(PipelineError::Checkpoint {
            path: path.to_path_buf(),
            message: format!("format {:?}, expected {CHECKPOINT_FORMAT:?}", c.format),
        });
    }
    let graph = SceneGraph::from_json_str(&c.graph.to_string())?;
    Ok((graph, c.state, c.chunks))
}

fn save_checkpoint(path: &Path, mapper: &Mapper, chunks: &[ChunkRecord]) -> Result<()> {
    let graph_text = mapper.graph().to_json_string(&SaveOptions { include_clouds: true, pretty: false })?;
    let graph: serde_json::Value = serde_json::from_str(&graph_text)
        .map_err(|e| PipelineError::Checkpoint { path: path.to_path_buf(), message: e.to_string() })?;
    let c = Checkpoint {
        format: CHECKPOINT_FORMAT.into(),
        state: mapper.state().clone(),
        chunks: chunks.to_vec(),
        graph,
    };
    let bytes = serde_json::to_vec(&c)
        .map_err(|e| PipelineError::Checkpoint { path: path.to_path_buf(), message: e.to_string() })?;
    write_atomic(path, &bytes)
}

/// Runs a build. `progress` is called from this thread.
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
    let checkpoint_path = options.out_dir.join("checkpoint.json");
    let (mut mapper, mut records) = if options.resume && checkpoint_path.is_file() {
        let (graph, state, records) = load_checkpoint(&checkpoint_path)?;
        tracing::info!(
            "resuming from {} ({} chunks done)",
            checkpoint_path.display(),
            state.chunks_done.len()
        );
        (Mapper::resume(graph, state, options.mapping.clone())?, records)
    } else {
        if options.resume {
            tracing::warn!("--resume: no checkpoint in {}, starting afresh", options.out_dir.display());
        }
        let config = GraphConfig { world_up: dataset.world_up(), ..GraphConfig::default() };
        (Mapper::new(SceneGraph::new(config)?, options.mapping.clone())?, Vec::new())
    };
    let chunks: Vec<Vec<usize>> =
        (0..dataset.len()).collect::<Vec<_>>().chunks(options.chunk_size).map(<[usize]>::to_vec).collect();
    let todo: Vec<usize> = (0..chunks.len()).filter(|c| !mapper.is_done(*c)).collect();
    progress(Progress::Start { total: chunks.len(), done: chunks.len() - todo.len() });

    let runner = match &options.backend {
        Some(backend) => VlmRunner::with_backend(Arc::clone(backend), &options.vlm)?,
        None => VlmRunner::from_config(&options.vlm)?,
    };
    let parked: Arc<Mutex<BTreeMap<usize, ParkedChunk>>> = Arc::new(Mutex::new(BTreeMap::new()));
    let requests = {
        let parked = Arc::clone(&parked);
        let dataset = &dataset;
        let chunks = &chunks;
        todo.clone().into_iter().map(move |ci| {
            let t = Instant::now();
            let mut frames = Vec::with_capacity(chunks[ci].len());
            let mut warnings = Vec::new();
            for &i in &chunks[ci] {
                match dataset.load(i) {
                    Ok(f) => frames.push(f),
                    Err(e) => warnings.push(format!("chunk {ci}: frame skipped: {e}")),
                }
            }
            let request = ChunkRequest {
                chunk_index: ci,
                frames: frames
                    .iter()
                    .map(|f| ChunkFrame { name: f.name.clone(), image: Arc::new(f.color.clone()) })
                    .collect(),
            };
            if let Ok(mut map) = parked.lock() {
                map.insert(ci, (frames, t.elapsed().as_secs_f64(), warnings));
            }
            request
        })
    };
    let abort_after: Option<usize> = std::env::var(ABORT_AFTER_CHUNKS_ENV).ok().and_then(|v| v.parse().ok());
    let mut first_error: Option<PipelineError> = None;
    let (mut applied, mut failed) = (0usize, 0usize);
    let vlm_report = runner.run(requests, |outcome: &ChunkOutcome| {
        if first_error.is_some() {
            return;
        }
        let ci = outcome.chunk_index;
        let (frames, load_s, mut warnings) = parked
            .lock()
            .ok()
            .and_then(|mut m| m.remove(&ci))
            .unwrap_or_else(|| (Vec::new(), 0.0, Vec::new()));
        let vlm_s = outcome.calls.iter().map(|c| c.latency_ms).sum::<f64>() / 1000.0;
        let mut record = ChunkRecord {
            chunk_index: ci,
            frames: frames.iter().map(|f| f.name.clone()).collect(),
            load_s,
            vlm_s,
            vlm_calls: outcome.calls.len(),
            failed: None,
            mapping: None,
            warnings: Vec::new(),
        };
        match &outcome.result {
            Ok(graph) if graph.frames.len() == frames.len() => match mapper.process_chunk(graph, &frames) {
                Ok(r) => {
                    warnings.extend(graph.warnings.iter().cloned());
                    warnings.extend(r.warnings.iter().cloned());
                    record.mapping = Some(r);
                    applied += 1;
                }
                Err(e) => {
                    first_error = Some(e.into());
                    return;
                }
            },
            Ok(graph) => {
                record.failed = Some(format!(
                    "the answer covers {} frames but {} were loaded",
                    graph.frames.len(),
                    frames.len()
                ));
                mapper.skip_chunk(ci);
                failed += 1;
            }
            Err(f) => {
                record.failed = Some(f.reason.clone());
                mapper.skip_chunk(ci);
                failed += 1;
            }
        }
        let chunk_failed = record.failed.is_some();
        for w in &warnings {
            tracing::warn!("{w}");
        }
        record.warnings = warnings;
        records.push(record);
        if let Err(e) = save_checkpoint(&checkpoint_path, &mapper, &records) {
            first_error = Some(e);
            return;
        }
        progress(Progress::Chunk { index: ci, objects: mapper.graph().num_objects(), failed: chunk_failed });
        if abort_after.is_some_and(|n| applied + failed >= n) {
            std::process::abort();
        }
    });
    if let Some(e) = first_error {
        return Err(e);
    }
    records.sort_by_key(|r| r.chunk_index);
    let map_path = write_map(&mapper, &options.out_dir)?;
    if map_path.is_some() {
        mapper.graph_mut().building_mut().map = Some(MAP_YAML.into());
    }
    let graph_path = options.out_dir.join("graph.json");
    let graph_text = mapper.graph().to_json_string(&SaveOptions { include_clouds: true, pretty: true })?;
    write_atomic(&graph_path, graph_text.as_bytes())?;
    let viewer_path = if options.write_viewer {
        let path = options.out_dir.join("index.html");
        let html =
            zing3d_viewer::viewer_html_from_graph(mapper.graph(), &zing3d_viewer::ViewerOptions::default())?;
        write_atomic(&path, html.as_bytes())?;
        Some(path)
    } else {
        None
    };
    let report = RunReport::new(options, &dataset, &records, vlm_report, started.elapsed().as_secs_f64());
    let report_path = options.out_dir.join("run_report.json");
    let report_text = serde_json::to_string_pretty(&report)
        .map_err(|e| PipelineError::Checkpoint { path: report_path.clone(), message: e.to_string() })?;
    write_atomic(&report_path, report_text.as_bytes())?;
    let g = mapper.graph();
    Ok(BuildSummary {
        chunks: chunks.len(),
        chunks_applied: applied,
        chunks_failed: failed,
        objects: g.num_objects(),
        rooms: g.num_rooms(),
        relations: g.num_relations(),
        graph_path,
        report_path,
        viewer_path,
        map_path,
        wall_time_s: started.elapsed().as_secs_f64(),
    })
}

/// The traversability map's YAML file, beside graph.json (its image is `map.pgm`).
pub const MAP_YAML: &str = "map.yaml";

/// A step the robot drives over (a threshold, a rug's edge), metres above the floor.
pub const MAP_STEP_M: f64 = 0.1;
/// What is at most this high above the floor blocks the robot, metres: a mobile base with a sensor
/// mast; a table top at 0.75 m blocks it, a lamp's shade at 1.6 m does not.
pub const MAP_ROBOT_HEIGHT_M: f64 = 1.2;

/// Writes `map.pgm` + `map.yaml` (ROS `map_server`) from the engine's structure model; `None` when no
/// floor was seen.
fn write_map(mapper: &Mapper, out_dir: &Path) -> Result<Option<PathBuf>> {
    let Some(t) = mapper.structure().traversability(MAP_STEP_M, MAP_ROBOT_HEIGHT_M) else {
        return Ok(None);
    };
    let Ok(map) = zing3d_query::OccupancyMap::from_traversability(&t, mapper.graph().config().world_up)
    else {
        return Ok(None);
    };
    let mut pgm = Vec::new();
    map.write_pgm(&mut pgm)
        .map_err(|e| PipelineError::Checkpoint { path: out_dir.join("map.pgm"), message: e.to_string() })?;
    write_atomic(&out_dir.join("map.pgm"), &pgm)?;
    let yaml_path = out_dir.join(MAP_YAML);
    write_atomic(&yaml_path, map.yaml("map.pgm").as_bytes())?;
    Ok(Some(yaml_path))
}
