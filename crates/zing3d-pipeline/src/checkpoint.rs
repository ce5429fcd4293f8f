//! The checkpoint: what shaped a run ([`RunIdentity`]), the graph and the engine state, written
//! atomically after every chunk with a checksum, read back to resume a run or to continue its graph
//! with the next visit (`--from`).

use std::path::{Path, PathBuf};

use serde::{Deserialize, Serialize};
use zing3d_graph::{SaveOptions, SceneGraph};
use zing3d_mapping::{Mapper, MapperState, MappingConfig};
use zing3d_vlm::VlmRunner;

use crate::error::{PipelineError, Result};
use crate::report::{CHECKPOINT_FORMAT, CHECKPOINT_VERSION, ChunkRecord};
use crate::select::frames_per_call_of;
use crate::{BuildOptions, write_atomic};

/// Everything that shapes a build's result. A checkpoint records it; a resume must match it exactly, or
/// the resumed graph would mix two runs (chunks cut differently, frames of another stride, another model).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct RunIdentity {
    /// The zing3d version that wrote the checkpoint.
    pub zing3d_version: String,
    /// The dataset's layout.
    pub dataset_format: String,
    /// Frames read, after the read options.
    pub frames: usize,
    /// Name of the first frame read.
    pub first_frame: String,
    /// Name of the last frame read.
    pub last_frame: String,
    /// Which frames. Lenient reading and the image limits are left out: they only decide whether an
    /// unreadable frame stops the run, and a run stopped at one may resume leniently.
    pub frames_selected: FrameSelection,
    /// Frames per chunk.
    pub chunk_size: usize,
    /// Where chunks were cut (`fixed`, `motion:OVERLAP`); a checkpoint without it cut them fixed.
    #[serde(default = "fixed_chunking")]
    pub chunking: String,
    /// Frames of a chunk sent to the VLM (`all` or a budget); a checkpoint without it sent all.
    #[serde(default = "all_frames")]
    pub frames_per_call: String,
    /// Longest image side sent, pixels (0: as read); a checkpoint without it sent 1024.
    #[serde(default = "default_image_side")]
    pub max_image_side: u32,
    /// The chunk prompt's version.
    pub prompt_version: String,
    /// The VLM backend.
    pub vlm_backend: String,
    /// Its model.
    pub vlm_model: String,
    /// The bounds on an answer.
    pub answer_limits: zing3d_vlm::AnswerLimits,
    /// The engine's settings (`explain`, which only records, left out).
    pub mapping: serde_json::Value,
    /// The graph it continues (`--from`), as given; absent for a first visit.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub from: Option<String>,
}

/// The read options that choose frames.
#[derive(Debug, Clone, PartialEq, Eq, Serialize, Deserialize)]
pub struct FrameSelection {
    /// Every n-th frame.
    pub stride: usize,
    /// First frame.
    pub start: usize,
    /// Stop before this frame.
    pub end: Option<usize>,
    /// At most this many frames.
    pub max_frames: Option<usize>,
}

impl RunIdentity {
    pub(crate) fn new(
        options: &BuildOptions,
        dataset: &zing3d_datasets::Dataset,
        runner: &VlmRunner,
    ) -> Result<Self> {
        let mut mapping = serde_json::to_value(&options.mapping)
            .map_err(|e| PipelineError::Options(format!("engine settings: {e}")))?;
        if let Some(m) = mapping.as_object_mut() {
            m.remove("explain");
        }
        let name = |i: Option<usize>| {
            i.and_then(|i| dataset.entries().get(i)).map_or_else(String::new, |e| e.name.clone())
        };
        Ok(Self {
            zing3d_version: env!("CARGO_PKG_VERSION").into(),
            dataset_format: dataset.format().to_string(),
            frames: dataset.len(),
            first_frame: name(Some(0)),
            last_frame: name(dataset.len().checked_sub(1)),
            frames_selected: FrameSelection {
                stride: options.read.stride,
                start: options.read.start,
                end: options.read.end,
                max_frames: options.read.max_frames,
            },
            chunk_size: options.chunk_size,
            chunking: options.chunking.key(),
            frames_per_call: frames_per_call_of(options, runner).key(),
            max_image_side: runner.options().image.max_long_side_px,
            prompt_version: runner.options().chunk_prompt.version.into(),
            vlm_backend: runner.backend().name().into(),
            vlm_model: runner.backend().model().into(),
            answer_limits: runner.options().limits,
            mapping,
            from: options.from.as_ref().map(|p| p.display().to_string()),
        })
    }

    /// What differs from `other` (the checkpoint's), one `key: checkpoint X, now Y` line per difference.
    #[must_use]
    pub fn differences(&self, checkpoint: &Self) -> Vec<String> {
        let (now, then) = match (serde_json::to_value(self), serde_json::to_value(checkpoint)) {
            (Ok(a), Ok(b)) => (a, b),
            _ => return vec!["the run settings cannot be compared".into()],
        };
        let mut out = Vec::new();
        diff_values("", &then, &now, &mut out);
        out
    }
}

fn diff_values(path: &str, then: &serde_json::Value, now: &serde_json::Value, out: &mut Vec<String>) {
    use serde_json::Value;
    match (then, now) {
        (Value::Object(a), Value::Object(b)) => {
            let keys: std::collections::BTreeSet<&String> = a.keys().chain(b.keys()).collect();
            for k in keys {
                let sub = if path.is_empty() { k.clone() } else { format!("{path}.{k}") };
                diff_values(&sub, a.get(k).unwrap_or(&Value::Null), b.get(k).unwrap_or(&Value::Null), out);
            }
        }
        (a, b) if a != b => out.push(format!("{path}: {a} in the checkpoint, {b} now")),
        _ => {}
    }
}

/// The checkpoint file: what shaped the run, the graph and the engine state, one atomic write.
#[derive(Debug, Serialize, Deserialize)]
struct CheckpointFile {
    format: String,
    /// Absent in checkpoints written before versions were recorded: version 1.
    #[serde(default = "first_version")]
    version: u32,
    run: Option<RunIdentity>,
    state: MapperState,
    chunks: Vec<ChunkRecord>,
    graph: serde_json::Value,
}

fn fixed_chunking() -> String {
    "fixed".into()
}

fn all_frames() -> String {
    "all".into()
}

fn default_image_side() -> u32 {
    zing3d_vlm::ImageEncodeConfig::default().max_long_side_px
}

fn first_version() -> u32 {
    1
}

/// A checkpoint read back: what shaped the run, the graph, the engine state and the chunk records.
#[derive(Debug)]
pub struct Checkpoint {
    /// The options of the run that wrote it.
    pub run: RunIdentity,
    /// The graph after its last chunk.
    pub graph: SceneGraph,
    /// The engine's state.
    pub state: MapperState,
    /// One record per chunk handled (applied or failed).
    pub chunks: Vec<ChunkRecord>,
}

/// Reads a checkpoint's bytes (`path` names it in errors).
///
/// # Errors
/// [`PipelineError::Checkpoint`] when it is not a checkpoint of this format and version, or its graph
/// does not load.
pub fn parse_checkpoint_at(bytes: &[u8], path: &Path) -> Result<Checkpoint> {
    let bad = |message: String| PipelineError::Checkpoint { path: path.to_path_buf(), message };
    let checked = verify_checksum(bytes).map_err(bad)?;
    let c: CheckpointFile = serde_json::from_slice(bytes).map_err(|e| bad(e.to_string()))?;
    if c.format != CHECKPOINT_FORMAT {
        return Err(bad(format!("format {:?}, expected {CHECKPOINT_FORMAT:?}", c.format)));
    }
    let readable = c.version == CHECKPOINT_VERSION || c.version == UNCHECKED_CHECKPOINT_VERSION;
    if !readable {
        return Err(bad(format!(
            "format version {}, this zing3d reads versions {UNCHECKED_CHECKPOINT_VERSION} and {CHECKPOINT_VERSION}: it cannot be resumed; \
             run without --resume (or in another --out) to start afresh",
            c.version
        )));
    }
    if c.version == CHECKPOINT_VERSION && !checked {
        return Err(bad(format!(
            "it has no checksum ({CHECKSUM_KEY}), which version {CHECKPOINT_VERSION} ends with: it was cut or edited"
        )));
    }
    let run = c.run.ok_or_else(|| bad("no run settings recorded".into()))?;
    let graph =
        SceneGraph::from_json_str(&c.graph.to_string()).map_err(|e| bad(format!("its graph: {e}")))?;
    Ok(Checkpoint { run, graph, state: c.state, chunks: c.chunks })
}

/// The last key of a checkpoint: `"crc32:XXXXXXXX"`, the CRC-32 of the file's bytes before
/// `,"checksum":` with the closing `}` (the checkpoint without it). A flipped bit or a hand edit
/// anywhere shows.
pub const CHECKSUM_KEY: &str = "checksum";

/// The checkpoint version written before checksums, still resumed.
const UNCHECKED_CHECKPOINT_VERSION: u32 = 2;

fn checksum_of(body: &[u8]) -> String {
    format!("crc32:{:08x}", crc32fast::hash(body))
}

/// Appends the checksum of a serialized JSON object as its last key.
fn with_checksum(mut body: Vec<u8>) -> Vec<u8> {
    let sum = checksum_of(&body);
    if body.last() == Some(&b'}') {
        body.pop();
        body.extend_from_slice(format!(",\"{CHECKSUM_KEY}\":\"{sum}\"}}").as_bytes());
    }
    body
}

/// Whether the bytes end with a checksum (`Ok(false)`: none), and that it matches.
fn verify_checksum(bytes: &[u8]) -> std::result::Result<bool, String> {
    let marker = format!(",\"{CHECKSUM_KEY}\":\"");
    let tail_len = marker.len() + "crc32:".len() + 8 + 2;
    if bytes.len() < tail_len || !bytes.ends_with(b"\"}") {
        return Ok(false);
    }
    let at = bytes.len() - tail_len;
    if !bytes[at..].starts_with(marker.as_bytes()) {
        return Ok(false);
    }
    let stored = String::from_utf8_lossy(&bytes[at + marker.len()..bytes.len() - 2]).into_owned();
    let mut body = bytes[..at].to_vec();
    body.push(b'}');
    let computed = checksum_of(&body);
    if stored == computed {
        Ok(true)
    } else {
        Err(format!(
            "its checksum does not match its content ({stored} recorded, {computed} computed): the file was damaged or edited; \
             run without --resume (or in another --out) to start afresh"
        ))
    }
}

/// Reads a checkpoint's bytes, as [`parse_checkpoint_at`] with the name `checkpoint.json`.
///
/// # Errors
/// As [`parse_checkpoint_at`].
pub fn parse_checkpoint(bytes: &[u8]) -> Result<Checkpoint> {
    parse_checkpoint_at(bytes, Path::new(CHECKPOINT_FILE))
}

/// The checkpoint's file name in the output folder.
pub const CHECKPOINT_FILE: &str = "checkpoint.json";

pub(crate) fn load_checkpoint(path: &Path) -> Result<Checkpoint> {
    let bytes = std::fs::read(path).map_err(|e| PipelineError::io("read", path, e))?;
    parse_checkpoint_at(&bytes, path)
}

pub(crate) fn save_checkpoint(
    path: &Path,
    run: &RunIdentity,
    mapper: &Mapper,
    chunks: &[ChunkRecord],
) -> Result<()> {
    let graph_text = mapper.graph().to_json_string(&SaveOptions { include_clouds: true, pretty: false })?;
    let graph: serde_json::Value = serde_json::from_str(&graph_text)
        .map_err(|e| PipelineError::Checkpoint { path: path.to_path_buf(), message: e.to_string() })?;
    let c = CheckpointFile {
        format: CHECKPOINT_FORMAT.into(),
        version: CHECKPOINT_VERSION,
        run: Some(run.clone()),
        state: mapper.state().clone(),
        chunks: chunks.to_vec(),
        graph,
    };
    let bytes = serde_json::to_vec(&c)
        .map_err(|e| PipelineError::Checkpoint { path: path.to_path_buf(), message: e.to_string() })?;
    write_atomic(path, &with_checksum(bytes))
}

/// The engine continuing the graph of an earlier build (`--from`: its `graph.json` or its output
/// folder) for the next visit: with the `checkpoint.json` beside it, that build's graph and engine
/// state; else the graph alone. The dataset must share the graph's up axis.
pub(crate) fn continue_from(
    from: &Path,
    mapping: &MappingConfig,
    dataset: &zing3d_datasets::Dataset,
) -> Result<Mapper> {
    let (graph_path, dir) = if from.is_dir() {
        (from.join("graph.json"), from.to_path_buf())
    } else {
        (from.to_path_buf(), from.parent().map_or_else(PathBuf::new, Path::to_path_buf))
    };
    let checkpoint = dir.join(CHECKPOINT_FILE);
    // The checkpoint holds the graph of its folder's graph.json, not of another file beside it.
    let with_state =
        checkpoint.is_file() && graph_path.file_name() == Some(std::ffi::OsStr::new("graph.json"));
    let mut mapper = if with_state {
        let c = load_checkpoint(&checkpoint)?;
        tracing::info!(
            "continuing {} with its engine state ({})",
            graph_path.display(),
            checkpoint.display()
        );
        Mapper::resume(c.graph, c.state, mapping.clone())?
    } else {
        let text =
            std::fs::read_to_string(&graph_path).map_err(|e| PipelineError::io("read", &graph_path, e))?;
        let graph = SceneGraph::from_json_str(&text)?;
        tracing::info!(
            "continuing {} (no checkpoint beside it: the engine state is learned afresh)",
            graph_path.display()
        );
        Mapper::new(graph, mapping.clone())?
    };
    let (then, now) = (mapper.graph().config().world_up, dataset.world_up());
    if then.up().dot(&now.up()) < 0.999 {
        return Err(PipelineError::Options(format!(
            "--from {}: the graph's up axis {:?} is not this dataset's {:?}; both sequences must share one world frame",
            graph_path.display(),
            then.up().into_inner(),
            now.up().into_inner()
        )));
    }
    mapper.next_visit();
    Ok(mapper)
}
