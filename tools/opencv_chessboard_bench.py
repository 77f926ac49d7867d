#!/usr/bin/env python3
"""cv2.findChessboardCorners (9x6, ADAPTIVE_THRESH | NORMALIZE_IMAGE, OpenCV's defaults) on the
640x480 OpenCV sample image left01.jpg, single thread, to compare with
`cargo bench -p stereotype-calib --bench calib -- find_chessboard`.

Usage: python3 tools/opencv_chessboard_bench.py /work/shared/data/calib/opencv_stereo_9x6/left01.jpg
"""
import sys
import time

import cv2

img = cv2.imread(sys.argv[1], cv2.IMREAD_GRAYSCALE)
cv2.setNumThreads(1)
flags = cv2.CALIB_CB_ADAPTIVE_THRESH | cv2.CALIB_CB_NORMALIZE_IMAGE
ts = []
for i in range(30):
    t = time.perf_counter()
    ok, c = cv2.findChessboardCorners(img, (9, 6), flags=flags)
    ts.append(time.perf_counter() - t)
assert ok
ts.sort()
print(f"cv2.findChessboardCorners 640x480: median {ts[len(ts) // 2] * 1e3:.2f} ms, min {ts[0] * 1e3:.2f} ms")
