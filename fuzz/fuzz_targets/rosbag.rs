//! ROS 2 bags: arbitrary bytes as a rosbag2 MCAP file, scanned (records, chunks, CDR messages, the TF
//! tree), turned into frames with the default choices, and every frame's colour and depth read back.
//! Nothing may panic or allocate beyond the input's size (chunk sizes are checked before they unpack).
#![no_main]

use std::io::Cursor;

use libfuzzer_sys::fuzz_target;
use zing3d_ros::{BagOptions, BagReader, scan_bag};

zing3d_fuzz::limited_alloc!();

fuzz_target!(init: zing3d_fuzz::init(), |data: &[u8]| {
    let Ok(mut scanned) = scan_bag(vec![Cursor::new(data)]) else { return };
    let _ = scanned.topics();
    let frames = scanned.frames(&BagOptions::default());
    zing3d_fuzz::report(format_args!("bag frames"), &frames.as_ref().map(|f| f.frames.len()));
    let Ok(bag) = frames else { return };
    let Ok(reader) = BagReader::new(vec![Cursor::new(data)]) else { return };
    for frame in bag.frames.iter().take(4) {
        let _ = reader.color(&bag, frame, 8192);
        if let Ok(zing3d_ros::DepthPixels::Metres(depth)) = reader.depth(&bag, frame, 8192) {
            assert_eq!(depth.as_slice().len(), depth.width() as usize * depth.height() as usize);
        }
        assert!(frame.world_from_camera.translation.vector.iter().all(|v| v.is_finite()));
    }
});
