//! Bad input gives a clear error naming the file and frame, or (lenient) a skipped frame; never a panic.

use std::path::Path;

use zing3d_datasets::{DatasetError, ReadOptions};

use crate::data_dir;

/// Copies a few 7-Scenes frames into a temporary 7-Scenes layout.
fn small_seven_scenes(dir: &Path, frames: &[&str]) {
    let src = data_dir().join("7scenes_redkitchen");
    std::fs::copy(src.join("camera-intrinsics.txt"), dir.join("camera-intrinsics.txt")).unwrap();
    for f in frames {
        for ext in ["color.jpg", "depth.png", "pose.txt"] {
            std::fs::copy(src.join(format!("frames/frame-{f}.{ext}")), dir.join(format!("frame-{f}.{ext}")))
                .unwrap();
        }
    }
}

#[test]
fn nan_pose_is_an_error_naming_the_frame_or_skipped_when_lenient() {
    let dir = tempfile::tempdir().unwrap();
    small_seven_scenes(dir.path(), &["000000", "000005", "000010"]);
    std::fs::write(dir.path().join("frame-000005.pose.txt"), "nan 0 0 0\n0 1 0 0\n0 0 1 0\n0 0 0 1\n")
        .unwrap();
    let err = zing3d_datasets::open(dir.path(), &ReadOptions::default()).unwrap_err();
    assert!(matches!(err, DatasetError::BadFrame { frame: 5, .. }), "{err}");
    assert!(err.to_string().contains("frame-000005"), "{err}");
    let lenient =
        zing3d_datasets::open(dir.path(), &ReadOptions { lenient: true, ..Default::default() }).unwrap();
    assert_eq!(lenient.len(), 2);
    let skipped: Vec<String> = lenient.skipped().map(ToString::to_string).collect();
    assert!(skipped.len() == 1 && skipped[0].contains("frame 5"), "{skipped:?}");
}

#[test]
fn a_lenient_skip_while_indexing_keeps_its_place_in_the_selection() {
    use zing3d_datasets::SelectedFrame;
    let dir = tempfile::tempdir().unwrap();
    small_seven_scenes(dir.path(), &["000000", "000005", "000010", "000015"]);
    std::fs::write(dir.path().join("frame-000005.pose.txt"), "1e3 0 0 0\n0 1 0 0\n0 0 1 0\n0 0 0 1\n")
        .unwrap();
    std::fs::remove_file(dir.path().join("frame-000010.depth.png")).unwrap();
    let options = ReadOptions { lenient: true, ..Default::default() };
    let d = zing3d_datasets::open(dir.path(), &options).unwrap();
    // Frame 5's pose is not rigid; frame 10's depth file is missing (7-Scenes pairs files by name,
    // so the missing file surfaces when the frame is read, a gap in its chunk too).
    let places: Vec<String> = d
        .selection()
        .into_iter()
        .map(|s| match s {
            SelectedFrame::Indexed(i) => d.entries()[i].name.clone(),
            SelectedFrame::Skipped(f) => format!("gap {}", f.name),
        })
        .collect();
    assert_eq!(places, ["frame-000000", "gap frame-000005", "frame-000010", "frame-000015"]);
    assert_eq!(d.len(), 3);
    // max_frames counts places of the selection, gaps included: the chunking does not depend on skips.
    let d = zing3d_datasets::open(dir.path(), &ReadOptions { max_frames: Some(2), ..options }).unwrap();
    assert_eq!((d.selection().len(), d.len()), (2, 1));
}

#[test]
fn corrupt_and_missing_images_name_the_file() {
    let dir = tempfile::tempdir().unwrap();
    small_seven_scenes(dir.path(), &["000000", "000005", "000010"]);
    let depth = dir.path().join("frame-000005.depth.png");
    let bytes = std::fs::read(&depth).unwrap();
    std::fs::write(&depth, &bytes[..bytes.len() / 3]).unwrap(); // truncated PNG
    std::fs::remove_file(dir.path().join("frame-000010.color.jpg")).unwrap();
    std::fs::write(dir.path().join("frame-000010.color.png"), b"not an image").unwrap();
    let d = zing3d_datasets::open(dir.path(), &ReadOptions::default()).unwrap();
    assert!(d.load(0).is_ok());
    let e1 = d.load(1).unwrap_err().to_string();
    assert!(e1.contains("frame-000005.depth.png"), "{e1}");
    let e2 = d.load(2).unwrap_err().to_string();
    assert!(e2.contains("frame-000010.color.png"), "{e2}");
    // Strict iteration yields the errors in place; lenient iteration skips them and keeps the good frame.
    assert_eq!(d.frames().filter(|f| f.is_err()).count(), 2);
    let lenient =
        zing3d_datasets::open(dir.path(), &ReadOptions { lenient: true, ..Default::default() }).unwrap();
    let ok: Vec<String> = lenient.frames().map(|f| f.unwrap().name).collect();
    assert_eq!(ok, ["frame-000000"]);
    // A deleted depth file.
    std::fs::remove_file(dir.path().join("frame-000000.depth.png")).unwrap();
    let e3 = d.load(0).unwrap_err().to_string();
    assert!(e3.contains("frame-000000.depth.png"), "{e3}");
}

#[test]
fn wrong_image_size_is_a_frame_error() {
    let dir = tempfile::tempdir().unwrap();
    small_seven_scenes(dir.path(), &["000000", "000005"]);
    let small =
        image::ImageBuffer::<image::Luma<u16>, _>::from_raw(320, 240, vec![1000u16; 320 * 240]).unwrap();
    small.save(dir.path().join("frame-000005.depth.png")).unwrap();
    let d = zing3d_datasets::open(dir.path(), &ReadOptions::default()).unwrap();
    let err = d.load(1).unwrap_err();
    assert!(
        matches!(err, DatasetError::BadFrame { frame: 5, .. }) && err.to_string().contains("320x240"),
        "{err}"
    );
    // 8-bit depth is refused rather than silently misread.
    image::GrayImage::new(640, 480).save(dir.path().join("frame-000005.depth.png")).unwrap();
    let err = d.load(1).unwrap_err().to_string();
    assert!(err.contains("16-bit"), "{err}");
}

#[test]
fn malformed_trajectory_and_camera_files() {
    let src = data_dir().join("redwood_rgbd");
    let dir = tempfile::tempdir().unwrap();
    for sub in ["color", "depth"] {
        std::fs::create_dir_all(dir.path().join(sub)).unwrap();
        for e in std::fs::read_dir(src.join(sub)).unwrap() {
            let e = e.unwrap();
            std::fs::copy(e.path(), dir.path().join(sub).join(e.file_name())).unwrap();
        }
    }
    let log = std::fs::read_to_string(src.join("trajectory.log")).unwrap();
    let mut lines: Vec<&str> = log.lines().collect();
    lines.truncate(lines.len() - 2); // cut the last matrix short
    std::fs::write(dir.path().join("trajectory.log"), lines.join("\n")).unwrap();
    let err = zing3d_datasets::open(dir.path(), &ReadOptions::default()).unwrap_err().to_string();
    assert!(err.contains("trajectory.log") && err.contains("multiple of 5"), "{err}");
    std::fs::write(dir.path().join("trajectory.log"), log.replacen("0.0 0.0 0.0 1.0", "0.0 0.0 zero 1.0", 1))
        .unwrap();
    let err = zing3d_datasets::open(dir.path(), &ReadOptions::default()).unwrap_err().to_string();
    assert!(err.contains("trajectory.log:") && err.contains("zero"), "{err}");
    std::fs::write(dir.path().join("trajectory.log"), &log).unwrap();
    std::fs::write(
        dir.path().join("camera.json"),
        "{\"width\": 640, \"height\": 480, \"intrinsic_matrix\": [1, 2]}",
    )
    .unwrap();
    let err = zing3d_datasets::open(dir.path(), &ReadOptions::default()).unwrap_err().to_string();
    assert!(err.contains("camera.json") && err.contains("9 numbers"), "{err}");
}

/// Copies the Redwood sample (Open3D layout) into `dir`.
fn redwood_copy(dir: &Path) {
    let src = data_dir().join("redwood_rgbd");
    for sub in ["color", "depth"] {
        std::fs::create_dir_all(dir.join(sub)).unwrap();
        for e in std::fs::read_dir(src.join(sub)).unwrap() {
            let e = e.unwrap();
            std::fs::copy(e.path(), dir.join(sub).join(e.file_name())).unwrap();
        }
    }
    std::fs::copy(src.join("trajectory.log"), dir.join("trajectory.log")).unwrap();
}

#[test]
fn truncated_jpeg_is_a_frame_error_or_skipped_when_lenient() {
    let dir = tempfile::tempdir().unwrap();
    small_seven_scenes(dir.path(), &["000000", "000005"]);
    let color = dir.path().join("frame-000005.color.jpg");
    let bytes = std::fs::read(&color).unwrap();
    std::fs::write(&color, &bytes[..bytes.len() * 2 / 3]).unwrap();
    // The decoder fills the missing part with grey and says nothing: the reader must notice.
    let d = zing3d_datasets::open(dir.path(), &ReadOptions::default()).unwrap();
    assert!(d.load(0).is_ok());
    let err = d.load(1).unwrap_err();
    assert!(
        matches!(err, DatasetError::BadFrame { frame: 5, .. }) && err.to_string().contains("truncated JPEG"),
        "{err}"
    );
    let lenient =
        zing3d_datasets::open(dir.path(), &ReadOptions { lenient: true, ..Default::default() }).unwrap();
    let names: Vec<String> = lenient.frames().map(|f| f.unwrap().name).collect();
    assert_eq!(names, ["frame-000000"]);
    // The same bytes through the byte-level decoder: the image and the reason it looks damaged.
    let (rgb, damage) = zing3d_datasets::decode_color(
        &bytes[..bytes.len() * 2 / 3],
        zing3d_datasets::ColorEncoding::ImageFile,
        &zing3d_datasets::ImageLimits::default(),
    )
    .unwrap();
    assert_eq!(rgb.dimensions(), (640, 480));
    assert!(damage.is_some_and(|m| m.contains("end-of-image")));
    let (_, intact) = zing3d_datasets::decode_color(
        &bytes,
        zing3d_datasets::ColorEncoding::ImageFile,
        &zing3d_datasets::ImageLimits::default(),
    )
    .unwrap();
    assert_eq!(intact, None);
}

#[test]
fn lenient_open3d_skips_a_frame_whose_depth_file_is_missing() {
    let dir = tempfile::tempdir().unwrap();
    redwood_copy(dir.path());
    let n = std::fs::read_dir(dir.path().join("color")).unwrap().count();
    std::fs::remove_file(dir.path().join("depth/00002.png")).unwrap();
    // Strict: opening works (frames pair by number), reading names the missing file.
    let err = zing3d_datasets::open(dir.path(), &ReadOptions::default()).unwrap_err();
    assert!(matches!(err, DatasetError::BadFrame { frame: 2, .. }), "{err}");
    assert!(err.to_string().contains("no depth image for colour image"), "{err}");
    let lenient =
        zing3d_datasets::open(dir.path(), &ReadOptions { lenient: true, ..Default::default() }).unwrap();
    assert_eq!(lenient.len(), n - 1);
    let names: Vec<String> = lenient.frames().map(|f| f.unwrap().name).collect();
    assert!(!names.contains(&"00002".to_string()) && names.contains(&"00003".to_string()), "{names:?}");
    // Frames after the gap keep their own poses (frame 3 is trajectory entry 3, not 2).
    let full = zing3d_datasets::open(&data_dir().join("redwood_rgbd"), &ReadOptions::default()).unwrap();
    let pose3 = full.load(3).unwrap().world_from_camera;
    let after_gap = lenient.frames().map(|f| f.unwrap()).find(|f| f.name == "00003").unwrap();
    assert_eq!(after_gap.world_from_camera, pose3);
}

#[test]
fn images_over_the_size_limit_are_refused_before_decoding() {
    let dir = tempfile::tempdir().unwrap();
    small_seven_scenes(dir.path(), &["000000"]);
    let limits = zing3d_datasets::ImageLimits { max_dimension: 320, ..Default::default() };
    let d = zing3d_datasets::open(dir.path(), &ReadOptions { limits, ..Default::default() }).unwrap();
    let err = d.load(0).unwrap_err().to_string();
    assert!(err.contains("frame-000000.depth.png") && err.to_lowercase().contains("limit"), "{err}");
    // A PNG header claiming 100000 x 100000 pixels with no data behind it: a clear error, no allocation.
    let mut png = Vec::new();
    image::ImageBuffer::<image::Luma<u16>, _>::from_raw(2, 2, vec![0u16; 4])
        .unwrap()
        .write_to(&mut std::io::Cursor::new(&mut png), image::ImageFormat::Png)
        .unwrap();
    png[16..20].copy_from_slice(&100_000u32.to_be_bytes());
    png[20..24].copy_from_slice(&100_000u32.to_be_bytes());
    let crc = crc32(&png[12..29]);
    png[29..33].copy_from_slice(&crc.to_be_bytes());
    let err = zing3d_datasets::decode_depth(
        &png,
        zing3d_datasets::DepthEncoding::Integer { units_per_metre: 1000.0, invalid: None },
        &zing3d_datasets::ImageLimits::default(),
    )
    .unwrap_err();
    assert!(err.contains("limit") || err.contains("dimension"), "{err}");
    let bad = ReadOptions {
        limits: zing3d_datasets::ImageLimits { max_dimension: 0, ..Default::default() },
        ..Default::default()
    };
    assert!(bad.validate().is_err());
}

/// CRC-32 (IEEE) of a PNG chunk's type and data.
fn crc32(bytes: &[u8]) -> u32 {
    let mut crc = 0xFFFF_FFFFu32;
    for &b in bytes {
        crc ^= u32::from(b);
        for _ in 0..8 {
            crc = if crc & 1 == 1 { (crc >> 1) ^ 0xEDB8_8320 } else { crc >> 1 };
        }
    }
    !crc
}

#[test]
fn a_jpeg_that_makes_the_decoder_panic_is_an_error_not_a_crash() {
    // Found by the color_image fuzz target: zing3d's own bytes, 581 of them, on which zune-jpeg's AVX2
    // IDCT unwraps a None. On a machine where the decoder takes another path it may decode or fail,
    // but it must return.
    let bytes =
        std::fs::read(std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/data/malformed_idct.jpg"))
            .unwrap();
    let out = zing3d_datasets::decode_color(
        &bytes,
        zing3d_datasets::ColorEncoding::ImageFile,
        &zing3d_datasets::ImageLimits::default(),
    );
    if let Err(e) = out {
        assert!(!e.is_empty());
    }
}

#[test]
fn tum_samples_with_a_timestamp_out_of_range_are_left_out() {
    // Found by the trajectory fuzz target: `1e309` parses to infinity, and such a sample was kept.
    let text = "# ground truth\n1.0 0 0 0 0 0 0 1\n1e309 1 1 1 0 0 0 1\n2.0 0 0 1 0 0 0 1\n";
    let samples = zing3d_datasets::parse_tum_groundtruth(text).unwrap();
    assert_eq!(samples.iter().map(|(t, _)| *t).collect::<Vec<_>>(), [1.0, 2.0]);
}

#[test]
fn absurd_but_finite_poses_and_intrinsics_are_refused_and_a_pose_is_skipped_when_lenient() {
    let dir = tempfile::tempdir().unwrap();
    small_seven_scenes(dir.path(), &["000000", "000005", "000010"]);
    std::fs::write(dir.path().join("frame-000005.pose.txt"), "1 0 0 1e308\n0 1 0 0\n0 0 1 0\n0 0 0 1\n")
        .unwrap();
    let err = zing3d_datasets::open(dir.path(), &ReadOptions::default()).unwrap_err();
    assert!(matches!(err, DatasetError::BadFrame { frame: 5, .. }), "{err}");
    assert!(err.to_string().contains("translation"), "{err}");
    let lenient =
        zing3d_datasets::open(dir.path(), &ReadOptions { lenient: true, ..Default::default() }).unwrap();
    assert_eq!((lenient.len(), lenient.selection().len()), (2, 3));
    assert!(lenient.skipped().all(|f| f.source_index == 5 && f.reason.contains("translation")));
    // A principal point of 1e308 is no camera: the calibration file is named.
    std::fs::write(dir.path().join("camera-intrinsics.txt"), "585 0 1e308\n0 585 240\n0 0 1\n").unwrap();
    let err = zing3d_datasets::open(dir.path(), &ReadOptions { lenient: true, ..Default::default() })
        .unwrap_err()
        .to_string();
    assert!(err.contains("camera-intrinsics.txt") && err.contains("cx") && err.contains("outside"), "{err}");
}

#[test]
fn a_confined_dataset_refuses_a_manifest_path_and_links_that_lead_out_of_its_folder() {
    let tmp = tempfile::tempdir().unwrap();
    let (root, outside) = (tmp.path().join("root"), tmp.path().join("outside"));
    let ds = root.join("ds");
    std::fs::create_dir_all(&ds).unwrap();
    std::fs::create_dir_all(&outside).unwrap();
    let src = data_dir().join("7scenes_redkitchen/frames");
    std::fs::copy(src.join("frame-000000.color.jpg"), outside.join("secret.jpg")).unwrap();
    std::fs::copy(src.join("frame-000000.color.jpg"), ds.join("rgb.jpg")).unwrap();
    std::fs::copy(src.join("frame-000000.depth.png"), ds.join("depth.png")).unwrap();
    let manifest = |color: &str| {
        format!(
            "format = \"zing3d-manifest\"\nversion = 1\n[camera]\nwidth = 640\nheight = 480\nfx = 585.0\n\
             [[frames]]\ncolor = \"{color}\"\ndepth = \"depth.png\"\n\
             world_from_camera = [1, 0, 0, 0, 0, 1, 0, 0, 0, 0, 1, 0, 0, 0, 0, 1]\n"
        )
    };
    let confined = ReadOptions { confine_to: Some(root.clone()), ..Default::default() };
    // A manifest naming a file beyond the folder: read unconfined, refused confined.
    std::fs::write(ds.join("zing3d.toml"), manifest("../../outside/secret.jpg")).unwrap();
    assert!(zing3d_datasets::open(&ds, &ReadOptions::default()).unwrap().load(0).is_ok());
    let err = zing3d_datasets::open(&ds, &confined).unwrap_err();
    assert!(matches!(err, DatasetError::Outside { .. }), "{err}");
    assert!(err.to_string().contains("secret.jpg"), "{err}");
    // `..` that stays inside is fine.
    std::fs::write(ds.join("zing3d.toml"), manifest("../ds/rgb.jpg")).unwrap();
    let d = zing3d_datasets::open(&ds, &confined).unwrap();
    assert!(d.load(0).is_ok());
    // A link to a file outside, there when the dataset opens or made after: refused either way.
    #[cfg(unix)]
    {
        std::fs::remove_file(ds.join("rgb.jpg")).unwrap();
        std::os::unix::fs::symlink(outside.join("secret.jpg"), ds.join("rgb.jpg")).unwrap();
        let err = d.load(0).unwrap_err();
        assert!(matches!(err, DatasetError::Outside { .. }), "{err}");
        let err = zing3d_datasets::open(&ds, &confined).unwrap_err();
        assert!(matches!(err, DatasetError::Outside { .. }), "{err}");
        // A linked manifest (or any file read while indexing) is refused too.
        std::fs::write(outside.join("m.toml"), manifest("rgb.jpg")).unwrap();
        std::fs::remove_file(ds.join("zing3d.toml")).unwrap();
        std::os::unix::fs::symlink(outside.join("m.toml"), ds.join("zing3d.toml")).unwrap();
        let err = zing3d_datasets::open(&ds, &confined).unwrap_err();
        assert!(matches!(err, DatasetError::Outside { .. } | DatasetError::NotDetected { .. }), "{err}");
    }
}
