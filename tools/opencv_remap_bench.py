#!/usr/bin/env python3
"""cv2.remap (INTER_LINEAR, BORDER_CONSTANT) timing on 1280x720 grey and RGB with
precomputed fixed-point maps, the same map and images as crates/stereotype-calib/benches/calib.rs.

Also checks agreement with our remap: pass --ours DIR with gray.png and rgb.png written by
`cargo run --release -p stereotype-calib --example remap_dump DIR`.

Usage: python3 tools/opencv_remap_bench.py [--threads 1 2] [--ours DIR]
"""
import argparse
import time

import cv2
import numpy as np


def inputs():
    y, x = np.mgrid[0:720, 0:1280]
    grey = ((x * 7 + y * 3) % 256).astype(np.uint8)
    rgb = np.dstack([(x % 256), (y % 256), ((x + y) % 256)]).astype(np.uint8)
    k = np.array([[900.0, 0, 640], [0, 900.0, 360], [0, 0, 1]])
    d = np.array([-0.3, 0.1, 0.001, -0.001, 0.0])
    m1, m2 = cv2.initUndistortRectifyMap(k, d, None, k, (1280, 720), cv2.CV_16SC2)
    return grey, rgb, m1, m2


def bench(f, runs=200):
    for _ in range(10):
        f()
    ts = []
    for _ in range(runs):
        t = time.perf_counter()
        f()
        ts.append(time.perf_counter() - t)
    ts.sort()
    return ts[len(ts) // 2] * 1e3, ts[0] * 1e3


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--threads", type=int, nargs="+", default=[1, 2])
    ap.add_argument("--ours", default=None)
    a = ap.parse_args()
    grey, rgb, m1, m2 = inputs()
    for t in a.threads:
        cv2.setNumThreads(t)
        for name, img in [("gray", grey), ("rgb", rgb)]:
            med, mn = bench(lambda: cv2.remap(img, m1, m2, cv2.INTER_LINEAR, borderMode=cv2.BORDER_CONSTANT))
            print(f"cv2.remap {name} 1280x720 threads={t}: median {med:.3f} ms, min {mn:.3f} ms")
        # The keyboard band of examples/remap_time.rs: rows 440..680, columns 120..1160.
        r1, r2 = m1[440:680, 120:1160].copy(), m2[440:680, 120:1160].copy()
        for name, img in [("gray", grey), ("rgb", rgb)]:
            med, mn = bench(lambda: cv2.remap(img, r1, r2, cv2.INTER_LINEAR, borderMode=cv2.BORDER_CONSTANT))
            print(f"cv2.remap {name} roi 1040x240 threads={t}: median {med:.3f} ms, min {mn:.3f} ms")
    if a.ours:
        for name, img in [("gray", grey), ("rgb", rgb)]:
            ref = cv2.remap(img, m1, m2, cv2.INTER_LINEAR, borderMode=cv2.BORDER_CONSTANT)
            flag = cv2.IMREAD_GRAYSCALE if name == "gray" else cv2.IMREAD_COLOR_RGB
            ours = cv2.imread(f"{a.ours}/{name}.png", flag)
            diff = np.abs(ours.astype(int) - ref.astype(int))
            print(f"{name}: within 1 level on {100.0 * np.mean(diff <= 1):.4f}% of values, max diff {diff.max()}")


if __name__ == "__main__":
    main()
