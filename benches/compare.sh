#!/usr/bin/env bash
# fisheye-stereo's benchmark and the OpenCV baseline on the same pair and maps, one run
# after the other on the same machine (needs: pip install opencv-python-headless numpy).
set -euo pipefail
cd "$(dirname "$0")/.."
dir="${1:-$(mktemp -d)}"
cargo build --release --quiet
target/release/fisheye-stereo bench --runs "${RUNS:-15}" --inputs-out "$dir" 2>/dev/null
python3 benches/opencv_baseline.py "$dir"
