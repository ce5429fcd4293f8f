//! `zing3d._native.Mapper`: frames streamed from a robot or a simulator, cut into chunks, each chunk
//! sent to the VLM and applied to the engine on a worker thread in order, while the caller goes on
//! adding frames.

use std::path::PathBuf;
use std::sync::mpsc::{Receiver, SyncSender, TrySendError, sync_channel};
use std::sync::{Arc, Condvar, Mutex, MutexGuard, PoisonError};

use pyo3::prelude::*;
use zing3d_geometry::{Frame, PinholeIntrinsics, WorldUp};
use zing3d_mapping::{Mapper, MappingConfig};
use zing3d_pipeline::ChunkRecord;
use zing3d_vlm::VlmRunner;

use crate::errors::{Kind, OrRaise, error};
use crate::graph::NativeGraph;
use crate::vlm::VlmOptions;

/// One chunk for the worker.
struct Job {
    index: usize,
    frames: Vec<Frame>,
}

/// What the worker and the caller share.
#[derive(Default)]
struct State {
    /// The engine, made with the first chunk (the world's up may come from its poses).
    mapper: Option<Mapper>,
    /// Every chunk's record, in order.
    records: Vec<ChunkRecord>,
    /// Records not yet handed to the caller.
    unreported: Vec<ChunkRecord>,
    /// Chunks the worker has finished (applied, failed, or skipped after an error).
    finished: usize,
    /// The engine error that stopped the stream.
    error: Option<String>,
    /// Buffers of applied frames, for the next frames' pixels.
    pool: crate::arrays::BufferPool,
    /// Set when the caller is gone: queued chunks are dropped.
    closed: bool,
}

struct Shared {
    state: Mutex<State>,
    changed: Condvar,
}

impl Shared {
    fn lock(&self) -> MutexGuard<'_, State> {
        self.state.lock().unwrap_or_else(PoisonError::into_inner)
    }
}

/// The worker: VLM call, then the engine, one chunk at a time in order.
struct Worker {
    runner: VlmRunner,
    /// Frames of each chunk sent to the VLM (chosen by coverage); the answer is spread onto all.
    frames_per_call: zing3d_pipeline::FramesPerCall,
    config: MappingConfig,
    world_up: Option<WorldUp>,
    shared: Arc<Shared>,
}

impl Worker {
    fn run(self, jobs: &Receiver<Job>) {
        while let Ok(job) = jobs.recv() {
            let skip = {
                let s = self.shared.lock();
                s.closed || s.error.is_some()
            };
            let frames = if skip { job.frames } else { self.chunk(job) };
            let mut s = self.shared.lock();
            for f in frames {
                s.pool.recycle(f);
            }
            s.finished += 1;
            self.shared.changed.notify_all();
        }
    }

    /// Maps one chunk; gives its frames back (for their buffers).
    fn chunk(&self, job: Job) -> Vec<Frame> {
        let sent = zing3d_pipeline::select_frames(
            &job.frames,
            self.frames_per_call,
            &zing3d_pipeline::FrameSelectConfig::default(),
        );
        let partial = sent.len() < job.frames.len();
        let names: Vec<String> = job.frames.iter().map(|f| f.name.clone()).collect();
        let request = zing3d_pipeline::chunk_request_sent(job.index, &job.frames, &sent);
        let mut answer: Result<zing3d_vlm::ChunkGraph, String> = Err("the VLM runner gave no outcome".into());
        let mut calls = Vec::new();
        self.runner.run(std::iter::once(request), |o| {
            answer = o
                .result
                .as_ref()
                .map(|g| if partial { g.spread_onto(&sent, &names) } else { g.clone() })
                .map_err(|f| f.reason.clone());
            calls.clone_from(&o.calls);
        });
        let mut s = self.shared.lock();
        if s.mapper.is_none() {
            let up = self.world_up.unwrap_or_else(|| {
                let poses: Vec<_> = job.frames.iter().map(|f| f.world_from_camera).collect();
                zing3d_datasets::estimate_world_up(&poses)
            });
            let made = zing3d_graph::SceneGraph::new(self.config.graph_config(up))
                .map_err(|e| crate::errors::chain(&e))
                .and_then(|g| Mapper::new(g, self.config.clone()).map_err(|e| crate::errors::chain(&e)));
            match made {
                Ok(m) => s.mapper = Some(m),
                Err(e) => {
                    s.error = Some(format!("the engine could not start: {e}"));
                    return job.frames;
                }
            }
        }
        let Some(mapper) = s.mapper.as_mut() else { return job.frames };
        let applied = zing3d_pipeline::apply_chunk(
            mapper,
            job.index,
            &job.frames,
            answer.as_ref().map_err(Clone::clone),
            &calls,
            0.0,
            Vec::new(),
        );
        match applied {
            Ok(mut record) => {
                if partial {
                    record.frames_sent = Some(sent.iter().filter_map(|&i| names.get(i).cloned()).collect());
                }
                s.records.push(record.clone());
                s.unreported.push(record);
            }
            Err(e) => s.error = Some(format!("chunk {}: {}", job.index, crate::errors::chain(&e))),
        }
        job.frames
    }
}

/// A streaming engine.
#[pyclass(name = "Mapper", module = "zing3d._native")]
pub struct NativeMapper {
    intrinsics: PinholeIntrinsics,
    /// The world's up direction as given (`None`: estimated from the first chunk).
    world_up: Option<WorldUp>,
    chunk: usize,
    pending: Vec<Frame>,
    frames_added: usize,
    chunks_sent: usize,
    jobs: Option<SyncSender<Job>>,
    shared: Arc<Shared>,
}

impl std::fmt::Debug for NativeMapper {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("NativeMapper").field("frames_added", &self.frames_added).finish_non_exhaustive()
    }
}

fn records_json(records: &[ChunkRecord]) -> PyResult<Vec<String>> {
    records.iter().map(|r| serde_json::to_string(r).or_raise(Kind::Engine)).collect()
}

impl NativeMapper {
    /// Hands the pending frames to the worker as one chunk (waiting while `max_queued` chunks wait).
    fn send_chunk(&mut self, py: Python<'_>) -> PyResult<()> {
        if self.pending.is_empty() {
            return Ok(());
        }
        let Some(jobs) = &self.jobs else { return Err(error(Kind::Engine, "the mapper is finished")) };
        let job = Job { index: self.chunks_sent, frames: std::mem::take(&mut self.pending) };
        match jobs.try_send(job) {
            Ok(()) => {}
            Err(TrySendError::Full(job)) => {
                py.detach(|| jobs.send(job))
                    .map_err(|_| error(Kind::Engine, "the mapper's worker is gone"))?;
            }
            Err(TrySendError::Disconnected(_)) => {
                return Err(error(Kind::Engine, "the mapper's worker is gone"));
            }
        }
        self.chunks_sent += 1;
        Ok(())
    }

    /// Raises the error that stopped the stream, if any.
    fn check(&self) -> PyResult<()> {
        match &self.shared.lock().error {
            Some(e) => Err(error(Kind::Engine, e.clone())),
            None => Ok(()),
        }
    }

    fn take_unreported(&self) -> PyResult<Vec<String>> {
        let records = std::mem::take(&mut self.shared.lock().unreported);
        records_json(&records)
    }
}

#[pymethods]
impl NativeMapper {
    #[new]
    #[pyo3(signature = (
        fx, fy, cx, cy, width, height, world_up = None, vlm = None, chunk = 10, grounding = None,
        mapping_config = None, sim_dataset = None, sim_noise = 1.0, sim_seed = 0, base_url = None,
        model = None, concurrency = None, no_cache = false, vlm_config = None, max_queued_chunks = 2,
        frames_per_call = None
    ))]
    fn new(
        fx: f64,
        fy: f64,
        cx: f64,
        cy: f64,
        width: u32,
        height: u32,
        world_up: Option<[f64; 3]>,
        vlm: Option<String>,
        chunk: usize,
        grounding: Option<String>,
        mapping_config: Option<PathBuf>,
        sim_dataset: Option<PathBuf>,
        sim_noise: f64,
        sim_seed: u64,
        base_url: Option<String>,
        model: Option<String>,
        concurrency: Option<usize>,
        no_cache: bool,
        vlm_config: Option<PathBuf>,
        max_queued_chunks: usize,
        frames_per_call: Option<Bound<'_, PyAny>>,
    ) -> PyResult<Self> {
        if chunk == 0 {
            return Err(error(Kind::Argument, "chunk: at least 1 frame per chunk"));
        }
        let intrinsics = PinholeIntrinsics::new(width, height, fx, fy, cx, cy).or_raise(Kind::Argument)?;
        let world_up = world_up
            .map(|u| WorldUp::from_up(zing3d_geometry::nalgebra::Vector3::new(u[0], u[1], u[2])))
            .transpose()
            .or_raise(Kind::Argument)?;
        let config = crate::build::mapping_config(mapping_config.as_deref(), grounding.as_deref())?;
        let options = VlmOptions {
            backend: vlm,
            base_url,
            model,
            concurrency,
            no_cache,
            config: vlm_config,
            sim_noise,
            sim_seed,
        };
        let resolved = options.resolve()?;
        let runner = options.runner(&resolved, sim_dataset.as_deref())?;
        let shared = Arc::new(Shared { state: Mutex::new(State::default()), changed: Condvar::new() });
        let (tx, rx) = sync_channel::<Job>(max_queued_chunks.max(1));
        let frames_per_call = frames_per_call
            .as_ref()
            .map(crate::build::parse_frames_per_call)
            .transpose()?
            .unwrap_or(zing3d_pipeline::DEFAULT_FRAMES_PER_CALL);
        let worker = Worker { runner, frames_per_call, config, world_up, shared: Arc::clone(&shared) };
        std::thread::Builder::new()
            .name("zing3d-mapper".into())
            .spawn(move || worker.run(&rx))
            .map_err(|e| error(Kind::Engine, format!("cannot start the mapper's worker: {e}")))?;
        Ok(Self {
            intrinsics,
            world_up,
            chunk,
            pending: Vec::new(),
            frames_added: 0,
            chunks_sent: 0,
            jobs: Some(tx),
            shared,
        })
    }

    /// Adds a frame; returns the records (JSON) of the chunks finished since the last call.
    #[pyo3(signature = (color, depth, world_from_camera, depth_scale = None, timestamp = None, name = None))]
    fn add_frame(
        &mut self,
        py: Python<'_>,
        color: &Bound<'_, PyAny>,
        depth: &Bound<'_, PyAny>,
        world_from_camera: &Bound<'_, PyAny>,
        depth_scale: Option<f32>,
        timestamp: Option<f64>,
        name: Option<String>,
    ) -> PyResult<Vec<String>> {
        self.check()?;
        if self.jobs.is_none() {
            return Err(error(Kind::Engine, "the mapper is finished: make a new one"));
        }
        let (color, depth) = {
            let mut s = self.shared.lock();
            let color = crate::arrays::color_image(color, &mut s.pool)?;
            (color, crate::arrays::depth_image(depth, depth_scale, &mut s.pool)?)
        };
        let pose = crate::arrays::pose(world_from_camera, "world_from_camera")?;
        let k = &self.intrinsics;
        if (depth.width(), depth.height()) != (k.width, k.height) {
            return Err(error(
                Kind::Array,
                format!(
                    "depth is {}x{}, the intrinsics are {}x{}",
                    depth.width(),
                    depth.height(),
                    k.width,
                    k.height
                ),
            ));
        }
        let color_intrinsics = if (color.width(), color.height()) == (k.width, k.height) {
            None
        } else {
            Some(k.scaled_to(color.width(), color.height()).or_raise(Kind::Array)?)
        };
        if let Some(t) = timestamp
            && !t.is_finite()
        {
            return Err(error(Kind::Argument, format!("timestamp {t}: a finite number of seconds")));
        }
        let index = self.frames_added;
        let frame = Frame {
            index,
            name: name.unwrap_or_else(|| format!("{index:06}")),
            source_index: index,
            timestamp_s: timestamp,
            color,
            depth,
            intrinsics: *k,
            color_intrinsics,
            world_from_camera: pose,
            instances: None,
            color_path: PathBuf::new(),
            depth_path: PathBuf::new(),
        };
        self.pending.push(frame);
        self.frames_added += 1;
        if self.pending.len() >= self.chunk {
            self.send_chunk(py)?;
        }
        self.take_unreported()
    }

    /// Sends the last, partial chunk and waits until every chunk is applied; returns the records of
    /// the chunks finished since the last report. The mapper takes no frames after this.
    fn finish(&mut self, py: Python<'_>) -> PyResult<Vec<String>> {
        self.send_chunk(py)?;
        self.jobs = None;
        self.wait(py)?;
        self.take_unreported()
    }

    /// Waits until the chunks handed to the worker are applied (the partial chunk stays pending).
    fn wait(&self, py: Python<'_>) -> PyResult<()> {
        let sent = self.chunks_sent;
        py.detach(|| {
            let mut s = self.shared.lock();
            while s.finished < sent {
                s = self.shared.changed.wait(s).unwrap_or_else(PoisonError::into_inner);
            }
        });
        self.check()
    }

    /// The graph as it stands (the chunks applied so far), with the traversability map when a floor
    /// was seen.
    fn graph(&self, py: Python<'_>) -> PyResult<NativeGraph> {
        py.detach(|| {
            let s = self.shared.lock();
            match &s.mapper {
                Some(m) => {
                    let (maps, no_map) = match zing3d_pipeline::maps_of(m) {
                        Ok(maps) => (maps, None),
                        Err(why) => (Vec::new(), Some(why)),
                    };
                    Ok(NativeGraph { graph: m.graph().clone(), maps, no_map })
                }
                None => {
                    let config = MappingConfig::default().graph_config(self.world_up.unwrap_or_default());
                    zing3d_graph::SceneGraph::new(config)
                        .map(|graph| NativeGraph {
                            graph,
                            maps: Vec::new(),
                            no_map: Some("no chunk is applied yet".into()),
                        })
                        .or_raise(Kind::Engine)
                }
            }
        })
    }

    /// Every chunk's record so far (JSON), in order.
    fn records(&self) -> PyResult<Vec<String>> {
        records_json(&self.shared.lock().records)
    }

    /// Frames added.
    #[getter]
    fn frames_added(&self) -> usize {
        self.frames_added
    }

    /// Chunks handed to the worker and not finished yet.
    #[getter]
    fn chunks_in_flight(&self) -> usize {
        self.chunks_sent.saturating_sub(self.shared.lock().finished)
    }

    /// Frames waiting for their chunk to fill.
    #[getter]
    fn frames_pending(&self) -> usize {
        self.pending.len()
    }
}

impl Drop for NativeMapper {
    fn drop(&mut self) {
        self.shared.lock().closed = true;
        self.jobs = None;
    }
}
