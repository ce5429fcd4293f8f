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
    let ColorPixels::Rgb(rgb) = reader.color(&bag, f, 8192).expect("colour") else { panic!("raw colour") };
    assert_eq!(rgb.as_raw()[0], 5, "frame 5's colour");
    let DepthPixels::Metres(depth) = reader.depth(&bag, f, 8192).expect("depth") else { panic!("raw depth") };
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

fn stamped(stamps_ms: &[i64]) -> Vec<Stamped> {
    let msg = Msg {
        file: 0,
        at: crate::container::MessageRef {
            channel_id: 0,
            log_time_ns: 0,
            location: crate::container::Location::Direct(0),
        },
    };
    stamps_ms.iter().map(|t| Stamped { stamp_ns: t * 1_000_000, msg }).collect()
}

#[test]
fn the_closest_pairs_are_matched_first_and_no_free_message_is_left_within_the_tolerance() {
    // Colour 33 is closer to depth 18 than colour 0 is.
    assert_eq!(match_stamps(&stamped(&[0, 33]), &stamped(&[18]), 20_000_000), vec![(1, 0)]);
    // Colour 9 takes depth 10; colour 11 still finds depth 0, 11 ms away.
    assert_eq!(match_stamps(&stamped(&[9, 11]), &stamped(&[0, 10]), 20_000_000), vec![(0, 1), (1, 0)]);
    assert!(match_stamps(&stamped(&[0]), &stamped(&[30]), 20_000_000).is_empty());
}

/// A 4x3 camera (colour and depth on `frame`), one frame at `t`, with the given extra messages.
fn one_frame(
    extra_channels: &[(&str, &str)],
    extra: Vec<(usize, u64, Vec<u8>)>,
    frame_info: (u32, u32),
) -> Vec<u8> {
    let mut channels = vec![
        ("/camera/color/image_raw", "sensor_msgs/msg/Image"),
        ("/camera/depth/image_raw", "sensor_msgs/msg/Image"),
        ("/camera/depth/camera_info", "sensor_msgs/msg/CameraInfo"),
    ];
    channels.extend_from_slice(extra_channels);
    let mm: Vec<u8> = (0..12).flat_map(|_| 1000u16.to_le_bytes()).collect();
    let mut info = camera_info_payload(T0, frame_info.0, frame_info.1, K, &[0.0; 5]);
    if frame_info != (4, 3) {
        // binning_x and binning_y, just before the region of interest (5 fields, 17 bytes at the end).
        let at = info.len() - 17 - 8;
        info[at..at + 4].copy_from_slice(&2u32.to_le_bytes());
        info[at + 4..at + 8].copy_from_slice(&2u32.to_le_bytes());
    }
    let mut messages = vec![
        (0, T0 as u64, image_payload(T0, 4, 3, "rgb8", &[1; 36])),
        (1, T0 as u64, image_payload(T0, 4, 3, "16UC1", &mm)),
        (2, T0 as u64, info),
    ];
    messages.extend(extra);
    bag(&channels, &messages, None)
}

#[test]
fn binning_scales_the_calibration_to_the_binned_images() {
    let bytes = one_frame(
        &[("/tf_static", "tf2_msgs/msg/TFMessage")],
        vec![(3, T0 as u64, tf_payload(&[(T0, "map", "camera_color_optical_frame", STILL)]))],
        (8, 6),
    );
    let bag = frames_of(bytes, &BagOptions::default()).expect("binned calibration");
    assert_eq!((bag.intrinsics.width, bag.intrinsics.fx, bag.intrinsics.cx), (4, 2.0, 1.0));
}

#[test]
fn the_world_frame_is_one_the_camera_connects_to_and_a_stamped_pose_is_its_trees() {
    // map holds only a tag; the camera's tree is odom's.
    let bytes = one_frame(
        &[("/tf_static", "tf2_msgs/msg/TFMessage")],
        vec![(
            3,
            T0 as u64,
            tf_payload(&[(T0, "map", "tag0", STILL), (T0, "odom", "camera_color_optical_frame", at(1.0))]),
        )],
        (4, 3),
    );
    let bag = frames_of(bytes, &BagOptions::default()).expect("odom reaches the camera");
    assert_eq!(bag.selection.world_frame, "odom");
    // A PoseStamped in map is the pose of base_link, the root static TF hangs the camera under.
    let mut pose = crate::cdr::CdrWriter::new();
    crate::msgs::tests::write_header(&mut pose, T0, "map");
    for v in [2.0, 0.0, 0.0, 0.0, 0.0, 0.0, 1.0] {
        pose.f64(v);
    }
    let bytes = one_frame(
        &[("/tf_static", "tf2_msgs/msg/TFMessage"), ("/mocap/pose", "geometry_msgs/msg/PoseStamped")],
        vec![
            (3, T0 as u64, tf_payload(&[(T0, "base_link", "camera_color_optical_frame", at(0.5))])),
            (4, T0 as u64, pose.finish()),
        ],
        (4, 3),
    );
    let bag = frames_of(bytes, &BagOptions::default()).expect("the pose topic joins");
    assert_eq!(bag.selection.pose_topic.as_deref(), Some("/mocap/pose"));
    assert_eq!(bag.selection.world_frame, "map");
    assert!((bag.frames[0].world_from_camera.translation.x - 2.5).abs() < 1e-12);
}

#[test]
fn two_unregistered_depth_cameras_ask_to_choose_and_extreme_stamps_do_not_overflow() {
    let mm: Vec<u8> = (0..12).flat_map(|_| 1000u16.to_le_bytes()).collect();
    // The frame_id's first letter (the string's bytes start at 16: header, stamp, length).
    let renamed = |mut p: Vec<u8>, c: u8| {
        p[16] = c;
        p
    };
    let channels = [
        ("/camera/color/image_raw", "sensor_msgs/msg/Image"),
        ("/front/depth/image_raw", "sensor_msgs/msg/Image"),
        ("/rear/depth/image_raw", "sensor_msgs/msg/Image"),
        ("/front/depth/camera_info", "sensor_msgs/msg/CameraInfo"),
    ];
    let messages = |colour_frame: u8| {
        vec![
            (0, T0 as u64, renamed(image_payload(T0, 4, 3, "rgb8", &[1; 36]), colour_frame)),
            (1, T0 as u64, renamed(image_payload(T0, 4, 3, "16UC1", &mm), b'f')),
            (2, T0 as u64, renamed(image_payload(T0, 4, 3, "16UC1", &mm), b'r')),
            (3, T0 as u64, camera_info_payload(T0, 4, 3, K, &[0.0; 5])),
        ]
    };
    let err = frames_of(bag(&channels, &messages(b'x'), None), &BagOptions::default())
        .expect_err("two")
        .to_string();
    assert!(err.contains("several depth topics") && err.contains("--depth-topic"), "{err}");
    // With the colour in the front camera's frame, its depth is the one registered to it.
    let err = frames_of(bag(&channels, &messages(b'f'), None), &BagOptions::default())
        .expect_err("no TF")
        .to_string();
    assert!(err.contains("no frame has a pose"), "the front depth was chosen: {err}");
    // Zero stamps with the latest recording time, and a transform at a negative second.
    let channels = [
        ("/camera/color/image_raw", "sensor_msgs/msg/Image"),
        ("/camera/depth/image_raw", "sensor_msgs/msg/Image"),
        ("/camera/depth/camera_info", "sensor_msgs/msg/CameraInfo"),
        ("/tf", "tf2_msgs/msg/TFMessage"),
    ];
    let messages = vec![
        (0, u64::MAX, image_payload(0, 4, 3, "rgb8", &[1; 36])),
        (1, u64::MAX, image_payload(0, 4, 3, "16UC1", &mm)),
        (2, 0, camera_info_payload(0, 4, 3, K, &[0.0; 5])),
        (3, 0, tf_payload(&[(-S, "map", "camera_color_optical_frame", STILL)])),
    ];
    let result = frames_of(bag(&channels, &messages, None), &BagOptions::default());
    assert!(result.is_err(), "the transform lies 2e18 ns before the images: no pose, and no overflow");
}
