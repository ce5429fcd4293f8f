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
    assert!(lenient.warnings().iter().any(|w| w.contains("frame 5")), "{:?}", lenient.warnings());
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
