//! Guards the one-storey generator: a one-storey house is drawn with the same random draws in the
//! same order whatever else the generator learns, so measured figures stay comparable.

use crate::dataset::{SynthConfig, scene_and_trajectory};

/// FNV-1a over 64-bit words.
struct Fnv(u64);

impl Fnv {
    fn word(&mut self, w: u64) {
        for b in w.to_le_bytes() {
            self.0 = (self.0 ^ u64::from(b)).wrapping_mul(0x0100_0000_01B3);
        }
    }

    fn f(&mut self, v: f64) {
        self.word(v.to_bits());
    }
}

/// A hash of every solid, object, room, door and pose of a configuration.
fn fingerprint(cfg: &SynthConfig) -> u64 {
    let (scene, poses) = scene_and_trajectory(cfg);
    let mut h = Fnv(0xCBF2_9CE4_8422_2325);
    for c in &scene.cuboids {
        for v in [c.centre.x, c.centre.y, c.centre.z, c.half.x, c.half.y, c.half.z, c.yaw_rad] {
            h.f(v);
        }
        h.word(u64::from(c.instance));
        for a in c.material.albedo {
            h.word(u64::from(a.to_bits()));
        }
    }
    for o in &scene.objects {
        h.word(u64::from(o.id));
        h.word(o.room as u64);
        for v in [o.centre.x, o.centre.y, o.centre.z, o.half.x, o.half.y, o.half.z, o.yaw_rad] {
            h.f(v);
        }
        for b in o.label.bytes() {
            h.word(u64::from(b));
        }
    }
    for r in &scene.rooms {
        for v in [r.min[0], r.min[1], r.max[0], r.max[1], r.height_m] {
            h.f(v);
        }
        for b in r.room_type.name().bytes() {
            h.word(u64::from(b));
        }
    }
    for d in &scene.doors {
        h.word(d.rooms.0 as u64);
        h.word(d.rooms.1 as u64);
        for v in [d.centre.x, d.centre.y, d.centre.z] {
            h.f(v);
        }
    }
    for p in &poses {
        for v in p.to_homogeneous().iter() {
            h.f(*v);
        }
    }
    h.0
}

#[test]
fn one_storey_houses_are_drawn_as_before() {
    let cases = [(1, 4, 150), (3, 4, 150), (7, 2, 60), (11, 8, 200), (5, 5, 150)];
    let got: Vec<u64> = cases
        .iter()
        .map(|&(seed, rooms, frames)| {
            fingerprint(&SynthConfig { seed, rooms, frames, ..SynthConfig::default() })
        })
        .collect();
    println!("fingerprints: {got:#018x?}");
    let want: [u64; 5] = [
        0xbf65_25b3_1910_6ecf,
        0xd252_95dc_62cf_dd91,
        0x17c7_c17c_1c5f_a23f,
        0xc385_acaa_be7e_1a41,
        0x2714_eb1c_a2e2_b31a,
    ];
    assert_eq!(got, want);
}

#[test]
fn one_storey_datasets_are_written_as_before() {
    let dir = std::env::temp_dir().join(format!("zing3d-synth-regression-{}", std::process::id()));
    let cfg = SynthConfig { seed: 1, rooms: 4, frames: 12, width: 96, height: 72, ..SynthConfig::default() };
    crate::dataset::write_dataset(&cfg, &dir, &mut |_, _| {}).expect("written");
    let mut h = Fnv(0xCBF2_9CE4_8422_2325);
    for f in ["truth.json", "zing3d.toml", "rgb/000005.png", "depth/000005.png", "instance/000011.png"] {
        for b in std::fs::read(dir.join(f)).expect("file") {
            h.word(u64::from(b));
        }
    }
    let _ = std::fs::remove_dir_all(&dir);
    println!("dataset fingerprint: {:#018x}", h.0);
    assert_eq!(h.0, 0x4dff_6151_23ff_eed3);
}
