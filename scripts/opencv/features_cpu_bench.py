#!/usr/bin/env python3
"""OpenCV side of crates/stereotype-features/examples/cpu_time.rs: process CPU time per call
(time.process_time, every thread) of FAST (t=20, NMS) on graf1 tiled to 640x480 / 1920x1080
and ORB detectAndCompute (500 / 2000) on 640x480. CPU time does not grow when other processes
share the cores, so it compares better than wall time on a loaded machine.

Usage: python3 scripts/opencv/features_cpu_bench.py /work/shared/data [seconds] [threads]
"""
import os
import sys
import time

import cv2
import numpy as np

data = sys.argv[1] if len(sys.argv) > 1 else os.environ["STEREOTYPE_DATA"]
seconds = float(sys.argv[2]) if len(sys.argv) > 2 else 3.0
cv2.setNumThreads(int(sys.argv[3]) if len(sys.argv) > 3 else 1)
p = cv2.cvtColor(cv2.imread(os.path.join(data, "images/opencv_samples/graf1.png")), cv2.COLOR_BGR2GRAY)


def tile(w, h):
    return np.tile(p, (h // p.shape[0] + 1, w // p.shape[1] + 1))[:h, :w].copy()


def per_call(f):
    n = f()
    t0 = time.process_time()
    calls = 0
    while time.process_time() - t0 < seconds:
        for _ in range(10):
            n = f()
        calls += 10
    return (time.process_time() - t0) / calls, n


fast = cv2.FastFeatureDetector_create(20, True)
for w, h in [(640, 480), (1920, 1080)]:
    im = tile(w, h)
    t, n = per_call(lambda: len(fast.detect(im)))
    print(f"fast {w}x{h}: {t * 1e3:.3f} ms CPU ({n} kps)")
im = tile(640, 480)
for n in [500, 2000]:
    orb = cv2.ORB_create(n)
    t, k = per_call(lambda: len(orb.detectAndCompute(im, None)[0]))
    print(f"orb {n} 640x480: {t * 1e3:.3f} ms CPU ({k} kps)")
print("threads", cv2.getNumThreads(), "cv2", cv2.__version__)
