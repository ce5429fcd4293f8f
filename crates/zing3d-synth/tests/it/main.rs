//! Integration tests of the synthetic scenes: the dataset reads like any other layout, depth and poses
//! agree by reprojection, the truth matches what was rendered, and the simulated VLM's answers go
//! through the real parser with the documented noise.
#![allow(clippy::unwrap_used)] // a test or bench fails loudly on a broken fixture

mod revisit;
mod rooms;
mod tokens;

use std::sync::OnceLock;

use zing3d_datasets::ReadOptions;
use zing3d_eval::SceneTruth;
use zing3d_synth::{SimProfile, SimVlm, SynthConfig, TRUTH_FILE, write_dataset};
use zing3d_vlm::{BoxConvention, ImageSizes, ParseContext, parse_chunk_answer};

/// One small dataset shared by the tests (rendering is the slow part).
fn dataset() -> &'static std::path::Path {
    static DIR: OnceLock<tempfile::TempDir> = OnceLock::new();
    DIR.get_or_init(|| {
        let dir = tempfile::tempdir().unwrap();
        let cfg =
            SynthConfig { seed: 5, rooms: 3, frames: 40, width: 160, height: 120, ..SynthConfig::default() };
        let s = write_dataset(&cfg, dir.path(), &mut |_, _| {}).unwrap();
        assert_eq!(s.frames, 40);
        dir
    })
    .path()
}

#[test]
fn the_dataset_reads_as_a_manifest_with_instances_and_z_up() {
    let ds = zing3d_datasets::open(dataset(), &ReadOptions::default()).unwrap();
    assert_eq!(ds.format(), zing3d_datasets::DatasetFormat::Manifest);
    assert_eq!(ds.len(), 40);
    assert_eq!((ds.intrinsics().width, ds.intrinsics().height), (160, 120));
    let up = ds.world_up();
    assert!((up.height_of(&zing3d_geometry::nalgebra::Vector3::z()) - 1.0).abs() < 1e-9);
    let f = ds.load(3).unwrap();
    let ids = f.instances.expect("instance ids");
    assert_eq!(ids.len(), 160 * 120);
    assert!(ids.iter().any(|&i| i > 0));
    // Depth: metres, from about 0.1 m to the far walls, mostly valid indoors.
    let valid = f.depth.as_slice().iter().filter(|&&d| d > 0.0).count();
    assert!(valid as f64 > 0.8 * (160.0 * 120.0), "{valid}");
    assert!(f.depth.as_slice().iter().all(|&d| d == 0.0 || (0.05..9.0).contains(&d)));
}

#[test]
fn depth_and_poses_agree_by_reprojection_between_frames() {
    let ds = zing3d_datasets::open(dataset(), &ReadOptions::default()).unwrap();
    let (a, b) = (ds.load(10).unwrap(), ds.load(12).unwrap());
    let right = median_error(&a, &b, &(b.world_from_camera.inverse() * a.world_from_camera));
    // Reading the poses the wrong way round (camera_from_world) must be clearly worse.
    let wrong = median_error(&a, &b, &(b.world_from_camera * a.world_from_camera.inverse()));
    println!("median reprojection error {right:.4} m; with inverted poses {wrong:.4} m");
    // At 160x120 a pixel spans about 1.5 cm at 2 m: a centimetre or so is the rounding of the lookup.
    assert!(right < 0.03, "median {right}");
    assert!(wrong > 5.0 * right, "inverted poses {wrong} vs {right}");
}

fn median_error(
    a: &zing3d_datasets::Frame,
    b: &zing3d_datasets::Frame,
    b_from_a: &zing3d_geometry::Pose,
) -> f64 {
    let k = a.intrinsics;
    let mut errors = Vec::new();
    for v in (0..k.height).step_by(3) {
        for u in (0..k.width).step_by(3) {
            let d = a.depth.get(u, v).unwrap_or(0.0);
            if d <= 0.0 {
                continue;
            }
            let p = zing3d_geometry::nalgebra::Point3::new(
                (f64::from(u) - k.cx) / k.fx * f64::from(d),
                (f64::from(v) - k.cy) / k.fy * f64::from(d),
                f64::from(d),
            );
            let q = b_from_a * p;
            if q.z <= 0.1 {
                continue;
            }
            let (ub, vb) = (k.fx * q.x / q.z + k.cx, k.fy * q.y / q.z + k.cy);
            let (ui, vi) = (ub.round(), vb.round());
            if ui < 0.0 || vi < 0.0 || ui >= f64::from(k.width) || vi >= f64::from(k.height) {
                continue;
            }
            let db = f64::from(b.depth.get(ui as u32, vi as u32).unwrap_or(0.0));
            if db > 0.0 {
                errors.push((db - q.z).abs());
            }
        }
    }
    errors.sort_by(f64::total_cmp);
    if errors.len() < 100 {
        return f64::INFINITY;
    }
    errors[errors.len() / 2]
}

#[test]
fn truth_lists_rooms_objects_and_relations_that_match_the_renders() {
    let truth = SceneTruth::load(&dataset().join(TRUTH_FILE)).unwrap();
    assert_eq!(truth.rooms.len(), 3);
    assert!(truth.objects.len() >= 12, "{}", truth.objects.len());
    // Rooms are joined by doors into one connected floor.
    assert!(truth.rooms.iter().all(|r| !r.adjacent.is_empty()));
    // Objects resting on others are related "on top of" or "inside" their support.
    for o in truth.objects.iter().filter(|o| o.resting_on.is_some()) {
        let p = o.resting_on.unwrap();
        assert!(truth.relations.iter().any(|r| r.subject == o.id && r.object == p), "object {}", o.id);
        let support = truth.object(p).unwrap();
        assert!(o.aabb_min[2] >= support.aabb_min[2] && o.aabb_min[2] <= support.aabb_max[2] + 1e-6);
    }
    // Seen-surface centroids lie inside (or on) their boxes.
    for o in truth.objects.iter().filter(|o| o.is_seen()) {
        for a in 0..3 {
            assert!(
                o.centroid[a] >= o.aabb_min[a] - 0.03 && o.centroid[a] <= o.aabb_max[a] + 0.03,
                "object {}",
                o.id
            );
        }
    }
    // Several instances of one class exist somewhere across seeds; here at least two objects share a label
    // or the scene has near-alike labels.
    let labels: Vec<&str> = truth.objects.iter().map(|o| o.label.as_str()).collect();
    assert!(labels.iter().any(|l| labels.iter().filter(|m| *m == l).count() > 1));
}

#[test]
fn same_seed_same_scene_and_other_seed_another() {
    let cfg = SynthConfig { seed: 9, rooms: 5, frames: 10, ..SynthConfig::default() };
    let (a, pa) = zing3d_synth::scene_and_trajectory(&cfg);
    let (b, pb) = zing3d_synth::scene_and_trajectory(&cfg);
    assert_eq!(a.cuboids, b.cuboids);
    assert_eq!(pa, pb);
    let (c, _) = zing3d_synth::scene_and_trajectory(&SynthConfig { seed: 10, ..cfg });
    assert_ne!(a.cuboids, c.cuboids);
    // Dining rooms hold four identical chairs when the generator placed the set.
    for seed in 0..8 {
        let (s, _) = zing3d_synth::scene_and_trajectory(&SynthConfig {
            seed,
            rooms: 8,
            frames: 2,
            ..SynthConfig::default()
        });
        let chairs: Vec<_> = s.objects.iter().filter(|o| o.label == "dining chair").collect();
        if chairs.len() >= 4 {
            assert!(chairs.iter().all(|c| c.colour == chairs[0].colour));
            return;
        }
    }
    panic!("no seed of 0..8 with 8 rooms placed a dining set with four chairs");
}

#[test]
fn synth_writes_the_same_files_on_every_run_of_a_seed() {
    // Issue 22, item 25: three runs of one seed gave three truth.json (centroids summed in a set's
    // order differed in their last digits).
    let cfg = SynthConfig { seed: 7, rooms: 2, frames: 12, width: 96, height: 72, ..SynthConfig::default() };
    let files = |dir: &std::path::Path| -> Vec<(String, Vec<u8>)> {
        let mut out = Vec::new();
        for sub in ["", "rgb", "depth", "instance"] {
            let mut names: Vec<_> = std::fs::read_dir(dir.join(sub))
                .unwrap()
                .map(|e| e.unwrap().path())
                .filter(|p| p.is_file())
                .collect();
            names.sort();
            out.extend(names.into_iter().map(|p| (p.display().to_string(), std::fs::read(&p).unwrap())));
        }
        out
    };
    let runs: Vec<Vec<(String, Vec<u8>)>> = (0..3)
        .map(|_| {
            let dir = tempfile::tempdir().unwrap();
            write_dataset(&cfg, dir.path(), &mut |_, _| {}).unwrap();
            files(dir.path())
                .into_iter()
                .map(|(p, b)| (p.replace(&dir.path().display().to_string(), ""), b))
                .collect()
        })
        .collect();
    assert!(runs[0].iter().any(|(p, _)| p.ends_with(TRUTH_FILE)));
    for other in &runs[1..] {
        assert_eq!(runs[0].len(), other.len());
        for ((pa, a), (pb, b)) in runs[0].iter().zip(other) {
            assert_eq!(pa, pb);
            assert!(a == b, "{pa} differs between two runs of one seed");
        }
    }
}

#[test]
fn reference_answers_of_chunks_of_no_frames_are_refused() {
    // Issue 22, item 25: `synth --chunk 0 --answers` wrote one-frame chunks.
    let out = tempfile::tempdir().unwrap();
    let e =
        zing3d_synth::write_reference_answers(dataset(), 0, SimProfile::default(), out.path()).unwrap_err();
    assert!(e.to_string().contains("at least 1 frame"), "{e}");
    assert_eq!(std::fs::read_dir(out.path()).unwrap().count(), 0, "nothing written");
}

fn parse(
    sim: &SimVlm,
    chunk: usize,
    names: &[String],
    attempt: u64,
) -> Result<zing3d_vlm::ChunkGraph, zing3d_vlm::Error> {
    let text = sim.answer(chunk, names, attempt).unwrap();
    let sizes = vec![ImageSizes::unscaled(160, 120); names.len()];
    parse_chunk_answer(
        &text,
        &ParseContext {
            chunk_index: chunk,
            frame_names: names,
            sizes: &sizes,
            convention: BoxConvention::GeminiYxyx1000,
            limits: zing3d_vlm::AnswerLimits::default(),
            masks: false,
        },
    )
}

#[test]
fn ideal_sim_answers_list_every_visible_object_with_tight_boxes() {
    let sim = SimVlm::open(dataset(), SimProfile::with_noise(0.0, 1)).unwrap();
    let ds = zing3d_datasets::open(dataset(), &ReadOptions::default()).unwrap();
    let names: Vec<String> = ds.entries()[0..10].iter().map(|e| e.name.clone()).collect();
    let graph = parse(&sim, 0, &names, 0).unwrap();
    assert!(!graph.objects.is_empty());
    let truth = SceneTruth::load(&dataset().join(TRUTH_FILE)).unwrap();
    for o in &graph.objects {
        assert!(
            truth.objects.iter().any(|t| t.label == o.label),
            "noise 0 uses canonical labels: {}",
            o.label
        );
    }
    let report = sim.report();
    assert_eq!(report.missed, 0);
    assert_eq!(report.hallucinated, 0);
    assert!((report.chunk_precision - 1.0).abs() < 1e-12);
    // Every box holds the object's visible pixels: check one view against the instance image.
    let f = ds.load(0).unwrap();
    let ids = f.instances.unwrap();
    for o in graph.objects.iter() {
        for v in o.views.iter().filter(|v| v.frame == 0) {
            let t = truth.objects.iter().find(|t| t.label == o.label).unwrap();
            let inside = ids.iter().enumerate().filter(|&(px, &id)| {
                id == t.id && {
                    let (x, y) = ((px % 160) as f64, (px / 160) as f64);
                    x >= v.box_px.x_min - 2.0
                        && x <= v.box_px.x_max + 2.0
                        && y >= v.box_px.y_min - 2.0
                        && y <= v.box_px.y_max + 2.0
                }
            });
            let total = ids.iter().filter(|&&id| id == t.id).count();
            // Several instances may share a label; the box holds all pixels of at least the one it is of.
            if truth.objects.iter().filter(|x| x.label == o.label).count() == 1 {
                assert_eq!(inside.count(), total, "{}", o.label);
            }
        }
    }
}

#[test]
fn default_noise_misses_invents_and_loosens_and_is_seeded() {
    let ds = zing3d_datasets::open(dataset(), &ReadOptions::default()).unwrap();
    let names: Vec<String> = ds.entries().iter().map(|e| e.name.clone()).collect();
    let run = |seed| {
        let sim = SimVlm::open(dataset(), SimProfile::with_noise(4.0, seed)).unwrap();
        let texts: Vec<String> =
            names.chunks(10).enumerate().map(|(c, n)| sim.answer(c, n, 1).unwrap()).collect();
        (texts, sim.report())
    };
    let (a, ra) = run(3);
    let (b, _) = run(3);
    assert_eq!(a, b, "same seed, same answers");
    let (c, _) = run(4);
    assert_ne!(a, c);
    assert!(ra.missed > 0, "{ra:?}");
    assert!(ra.chunk_precision < 1.0, "{ra:?}");
    // A first attempt may be truncated; the retry (attempt 1) never is, and parses.
    for (ci, n) in names.chunks(10).enumerate() {
        let sim = SimVlm::open(dataset(), SimProfile::with_noise(1.0, 7)).unwrap();
        parse(&sim, ci, n, 1).unwrap();
    }
}

#[test]
fn sim_refuses_a_dataset_without_truth() {
    let dir = tempfile::tempdir().unwrap();
    let err = SimVlm::open(dir.path(), SimProfile::default()).unwrap_err();
    assert!(err.to_string().contains("truth.json"), "{err}");
    assert!(SimVlm::open(dataset(), SimProfile::with_noise(-1.0, 0)).is_err());
}

#[test]
fn reference_answers_replay_and_their_inventory_is_valid() {
    let out = tempfile::tempdir().unwrap();
    zing3d_synth::write_reference_answers(dataset(), 10, SimProfile::default(), out.path()).unwrap();
    let chunks = zing3d_eval::load_reference_chunks(out.path()).unwrap();
    assert_eq!(chunks.len(), 4);
    let inventory = zing3d_eval::Inventory::load(&out.path().join("inventory.json")).unwrap();
    let listed: usize = chunks.iter().map(|(_, c)| c.objects.len()).sum();
    let members: usize = inventory.objects().iter().map(|o| o.members.len()).sum();
    assert_eq!(listed, members);
}
