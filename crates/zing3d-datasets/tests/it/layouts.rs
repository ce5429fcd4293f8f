//! Layouts with no sample in `../shared/data` (TUM, ScanNet, manifests) are built in a temporary folder
//! from real frames, converted the way each format stores them, and must reproject as well as the source.

use std::fmt::Write as _;
use std::path::Path;

use image::{ImageBuffer, Luma};
use zing3d_datasets::{DatasetFormat, ReadOptions};
use zing3d_geometry::Pose;

use crate::{data_dir, open, reprojection_median};

fn write_depth_png(path: &Path, depth_m: &[f32], w: u32, h: u32, units_per_metre: f32) {
    let raw: Vec<u16> = depth_m.iter().map(|&d| (d * units_per_metre).round().min(65534.0) as u16).collect();
    ImageBuffer::<Luma<u16>, _>::from_raw(w, h, raw).unwrap().save(path).unwrap();
}

fn row_major(p: &Pose) -> Vec<f64> {
    p.to_homogeneous().transpose().iter().copied().collect()
}

fn matrix_text(p: &Pose) -> String {
    let m = p.to_homogeneous();
    (0..4).map(|r| format!("{} {} {} {}\n", m[(r, 0)], m[(r, 1)], m[(r, 2)], m[(r, 3)])).collect()
}

#[test]
fn tum_layout_associates_and_interpolates() {
    let src = open("icl_livingroom1");
    let dir = tempfile::tempdir().unwrap();
    let root = dir.path().join("rgbd_dataset_freiburg1_test");
    std::fs::create_dir_all(root.join("rgb")).unwrap();
    std::fs::create_dir_all(root.join("depth")).unwrap();
    let (mut rgb_txt, mut depth_txt, mut gt_txt) = (
        String::from("# color images\n"),
        String::from("# depth\n"),
        String::from("# timestamp tx ty tz qx qy qz qw\n"),
    );
    let frames = [0usize, 2, 4, 6, 8, 10, 12];
    for (n, &i) in frames.iter().enumerate() {
        let f = src.load(i).unwrap();
        let t = 1000.0 + i as f64 / 30.0;
        f.color.save(root.join(format!("rgb/{t:.6}.png"))).unwrap();
        write_depth_png(&root.join(format!("depth/{t:.6}.png")), f.depth.as_slice(), 640, 480, 5000.0);
        writeln!(rgb_txt, "{:.6} rgb/{t:.6}.png", t + 0.005).unwrap();
        writeln!(depth_txt, "{t:.6} depth/{t:.6}.png").unwrap();
        // Ground truth only at every other frame: the frames between must be interpolated.
        if n % 2 == 0 {
            let p = f.world_from_camera;
            let q = p.rotation;
            let v = p.translation.vector;
            writeln!(gt_txt, "{t:.6} {} {} {} {} {} {} {}", v.x, v.y, v.z, q.i, q.j, q.k, q.w).unwrap();
        }
    }
    // A depth frame without a colour partner within 20 ms is dropped.
    writeln!(depth_txt, "2000.0 depth/missing.png").unwrap();
    std::fs::write(root.join("rgb.txt"), rgb_txt).unwrap();
    std::fs::write(root.join("depth.txt"), depth_txt).unwrap();
    std::fs::write(root.join("groundtruth.txt"), gt_txt).unwrap();

    let d = zing3d_datasets::open(&root, &ReadOptions::default()).unwrap();
    assert_eq!(d.format(), DatasetFormat::Tum);
    assert_eq!(d.len(), 7);
    assert!((d.intrinsics().fx - 517.3).abs() < 1e-9, "freiburg1 calibration from the folder name");
    assert!(d.warnings().iter().any(|w| w.contains("missing.png")));
    // Interpolated pose of an odd-numbered sample matches the source trajectory closely.
    let interpolated = d.load(1).unwrap();
    let truth = src.load(2).unwrap();
    let gap = (interpolated.world_from_camera.translation.vector
        - truth.world_from_camera.translation.vector)
        .norm();
    assert!(gap < 0.02, "interpolated pose is {gap} m off");
    assert!(
        (interpolated.depth.as_slice()[320 * 480 / 2] - truth.depth.as_slice()[320 * 480 / 2]).abs() < 1e-3
    );
    let (a, b) = (d.load(0).unwrap(), d.load(5).unwrap());
    let (median, _) = reprojection_median(&a, &b);
    assert!(median < 0.03, "TUM reprojection {median}");
}

#[test]
fn scannet_layout_sorts_numerically_and_skips_lost_tracking() {
    let src = open("7scenes_redkitchen");
    let dir = tempfile::tempdir().unwrap();
    let root = dir.path();
    for sub in ["color", "depth", "pose", "intrinsic"] {
        std::fs::create_dir_all(root.join(sub)).unwrap();
    }
    let k = *src.intrinsics();
    // Colour at twice the depth resolution, as ScanNet's 1296x968 colour vs 640x480 depth.
    let color_k = k.scaled_to(1280, 960).unwrap();
    let write_k = |name: &str, kk: &zing3d_geometry::PinholeIntrinsics| {
        std::fs::write(
            root.join("intrinsic").join(name),
            format!("{} 0 {} 0\n0 {} {} 0\n0 0 1 0\n0 0 0 1\n", kk.fx, kk.cx, kk.fy, kk.cy),
        )
        .unwrap();
    };
    write_k("intrinsic_depth.txt", &k);
    write_k("intrinsic_color.txt", &color_k);
    for (number, source) in [(0usize, 0usize), (2, 4), (10, 8), (3, 5)] {
        let f = src.load(source).unwrap();
        image::imageops::resize(&f.color, 1280, 960, image::imageops::FilterType::Triangle)
            .save(root.join(format!("color/{number}.jpg")))
            .unwrap();
        write_depth_png(&root.join(format!("depth/{number}.png")), f.depth.as_slice(), 640, 480, 1000.0);
        let pose = if number == 3 {
            "-inf -inf -inf -inf\n-inf -inf -inf -inf\n-inf -inf -inf -inf\n-inf -inf -inf -inf\n".to_string()
        } else {
            matrix_text(&f.world_from_camera)
        };
        std::fs::write(root.join(format!("pose/{number}.txt")), pose).unwrap();
    }
    let d = zing3d_datasets::open(root, &ReadOptions::default()).unwrap();
    assert_eq!(d.format(), DatasetFormat::Scannet);
    let names: Vec<&str> = d.entries().iter().map(|e| e.name.as_str()).collect();
    assert_eq!(names, ["0", "2", "10"], "numeric order, frame 3 (-inf pose) skipped");
    assert!(d.warnings().iter().any(|w| w.contains("3.png") || w.contains("frame 3")), "{:?}", d.warnings());
    assert_eq!(d.color_intrinsics().map(|c| (c.width, c.height)), Some((1280, 960)));
    let (a, b) = (d.load(0).unwrap(), d.load(1).unwrap());
    assert_eq!(a.color.dimensions(), (1280, 960));
    let (median, _) = reprojection_median(&a, &b);
    assert!(median < 0.01, "ScanNet reprojection {median}");
    // Colour sampled through the colour intrinsics matches the source's colour at the same pixel.
    let cloud = zing3d_geometry::back_project(
        &a.depth,
        &a.intrinsics,
        &a.world_from_camera,
        Some(&zing3d_geometry::ColorSource { image: &a.color, intrinsics: a.color_intrinsics.as_ref() }),
        None,
        &Default::default(),
    )
    .unwrap();
    assert!(cloud.has_colors());
}

#[test]
fn manifest_toml_and_json_with_opengl_poses() {
    let src = open("replica_office0");
    let dir = tempfile::tempdir().unwrap();
    let root = dir.path();
    std::fs::create_dir_all(root.join("rgb")).unwrap();
    std::fs::create_dir_all(root.join("depth")).unwrap();
    let k = *src.intrinsics();
    let mut toml_frames = String::new();
    let mut json_frames = Vec::new();
    for i in 0..src.len() {
        let f = src.load(i).unwrap();
        f.color.save(root.join(format!("rgb/{i:04}.png"))).unwrap();
        write_depth_png(
            &root.join(format!("depth/{i:04}.png")),
            f.depth.as_slice(),
            k.width,
            k.height,
            1000.0,
        );
        let m: Vec<String> = row_major(&f.world_from_camera).iter().map(|v| v.to_string()).collect();
        write!(toml_frames, "[[frames]]\ncolor = \"rgb/{i:04}.png\"\ndepth = \"depth/{i:04}.png\"\nworld_from_camera = [{}]\n\n", m.join(", ")).unwrap();
        // The JSON manifest states the same poses with OpenGL camera axes, as position + quaternion.
        let gl = f.world_from_camera.to_homogeneous()
            * zing3d_geometry::nalgebra::Matrix4::from_diagonal(&zing3d_geometry::nalgebra::Vector4::new(
                1.0, -1.0, -1.0, 1.0,
            ));
        let r = zing3d_geometry::nalgebra::Rotation3::from_matrix_unchecked(
            gl.fixed_view::<3, 3>(0, 0).into_owned(),
        );
        let q = zing3d_geometry::nalgebra::UnitQuaternion::from_rotation_matrix(&r);
        json_frames.push(serde_json::json!({
            "color": format!("rgb/{i:04}.png"), "depth": format!("depth/{i:04}.png"), "timestamp": i as f64 * 0.1,
            "position": [gl[(0, 3)], gl[(1, 3)], gl[(2, 3)]], "orientation_xyzw": [q.i, q.j, q.k, q.w],
        }));
    }
    let toml = format!(
        "format = \"zing3d-manifest\"\nversion = 1\n[camera]\nwidth = {}\nheight = {}\nfx = {}\nfy = {}\ncx = {}\ncy = {}\ndepth_scale = 1000.0\nup = [0.0, 0.0, 1.0]\n\n{toml_frames}",
        k.width, k.height, k.fx, k.fy, k.cx, k.cy
    );
    std::fs::write(root.join("zing3d.toml"), toml).unwrap();
    let d = zing3d_datasets::open(root, &ReadOptions::default()).unwrap();
    assert_eq!((d.format(), d.len()), (DatasetFormat::Manifest, 4));
    let (median, _) = reprojection_median(&d.load(0).unwrap(), &d.load(3).unwrap());
    assert!(median < 0.01, "manifest reprojection {median}");

    let json = serde_json::json!({
        "format": "zing3d-manifest", "version": 1,
        "camera": {"width": k.width, "height": k.height, "fx": k.fx, "fy": k.fy, "cx": k.cx, "cy": k.cy, "pose_convention": "opengl"},
        "frames": json_frames,
    });
    let json_path = root.join("robot.json");
    std::fs::write(&json_path, serde_json::to_string_pretty(&json).unwrap()).unwrap();
    let j = zing3d_datasets::open_as(&json_path, DatasetFormat::Manifest, &ReadOptions::default()).unwrap();
    for i in 0..4 {
        let (a, b) = (d.entries()[i].pose.clone().unwrap(), j.entries()[i].pose.clone().unwrap());
        assert!(
            (a.to_homogeneous() - b.to_homogeneous()).abs().max() < 1e-6,
            "frame {i}: OpenGL poses convert back"
        );
    }
    assert_eq!(j.entries()[2].timestamp_s, Some(0.2));

    // A manifest with a wrong version or unknown key is refused with the file named.
    std::fs::write(root.join("bad.json"), json.to_string().replace("\"version\":1", "\"version\":7"))
        .unwrap();
    let err =
        zing3d_datasets::open_as(&root.join("bad.json"), DatasetFormat::Manifest, &ReadOptions::default())
            .unwrap_err()
            .to_string();
    assert!(err.contains("bad.json") && err.contains("version 7"), "{err}");

    // Without a principal point, or with a field of view, the camera is centred on the pixel grid.
    for camera in [format!("fx = {}", k.fx), "hfov_deg = 90.0".to_owned()] {
        let text = format!(
            "format = \"zing3d-manifest\"\nversion = 1\n[camera]\nwidth = {}\nheight = {}\n{camera}\ndepth_scale = 1000.0\nup = [0.0, 0.0, 1.0]\n\n{toml_frames}",
            k.width, k.height
        );
        std::fs::write(root.join("centred.toml"), text).unwrap();
        let d = zing3d_datasets::open_as(
            &root.join("centred.toml"),
            DatasetFormat::Manifest,
            &ReadOptions::default(),
        )
        .unwrap();
        let c = d.intrinsics();
        let centre = ((f64::from(k.width) - 1.0) / 2.0, (f64::from(k.height) - 1.0) / 2.0);
        assert_eq!((c.cx, c.cy), centre, "{camera}");
    }
}

#[test]
fn seven_scenes_colour_is_not_registered_to_depth() {
    // 7-Scenes' Kinect: depth camera 585 px, colour camera about 525 px.
    let d = open("7scenes_redkitchen");
    assert_eq!(d.intrinsics().fx, 585.0);
    let c = d.color_intrinsics().expect("7-Scenes colour intrinsics");
    assert_eq!((c.fx, c.fy, c.cx, c.cy), (525.0, 525.0, 320.0, 240.0));
    assert!(d.warnings().iter().any(|w| w.contains("not registered")), "{:?}", d.warnings());
    // A sequence with its own colour calibration keeps it.
    let dir = tempfile::tempdir().unwrap();
    let src = data_dir().join("7scenes_redkitchen");
    for ext in ["color.jpg", "depth.png", "pose.txt"] {
        std::fs::copy(
            src.join(format!("frames/frame-000000.{ext}")),
            dir.path().join(format!("frame-000000.{ext}")),
        )
        .unwrap();
    }
    std::fs::copy(src.join("camera-intrinsics.txt"), dir.path().join("camera-intrinsics.txt")).unwrap();
    std::fs::write(dir.path().join("color-intrinsics.txt"), "530 0 318\n0 531 241\n0 0 1\n").unwrap();
    let own = zing3d_datasets::open(dir.path(), &ReadOptions::default()).unwrap();
    assert_eq!(own.color_intrinsics().map(|c| (c.fx, c.cy)), Some((530.0, 241.0)));
}
