//! Any byte string as a CDR-serialised ROS 2 message (sensor_msgs/msg/Imu or our
//! GyroArray): decoded or refused, never a crash or an unbounded allocation.
#![no_main]

use gyrofuse::io::ros2::{from_cdr, GyroArray, Imu};

libfuzzer_sys::fuzz_target!(|data: &[u8]| {
    let _ = from_cdr::<Imu>(data);
    let _ = from_cdr::<GyroArray>(data);
});
