//! The run report: what a build did, chunk by chunk, and what the VLM cost.

use serde::{Deserialize, Serialize};
use zing3d_datasets::Dataset;
use zing3d_mapping::ChunkReport;

use crate::BuildOptions;

/// Format name of `run_report.json`.
pub const RUN_REPORT_FORMAT: &str = "zing3d-run-report";
/// Version of `run_report.json`.
pub const RUN_REPORT_VERSION: u32 = 1;
/// Format name of `checkpoint.json`.
pub const CHECKPOINT_FORMAT: &str = "zing3d-checkpoint";
/// Version of `checkpoint.json`: 2 records the run's settings ([`crate::RunIdentity`]); 3 ends with a
/// checksum of everything before it ([`crate::CHECKSUM_KEY`]). Version 2 checkpoints still resume.
pub const CHECKPOINT_VERSION: u32 = 3;

/// One chunk of a run.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct ChunkRecord {
    /// Chunk index.
    pub chunk_index: usize,
    /// Its frames' names.
    pub frames: Vec<String>,
    /// Decoding the frames, seconds.
    pub load_s: f64,
    /// VLM latency summed over the chunk's calls, seconds.
    pub vlm_s: f64,
    /// VLM calls made (retries included; a cache hit counts one).
    pub vlm_calls: usize,
    /// The frames the VLM was sent, when not all of them (`--frames-per-call`).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub frames_sent: Option<Vec<String>>,
    /// Why the chunk was skipped, when it was.
    pub failed: Option<String>,
    /// What the engine did (stage timings included).
    pub mapping: Option<ChunkReport>,
    /// Warnings of the chunk.
    pub warnings: Vec<String>,
}

/// `run_report.json`.
#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct RunReport {
    /// [`RUN_REPORT_FORMAT`].
    pub format: String,
    /// [`RUN_REPORT_VERSION`].
    pub version: u32,
    /// Dataset folder.
    pub dataset: String,
    /// Its layout.
    pub dataset_format: String,
    /// Frames read.
    pub frames: usize,
    /// What a ROS 2 bag's reader chose and dropped: topics, world and camera frames, colour and depth
    /// messages left unmatched, pairs without a pose.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub source: Option<serde_json::Value>,
    /// Frame stride.
    pub stride: usize,
    /// Frames per chunk.
    pub chunk_size: usize,
    /// The chunk prompt's version.
    pub prompt_version: String,
    /// Grounder.
    pub grounding: String,
    /// Per chunk, in order.
    pub chunks: Vec<ChunkRecord>,
    /// Chunks skipped because their VLM call failed.
    pub failed_chunks: Vec<usize>,
    /// Engine time (grounding + lifting + merging + relations + rooms) summed, seconds.
    pub engine_s: f64,
    /// Median engine time per frame, milliseconds.
    pub engine_ms_per_frame_median: f64,
    /// The VLM layer's own report (usage, calls, failures) of this invocation.
    pub vlm: zing3d_vlm::RunReport,
    /// Wall time of this invocation, seconds.
    pub wall_time_s: f64,
    /// All warnings: the dataset's (`dataset: ...`, raised while opening it), then the chunks' in chunk
    /// order (frames skipped, the answer's, the engine's).
    pub warnings: Vec<String>,
}

impl RunReport {
    pub(crate) fn new(
        options: &BuildOptions,
        dataset: &Dataset,
        chunks: &[ChunkRecord],
        vlm: zing3d_vlm::RunReport,
        wall_time_s: f64,
    ) -> Self {
        let mut per_frame: Vec<f64> = chunks
            .iter()
            .filter_map(|c| {
                c.mapping.as_ref().map(|m| 1000.0 * m.timings.total_s() / c.frames.len().max(1) as f64)
            })
            .collect();
        per_frame.sort_by(f64::total_cmp);
        Self {
            format: RUN_REPORT_FORMAT.into(),
            version: RUN_REPORT_VERSION,
            dataset: dataset.root().display().to_string(),
            dataset_format: dataset.format().to_string(),
            frames: dataset.len(),
            source: dataset.source_report(),
            stride: options.read.stride,
            chunk_size: options.chunk_size,
            prompt_version: vlm.prompt_version.clone(),
            grounding: format!("{:?}", options.mapping.grounding),
            failed_chunks: chunks.iter().filter(|c| c.failed.is_some()).map(|c| c.chunk_index).collect(),
            engine_s: chunks.iter().filter_map(|c| c.mapping.as_ref().map(|m| m.timings.total_s())).sum(),
            engine_ms_per_frame_median: per_frame.get(per_frame.len() / 2).copied().unwrap_or(0.0),
            warnings: dataset
                .warnings()
                .iter()
                .map(|w| format!("dataset: {w}"))
                .chain(chunks.iter().flat_map(|c| c.warnings.iter().cloned()))
                .collect(),
            chunks: chunks.to_vec(),
            vlm,
            wall_time_s,
        }
    }
}
