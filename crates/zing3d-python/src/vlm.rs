//! Which VLM: the names `build`, `Mapper` and `query` take (`sim`, `replay:DIR`, `gemini`, `openai`,
//! and `offline` for queries), resolved as the CLI resolves its flags: arguments over the environment
//! over the settings file over the defaults. API keys come from the environment or the settings file.

use std::path::{Path, PathBuf};
use std::sync::Arc;

use pyo3::prelude::*;
use zing3d_geometry::nalgebra::Point3;
use zing3d_graph::SceneGraph;
use zing3d_query::{OccupancyMap, QueryOptions, QueryResult};
use zing3d_vlm::{BackendKind, ResolvedVlmConfig, VlmBackend};

use crate::errors::{Kind, OrRaise, error};

/// The VLM options every entry point takes.
#[derive(Debug, Clone, Default)]
pub struct VlmOptions {
    /// `sim`, `replay:DIR`, `gemini`, `openai` (default: the settings file's, else `gemini`).
    pub backend: Option<String>,
    /// The API's base URL.
    pub base_url: Option<String>,
    /// The model name.
    pub model: Option<String>,
    /// Chunk calls in flight.
    pub concurrency: Option<usize>,
    /// Bypass the answer cache.
    pub no_cache: bool,
    /// A TOML settings file (`--vlm-config`).
    pub config: Option<PathBuf>,
    /// With `sim`: noise of the simulated answers (1 = the default profile).
    pub sim_noise: f64,
    /// With `sim`: seed of the simulated answers.
    pub sim_seed: u64,
}

impl VlmOptions {
    /// The resolved settings.
    pub fn resolve(&self) -> PyResult<ResolvedVlmConfig> {
        if !(self.sim_noise.is_finite() && self.sim_noise >= 0.0) {
            return Err(error(Kind::Argument, format!("sim_noise {}: 0 or more", self.sim_noise)));
        }
        let file = match &self.config {
            Some(path) => zing3d_vlm::VlmConfig::load(path).or_raise(Kind::Vlm)?,
            None => zing3d_vlm::VlmConfig::default(),
        };
        let overrides = zing3d_vlm::VlmOverrides {
            backend: self.backend.clone(),
            base_url: self.base_url.clone(),
            model: self.model.clone(),
            concurrency: self.concurrency,
            no_cache: self.no_cache,
        };
        file.resolve(&overrides).or_raise(Kind::Vlm)
    }

    /// The simulated VLM over the synthetic dataset at `dataset`, when the settings name `sim`.
    pub fn sim_backend(
        &self,
        resolved: &ResolvedVlmConfig,
        dataset: &Path,
    ) -> PyResult<Option<Arc<zing3d_synth::SimVlm>>> {
        if resolved.backend != BackendKind::Sim {
            return Ok(None);
        }
        let profile = zing3d_synth::SimProfile::with_noise(self.sim_noise, self.sim_seed);
        zing3d_synth::SimVlm::open(dataset, profile).map(|s| Some(Arc::new(s))).map_err(|e| {
            error(Kind::Vlm, format!("vlm=\"sim\" over {}: {}", dataset.display(), crate::errors::chain(&e)))
        })
    }

    /// The chunk runner: the simulated VLM over `sim_dataset` for `sim`, else the backend the settings
    /// name.
    pub fn runner(
        &self,
        resolved: &ResolvedVlmConfig,
        sim_dataset: Option<&Path>,
    ) -> PyResult<zing3d_vlm::VlmRunner> {
        if resolved.backend == BackendKind::Sim {
            let Some(dataset) = sim_dataset else {
                return Err(error(
                    Kind::Vlm,
                    "vlm=\"sim\" answers from a synthetic dataset: give sim_dataset",
                ));
            };
            let sim = self.sim_backend(resolved, dataset)?.ok_or_else(|| error(Kind::Vlm, "no simulator"))?;
            return zing3d_vlm::VlmRunner::with_backend(sim as Arc<dyn VlmBackend>, resolved)
                .or_raise(Kind::Vlm);
        }
        zing3d_vlm::VlmRunner::from_config(resolved).or_raise(Kind::Vlm)
    }
}

/// Who chooses a query's goal.
pub enum VlmChoice {
    /// The offline ranker.
    Offline,
    /// The simulated query VLM over a synthetic dataset's truth.
    Sim(Box<zing3d_synth::SimQueryVlm>),
    /// A VLM backend, or why it could not be built (the ranker then answers and says so).
    Backend(Result<(Arc<dyn VlmBackend>, Option<zing3d_vlm::AnswerCache>), String>),
}

impl VlmChoice {
    /// The chooser `vlm` names.
    pub fn for_query(
        vlm: Option<&str>,
        sim_dataset: Option<PathBuf>,
        noise: f64,
        seed: u64,
    ) -> PyResult<Self> {
        Ok(match vlm {
            None | Some("offline") => Self::Offline,
            Some("sim") => {
                let Some(dataset) = sim_dataset else {
                    return Err(error(
                        Kind::Query,
                        "vlm=\"sim\" answers from a synthetic dataset: give sim_dataset",
                    ));
                };
                Self::Sim(Box::new(
                    zing3d_synth::SimQueryVlm::open(&dataset, noise, seed).or_raise(Kind::Query)?,
                ))
            }
            Some(name) => {
                let options = VlmOptions {
                    backend: Some(name.to_owned()),
                    sim_noise: noise,
                    sim_seed: seed,
                    ..VlmOptions::default()
                };
                let config = options.resolve()?;
                Self::Backend(zing3d_vlm::build_backend(&config).map_err(|e| e.to_string()).map(|b| {
                    let cache = config.cache_dir.as_ref().and_then(|d| zing3d_vlm::AnswerCache::open(d).ok());
                    (b, cache)
                }))
            }
        })
    }

    /// The query's answer.
    pub fn answer(
        &self,
        graph: &SceneGraph,
        maps: &[OccupancyMap],
        text: &str,
        pose: Option<&Point3<f64>>,
        options: &QueryOptions,
    ) -> PyResult<QueryResult> {
        let offline = || zing3d_query::answer(graph, maps, text, pose, options).or_raise(Kind::Query);
        match self {
            Self::Offline => offline(),
            Self::Sim(sim) => zing3d_query::answer_with_vlm(graph, maps, text, pose, options, sim.as_ref())
                .or_raise(Kind::Query),
            Self::Backend(Ok((backend, cache))) => zing3d_query::answer_with_vlm_cached(
                graph,
                maps,
                text,
                pose,
                options,
                backend.as_ref(),
                cache.as_ref(),
            )
            .or_raise(Kind::Query),
            Self::Backend(Err(why)) => {
                let mut r = offline()?;
                r.warnings.push(format!("the VLM could not be used: {why}; the offline ranker chose"));
                Ok(r)
            }
        }
    }
}
