//! The service over a real socket on loopback: streaming the ICL living room gives the graph of
//! `zing3d build`, subscribers get every change in order, hostile requests get 4xx, limits and auth hold.
#![allow(clippy::unwrap_used)]

mod bounds;
mod client;
mod hardening;
mod hostile;
mod stream;

use std::path::{Path, PathBuf};

use zing3d_graph::{SaveOptions, SceneGraph};
use zing3d_server::{RunningServer, ServerConfig};

/// Tests in this binary run one at a time: each starts a server with its own threads, and the hostile
/// test measures the process's memory, which other tests running beside it would change.
pub async fn serial() -> tokio::sync::MutexGuard<'static, ()> {
    static LOCK: tokio::sync::Mutex<()> = tokio::sync::Mutex::const_new(());
    LOCK.lock().await
}

pub use zing3d_testdata::data_dir;

pub fn living_room() -> PathBuf {
    data_dir().join("icl_livingroom1")
}

pub fn replay_vlm() -> zing3d_vlm::ResolvedVlmConfig {
    let answers = living_room().join("reference_2dsg");
    zing3d_vlm::VlmConfig::default()
        .resolve(&zing3d_vlm::VlmOverrides {
            backend: Some(format!("replay:{}", answers.display())),
            no_cache: true,
            ..Default::default()
        })
        .unwrap()
}

pub fn config(store: &Path) -> ServerConfig {
    let mut c = ServerConfig::new(replay_vlm());
    c.port = 0;
    c.store_dir = store.to_path_buf();
    c
}

pub async fn start(config: ServerConfig) -> RunningServer {
    zing3d_server::start(config).await.unwrap()
}

/// Where [`built_graph`] builds (its `run_report.json`, `map.yaml`, ...).
pub fn built_dir() -> std::path::PathBuf {
    std::path::PathBuf::from(env!("CARGO_TARGET_TMPDIR"))
        .join(format!("server-living-room-{}", std::process::id()))
}

/// `zing3d build` of the living room, every 5th frame, chunks of 10, replayed answers: built once per
/// test binary, into a folder of the test target directory.
pub fn built_graph() -> SceneGraph {
    static BUILT: std::sync::OnceLock<SceneGraph> = std::sync::OnceLock::new();
    BUILT
        .get_or_init(|| {
            let out = built_dir();
            let _ = std::fs::remove_dir_all(&out);
            // The build runs its own async runtime: off the test's runtime threads.
            std::thread::spawn(move || build_on_this_thread(&out)).join().unwrap()
        })
        .clone()
}

fn build_on_this_thread(out: &Path) -> SceneGraph {
    let mut options = zing3d_pipeline::BuildOptions::new(living_room(), out.to_path_buf(), replay_vlm());
    options.read.stride = 5;
    options.write_viewer = false;
    zing3d_pipeline::build(&options, &mut |_| {}).unwrap();
    SceneGraph::from_json_str(&std::fs::read_to_string(out.join("graph.json")).unwrap()).unwrap()
}

/// A graph's JSON with clouds, the map references left out (a build names its map files, a session
/// serves its map at `/map`).
pub fn canonical(mut g: SceneGraph) -> String {
    g.building_mut().map = None;
    let floors = g.floors().iter().map(|f| zing3d_graph::FloorNode { map: None, ..f.clone() }).collect();
    let stairs = g.stairs().to_vec();
    g.set_floor_layer(floors, stairs).unwrap();
    g.to_json_string(&SaveOptions { include_clouds: true, pretty: true }).unwrap()
}

/// Panics with the first differing lines of two texts.
pub fn assert_same_text(expected: &str, actual: &str, what: &str) {
    if expected == actual {
        return;
    }
    let (a, b): (Vec<&str>, Vec<&str>) = (expected.lines().collect(), actual.lines().collect());
    let first = a.iter().zip(&b).position(|(x, y)| x != y).unwrap_or(a.len().min(b.len()));
    let show = |l: &[&str]| {
        l.iter().skip(first.saturating_sub(3)).take(8).map(|s| format!("{s}\n")).collect::<String>()
    };
    panic!(
        "{what}: first difference at line {}\n--- expected\n{}--- actual\n{}",
        first + 1,
        show(&a),
        show(&b)
    );
}
