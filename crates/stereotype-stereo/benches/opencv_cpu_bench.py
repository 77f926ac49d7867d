#!/usr/bin/env python3
"""Side-by-side 1-thread CPU time of our matchers (examples/run_pair) and OpenCV 5.1's.

For a loaded shared machine: process CPU time (user + system) of a 1-thread run is far steadier
than wall time when other jobs compete for the cores. Both sides run back to back, alternating,
--rounds times; each round times --runs frames after a warm-up; the figure is the minimum over
rounds of the per-frame CPU ms (ours: run_pair's own /proc/self/stat reading; OpenCV:
time.process_time around compute). Parameters as tools/opencv_stereo_bench.py (BM block 15,
uniqueness 15, texture 10, speckle 100/2 (16x), disp12MaxDiff 1; SGBM block 5, P1 200, P2 800,
uniqueness 10, speckle 100/2, disp12MaxDiff 1 (+ its 3x3 median); ours: run_pair bm / sgm5 /
sgm3 / sgm8 with the same post-processing).

  python3 crates/stereotype-stereo/benches/opencv_cpu_bench.py \\
      --bin /work/target-stereo/release/examples/run_pair --pair-dir /tmp/pairs
"""
import argparse, os, re, subprocess, time
import cv2

SIZES = {640: 480, 1280: 720, 1920: 1080}
OURS = {"bm": "bm", "sgbm": "sgm5", "3way": "sgm3", "hh": "sgm8"}


def cv_matcher(kind, nd):
    if kind == "bm":
        m = cv2.StereoBM_create(numDisparities=nd, blockSize=15)
        m.setUniquenessRatio(15); m.setTextureThreshold(10)
        m.setSpeckleWindowSize(100); m.setSpeckleRange(2); m.setDisp12MaxDiff(1)
        return m
    mode = {"sgbm": cv2.STEREO_SGBM_MODE_SGBM, "hh": cv2.STEREO_SGBM_MODE_HH,
            "3way": cv2.STEREO_SGBM_MODE_SGBM_3WAY}[kind]
    return cv2.StereoSGBM_create(minDisparity=0, numDisparities=nd, blockSize=5, P1=200, P2=800,
                                 disp12MaxDiff=1, uniquenessRatio=10, speckleWindowSize=100,
                                 speckleRange=2, mode=mode)


def cv_cpu(m, L, R, runs):
    m.compute(L, R)
    t = time.process_time()
    for _ in range(runs):
        m.compute(L, R)
    return (time.process_time() - t) * 1e3 / runs


def ours_cpu(binary, l, r, kind, nd, runs):
    env = dict(os.environ, RAYON_NUM_THREADS="1")
    # One warm-up frame is inside: run_pair times all N frames after reading the images.
    out = subprocess.run([binary, l, r, OURS[kind], str(nd), str(runs)], env=env, check=True,
                         capture_output=True, text=True).stderr
    return float(re.search(r"([0-9.]+) CPU ms per frame", out).group(1))


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--bin", required=True)
    ap.add_argument("--pair-dir", required=True)
    ap.add_argument("--widths", default="640,1280,1920")
    ap.add_argument("--ndisp", default="64,128")
    ap.add_argument("--kinds", default="bm,sgbm")
    ap.add_argument("--runs", type=int, default=5)
    ap.add_argument("--rounds", type=int, default=3)
    a = ap.parse_args()
    cv2.setNumThreads(1)
    print("| size | ndisp | OpenCV mode | ours | OpenCV CPU ms | ours CPU ms | speed-up |")
    print("|---|---|---|---|---|---|---|")
    for w in map(int, a.widths.split(",")):
        l, r = f"{a.pair_dir}/l{w}.png", f"{a.pair_dir}/r{w}.png"
        L, R = cv2.imread(l, 0), cv2.imread(r, 0)
        for nd in map(int, a.ndisp.split(",")):
            for kind in a.kinds.split(","):
                m = cv_matcher(kind, nd)
                cv, us = [], []
                for _ in range(a.rounds):
                    cv.append(cv_cpu(m, L, R, a.runs))
                    us.append(ours_cpu(a.bin, l, r, kind, nd, a.runs))
                c, u = min(cv), min(us)
                print(f"| {w}x{SIZES[w]} | {nd} | {kind} | run_pair {OURS[kind]} | {c:.1f} | {u:.1f} | {c / u:.2f}× |",
                      flush=True)


if __name__ == "__main__":
    main()
