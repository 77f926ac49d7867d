#!/usr/bin/env python3
"""OpenCV side of crates/stereotype-geom/benches/ransac.rs (single thread).

Same scene distributions as the Rust bench (numpy RNG, so not the same samples):
homography 2000 matches / 50 % outliers / sigma 0.5 px / 3 px; essential 1000 matches /
30 % outliers / sigma 0.5 px / f = 800 / 1 px; PnP 500 points / 30 % outliers / sigma 1 px /
8 px. Prints the median time per call and the accuracy against the ground truth.

Usage: python3 scripts/opencv/geom_ransac_bench.py [repeats]
"""
import sys
import time

import cv2
import numpy as np

cv2.setNumThreads(1)
REPS = int(sys.argv[1]) if len(sys.argv) > 1 else 50
K = np.array([[800.0, 0, 320], [0, 800, 240], [0, 0, 1]])
rng = np.random.default_rng(7)


def timeit(f):
    f()
    ts = []
    for _ in range(REPS):
        t0 = time.perf_counter()
        f()
        ts.append(time.perf_counter() - t0)
    return np.median(ts)


def rot_err_deg(a, b):
    r, _ = cv2.Rodrigues(a.T @ b)
    return np.degrees(np.linalg.norm(r))


# Homography.
H = np.array([[0.9, -0.2, 30.0], [0.15, 1.1, -12.0], [2e-4, -1e-4, 1.0]])
src = rng.uniform([0, 0], [640, 480], (2000, 2))
dst = cv2.perspectiveTransform(src[None], H)[0] + rng.normal(0, 0.5, (2000, 2))
dst[1::2] = rng.uniform([0, 0], [640, 480], (1000, 2))
t = timeit(lambda: cv2.findHomography(src, dst, cv2.RANSAC, 3.0))
Hc, _ = cv2.findHomography(src, dst, cv2.RANSAC, 3.0)
corners = np.array([[[0, 0], [640, 0], [640, 480], [0, 480]]], float)
err = np.abs(cv2.perspectiveTransform(corners, Hc) - cv2.perspectiveTransform(corners, H)).max()
print(f"homography_ransac_2000_50pct: {t * 1e3:.3f} ms, max corner error {err:.3f} px")

# Essential.
R, _ = cv2.Rodrigues(np.array([0.1, -0.15, 0.05]))
tt = np.array([1.0, 0.1, 0.2])
tt /= np.linalg.norm(tt)
pts = []
while len(pts) < 1000:
    z = rng.uniform(2, 8)
    p = np.array([rng.uniform(-0.5, 0.5) * z, rng.uniform(-0.4, 0.4) * z, z])
    if (R @ p + tt)[2] >= 0.5:
        pts.append(p)
P = np.array(pts)
Q = P @ R.T + tt
a = (P @ K.T)[:, :2] / P[:, 2:]
b = (Q @ K.T)[:, :2] / Q[:, 2:]
b[:300] = rng.uniform([0, 0], [640, 480], (300, 2))
a = a + rng.normal(0, 0.5, a.shape)
b = b + rng.normal(0, 0.5, b.shape)
t = timeit(lambda: cv2.findEssentialMat(a, b, K, cv2.RANSAC, 0.999, 1.0))
E, mask = cv2.findEssentialMat(a, b, K, cv2.RANSAC, 0.999, 1.0)
E = E[:3]
_, Rr, tr, _ = cv2.recoverPose(E, a, b, K, mask=mask)
terr = np.degrees(np.arccos(np.clip(tr.ravel() @ tt, -1, 1)))
print(
    f"essential_ransac_1000_30pct: {t * 1e3:.3f} ms, rotation error {rot_err_deg(Rr, R):.4f} deg, "
    f"translation angle {terr:.4f} deg, inliers {int(mask.sum())}"
)

# PnP.
Rw, _ = cv2.Rodrigues(np.array([0.2, -0.3, 0.4]))
tw = np.array([0, 0, 1000.0]) - Rw @ np.array([200.0, 200, 0])
W = np.column_stack([rng.uniform(0, 400, 500), rng.uniform(0, 400, 500), rng.uniform(-200, 200, 500)])
C = W @ Rw.T + tw
img = (C @ K.T)[:, :2] / C[:, 2:] + rng.normal(0, 1.0, (500, 2))
img[:150] = rng.uniform([0, 0], [640, 480], (150, 2))
args = dict(iterationsCount=100, reprojectionError=8.0, confidence=0.99, flags=cv2.SOLVEPNP_P3P)
t = timeit(lambda: cv2.solvePnPRansac(W, img, K, None, **args))
ok, rv, tv, inl = cv2.solvePnPRansac(W, img, K, None, **args)
Rp, _ = cv2.Rodrigues(rv)
print(
    f"pnp_ransac_500_30pct (P3P): {t * 1e3:.3f} ms, rotation error {rot_err_deg(Rp, Rw):.4f} deg, "
    f"translation error {np.linalg.norm(tv.ravel() - tw):.3f} mm, inliers {len(inl)}"
)
args["flags"] = cv2.SOLVEPNP_EPNP
t = timeit(lambda: cv2.solvePnPRansac(W, img, K, None, **args))
print(f"pnp_ransac_500_30pct (EPnP default): {t * 1e3:.3f} ms")
