//! Every sample reads with the right format, frame count and intrinsics.

use zing3d_datasets::{DatasetFormat, ReadOptions};

use crate::{data_dir, open, open_with};

struct Expect {
    name: &'static str,
    format: DatasetFormat,
    frames: usize,
    size: (u32, u32),
    k: (f64, f64, f64, f64),
}

const SAMPLES: &[Expect] = &[
    Expect {
        name: "replica_office0",
        format: DatasetFormat::Replica,
        frames: 4,
        size: (1200, 680),
        k: (600.0, 600.0, 599.5, 339.5),
    },
    Expect {
        name: "7scenes_redkitchen",
        format: DatasetFormat::SevenScenes,
        frames: 200,
        size: (640, 480),
        k: (585.0, 585.0, 320.0, 240.0),
    },
    Expect {
        name: "icl_livingroom1",
        format: DatasetFormat::Open3d,
        frames: 211,
        size: (640, 480),
        k: (525.0, 525.0, 319.5, 239.5),
    },
    Expect {
        name: "redwood_rgbd",
        format: DatasetFormat::Open3d,
        frames: 5,
        size: (640, 480),
        k: (525.0, 525.0, 319.5, 239.5),
    },
    Expect {
        name: "3dmatch_studyroom",
        format: DatasetFormat::SevenScenes,
        frames: 5,
        size: (640, 480),
        k: (570.342, 570.342, 320.0, 240.0),
    },
    Expect {
        name: "habitat_views",
        format: DatasetFormat::Habitat,
        frames: 4,
        size: (640, 480),
        // 90 degrees across the whole image (a symmetric frustum): the principal point is the middle of
        // the pixel grid, (W - 1) / 2, in pixel-centre coordinates.
        k: (320.0, 320.0, 319.5, 239.5),
    },
];

#[test]
fn every_sample_reads_with_its_frame_count_and_intrinsics() {
    for e in SAMPLES {
        let d = open(e.name);
        assert_eq!(d.format(), e.format, "{}", e.name);
        assert_eq!(d.len(), e.frames, "{}", e.name);
        let k = d.intrinsics();
        assert_eq!((k.width, k.height), e.size, "{}", e.name);
        for (got, want) in [(k.fx, e.k.0), (k.fy, e.k.1), (k.cx, e.k.2), (k.cy, e.k.3)] {
            assert!((got - want).abs() < 1e-3, "{}: {k:?}", e.name);
        }
        // The first and last frames decode, with depth in a plausible indoor range.
        for i in [0, d.len() - 1] {
            let f = d.load(i).unwrap_or_else(|err| panic!("{} frame {i}: {err}", e.name));
            assert_eq!(f.color.dimensions(), e.size, "{}", e.name);
            let s = f.depth.stats();
            assert!(s.valid_fraction > 0.5 && s.min_m > 0.05 && s.max_m < 20.0, "{}: {s:?}", e.name);
            assert!(f.world_from_camera.translation.vector.iter().all(|v| v.is_finite()));
        }
    }
}

#[test]
fn frame_names_follow_the_files() {
    let icl = open("icl_livingroom1");
    assert_eq!(icl.entries()[5].name, "00005");
    let kitchen = open("7scenes_redkitchen");
    assert_eq!(kitchen.entries()[20].name, "frame-000100");
    let replica = open("replica_office0");
    assert_eq!(replica.entries()[3].source_index, 3);
}

#[test]
fn read_options_select_frames() {
    let opts = ReadOptions { stride: 5, start: 10, end: Some(60), max_frames: Some(4), ..Default::default() };
    let d = open_with("icl_livingroom1", &opts);
    let names: Vec<&str> = d.entries().iter().map(|e| e.name.as_str()).collect();
    assert_eq!(names, ["00010", "00015", "00020", "00025"]);
    let every_fifth = open_with("icl_livingroom1", &ReadOptions { stride: 5, ..Default::default() });
    assert_eq!(every_fifth.len(), 43, "the reference 2D scene graphs cover 43 frames");
    assert!(
        zing3d_datasets::open(
            &data_dir().join("icl_livingroom1"),
            &ReadOptions { stride: 0, ..Default::default() }
        )
        .is_err()
    );
    assert!(
        zing3d_datasets::open(
            &data_dir().join("icl_livingroom1"),
            &ReadOptions { start: 300, ..Default::default() }
        )
        .is_err()
    );
}

#[test]
fn world_up_is_known_or_estimated() {
    use zing3d_geometry::nalgebra::Vector3;
    let up = |n: &str| open(n).world_up().up().into_inner();
    assert_eq!(up("replica_office0"), Vector3::z());
    assert_eq!(up("habitat_views"), Vector3::y());
    // 7-Scenes ships gravity-direction.txt; up is its opposite.
    let k = up("7scenes_redkitchen");
    assert!((k - Vector3::new(0.0089, -0.9044, -0.4265).normalize()).norm() < 1e-3);
    // ICL's world is its first camera, held level: up is -Y.
    assert_eq!(up("icl_livingroom1"), -Vector3::y());
}

#[test]
fn detection_refuses_unknown_folders() {
    let dir = tempfile::tempdir().unwrap();
    std::fs::write(dir.path().join("notes.txt"), "nothing here").unwrap();
    let err = zing3d_datasets::open(dir.path(), &ReadOptions::default()).unwrap_err().to_string();
    assert!(err.contains("no known dataset layout") && err.contains("replica"), "{err}");
    let err =
        zing3d_datasets::open(&dir.path().join("absent"), &ReadOptions::default()).unwrap_err().to_string();
    assert!(err.contains("absent"), "{err}");
}
