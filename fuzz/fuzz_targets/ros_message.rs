//! ROS 2 messages: arbitrary bytes as one CDR payload of the type the first byte picks (and is not part
//! of the payload): 0 Image (and its pixels as colour and as depth), 1 CompressedImage (and its
//! compressedDepth header), 2 CameraInfo, 3 TFMessage, 4 Odometry, 5 PoseStamped.
#![no_main]

use libfuzzer_sys::fuzz_target;
use zing3d_ros::msgs::{self, MessageKind};

zing3d_fuzz::limited_alloc!();

fuzz_target!(init: zing3d_fuzz::init(), |data: &[u8]| {
    let Some((&selector, payload)) = data.split_first() else { return };
    match selector % 6 {
        0 => {
            if let Ok(img) = msgs::decode_image(payload) {
                assert!(img.data.len() <= payload.len());
                if let Ok(rgb) = zing3d_ros::color_from_image(&img) {
                    assert_eq!(rgb.as_raw().len(), img.width as usize * img.height as usize * 3);
                }
                let _ = zing3d_ros::depth_from_image(&img);
            }
        }
        1 => {
            if let Ok(img) = msgs::decode_compressed_image(payload) {
                let _ = zing3d_ros::depth_from_compressed(&img);
            }
        }
        2 => zing3d_fuzz::report(format_args!("camera info"), &msgs::decode_camera_info(payload).map(|i| i.k)),
        3 => zing3d_fuzz::report(format_args!("tf"), &msgs::decode_tf(payload).map(|t| t.len())),
        4 => zing3d_fuzz::report(format_args!("odometry"), &msgs::decode_pose(MessageKind::Odometry, payload).map(|p| p.transform)),
        _ => zing3d_fuzz::report(format_args!("pose"), &msgs::decode_pose(MessageKind::PoseStamped, payload).map(|p| p.transform)),
    }
});
