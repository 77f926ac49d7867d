#!/usr/bin/env python3
"""OpenCV side of the features benches (crates/stereotype-features/benches/features.rs), on the
same inputs: graf1.png tiled to 640x480 and 1920x1080 for FAST (threshold 20, NMS), 640x480
for ORB detectAndCompute (500 / 2000 features), ORB descriptors of graf1 tiled to 1280x960 for
BFMatcher(NORM_HAMMING).knnMatch(k=2) 2000 x 2000, and findHomography(RANSAC, 3) on 2000
synthetic matches with 50 % outliers. Median of N runs, cv2.setNumThreads(T).
Run: python3 tools/opencv_features_bench.py /work/shared/data [threads]"""
import os, sys, time, statistics
import cv2, numpy as np

data = sys.argv[1] if len(sys.argv) > 1 else os.environ["STEREOTYPE_DATA"]
threads = int(sys.argv[2]) if len(sys.argv) > 2 else cv2.getNumThreads()
cv2.setNumThreads(threads)
p = cv2.cvtColor(cv2.imread(os.path.join(data, "images/opencv_samples/graf1.png")), cv2.COLOR_BGR2GRAY)
tile = lambda w, h: np.tile(p, (h // p.shape[0] + 1, w // p.shape[1] + 1))[:h, :w].copy()

def med(f, n=30):
    f()
    ts = []
    for _ in range(n):
        t = time.perf_counter(); f(); ts.append((time.perf_counter() - t) * 1e3)
    return statistics.median(ts)

fast = cv2.FastFeatureDetector_create(20, True)
for w, h in [(640, 480), (1920, 1080)]:
    im = tile(w, h)
    print(f"fast {w}x{h}: {med(lambda: fast.detect(im)):.3f} ms ({len(fast.detect(im))} kps)")
im = tile(640, 480)
for n in [500, 2000]:
    orb = cv2.ORB_create(n)
    print(f"orb {n} 640x480: {med(lambda: orb.detectAndCompute(im, None)):.3f} ms")
orb = cv2.ORB_create(2000)
_, d = orb.detectAndCompute(tile(1280, 960), None)
q = np.resize(d, (2000, 32)); t = np.resize(d[::-1], (2000, 32))
bf = cv2.BFMatcher(cv2.NORM_HAMMING)
print(f"knn2 2000x2000: {med(lambda: bf.knnMatch(q, t, k=2), 10):.3f} ms")
rng = np.random.default_rng(5)
H = np.array([[0.9, -0.2, 30.0], [0.15, 1.1, -12.0], [2e-4, -1e-4, 1.0]])
src = rng.uniform([0, 0], [640, 480], (2000, 2))
dst = cv2.perspectiveTransform(src.reshape(-1, 1, 2), H).reshape(-1, 2) + rng.normal(0, 0.5, (2000, 2))
dst[1::2] = rng.uniform([0, 0], [640, 480], (1000, 2))
src32, dst32 = src.astype(np.float32), dst.astype(np.float32)
print(f"findHomography RANSAC 2000 (50% out): {med(lambda: cv2.findHomography(src32, dst32, cv2.RANSAC, 3.0)):.3f} ms")
print("threads", threads, "cv2", cv2.__version__)
