//! Full-frame back-projection + world transform + 2 cm voxel downsampling of the 200 7-Scenes frames.
//!
//! Run: `cargo bench -p zing3d-datasets --bench fusion`
//!
//! Each frame is downsampled on its own (the semantics of Open3D's `create_from_rgbd_image` followed by
//! `voxel_down_sample`, the reference this is compared with). Image decoding is timed separately and
//! excluded from the fusion figures. Compared: the fused path (`integrate_depth`, used by `zing3d fuse`)
//! and the two-step path (`back_project` then `voxel_downsample`), on one thread and on all cores.

use std::path::PathBuf;
use std::time::Instant;

use rayon::prelude::*;
use zing3d_datasets::{Frame, ReadOptions};
use zing3d_geometry::{
    BackProjectOptions, ColorSource, DepthRange, VoxelGrid, back_project, integrate_depth, voxel_downsample,
};

const VOXEL_M: f32 = 0.02;
const MAX_DEPTH_M: f32 = 4.0;
/// Timed repetitions of each variant; the median is reported.
const REPETITIONS: usize = 7;
/// Open3D's frames per second on these frames as the issue that set the fusion target quoted it
/// (Open3D 0.20, a 2-core machine like this one; 2026). Used, and labelled so, only when the baseline
/// cannot run here (`benches/open3d_fusion.py` needs `python3` with `open3d`).
const OPEN3D_REFERENCE_FPS: f64 = 50.0;

/// The Open3D baseline: frames per second and how the figure was obtained. Runs
/// `benches/open3d_fusion.py` with `$ZING3D_PYTHON` (default `python3`) on the same frames; falls back to
/// [`OPEN3D_REFERENCE_FPS`], saying so.
fn open3d_baseline(root: &std::path::Path, max_frames: Option<usize>) -> (f64, String) {
    let python = std::env::var("ZING3D_PYTHON").unwrap_or_else(|_| "python3".into());
    let script = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("benches/open3d_fusion.py");
    let mut cmd = std::process::Command::new(&python);
    cmd.arg(&script).arg(root).arg(VOXEL_M.to_string()).arg(MAX_DEPTH_M.to_string());
    if let Some(n) = max_frames {
        cmd.arg(n.to_string());
    }
    let reference = |why: String| {
        (
            OPEN3D_REFERENCE_FPS,
            format!("Open3D: {OPEN3D_REFERENCE_FPS} frames/s, a dated reference (not run: {why})"),
        )
    };
    let out = match cmd.output() {
        Ok(o) => o,
        Err(e) => return reference(format!("{python}: {e}")),
    };
    if !out.status.success() {
        let err = String::from_utf8_lossy(&out.stderr);
        return reference(err.lines().last().unwrap_or("failed").trim().to_owned());
    }
    let line = String::from_utf8_lossy(&out.stdout);
    let v: serde_json::Value = match serde_json::from_str(line.trim()) {
        Ok(v) => v,
        Err(e) => return reference(format!("unreadable output: {e}")),
    };
    match v["fps"].as_f64() {
        Some(fps) if fps > 0.0 => (
            fps,
            format!(
                "Open3D {} measured now: {fps:.0} frames/s ({} points, {} voxels)",
                v["open3d"].as_str().unwrap_or("?"),
                v["points"],
                v["voxels"]
            ),
        ),
        _ => reference("no fps in its output".into()),
    }
}

fn options() -> BackProjectOptions {
    BackProjectOptions { depth_range: DepthRange { min_m: 0.0, max_m: MAX_DEPTH_M }, pixel_stride: 1 }
}

fn fused(f: &Frame, grid: &mut VoxelGrid) -> (usize, usize) {
    grid.clear();
    let color = ColorSource { image: &f.color, intrinsics: None };
    let n =
        integrate_depth(grid, &f.depth, &f.intrinsics, &f.world_from_camera, Some(&color), None, &options())
            .expect("integrate");
    (n, grid.len())
}

fn two_step(f: &Frame) -> (usize, usize) {
    let color = ColorSource { image: &f.color, intrinsics: None };
    let cloud = back_project(&f.depth, &f.intrinsics, &f.world_from_camera, Some(&color), None, &options())
        .expect("back-project");
    let down = voxel_downsample(&cloud, VOXEL_M).expect("voxel");
    (cloud.len(), down.len())
}

fn median(mut v: Vec<f64>) -> f64 {
    v.sort_by(f64::total_cmp);
    v[v.len() / 2]
}

/// CPU time of the whole process (all threads), seconds, from `/proc/self/stat` (Linux; 0 elsewhere).
fn process_cpu_s() -> f64 {
    let Ok(stat) = std::fs::read_to_string("/proc/self/stat") else { return 0.0 };
    // Fields after the command name: utime and stime are the 12th and 13th (clock ticks, 100 Hz).
    let rest = stat.rsplit(')').next().unwrap_or_default();
    let f: Vec<f64> = rest.split_whitespace().skip(11).take(2).filter_map(|v| v.parse().ok()).collect();
    f.iter().sum::<f64>() / 100.0
}

/// Median wall seconds, median CPU seconds, and the last run's (points in, voxels out).
fn time<F: FnMut() -> (usize, usize)>(mut f: F) -> (f64, f64, usize, usize) {
    let mut secs = Vec::new();
    let mut cpu = Vec::new();
    let mut counts = (0, 0);
    for _ in 0..REPETITIONS {
        let (t, c) = (Instant::now(), process_cpu_s());
        counts = f();
        secs.push(t.elapsed().as_secs_f64());
        cpu.push(process_cpu_s() - c);
    }
    (median(secs), median(cpu), counts.0, counts.1)
}

fn main() {
    let root = zing3d_testdata::dataset("7scenes_redkitchen");
    // ZING3D_BENCH_FRAMES=N limits the frames (for instruction counting under callgrind).
    let max_frames = std::env::var("ZING3D_BENCH_FRAMES").ok().and_then(|v| v.parse().ok());
    let dataset = zing3d_datasets::open(&root, &ReadOptions { max_frames, ..Default::default() })
        .unwrap_or_else(|e| panic!("cannot open {}: {e}", root.display()));
    let t = Instant::now();
    let frames: Vec<Frame> =
        (0..dataset.len()).into_par_iter().map(|i| dataset.load(i).expect("frame")).collect();
    let decode_s = t.elapsed().as_secs_f64();
    let n = frames.len();
    let threads = rayon::current_num_threads();
    println!(
        "{n} frames of {}x{}, voxel {VOXEL_M} m, depth <= {MAX_DEPTH_M} m, {threads} threads",
        frames[0].depth.width(),
        frames[0].depth.height()
    );
    println!(
        "decode (PNG depth + JPEG colour, excluded below): {:.2} s, {:.0} frames/s",
        decode_s,
        n as f64 / decode_s
    );
    let (open3d_fps, open3d_label) = open3d_baseline(&root, max_frames);
    println!("{open3d_label}");
    println!();
    println!(
        "{:<22} {:>9} {:>9} {:>10} {:>11} {:>10} {:>14}",
        "variant", "wall s", "cpu s", "frames/s", "points/s", "vs Open3D", "frames/cpu-s"
    );
    let report = |name: &str, (s, cpu, pts, _vox): (f64, f64, usize, usize)| {
        let fps = n as f64 / s;
        let per_cpu = if cpu > 0.0 { format!("{:.0}", n as f64 / cpu) } else { "-".into() };
        println!(
            "{name:<22} {s:>9.3} {cpu:>9.2} {fps:>10.0} {:>10.1}M {:>9.1}x {per_cpu:>14}",
            pts as f64 / s / 1e6,
            fps / open3d_fps
        );
    };
    report(
        "fused, 1 thread",
        time(|| {
            let mut grid = VoxelGrid::new(VOXEL_M).expect("grid");
            frames.iter().map(|f| fused(f, &mut grid)).fold((0, 0), |a, b| (a.0 + b.0, a.1 + b.1))
        }),
    );
    report(
        "two-step, 1 thread",
        time(|| frames.iter().map(two_step).fold((0, 0), |a, b| (a.0 + b.0, a.1 + b.1))),
    );
    report(
        &format!("fused, {threads} threads"),
        time(|| {
            frames
                .par_iter()
                .map_init(|| VoxelGrid::new(VOXEL_M).expect("grid"), |g, f| fused(f, g))
                .reduce(|| (0, 0), |a, b| (a.0 + b.0, a.1 + b.1))
        }),
    );
    report(
        &format!("two-step, {threads} threads"),
        time(|| frames.par_iter().map(two_step).reduce(|| (0, 0), |a, b| (a.0 + b.0, a.1 + b.1))),
    );
    let (_, _, pts, vox) = time(|| {
        let mut grid = VoxelGrid::new(VOXEL_M).expect("grid");
        frames.iter().map(|f| fused(f, &mut grid)).fold((0, 0), |a, b| (a.0 + b.0, a.1 + b.1))
    });
    println!();
    println!(
        "per frame: {:.0} valid points in, {:.0} voxels out",
        pts as f64 / n as f64,
        vox as f64 / n as f64
    );
}
