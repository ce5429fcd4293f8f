//! Writing a synthetic scene as a dataset: a `zing3d-manifest` (read by `zing3d-datasets` like any
//! other layout) with colour, 16-bit depth and 16-bit instance PNGs, plus `truth.json`.
//!
//! ```text
//! <out>/zing3d.toml          manifest: camera, up axis, one entry per frame with its pose
//! <out>/rgb/000000.png       colour, sRGB
//! <out>/depth/000000.png     uint16 millimetres, 0 = no depth
//! <out>/instance/000000.png  uint16 instance ids, 0 = structure or nothing (ids = truth object ids)
//! <out>/truth.json           zing3d-scene-truth v1
//! ```

use std::path::{Path, PathBuf};

use image::codecs::png::{CompressionType, FilterType, PngEncoder};
use image::{ExtendedColorType, ImageEncoder};
use rayon::prelude::*;
use serde::Serialize;
use zing3d_datasets::{MANIFEST_FORMAT, MANIFEST_VERSION, Manifest, ManifestCamera, ManifestFrame};
use zing3d_eval::{SceneTruth, TruthChange, TruthChangeKind};
use zing3d_geometry::nalgebra::Point3;
use zing3d_geometry::{CameraConvention, PinholeIntrinsics, Pose};

use crate::error::{Result, SynthError};
use crate::layout::{Change, ChangeKind, LayoutConfig, generate, generate_revisit};
use crate::render::{RenderConfig, Renderer};
use crate::rng::Rng;
use crate::scene::Scene;
use crate::sensor::SensorModel;
use crate::trajectory::trajectory;
use crate::truth::{Seen, scene_truth};

/// Name of the truth file in a synthetic dataset.
pub const TRUTH_FILE: &str = "truth.json";
/// Name of the manifest in a synthetic dataset.
pub const MANIFEST_FILE: &str = "zing3d.toml";
/// Frames rendered per parallel batch (bounds memory).
const BATCH: usize = 16;
/// Default frames per storey: a one-storey house's default frame count (a two-storey house's is
/// twice it).
pub const FRAMES_PER_STOREY: usize = 150;

/// What to generate.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct SynthConfig {
    /// Seed: the same seed gives the same scene, frames and truth.
    pub seed: u64,
    /// Rooms, 2 to 8 (on each storey).
    pub rooms: usize,
    /// Storeys, 1 or 2; with 2 a staircase joins them (and a tour of both wants about twice the
    /// frames).
    pub floors: usize,
    /// Door widths, metres: each door's drawn from `[min, max]` ([`LayoutConfig::door_width_m`]).
    pub door_width_m: [f64; 2],
    /// One open-plan space per storey ([`LayoutConfig::open_plan`]).
    pub open_plan: bool,
    /// Frames along the trajectory.
    pub frames: usize,
    /// Image width, pixels.
    pub width: u32,
    /// Image height, pixels.
    pub height: u32,
    /// Horizontal field of view, degrees.
    pub hfov_deg: f64,
    /// Pass depth through the default depth sensor model ([`SensorModel::default`]: noise, flying
    /// pixels, holes, quantisation); false writes exact depth ([`SensorModel::ideal`]).
    pub depth_noise: bool,
}

impl Default for SynthConfig {
    fn default() -> Self {
        Self {
            seed: 1,
            rooms: 4,
            floors: 1,
            door_width_m: [crate::DOOR_WIDTH_M; 2],
            open_plan: false,
            frames: FRAMES_PER_STOREY,
            width: 640,
            height: 480,
            hfov_deg: 70.0,
            depth_noise: true,
        }
    }
}

impl SynthConfig {
    /// Checks the ranges.
    ///
    /// # Errors
    /// [`SynthError::Config`].
    pub fn validate(&self) -> Result<()> {
        let bad = |m: String| Err(SynthError::Config(m));
        if !(2..=8).contains(&self.rooms) {
            return bad(format!("rooms must be 2 to 8, not {}", self.rooms));
        }
        if !(1..=2).contains(&self.floors) {
            return bad(format!("floors (storeys) must be 1 or 2, not {}", self.floors));
        }
        let [lo, hi] = self.door_width_m;
        if !(lo.is_finite() && hi.is_finite() && (0.6..=1.2).contains(&lo) && (lo..=1.2).contains(&hi)) {
            return bad(format!("door widths must be 0.6 to 1.2 m, min <= max, not {lo}-{hi}"));
        }
        if self.frames == 0 || self.frames > 100_000 {
            return bad(format!("frames must be 1 to 100000, not {}", self.frames));
        }
        if !(32..=4096).contains(&self.width) || !(32..=4096).contains(&self.height) {
            return bad(format!("image size {}x{} out of 32..4096", self.width, self.height));
        }
        if !(self.hfov_deg.is_finite() && (20.0..=150.0).contains(&self.hfov_deg)) {
            return bad(format!("hfov must be 20 to 150 degrees, not {}", self.hfov_deg));
        }
        Ok(())
    }

    /// The depth sensor model the dataset is rendered with.
    #[must_use]
    pub fn sensor(&self) -> SensorModel {
        if self.depth_noise { SensorModel::default() } else { SensorModel::ideal() }
    }

    /// The camera intrinsics (square pixels, centred principal point).
    ///
    /// # Errors
    /// [`SynthError::Config`] for impossible sizes.
    pub fn intrinsics(&self) -> Result<PinholeIntrinsics> {
        PinholeIntrinsics::from_hfov(self.width, self.height, self.hfov_deg.to_radians())
            .map_err(|e| SynthError::Config(e.to_string()))
    }
}

/// What was written.
#[derive(Debug, Clone, Serialize)]
pub struct SynthSummary {
    /// The dataset folder.
    pub dir: PathBuf,
    /// Frames written.
    pub frames: usize,
    /// Rooms.
    pub rooms: usize,
    /// Objects in the scene (its truth's: not those a revisit removed).
    pub objects: usize,
    /// Objects seen in at least one frame.
    pub objects_seen: usize,
    /// Seconds spent rendering (all frames, all threads' wall time).
    pub render_s: f64,
}

fn png(path: &Path, bytes: &[u8], w: u32, h: u32, kind: ExtendedColorType) -> Result<()> {
    let mut encoded = Vec::new();
    PngEncoder::new_with_quality(&mut encoded, CompressionType::Fast, FilterType::Sub)
        .write_image(bytes, w, h, kind)
        .map_err(|e| SynthError::Image { path: path.into(), message: e.to_string() })?;
    write_file(path, &encoded)
}

fn u16_bytes(values: impl Iterator<Item = u16>) -> Vec<u8> {
    values.flat_map(u16::to_ne_bytes).collect()
}

/// Generates the scene and trajectory of `cfg` (no files).
#[must_use]
pub fn scene_and_trajectory(cfg: &SynthConfig) -> (Scene, Vec<Pose>) {
    let scene = generate(&LayoutConfig {
        seed: cfg.seed,
        rooms: cfg.rooms,
        floors: cfg.floors,
        door_width_m: cfg.door_width_m,
        open_plan: cfg.open_plan,
    });
    let poses = trajectory(&scene, cfg.frames, cfg.seed);
    (scene, poses)
}

/// Generates, renders and writes a synthetic dataset into `dir` (created if needed).
/// `progress(done, total)` is called after each batch of frames.
///
/// # Errors
/// [`SynthError::Config`] for bad settings; [`SynthError::Io`] / [`SynthError::Image`] naming the file.
pub fn write_dataset(
    cfg: &SynthConfig,
    dir: &Path,
    progress: &mut dyn FnMut(usize, usize),
) -> Result<SynthSummary> {
    cfg.validate()?;
    let (scene, poses) = scene_and_trajectory(cfg);
    write_scene(cfg, &scene, &poses, dir, progress, |_| {})
}

/// The folders of the two visits [`write_revisit`] writes, in visit order.
pub const VISIT_DIRS: [&str; 2] = ["visit1", "visit2"];

/// What [`write_revisit`] wrote.
#[derive(Debug, Clone, Serialize)]
pub struct RevisitSummary {
    /// The first visit's dataset (`DIR/visit1`).
    pub first: SynthSummary,
    /// The second visit's dataset (`DIR/visit2`).
    pub second: SynthSummary,
    /// What changed between them, as the second visit's truth lists it.
    pub changes: Vec<TruthChange>,
}

/// Generates a one-storey house, renders a first visit, makes `changes` realistic changes
/// ([`generate_revisit`]: a chair pushed about a metre, a small object carried to another surface,
/// a lamp taken away, a box brought in, and round again) and renders a second visit along another
/// path, into `dir/visit1` and `dir/visit2`, each a dataset with its own `truth.json` (`visit` 1 and
/// 2; the second lists the `changes`, and holds neither the removed objects nor their relations).
/// Both share one world frame. `progress(done, total)` counts the frames of both visits.
///
/// # Errors
/// As [`write_dataset`]; [`SynthError::Config`] for a two-storey house.
pub fn write_revisit(
    cfg: &SynthConfig,
    changes: usize,
    dir: &Path,
    progress: &mut dyn FnMut(usize, usize),
) -> Result<RevisitSummary> {
    cfg.validate()?;
    if cfg.floors > 1 {
        return Err(SynthError::Config("a revisit is made of a one-storey house (--floors 1)".into()));
    }
    let revisit = generate_revisit(
        &LayoutConfig {
            seed: cfg.seed,
            rooms: cfg.rooms,
            floors: 1,
            door_width_m: cfg.door_width_m,
            open_plan: cfg.open_plan,
        },
        changes,
    );
    let first_poses = trajectory(&revisit.first, cfg.frames, cfg.seed);
    // Another walk through the house, from draws of its own.
    let second_poses =
        trajectory(&revisit.second, cfg.frames, Rng::derive(cfg.seed, "second visit", 0).next_u64());
    let total = first_poses.len() + second_poses.len();
    let first = write_scene(
        cfg,
        &revisit.first,
        &first_poses,
        &dir.join(VISIT_DIRS[0]),
        &mut |d, _| progress(d, total),
        |t| {
            t.visit = Some(1);
        },
    )?;
    let removed = revisit.removed();
    let listed: Vec<TruthChange> = revisit.changes.iter().map(truth_change).collect();
    let offset = first_poses.len();
    let second = write_scene(
        cfg,
        &revisit.second,
        &second_poses,
        &dir.join(VISIT_DIRS[1]),
        &mut |d, _| progress(offset + d, total),
        |t| {
            t.visit = Some(2);
            t.objects.retain(|o| !removed.contains(&o.id));
            t.relations.retain(|r| !removed.contains(&r.subject) && !removed.contains(&r.object));
            t.changes.clone_from(&listed);
        },
    )?;
    Ok(RevisitSummary { first, second, changes: listed })
}

fn truth_change(c: &Change) -> TruthChange {
    let at = |p: Option<Point3<f64>>| p.map(|p| [p.x, p.y, p.z]);
    TruthChange {
        change: match c.kind {
            ChangeKind::Moved => TruthChangeKind::Moved,
            ChangeKind::Removed => TruthChangeKind::Removed,
            ChangeKind::Added => TruthChangeKind::Added,
        },
        id: c.id,
        label: c.label.clone(),
        from: at(c.from),
        to: at(c.to),
    }
}

/// Renders `poses` of `scene` and writes them into `dir` with the manifest and the truth (`finish`
/// completes the truth before it is written).
fn write_scene(
    cfg: &SynthConfig,
    scene: &Scene,
    poses: &[Pose],
    dir: &Path,
    progress: &mut dyn FnMut(usize, usize),
    finish: impl FnOnce(&mut SceneTruth),
) -> Result<SynthSummary> {
    let k = cfg.intrinsics()?;
    for sub in ["rgb", "depth", "instance"] {
        let p = dir.join(sub);
        std::fs::create_dir_all(&p).map_err(|e| SynthError::io("create", &p, e))?;
    }
    let renderer = Renderer::new(
        scene,
        RenderConfig { seed: cfg.seed, sensor: cfg.sensor(), ..RenderConfig::default() },
    );
    let started = std::time::Instant::now();
    let mut seen = Seen::default();
    let (w, h) = (cfg.width, cfg.height);
    for start in (0..poses.len()).step_by(BATCH) {
        let end = (start + BATCH).min(poses.len());
        let results: Vec<Result<Seen>> = (start..end)
            .into_par_iter()
            .map(|f| {
                let view = renderer.render(&k, &poses[f], f as u64);
                let name = format!("{f:06}.png");
                png(&dir.join("rgb").join(&name), view.color.as_raw(), w, h, ExtendedColorType::Rgb8)?;
                let depth = u16_bytes(
                    view.depth_m.iter().map(|&d| (f64::from(d) * 1000.0).round().clamp(0.0, 65_534.0) as u16),
                );
                png(&dir.join("depth").join(&name), &depth, w, h, ExtendedColorType::L16)?;
                let inst = u16_bytes(view.instances.iter().map(|&i| i.min(u32::from(u16::MAX)) as u16));
                png(&dir.join("instance").join(&name), &inst, w, h, ExtendedColorType::L16)?;
                // The seen surface, from exact depth.
                let mut s = Seen::default();
                let mut per: std::collections::HashMap<u32, Vec<[f64; 3]>> = std::collections::HashMap::new();
                for (px, (&id, &z)) in view.instances.iter().zip(&view.exact_depth_m).enumerate() {
                    if id == 0 || z <= 0.0 {
                        continue;
                    }
                    let (u, v) = ((px % w as usize) as f64, (px / w as usize) as f64);
                    let z = f64::from(z);
                    let p_c = zing3d_geometry::nalgebra::Point3::new(
                        (u - k.cx) / k.fx * z,
                        (v - k.cy) / k.fy * z,
                        z,
                    );
                    let p = poses[f] * p_c;
                    per.entry(id).or_default().push([p.x, p.y, p.z]);
                }
                for (id, pts) in per {
                    s.add_points(id, pts.into_iter());
                }
                Ok(s)
            })
            .collect();
        for r in results {
            seen.merge(r?);
        }
        progress(end, poses.len());
    }
    let render_s = started.elapsed().as_secs_f64();
    let manifest = Manifest {
        format: MANIFEST_FORMAT.into(),
        version: MANIFEST_VERSION,
        camera: ManifestCamera {
            width: w,
            height: h,
            fx: Some(k.fx),
            fy: Some(k.fy),
            cx: Some(k.cx),
            cy: Some(k.cy),
            hfov_deg: None,
            depth_scale: 1000.0,
            depth_invalid: None,
            pose_convention: CameraConvention::OpenCv,
            up: Some([0.0, 0.0, 1.0]),
        },
        frames: poses
            .iter()
            .enumerate()
            .map(|(f, pose)| ManifestFrame {
                color: format!("rgb/{f:06}.png").into(),
                depth: format!("depth/{f:06}.png").into(),
                instances: Some(format!("instance/{f:06}.png").into()),
                timestamp: Some(f as f64 / 10.0),
                world_from_camera: Some(pose.to_homogeneous().transpose().as_slice().to_vec()),
                position: None,
                orientation_xyzw: None,
            })
            .collect(),
    };
    let text = toml::to_string(&manifest)
        .map_err(|e| SynthError::Serialize { what: "manifest", message: e.to_string() })?;
    let rooms = if cfg.floors > 1 {
        format!("{} rooms on each of {} storeys", cfg.rooms, cfg.floors)
    } else {
        format!("{} rooms", cfg.rooms)
    };
    let header = format!(
        "# zing3d synthetic scene: seed {}, {rooms}, {} frames at {}x{}, hfov {} deg. Generated by `zing3d synth`.\n",
        cfg.seed, cfg.frames, w, h, cfg.hfov_deg
    );
    write_file(&dir.join(MANIFEST_FILE), format!("{header}{text}").as_bytes())?;
    let mut truth = scene_truth(scene, &seen);
    finish(&mut truth);
    write_file(&dir.join(TRUTH_FILE), truth.to_json_string()?.as_bytes())?;
    Ok(SynthSummary {
        dir: dir.to_path_buf(),
        frames: poses.len(),
        rooms: scene.rooms.len(),
        objects: truth.objects.len(),
        objects_seen: truth.objects.iter().filter(|o| o.is_seen()).count(),
        render_s,
    })
}

fn write_file(path: &Path, bytes: &[u8]) -> Result<()> {
    zing3d_io::write_atomic(path, bytes).map_err(|e| SynthError::io("write", path, e))
}
