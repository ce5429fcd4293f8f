//! `build` (a dataset through a VLM into a graph, as `zing3d build` does), `synth` (a synthetic
//! scene), and `Dataset` (any supported dataset's frames as numpy arrays).

use std::path::{Path, PathBuf};
use std::sync::Arc;

use numpy::{PyArray1, PyArrayMethods};
use pyo3::prelude::*;
use pyo3::types::PyDict;
use zing3d_datasets::{DatasetFormat, DepthEncoding, ReadOptions};
use zing3d_mapping::{GroundingKind, MappingConfig};
use zing3d_pipeline::{BuildOptions, Progress};

use crate::errors::{Kind, OrRaise, error};
use crate::graph::NativeGraph;
use crate::vlm::VlmOptions;

/// The frames a dataset is read with; `bag` is the JSON of a ROS 2 bag's options (topics, frames,
/// synchronisation), as the CLI's bag flags give them.
pub fn read_options(
    stride: usize,
    start: usize,
    end: Option<usize>,
    max_frames: Option<usize>,
    lenient: bool,
    bag: Option<&str>,
) -> PyResult<ReadOptions> {
    let bag = match bag {
        Some(json) => {
            serde_json::from_str(json).map_err(|e| error(Kind::Argument, format!("bag options: {e}")))?
        }
        None => zing3d_datasets::BagOptions::default(),
    };
    Ok(ReadOptions { stride, start, end, max_frames, lenient, bag, ..ReadOptions::default() })
}

/// A layout by name (`None`: detected).
pub fn format(name: Option<&str>) -> PyResult<Option<DatasetFormat>> {
    name.map(|n| {
        DatasetFormat::from_name(n).ok_or_else(|| {
            let known: Vec<&str> = DatasetFormat::ALL.iter().map(|f| f.name()).collect();
            error(Kind::Argument, format!("unknown dataset format {n:?}: one of {}", known.join(", ")))
        })
    })
    .transpose()
}

/// The engine's settings: the file when given, `grounding` over it.
pub fn mapping_config(file: Option<&Path>, grounding: Option<&str>) -> PyResult<MappingConfig> {
    let mut config = match file {
        Some(path) => MappingConfig::load(path).or_raise(Kind::Engine)?,
        None => MappingConfig::default(),
    };
    if let Some(name) = grounding {
        config.grounding = GroundingKind::from_name(name).ok_or_else(|| {
            let known: Vec<&str> = GroundingKind::ALL.iter().map(|g| g.name()).collect();
            error(Kind::Argument, format!("unknown grounding {name:?}: one of {}", known.join(", ")))
        })?;
    }
    config.validate().or_raise(Kind::Engine)?;
    Ok(config)
}

/// A number or a word given from Python, as the text the CLI's parsers read (anything else: its repr).
fn count_or_word(v: &Bound<'_, PyAny>) -> String {
    v.extract::<i64>()
        .map(|n| n.to_string())
        .or_else(|_| v.extract::<String>())
        .unwrap_or_else(|_| v.repr().map(|r| r.to_string()).unwrap_or_default())
}

/// `frames_per_call`: a positive count or `"all"`.
pub(crate) fn parse_frames_per_call(v: &Bound<'_, PyAny>) -> PyResult<zing3d_pipeline::FramesPerCall> {
    zing3d_pipeline::FramesPerCall::parse(&count_or_word(v)).map_err(|e| error(Kind::Argument, e))
}

/// `max_image_side`: pixels, or `"full"` for the frames' own size.
fn parse_image_side(v: &Bound<'_, PyAny>) -> PyResult<u32> {
    zing3d_vlm::parse_image_side(&count_or_word(v))
        .map_err(|e| error(Kind::Argument, format!("max_image_side: {e}")))
}

/// Builds `dataset` into `out`: the graph (with its map) and the build's summary as JSON.
#[pyfunction]
#[pyo3(signature = (
    dataset, out, vlm = None, chunk = 10, stride = 1, start = 0, end = None, max_frames = None,
    lenient = false, format = None, grounding = None, mapping_config = None, resume = false,
    viewer = true, base_url = None, model = None, concurrency = None, no_cache = false,
    vlm_config = None, sim_noise = 1.0, sim_seed = 0, progress = None, bag = None, frames_per_call = None,
    max_image_side = None, from_graph = None
))]
pub fn build(
    py: Python<'_>,
    dataset: PathBuf,
    out: PathBuf,
    vlm: Option<String>,
    chunk: usize,
    stride: usize,
    start: usize,
    end: Option<usize>,
    max_frames: Option<usize>,
    lenient: bool,
    format: Option<String>,
    grounding: Option<String>,
    mapping_config: Option<PathBuf>,
    resume: bool,
    viewer: bool,
    base_url: Option<String>,
    model: Option<String>,
    concurrency: Option<usize>,
    no_cache: bool,
    vlm_config: Option<PathBuf>,
    sim_noise: f64,
    sim_seed: u64,
    progress: Option<Py<PyAny>>,
    bag: Option<String>,
    frames_per_call: Option<Bound<'_, PyAny>>,
    max_image_side: Option<Bound<'_, PyAny>>,
    from_graph: Option<PathBuf>,
) -> PyResult<(NativeGraph, String)> {
    let vlm_options = VlmOptions {
        backend: vlm,
        base_url,
        model,
        concurrency,
        no_cache,
        config: vlm_config,
        sim_noise,
        sim_seed,
    };
    let mut resolved = vlm_options.resolve()?;
    if let Some(side) = &max_image_side {
        resolved.settings.image.max_long_side_px = parse_image_side(side)?;
    }
    let sim = vlm_options.sim_backend(&resolved, &dataset)?;
    let cancel = Arc::new(std::sync::atomic::AtomicBool::new(false));
    let options = BuildOptions {
        dataset,
        format: self::format(format.as_deref())?,
        read: read_options(stride, start, end, max_frames, lenient, bag.as_deref())?,
        chunk_size: chunk,
        chunking: zing3d_pipeline::Chunking::Fixed,
        frames_per_call: frames_per_call.as_ref().map(parse_frames_per_call).transpose()?,
        frame_select: zing3d_pipeline::FrameSelectConfig::default(),
        out_dir: out.clone(),
        resume,
        from: from_graph,
        mapping: self::mapping_config(mapping_config.as_deref(), grounding.as_deref())?,
        vlm: resolved,
        backend: sim.clone().map(|s| s as Arc<dyn zing3d_vlm::VlmBackend>),
        write_viewer: viewer,
        cancel: Some(Arc::clone(&cancel)),
    };
    // The callback's first error, or a KeyboardInterrupt seen after a chunk, stops the build (the
    // chunks in flight are applied and the outputs written, so `resume=True` goes on) and is raised
    // when it returns.
    let mut callback_error: Option<PyErr> = None;
    let summary = py.detach(|| {
        let mut on_progress = |p: Progress| {
            Python::attach(|py| {
                let call = match (&progress, p) {
                    (None, _) => Ok(py.None()),
                    (Some(callback), Progress::Start { total, done }) => {
                        callback.call1(py, ("start", total, done, false))
                    }
                    (Some(callback), Progress::Chunk { index, objects, failed }) => {
                        callback.call1(py, ("chunk", index, objects, failed))
                    }
                };
                if let Err(e) = call.and_then(|_| py.check_signals()) {
                    cancel.store(true, std::sync::atomic::Ordering::SeqCst);
                    callback_error.get_or_insert(e);
                }
            });
        };
        zing3d_pipeline::build(&options, &mut on_progress)
    });
    if let Some(e) = callback_error {
        return Err(e);
    }
    let summary = summary.map_err(|e| {
        let kind = match &e {
            zing3d_pipeline::PipelineError::Dataset(_) | zing3d_pipeline::PipelineError::Frame { .. } => {
                Kind::Dataset
            }
            zing3d_pipeline::PipelineError::Vlm(_) => Kind::Vlm,
            zing3d_pipeline::PipelineError::Mapping(_) => Kind::Engine,
            _ => Kind::Build,
        };
        error(kind, crate::errors::chain(&e))
    })?;
    if let Some(sim) = sim {
        let path = out.join(zing3d_synth::SIM_REPORT_FILE);
        let text = serde_json::to_string_pretty(&sim.report()).or_raise(Kind::Build)?;
        zing3d_io::write_atomic(&path, text.as_bytes()).or_raise(Kind::Build)?;
    }
    if summary.chunks > 0 && summary.chunks_done == 0 {
        let reasons: Vec<&str> = summary.failures.iter().take(5).map(String::as_str).collect();
        return Err(error(
            Kind::Build,
            format!(
                "no chunk could be applied ({} of {} failed); the graph is empty: {}",
                summary.chunks_failed,
                summary.chunks,
                reasons.join("; ")
            ),
        ));
    }
    let graph = NativeGraph::read(&summary.graph_path)?;
    Ok((graph, serde_json::to_string(&summary).or_raise(Kind::Build)?))
}

/// Writes a synthetic scene (frames, `truth.json`, the manifest) to `out`: its summary as JSON.
#[pyfunction]
#[pyo3(signature = (out, seed = 1, rooms = 4, frames = 150, width = 640, height = 480, hfov_deg = 70.0, depth_noise = true, progress = None, floors = 1, door_widths = (0.9, 0.9), open_plan = false))]
#[allow(clippy::too_many_arguments)] // the keyword arguments of `zing3d.synth`
pub fn synth(
    py: Python<'_>,
    out: PathBuf,
    seed: u64,
    rooms: usize,
    frames: usize,
    width: u32,
    height: u32,
    hfov_deg: f64,
    depth_noise: bool,
    progress: Option<Py<PyAny>>,
    floors: usize,
    door_widths: (f64, f64),
    open_plan: bool,
) -> PyResult<String> {
    let config = zing3d_synth::SynthConfig {
        seed,
        rooms,
        floors,
        door_width_m: [door_widths.0, door_widths.1],
        open_plan,
        frames,
        width,
        height,
        hfov_deg,
        depth_noise,
    };
    config.validate().or_raise(Kind::Argument)?;
    let mut callback_error: Option<PyErr> = None;
    let summary = py.detach(|| {
        let mut on_progress = |done: usize, total: usize| {
            let Some(callback) = &progress else { return };
            Python::attach(|py| {
                if let Err(e) = callback.call1(py, (done, total)).and_then(|_| py.check_signals()) {
                    callback_error.get_or_insert(e);
                }
            });
        };
        zing3d_synth::write_dataset(&config, &out, &mut on_progress)
    });
    if let Some(e) = callback_error {
        return Err(e);
    }
    serde_json::to_string(&summary.or_raise(Kind::Synth)?).or_raise(Kind::Synth)
}

/// A dataset opened by the readers: frames decoded on demand into numpy arrays.
#[pyclass(name = "Dataset", module = "zing3d._native", frozen)]
#[derive(Debug)]
pub struct NativeDataset {
    dataset: zing3d_datasets::Dataset,
}

#[pymethods]
impl NativeDataset {
    #[new]
    #[pyo3(signature = (path, format = None, stride = 1, start = 0, end = None, max_frames = None, lenient = false, bag = None))]
    #[allow(clippy::too_many_arguments)]
    fn new(
        path: PathBuf,
        format: Option<String>,
        stride: usize,
        start: usize,
        end: Option<usize>,
        max_frames: Option<usize>,
        lenient: bool,
        bag: Option<String>,
    ) -> PyResult<Self> {
        let options = read_options(stride, start, end, max_frames, lenient, bag.as_deref())?;
        let dataset = match self::format(format.as_deref())? {
            Some(f) => zing3d_datasets::open_as(&path, f, &options),
            None => zing3d_datasets::open(&path, &options),
        }
        .or_raise(Kind::Dataset)?;
        Ok(Self { dataset })
    }

    fn __len__(&self) -> usize {
        self.dataset.len()
    }

    /// What the index knows without decoding an image, as JSON: layout, intrinsics, world up, depth
    /// storage, and per frame its name, timestamp, files and `world_from_camera` (row-major, OpenCV
    /// camera axes).
    fn info(&self) -> PyResult<String> {
        let k = self.dataset.intrinsics();
        let up = self.dataset.world_up().up();
        let depth = match self.dataset.depth_encoding() {
            DepthEncoding::Integer { units_per_metre, invalid } => {
                serde_json::json!({"kind": "integer", "units_per_metre": units_per_metre, "invalid": invalid})
            }
            DepthEncoding::Npy { units_per_metre } => {
                serde_json::json!({"kind": "npy", "units_per_metre": units_per_metre})
            }
        };
        let frames: Vec<serde_json::Value> = self
            .dataset
            .entries()
            .iter()
            .map(|e| {
                serde_json::json!({
                    "name": e.name,
                    "timestamp": e.timestamp_s,
                    "color": e.color_path,
                    "depth": e.depth_path,
                    "world_from_camera": e.pose.as_ref().ok().map(row_major),
                })
            })
            .collect();
        let info = serde_json::json!({
            "format": self.dataset.format().name(),
            "root": self.dataset.root(),
            "intrinsics": {"width": k.width, "height": k.height, "fx": k.fx, "fy": k.fy, "cx": k.cx, "cy": k.cy},
            "world_up": [up.x, up.y, up.z],
            "depth": depth,
            "frames": frames,
            "warnings": self.dataset.warnings(),
        });
        serde_json::to_string(&info).or_raise(Kind::Dataset)
    }

    /// Frame `index` decoded: a dict of `name`, `timestamp`, `color` (H x W x 3 uint8), `depth`
    /// (H x W float32 metres, 0 = no depth), `world_from_camera` (4 x 4 float64).
    fn frame<'py>(&self, py: Python<'py>, index: usize) -> PyResult<Bound<'py, PyDict>> {
        if index >= self.dataset.len() {
            return Err(pyo3::exceptions::PyIndexError::new_err(format!(
                "frame {index} of a dataset of {}",
                self.dataset.len()
            )));
        }
        let frame = py.detach(|| self.dataset.load(index)).or_raise(Kind::Dataset)?;
        let (w, h) = (frame.color.width() as usize, frame.color.height() as usize);
        let color = PyArray1::from_slice(py, frame.color.as_raw()).reshape([h, w, 3])?;
        let (dw, dh) = (frame.depth.width() as usize, frame.depth.height() as usize);
        let depth = PyArray1::from_slice(py, frame.depth.as_slice()).reshape([dh, dw])?;
        let pose = PyArray1::from_vec(py, row_major(&frame.world_from_camera)).reshape([4, 4])?;
        let d = PyDict::new(py);
        d.set_item("name", &frame.name)?;
        d.set_item("timestamp", frame.timestamp_s)?;
        d.set_item("color", color)?;
        d.set_item("depth", depth)?;
        d.set_item("world_from_camera", pose)?;
        Ok(d)
    }
}

/// A pose as 16 row-major numbers.
pub fn row_major(pose: &zing3d_geometry::Pose) -> Vec<f64> {
    let m = pose.to_homogeneous();
    (0..4).flat_map(|r| (0..4).map(move |c| m[(r, c)])).collect()
}
