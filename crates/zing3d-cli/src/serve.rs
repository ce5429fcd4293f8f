//! `zing3d serve`: the live mapping service (see docs/serve.md).

use std::net::IpAddr;
use std::path::PathBuf;
use std::sync::Arc;

use anyhow::{Context, Result};
use clap::Args;
use zing3d_server::{BackendFactory, BackendRequest, ServerConfig};
use zing3d_synth::SimProfile;

use crate::args::{EngineArgs, VlmArgs};

/// Arguments of `zing3d serve`.
#[derive(Debug, Args)]
pub struct ServeArgs {
    /// The store folder (a SQLite database: sessions, frames, answers, graph versions); a restart on the
    /// same folder resumes every unfinished session.
    #[arg(long, default_value = "zing3d-store")]
    pub store: PathBuf,
    /// Serve this graph.json read-only instead of mapping.
    #[arg(long)]
    pub graph: Option<PathBuf>,
    /// Port (0: any free port; the address is printed).
    #[arg(long, default_value_t = zing3d_server::DEFAULT_PORT)]
    pub port: u16,
    /// Address to bind; anything but loopback needs --token.
    #[arg(long, default_value = "127.0.0.1")]
    pub bind: IpAddr,
    /// Bearer token the API requires (at least 16 characters).
    #[arg(long, env = "ZING3D_TOKEN", hide_env_values = true)]
    pub token: Option<String>,
    /// Folder of datasets that sessions may map from the server's disk (`{"dataset": "name"}`).
    #[arg(long)]
    pub datasets: Option<PathBuf>,
    #[command(flatten)]
    pub vlm: VlmArgs,
    #[command(flatten)]
    pub engine: EngineArgs,
    /// Largest frame request, MiB.
    #[arg(long, default_value_t = 64)]
    pub max_frame_mb: usize,
    /// Largest image side accepted, pixels.
    #[arg(long, default_value_t = zing3d_datasets::DEFAULT_MAX_IMAGE_DIMENSION)]
    pub max_image_dimension: u32,
    /// Requests per second one client may make, sustained.
    #[arg(long, default_value_t = 100.0)]
    pub rate_limit: f64,
    /// Requests one client may make in a burst.
    #[arg(long, default_value_t = 200.0)]
    pub rate_burst: f64,
    /// Connections open at once (more wait in the listen queue).
    #[arg(long, default_value_t = 512)]
    pub max_connections: usize,
    /// Longest wait for a request's headers (and an idle connection's next request), seconds.
    #[arg(long, default_value_t = 10.0)]
    pub header_timeout_s: f64,
    /// Longest wait for a request's whole body, seconds (a slower upload gets 408).
    #[arg(long, default_value_t = 60.0)]
    pub body_timeout_s: f64,
    /// Request bodies held at once across all clients, MiB (more get 503 with Retry-After).
    #[arg(long, default_value_t = 256)]
    pub max_upload_mb: usize,
    /// Event-stream subscribers at once.
    #[arg(long, default_value_t = 256)]
    pub max_event_clients: usize,
    /// Queries with `vlm: true` in flight at once.
    #[arg(long, default_value_t = 4)]
    pub max_vlm_queries: usize,
    /// The one browser origin allowed to call the API cross-origin (default: none).
    #[arg(long)]
    pub cors_origin: Option<String>,
    /// A host name the server answers to besides loopback names and the bound address, when it has
    /// no token (repeatable): e.g. a name in /etc/hosts for this machine.
    #[arg(long = "allow-host", value_name = "NAME")]
    pub allow_hosts: Vec<String>,
    /// With `--vlm sim`: noise of the simulated answers (dataset sessions of synthetic scenes).
    #[arg(long, default_value_t = 1.0)]
    pub sim_noise: f64,
    /// With `--vlm sim`: seed of the simulated answers.
    #[arg(long, default_value_t = 0)]
    pub sim_seed: u64,
}

pub fn run(args: &ServeArgs) -> Result<()> {
    let vlm = args.vlm.resolve()?;
    let mapping = args.engine.mapping_config(false)?;
    let backends: Option<BackendFactory> = match vlm.backend {
        zing3d_vlm::BackendKind::Sim => {
            let profile = SimProfile::with_noise(args.sim_noise, args.sim_seed);
            Some(Arc::new(move |req: &BackendRequest<'_>| {
                let dataset = req.dataset.ok_or(
                    "the simulated VLM answers from a synthetic dataset's truth: create the session with a dataset",
                )?;
                let sim = zing3d_synth::SimVlm::open(dataset, profile).map_err(|e| e.to_string())?;
                Ok(Arc::new(sim) as Arc<dyn zing3d_vlm::VlmBackend>)
            }))
        }
        _ => None,
    };
    let mut config = ServerConfig::new(vlm);
    config.bind = args.bind;
    config.port = args.port;
    config.token = args.token.clone();
    config.store_dir = args.store.clone();
    config.graph = args.graph.clone();
    config.backends = backends;
    config.mapping = mapping;
    config.datasets_root = args.datasets.clone();
    config.cors_origin = args.cors_origin.clone();
    config.allowed_hosts = args.allow_hosts.clone();
    config.limits.max_frame_bytes = args.max_frame_mb.saturating_mul(1 << 20);
    config.limits.image.max_dimension = args.max_image_dimension;
    config.limits.rate_per_s = args.rate_limit;
    config.limits.rate_burst = args.rate_burst;
    config.limits.max_connections = args.max_connections;
    config.limits.header_read_timeout_s = args.header_timeout_s;
    config.limits.body_read_timeout_s = args.body_timeout_s;
    config.limits.max_body_bytes_in_flight = args.max_upload_mb.saturating_mul(1 << 20);
    config.limits.max_event_clients = args.max_event_clients;
    config.limits.max_vlm_queries = args.max_vlm_queries;
    config.validate()?;
    // The VLM is built per session; say now, not at the first session, when it cannot be (a finished
    // session and a served graph need none, so this does not refuse).
    if config.graph.is_none()
        && config.backends.is_none()
        && let Err(e) = zing3d_vlm::build_backend(&config.vlm)
    {
        tracing::warn!("no usable VLM: {e}");
        eprintln!(
            "warning: no usable VLM: {e}\n         new sessions will be refused until it is fixed (`zing3d vlm-check` tells more); finished sessions are served"
        );
    }
    let runtime = tokio::runtime::Builder::new_multi_thread()
        .enable_all()
        .thread_name("zing3d-serve")
        .build()
        .context("cannot start the async runtime")?;
    runtime.block_on(zing3d_server::serve(config))?;
    Ok(())
}
