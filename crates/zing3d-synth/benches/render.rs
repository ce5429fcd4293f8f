//! Renderer throughput: frames per second at 320x240 and 640x480 over a 4-room scene's trajectory
//! (colour, depth and instance ids; no file writing). Target: at least 20 frames/s at 320x240.
//!
//! `cargo bench -p zing3d-synth --bench render`

use std::time::Instant;

use zing3d_synth::{RenderConfig, Renderer, SynthConfig, scene_and_trajectory};

const FRAMES: usize = 60;
const SIZES: [(u32, u32); 2] = [(320, 240), (640, 480)];
const RUNS: usize = 5;

fn main() {
    let cfg = SynthConfig { rooms: 4, frames: FRAMES, ..SynthConfig::default() };
    let (scene, poses) = scene_and_trajectory(&cfg);
    println!(
        "scene: {} rooms, {} objects, {} cuboids; {FRAMES} frames per run, one thread",
        scene.rooms.len(),
        scene.objects.len(),
        scene.cuboids.len()
    );
    for (w, h) in SIZES {
        let k = SynthConfig { width: w, height: h, ..cfg.clone() }.intrinsics().expect("valid size");
        let renderer = Renderer::new(&scene, RenderConfig::default());
        let mut fps = Vec::new();
        for _ in 0..RUNS {
            let t = Instant::now();
            let mut lit = 0usize;
            for (f, pose) in poses.iter().enumerate() {
                let view = renderer.render(&k, pose, f as u64);
                lit += view.instances.iter().filter(|&&i| i != 0).count();
            }
            fps.push(FRAMES as f64 / t.elapsed().as_secs_f64());
            std::hint::black_box(lit);
        }
        fps.sort_by(f64::total_cmp);
        println!(
            "{w}x{h}: median {:.1} frames/s (range {:.1}-{:.1}, {RUNS} runs){}",
            fps[RUNS / 2],
            fps[0],
            fps[RUNS - 1],
            if w == 320 {
                format!("; target >= 20: {}", if fps[RUNS / 2] >= 20.0 { "met" } else { "NOT met" })
            } else {
                String::new()
            }
        );
    }
}
