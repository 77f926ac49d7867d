#!/usr/bin/env python3
"""OpenCV's cascade detector, timed and recorded, for side-by-side runs with stereotype-detect.

Needs OpenCV 4.x (OpenCV 5 dropped `cv2.CascadeClassifier`):
    pip install --target /tmp/cv4 opencv-python-headless==4.14.0.94 && export PYTHONPATH=/tmp/cv4

Usage:
    tools/opencv_detect_bench.py bench [--data DIR] [--runs N] [--threads T]
        Times cv2.CascadeClassifier.detectMultiScale(gray, 1.1, 3) on messi5.jpg and
        astronaut.png with haarcascade_frontalface_default.xml and
        lbpcascade_frontalface_improved.xml (grey from cv2.imread(..., IMREAD_GRAYSCALE)),
        median of N runs after one warm-up, and prints a table.
    tools/opencv_detect_bench.py detect IMAGE CASCADE [--neighbors N]
        Prints OpenCV's boxes (x y w h, one per line, sorted), e.g. to diff against
        `stereotype detect --json`.
    tools/opencv_detect_bench.py resize-reference
        Prints the JSON of INTER_LINEAR / INTER_LINEAR_EXACT checksums on the synthetic image
        that crates/stereotype-detect/tests/resize_opencv.rs regenerates.
"""
import argparse
import json
import os
import statistics
import sys
import time

import cv2
import numpy as np

PAIRS = [
    ("images/opencv_samples/messi5.jpg", "cascades/haarcascades/haarcascade_frontalface_default.xml"),
    ("images/opencv_samples/messi5.jpg", "cascades/lbpcascades/lbpcascade_frontalface_improved.xml"),
    ("images/skimage/astronaut.png", "cascades/haarcascades/haarcascade_frontalface_default.xml"),
    ("images/skimage/astronaut.png", "cascades/lbpcascades/lbpcascade_frontalface_improved.xml"),
]

RESIZE_SIZES = [(97, 61), (64, 40), (45, 29), (200, 150), (131, 83), (23, 17), (160, 100), (300, 7)]


def synthetic(w=160, h=100):
    """The test image of tests/resize_opencv.rs: v(x, y) = (x*x*7 + y*y*13 + x*y*3 + x*31) % 251."""
    y, x = np.mgrid[0:h, 0:w].astype(np.int64)
    return ((x * x * 7 + y * y * 13 + x * y * 3 + x * 31) % 251).astype(np.uint8)


def fnv1a64(data: bytes) -> int:
    h = 0xCBF29CE484222325
    for b in data:
        h ^= b
        h = (h * 0x100000001B3) & 0xFFFFFFFFFFFFFFFF
    return h


def cmd_bench(a):
    if not hasattr(cv2, "CascadeClassifier"):
        sys.exit(f"OpenCV {cv2.__version__} has no CascadeClassifier: use OpenCV 4.x")
    if a.threads:
        cv2.setNumThreads(a.threads)
    print(f"OpenCV {cv2.__version__}, threads {cv2.getNumThreads()}, median of {a.runs} runs")
    print("| image | cascade | boxes | OpenCV ms |")
    print("| --- | --- | --- | --- |")
    for img, casc in PAIRS:
        gray = cv2.imread(os.path.join(a.data, img), cv2.IMREAD_GRAYSCALE)
        c = cv2.CascadeClassifier(os.path.join(a.data, casc))
        boxes = c.detectMultiScale(gray, 1.1, 3)  # warm-up
        times = []
        for _ in range(a.runs):
            t = time.perf_counter()
            c.detectMultiScale(gray, 1.1, 3)
            times.append((time.perf_counter() - t) * 1e3)
        print(f"| {os.path.basename(img)} | {os.path.basename(casc)} | {len(boxes)} | {statistics.median(times):.2f} |")


def cmd_detect(a):
    gray = cv2.imread(a.image, cv2.IMREAD_GRAYSCALE)
    c = cv2.CascadeClassifier(a.cascade)
    for r in sorted(map(tuple, c.detectMultiScale(gray, 1.1, a.neighbors))):
        print(*r)


def cmd_resize_reference(_a):
    img = synthetic()
    out = {}
    for name, interp in (("linear", cv2.INTER_LINEAR), ("linear_exact", cv2.INTER_LINEAR_EXACT)):
        out[name] = [
            [w, h, fnv1a64(cv2.resize(img, (w, h), interpolation=interp).tobytes())] for w, h in RESIZE_SIZES
        ]
    print(json.dumps(out))


def main():
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    sub = p.add_subparsers(dest="cmd", required=True)
    b = sub.add_parser("bench")
    b.add_argument("--data", default=os.environ.get("STEREOTYPE_DATA", "../shared/data"))
    b.add_argument("--runs", type=int, default=20)
    b.add_argument("--threads", type=int, default=0)
    d = sub.add_parser("detect")
    d.add_argument("image")
    d.add_argument("cascade")
    d.add_argument("--neighbors", type=int, default=3)
    sub.add_parser("resize-reference")
    a = p.parse_args()
    {"bench": cmd_bench, "detect": cmd_detect, "resize-reference": cmd_resize_reference}[a.cmd](a)


if __name__ == "__main__":
    main()
