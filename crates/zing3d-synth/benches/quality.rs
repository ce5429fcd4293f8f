//! Graph quality against exact truth: 5 synthetic scenes (seeds 1-5, 4 rooms, 150 frames at 640x480)
//! built with the simulated VLM at default noise, then a noise sweep (0x, 1x, 2x, 4x) over the same
//! scenes. Prints the Table-I style table per scene, the targets and whether they are met.
//!
//! `cargo bench -p zing3d-synth --bench quality` (about 3 minutes on 2 cores)
//!
//! With `-- --ablation` it then builds the same scenes at default and 2x noise with the box-and-depth
//! grounding instead of segments, and each piece of segment grounding and association switched off in
//! turn (and the box-and-depth era's pieces all off), and prints what each buys: duplicates, wrong
//! merges, node precision, recall, object-count ratio and centroid error (about 15 minutes). The
//! box-and-depth pieces (carving, layer choice, view weights, ...) were ablated in their own time; see
//! `docs/mapping.md`.

use std::sync::Arc;

use zing3d_eval::{TruthEvalConfig, TruthReport, evaluate_truth, truth_table};
use zing3d_mapping::{GroundingKind, MappingConfig};
use zing3d_pipeline::BuildOptions;
use zing3d_synth::{SimProfile, SimVlm, SynthConfig, TRUTH_FILE, write_dataset};

const SEEDS: [u64; 5] = [1, 2, 3, 4, 5];
const NOISES: [f64; 4] = [0.0, 1.0, 2.0, 4.0];
const ABLATION_NOISES: [f64; 2] = [1.0, 2.0];

/// The engine with one piece switched off (or all of them).
fn variants() -> Vec<(&'static str, MappingConfig)> {
    let full = MappingConfig::default();
    let with = |f: &dyn Fn(&mut MappingConfig)| {
        let mut c = full.clone();
        f(&mut c);
        c
    };
    // Everything this benchmark's ablation switches, off at once (vocabulary and the fixed thresholds
    // stay): the engine before these pieces.
    let none = with(&|c| {
        c.grounding = GroundingKind::BoxDepth;
        c.centroid.method = zing3d_mapping::CentroidMethod::ChunkMedians;
        c.structure.enabled = false;
        c.multiview.carving = false;
        c.multiview.layer_agreement = false;
        c.multiview.view_weighting = false;
        c.association.proximity = false;
        c.association.uncertainty_tolerance = false;
        c.association.whole_chunk_veto = true;
        c.association.drop_same_surface = false;
        c.segments.support_surfaces = false;
    });
    vec![
        ("full (segment grounding)", full.clone()),
        ("box-depth grounding", with(&|c| c.grounding = GroundingKind::BoxDepth)),
        (
            "box-depth, chunk-median centroid (was)",
            with(&|c| {
                c.grounding = GroundingKind::BoxDepth;
                c.centroid.method = zing3d_mapping::CentroidMethod::ChunkMedians;
            }),
        ),
        ("- nesting by boxes", with(&|c| c.segments.nesting_margin = 0.0)),
        ("- background behind the front", with(&|c| c.segments.depth_extent_factor = 1.0e3)),
        ("- overlap over labels", with(&|c| c.association.overlap_over_labels = Some(false))),
        ("- healing pass", with(&|c| c.association.heal = false)),
        ("- parts one box held whole joined", with(&|c| c.association.join_held_whole = false)),
        ("- wall planes", with(&|c| c.segments.wall_planes = false)),
        ("- tall walls", with(&|c| c.segments.tall_walls = false)),
        ("- wall lines", with(&|c| c.structure.wall_lines = false)),
        ("- structure behind thin things", with(&|c| c.segments.structure_front_m = 1.0e3)),
        ("- parts apart (largest cluster only)", with(&|c| c.segments.part_share = 1.0)),
        ("- support surfaces", with(&|c| c.segments.support_surfaces = false)),
        ("- confirmation", with(&|c| c.confirm.enabled = false)),
        ("none of the above", none),
    ]
}

fn build(
    dataset: &std::path::Path,
    out: &std::path::Path,
    noise: f64,
    mapping: &MappingConfig,
) -> (TruthReport, zing3d_synth::SimReport, f64) {
    let sim = Arc::new(SimVlm::open(dataset, SimProfile::with_noise(noise, 0)).expect("sim"));
    let vlm = zing3d_vlm::VlmConfig::default().resolve_sim().expect("config");
    let options = BuildOptions {
        backend: Some(Arc::clone(&sim) as Arc<dyn zing3d_vlm::VlmBackend>),
        write_viewer: false,
        cancel: None,
        mapping: mapping.clone(),
        ..BuildOptions::new(dataset.to_path_buf(), out.to_path_buf(), vlm)
    };
    let summary = zing3d_pipeline::build(&options, &mut |_| {}).expect("build");
    let graph = zing3d_graph::SceneGraph::from_json_str(
        &std::fs::read_to_string(&summary.graph_path).expect("graph"),
    )
    .expect("graph json");
    let truth = zing3d_eval::SceneTruth::load(&dataset.join(TRUTH_FILE)).expect("truth");
    let mut report = evaluate_truth(&graph, &truth, &TruthEvalConfig::default());
    let sim_report = sim.report();
    report.sim_chunk_precision = Some(sim_report.chunk_precision);
    (report, sim_report, summary.wall_time_s)
}

fn main() {
    let root = tempfile::tempdir().expect("tempdir");
    let mut rows: Vec<(f64, u64, TruthReport, zing3d_synth::SimReport, f64)> = Vec::new();
    for seed in SEEDS {
        let dataset = root.path().join(format!("scene{seed}"));
        let s = write_dataset(&SynthConfig { seed, ..SynthConfig::default() }, &dataset, &mut |_, _| {})
            .expect("synth");
        println!(
            "seed {seed}: {} rooms, {} objects ({} seen), rendered in {:.1} s",
            s.rooms, s.objects, s.objects_seen, s.render_s
        );
        for noise in NOISES {
            let out = root.path().join(format!("out{seed}-{noise}"));
            let (report, sim, secs) = build(&dataset, &out, noise, &MappingConfig::default());
            rows.push((noise, seed, report, sim, secs));
        }
    }
    for noise in NOISES {
        let table: Vec<(String, &TruthReport)> =
            rows.iter().filter(|r| r.0 == noise).map(|r| (format!("seed {}", r.1), &r.2)).collect();
        println!("\nnoise {noise}x");
        println!("{}", truth_table(&table));
        let sims: Vec<&zing3d_synth::SimReport> =
            rows.iter().filter(|r| r.0 == noise).map(|r| &r.3).collect();
        let visible: usize = sims.iter().map(|s| s.visible).sum();
        let missed: usize = sims.iter().map(|s| s.missed).sum();
        let halluc: usize = sims.iter().map(|s| s.hallucinated).sum();
        let secs: Vec<f64> = rows.iter().filter(|r| r.0 == noise).map(|r| r.4).collect();
        println!(
            "sim: missed {missed} of {visible} visible chunk objects ({:.1}%), {halluc} hallucinated, {:.1} s per build (median)",
            100.0 * missed as f64 / visible.max(1) as f64,
            median(secs)
        );
        let reports: Vec<&TruthReport> = rows.iter().filter(|r| r.0 == noise).map(|r| &r.2).collect();
        let per_seed = |f: fn(&TruthReport) -> usize| {
            reports.iter().map(|r| f(r).to_string()).collect::<Vec<_>>().join("/")
        };
        println!(
            "rooms: {} room nodes ({} of them empty) for {} true rooms, per seed",
            per_seed(|r| r.room_nodes),
            per_seed(|r| r.empty_room_nodes),
            per_seed(|r| r.truth_rooms)
        );
        let per_seed_f = |f: fn(&TruthReport) -> Option<f64>| {
            reports
                .iter()
                .map(|r| f(r).map_or("-".into(), |v| format!("{v:.2}")))
                .collect::<Vec<_>>()
                .join("/")
        };
        println!(
            "rooms from the map: count {} for {}, IoU median {}, types {}, doorways P {} R {}, objects in the right room {}",
            per_seed(|r| r.room_count),
            per_seed(|r| r.truth_room_count),
            per_seed_f(|r| r.room_iou_median),
            per_seed_f(|r| r.room_type_precision),
            per_seed_f(|r| r.doorway_precision),
            per_seed_f(|r| r.doorway_recall),
            per_seed_f(|r| r.object_in_room_accuracy),
        );
    }
    let default: Vec<&TruthReport> = rows.iter().filter(|r| r.0 == 1.0).map(|r| &r.2).collect();
    let mean = |f: &dyn Fn(&TruthReport) -> Option<f64>| {
        let v: Vec<f64> = default.iter().filter_map(|r| f(r)).collect();
        if v.is_empty() { f64::NAN } else { v.iter().sum::<f64>() / v.len() as f64 }
    };
    let dup: Vec<usize> = default.iter().map(|r| r.duplicates).collect();
    let check = |name: &str, ok: bool, value: String| {
        println!("  {name:<40} {value:<24} {}", if ok { "met" } else { "NOT met" })
    };
    println!("\ntargets over seeds {SEEDS:?} at default noise (means):");
    let np = mean(&|r| r.node_precision);
    check("node precision >= 0.97", np >= 0.97, format!("{np:.3}"));
    check(
        "duplicates <= 1 per scene, 0 in >= 4 of 5",
        dup.iter().all(|&d| d <= 1) && dup.iter().filter(|&&d| d == 0).count() >= 4,
        format!("{dup:?}"),
    );
    let ep = mean(&|r| r.edge_precision);
    check("edge precision >= 0.96", ep >= 0.96, format!("{ep:.3}"));
    let rp = mean(&|r| r.room_precision);
    check("room precision >= 0.95", rp >= 0.95, format!("{rp:.3}"));
    let ce = mean(&|r| r.centroid_error_median_m);
    check("median centroid error <= 0.05 m", ce <= 0.05, format!("{ce:.3} m"));
    let cr = mean(&|r| r.object_count_ratio);
    check("object-count ratio in 0.95..1.05", (0.95..=1.05).contains(&cr), format!("{cr:.2}"));
    let rc = mean(&|r| r.recall);
    check("recall >= 0.93", rc >= 0.93, format!("{rc:.3}"));
    let iou = mean(&|r| r.room_iou_median);
    check("room polygon IoU median >= 0.8", iou >= 0.8, format!("{iou:.3}"));
    let exact = default.iter().filter(|r| r.room_count == r.truth_room_count).count();
    check("room count exact in >= 4 of 5", exact >= 4, format!("{exact} of {}", default.len()));
    let (dp, dr) = (mean(&|r| r.doorway_precision), mean(&|r| r.doorway_recall));
    check("doorway precision and recall >= 0.9", dp >= 0.9 && dr >= 0.9, format!("{dp:.3} / {dr:.3}"));
    let oir = mean(&|r| r.object_in_room_accuracy);
    check("object-in-room accuracy >= 0.97", oir >= 0.97, format!("{oir:.3}"));
    let tp = mean(&|r| r.room_type_precision);
    check("room type precision >= 0.95", tp >= 0.95, format!("{tp:.3}"));
    let double: Vec<&TruthReport> = rows.iter().filter(|r| r.0 == 2.0).map(|r| &r.2).collect();
    let np2 = double.iter().filter_map(|r| r.node_precision).sum::<f64>() / double.len().max(1) as f64;
    let dup2: Vec<usize> = double.iter().map(|r| r.duplicates).collect();
    println!("targets at 2x noise:");
    check("node precision >= 0.90", np2 >= 0.90, format!("{np2:.3}"));
    check("duplicates <= 3 per scene", dup2.iter().all(|&d| d <= 3), format!("{dup2:?}"));
    if std::env::args().any(|a| a == "--ablation") {
        ablation(root.path());
    }
}

/// Each piece off in turn, over the same scenes.
fn ablation(root: &std::path::Path) {
    println!("\nablation over seeds {SEEDS:?} (sums of duplicates and wrong merges; means of the rest)");
    println!(
        "{:<38} {:>5} {:>5} {:>6} {:>6} {:>6} {:>7} | {:>5} {:>5} {:>6} {:>6} {:>6} {:>7}",
        "engine",
        "dup",
        "wrong",
        "prec",
        "recall",
        "count",
        "cent cm",
        "dup",
        "wrong",
        "prec",
        "recall",
        "count",
        "cent cm"
    );
    println!("{:<38} {:^45} | {:^45}", "", "default noise", "2x noise");
    for (name, mapping) in variants() {
        let mut line = format!("{name:<38}");
        for noise in ABLATION_NOISES {
            let reports: Vec<TruthReport> = SEEDS
                .iter()
                .map(|seed| {
                    let dataset = root.join(format!("scene{seed}"));
                    let out = root.join(format!("ablation-{seed}-{noise}"));
                    let _ = std::fs::remove_dir_all(&out);
                    build(&dataset, &out, noise, &mapping).0
                })
                .collect();
            let mean = |f: &dyn Fn(&TruthReport) -> Option<f64>| {
                let v: Vec<f64> = reports.iter().filter_map(f).collect();
                if v.is_empty() { f64::NAN } else { v.iter().sum::<f64>() / v.len() as f64 }
            };
            let dup: usize = reports.iter().map(|r| r.duplicates).sum();
            let wrong: usize = reports.iter().map(|r| r.wrong_merges).sum();
            line += &format!(
                " {dup:>5} {wrong:>5} {:>6.3} {:>6.3} {:>6.2} {:>7.1}",
                mean(&|r| r.node_precision),
                mean(&|r| r.recall),
                mean(&|r| r.object_count_ratio),
                100.0 * mean(&|r| r.centroid_error_median_m)
            );
            if noise != ABLATION_NOISES[ABLATION_NOISES.len() - 1] {
                line += " |";
            }
        }
        println!("{line}");
    }
}

fn median(mut v: Vec<f64>) -> f64 {
    v.sort_by(f64::total_cmp);
    v.get(v.len() / 2).copied().unwrap_or(f64::NAN)
}
