#!/usr/bin/env bash
# fisheye-stereo's per-frame speed against OpenCV on the same inputs: `fisheye-stereo bench`
# runs OpenCV itself (through python3 with cv2, or $FISHEYE_PYTHON) after its own rows and
# prints the ratios; this runs it with the detected kernels and with each forced set.
# Needs: pip install opencv-python-headless numpy. RUNS sets the repetitions per row.
set -euo pipefail
cd "$(dirname "$0")/.."
cargo build --release --quiet
bin=target/release/fisheye-stereo
for kernels in detected avx2 portable; do
    echo "## rectification, --kernels $kernels"
    "$bin" bench --cpu-only --runs "${RUNS:-31}" --kernels "$kernels" 2>/dev/null || echo "(not on this CPU)"
    echo "## matching, --kernels $kernels"
    "$bin" bench --stereo --cpu-only --runs "${RUNS:-7}" --kernels "$kernels" 2>/dev/null || echo "(not on this CPU)"
done
