#!/usr/bin/env bash
# Regenerates the sample recordings in testdata/ with `gyrofuse simulate` (deterministic:
# the same seed gives the same files). Run from the repository root:
#   bash testdata/generate.sh
set -euo pipefail
cd "$(dirname "$0")/.."
cargo build --release --quiet
g=target/release/gyrofuse
out=testdata

# Layout: the main sample at the top (what `gyrofuse run testdata/` processes), the same
# data in the other formats in formats/, raw 200 Hz data in raw/, ROS 2 Imu topics in
# ros2/, a rate table in calibration/.
#
# The main sample: 6 gyros, 200 Hz block-averaged to 1 Hz, 1 h, static, gyro 4 drifting
# from t = 1000 s (the paper's situation); the same data in all three formats.
$g simulate -o $out/array6_1h.parquet --force --seed 7 --gyros 6 --rate 200 --duration 3600 --average 1 \
    --fault 4:bias_drift:1e-4@1000 --fault 4:noise_burst:3@1000
mkdir -p $out/formats $out/raw $out/ros2 $out/calibration
$g convert --force $out/array6_1h.parquet $out/formats/array6_1h.csv
$g convert --force $out/array6_1h.parquet $out/formats/array6_1h.mcap
cp $out/array6_1h.calibration.toml $out/formats/

# Raw 200 Hz voltages, one minute, to exercise block averaging.
$g simulate -o $out/raw/array6_200hz_1min.parquet --force --seed 8 --gyros 6 --rate 200 --duration 60

# ROS 2 style: one sensor_msgs/msg/Imu topic per gyro, rates in rad/s, 10 Hz, 10 min.
$g simulate -o $out/ros2/imu6_10hz_10min.mcap --force --seed 9 --gyros 6 --rate 10 --duration 600 \
    --output-rates --no-temperature --mcap-layout imu

# A rate table for `gyrofuse calibrate`: 7 rates held 60 s each, 1 Hz averages.
$g simulate -o $out/calibration/ratetable6.parquet --force --seed 10 --gyros 6 --rate 200 --duration 420 --average 1 \
    --profile=ratetable:-150,-100,-50,0,50,100,150@60 --truth-out $out/calibration/ratetable6.truth.json
ls -lR $out
