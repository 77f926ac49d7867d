#!/usr/bin/env bash
# Side-by-side timing of stereotype-calib against OpenCV (docs/bench/2026-12-13-calib.md):
# remap (1280x720 grey/RGB + a 1040x240 region, 1 and 2 threads) and chessboard detection on the
# OpenCV 640x480 sample image, ours then OpenCV's, back to back in one run.
# Usage: scripts/bench-calib.sh [DATA_DIR]   (DATA_DIR defaults to $STEREOTYPE_DATA or ../shared/data)
set -euo pipefail
cd "$(dirname "$0")/.."
data="${1:-${STEREOTYPE_DATA:-../shared/data}}"
img="$data/calib/opencv_stereo_9x6/left01.jpg"
echo "# $(date -u +%FT%TZ) $(git rev-parse --short HEAD) load: $(cut -d' ' -f1-3 /proc/loadavg)"
cargo build -q --release -p stereotype-calib --examples
bin="${CARGO_TARGET_DIR:-target}/release/examples"
"$bin/remap_time"
python3 tools/opencv_remap_bench.py --threads 1 2
tmp="$(mktemp -d)"
"$bin/remap_dump" "$tmp"
python3 tools/opencv_remap_bench.py --threads 1 --ours "$tmp" | grep within
rm -rf "$tmp"
if [ -f "$img" ]; then
  "$bin/chessboard_time" "$img"
  python3 tools/opencv_chessboard_bench.py "$img"
fi
