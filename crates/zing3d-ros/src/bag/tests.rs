//! Bags written in memory, read as frames.
use super::*;
use crate::container::tests::bag;
use crate::image::{ColorPixels, DepthPixels};
use crate::msgs::Transform;
use crate::msgs::tests::{camera_info_payload, image_payload, tf_payload};
use std::io::Cursor;

const S: i64 = 1_000_000_000;
const T0: i64 = 1_700_000_000 * S;
const K: [f64; 9] = [4.0, 0.0, 2.0, 0.0, 4.0, 1.5, 0.0, 0.0, 1.0];
const STILL: Transform = Transform { translation: [0.0; 3], rotation_xyzw: [0.0, 0.0, 0.0, 1.0] };

fn at(x: f64) -> Transform {
    Transform { translation: [x, 0.0, 0.0], rotation_xyzw: [0.0, 0.0, 0.0, 1.0] }
}

/// Ten frames 0.1 s apart: colour, depth 8 ms later, camera infos, TF map -> odom (static) ->
/// base_link (moving 1 m/s along x, sampled every 50 ms) -> camera_color_optical_frame (static);
/// the colour of frame 3 and the depth of frame 6 dropped; a second colour topic when `twin`.
fn frames_bag(twin: bool, with_tf: bool) -> Vec<u8> {
    let mut channels = vec![
        ("/camera/color/image_raw", "sensor_msgs/msg/Image"),
        ("/camera/aligned_depth_to_color/image_raw", "sensor_msgs/msg/Image"),
        ("/camera/aligned_depth_to_color/camera_info", "sensor_msgs/msg/CameraInfo"),
        ("/tf", "tf2_msgs/msg/TFMessage"),
        ("/tf_static", "tf2_msgs/msg/TFMessage"),
    ];
    if twin {
        channels.push(("/rear/color/image_raw", "sensor_msgs/msg/Image"));
    }
    let mut messages = Vec::new();
    let log = |t: i64| u64::try_from(t).expect("positive");
    if with_tf {
        messages.push((
            4,
            log(T0),
            tf_payload(&[(T0, "map", "odom", STILL), (T0, "base_link", "camera_color_optical_frame", STILL)]),
        ));
        for i in 0..=22 {
            let t = T0 + i * S / 20;
            messages.push((3, log(t), tf_payload(&[(t, "odom", "base_link", at(i as f64 * 0.05))])));
        }
    }
    for i in 0..10 {
        let t = T0 + i * S / 10;
        if i != 3 {
            messages.push((0, log(t), image_payload(t, 4, 3, "rgb8", &[i as u8; 36])));
            if twin {
                messages.push((5, log(t), image_payload(t, 4, 3, "rgb8", &[0; 36])));
            }
        }
        if i != 6 {
            let mm: Vec<u8> = (0..12).flat_map(|_| 1000u16.to_le_bytes()).collect();
            messages.push((1, log(t + 8_000_000), image_payload(t + 8_000_000, 4, 3, "16UC1", &mm)));
        }
        messages.push((2, log(t), camera_info_payload(t, 4, 3, K, &[0.0; 5])));
    }
    bag(&channels, &messages, Some(4096))
}

fn frames_of(bytes: Vec<u8>, options: &BagOptions) -> Result<BagFrames> {
    scan_bag(vec![Cursor::new(bytes)])?.frames(options)
}

#[test]
fn colour_depth_and_pose_are_matched_by_stamp_and_drops_are_counted() {
    let bytes = frames_bag(false, true);
    let mut scanned = scan_bag(vec![Cursor::new(bytes.clone())]).expect("scan");
    let topics = scanned.topics();
    let role = |t: &str| topics.iter().find(|i| i.topic == t).and_then(|i| i.role);
    assert_eq!(role("/camera/color/image_raw"), Some(Role::Color));
    assert_eq!(role("/camera/aligned_depth_to_color/image_raw"), Some(Role::Depth));
    assert_eq!(role("/tf_static"), Some(Role::TfStatic));
    let rate = topics.iter().find(|i| i.topic == "/tf").and_then(|i| i.rate_hz).expect("rate");
    assert!((rate - 20.0).abs() < 1e-6, "{rate}");
    let bag = scanned.frames(&BagOptions::default()).expect("frames");
    assert_eq!(bag.frames.len(), 8);
    assert_eq!(
        (bag.selection.unmatched_color, bag.selection.unmatched_depth, bag.selection.no_pose),
        (1, 1, 0)
    );
    assert_eq!(
        (bag.selection.world_frame.as_str(), bag.selection.camera_frame.as_str()),
        ("map", "camera_color_optical_frame")
    );
    assert_eq!((bag.intrinsics.width, bag.intrinsics.fx, bag.intrinsics.cy), (4, 4.0, 1.5));
    // Frame 5 (the fifth kept): depth at 0.508 s, the base at x = 0.508 interpolated between samples.
    let f = &bag.frames[4];
    assert_eq!(f.stamp_ns - T0, 508_000_000);
    assert!(
        (f.world_from_camera.translation.x - 0.508).abs() < 1e-9,
        "{}",
        f.world_from_camera.translation.x
    );
    let reader = BagReader::new(vec![Cursor::new(bytes)]).expect("reader");
    let ColorPixels::Rgb(rgb) = reader.color(&bag, f).expect("colour") else { panic!("raw colour") };
    assert_eq!(rgb.as_raw()[0], 5, "frame 5's colour");
    let DepthPixels::Metres(depth) = reader.depth(&bag, f).expect("depth") else { panic!("raw depth") };
    assert!((depth.as_slice()[0] - 1.0).abs() < 1e-6);
}

#[test]
fn ambiguous_or_missing_topics_and_poses_fail_naming_the_candidates() {
    let err =
        frames_of(frames_bag(true, true), &BagOptions::default()).expect_err("two colour topics").to_string();
    assert!(
        err.contains("/camera/color/image_raw")
            && err.contains("/rear/color/image_raw")
            && err.contains("--color-topic"),
        "{err}"
    );
    let chosen = BagOptions { color_topic: Some("/rear/color/image_raw".into()), ..BagOptions::default() };
    assert_eq!(frames_of(frames_bag(true, true), &chosen).expect("chosen").frames.len(), 8);
    let wrong = BagOptions { depth_topic: Some("/nope".into()), ..BagOptions::default() };
    let err = frames_of(frames_bag(false, true), &wrong).expect_err("no such topic").to_string();
    assert!(err.contains("/nope") && err.contains("/camera/aligned_depth_to_color/image_raw"), "{err}");
    let err = frames_of(frames_bag(false, false), &BagOptions::default()).expect_err("no TF").to_string();
    assert!(err.contains("no frame has a pose") && err.contains("no /tf"), "{err}");
    let world = BagOptions { world_frame: Some("earth".into()), ..BagOptions::default() };
    let err = frames_of(frames_bag(false, true), &world).expect_err("no such frame").to_string();
    assert!(err.contains("earth") && err.contains("odom"), "{err}");
    let tight = BagOptions { sync_tolerance_ms: 5.0, ..BagOptions::default() };
    let err = frames_of(frames_bag(false, true), &tight).expect_err("8 ms apart").to_string();
    assert!(err.contains("--sync-tolerance-ms"), "{err}");
}

#[test]
fn a_body_frame_camera_is_turned_into_optical_axes() {
    let options = BagOptions { camera_axes: CameraAxes::Body, ..BagOptions::default() };
    let bag = frames_of(frames_bag(false, true), &options).expect("frames");
    let forward = bag.frames[0].world_from_camera.rotation * nalgebra::Vector3::z();
    assert!((forward - nalgebra::Vector3::x()).norm() < 1e-12, "the optical z looks along the body's x");
    assert_eq!(namespace("/camera/color/image_raw/compressed"), "/camera/color");
    assert_eq!(base_topic("/camera/depth/image_raw/compressedDepth"), "/camera/depth/image_raw");
}
