#!/usr/bin/env bash
# Side-by-side timing of stereotype-calib against OpenCV (docs/bench/2026-12-13-calib.md):
# remap (1280x720 grey/RGB + a 1040x240 region, 1 and 2 threads) and chessboard detection on the
# OpenCV 640x480 sample image, ours then OpenCV's, back to back in one run.
# Usage: scripts/bench-calib.sh [DATA_DIR]   (DATA_DIR defaults to $STEREOTYPE_DATA or ../shared/data)
# Environment: CHESSBOARD_ONLY=1 skips remap; ROUNDS=N alternates the chessboard pair N times
# (default 3; on a loaded machine compare the best round of each side); COMMIT=… labels the run
# (default: git rev-parse --short HEAD).
set -euo pipefail
cd "$(dirname "$0")/.."
data="${1:-${STEREOTYPE_DATA:-../shared/data}}"
img="$data/calib/opencv_stereo_9x6/left01.jpg"
commit="${COMMIT:-$(git rev-parse --short HEAD)}"
echo "# $(date -u +%FT%TZ) $commit load: $(cut -d' ' -f1-3 /proc/loadavg)"
cargo build -q --release -p stereotype-calib --examples
bin="${CARGO_TARGET_DIR:-target}/release/examples"
if [ "${CHESSBOARD_ONLY:-0}" != 1 ]; then
  "$bin/remap_time"
  python3 tools/opencv_remap_bench.py --threads 1 2
  tmp="$(mktemp -d)"
  "$bin/remap_dump" "$tmp"
  python3 tools/opencv_remap_bench.py --threads 1 --ours "$tmp" | grep within
  rm -rf "$tmp"
fi
if [ -f "$img" ]; then
  for round in $(seq 1 "${ROUNDS:-3}"); do
    echo "## chessboard round $round, load: $(cut -d' ' -f1-3 /proc/loadavg)"
    "$bin/chessboard_time" "$img"
    python3 tools/opencv_chessboard_bench.py "$img"
  done
  # OpenCV's thread CPU time per call (not counting time preempted), to set beside
  # `cargo bench -p stereotype-calib --bench calib -- find_chessboard_detect_left01_640x480_cpu`.
  python3 - "$img" <<'PY'
import sys, time
import cv2
img = cv2.imread(sys.argv[1], cv2.IMREAD_GRAYSCALE)
cv2.setNumThreads(1)
flags = cv2.CALIB_CB_ADAPTIVE_THRESH | cv2.CALIB_CB_NORMALIZE_IMAGE
for _ in range(10):
    cv2.findChessboardCorners(img, (9, 6), flags=flags)
ts = []
for _ in range(200):
    t = time.thread_time_ns()
    ok, _c = cv2.findChessboardCorners(img, (9, 6), flags=flags)
    ts.append(time.thread_time_ns() - t)
    assert ok
ts.sort()
print(f"cv2.findChessboardCorners 640x480 thread CPU: median {ts[100] / 1e6:.3f} ms, min {ts[0] / 1e6:.3f} ms")
PY
fi
