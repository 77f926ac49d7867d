#!/usr/bin/env python3
"""Side-by-side speed of `stereotype bench stereo` and OpenCV's StereoBM / StereoSGBM.

Same grey pair, same disparity count, same thread count, one process after the other in one
session; each figure is the median of --runs timed runs after one warm-up (with --rounds N,
the best of N such medians, OpenCV and ours alternated). Parameters match
shared/tools/opencv_stereo_eval.py (BM: block 15, uniqueness 15, texture 10, speckle 100/2,
disp12MaxDiff 1; SGBM: block 5, P1 = 8·25, P2 = 32·25, uniqueness 10, speckle 100/2,
disp12MaxDiff 1, which always includes OpenCV's 3×3 median) and ours do the same
post-processing (speckle, LR check, uniqueness; SGM also the 3×3 median).

Pairs: --pair-dir holds l{W}.png / r{W}.png for each width (made from a Middlebury scene by
resizing). Pairs: ours vs OpenCV = bm vs StereoBM, sgm --paths 5 vs MODE_SGBM,
sgm --paths 8 vs MODE_HH, sgm --paths 3 vs MODE_SGBM_3WAY. Kind `bm` runs our default, which
also matches the left border band (`x < ndisp − 1 + block/2`) that StereoBM leaves invalid;
kind `bmcv` leaves it invalid too (`--opencv-border`), the same output region as OpenCV's.

  python3 tools/opencv_stereo_bench.py --bin target/release/stereotype --pair-dir /tmp/pairs --md out.md
"""
import argparse, json, subprocess, time
import cv2

SIZES = {640: 480, 1280: 720, 1920: 1080}


def cv_time(m, L, R, runs):
    m.compute(L, R)
    ts = []
    for _ in range(runs):
        t = time.perf_counter(); m.compute(L, R); ts.append((time.perf_counter() - t) * 1e3)
    return sorted(ts)[len(ts) // 2]


def cv_matcher(kind, nd):
    if kind in ("bm", "bmcv"):
        m = cv2.StereoBM_create(numDisparities=nd, blockSize=15)
        m.setUniquenessRatio(15); m.setTextureThreshold(10)
        m.setSpeckleWindowSize(100); m.setSpeckleRange(2); m.setDisp12MaxDiff(1)
        return m
    mode = {"sgbm": cv2.STEREO_SGBM_MODE_SGBM, "hh": cv2.STEREO_SGBM_MODE_HH,
            "3way": cv2.STEREO_SGBM_MODE_SGBM_3WAY}[kind]
    return cv2.StereoSGBM_create(minDisparity=0, numDisparities=nd, blockSize=5, P1=200, P2=800,
                                 disp12MaxDiff=1, uniquenessRatio=10, speckleWindowSize=100,
                                 speckleRange=2, mode=mode)


OURS = {"bm": ["--algo", "bm", "--block", "15"],
        "bmcv": ["--algo", "bm", "--block", "15", "--opencv-border"], "sgbm": ["--algo", "sgm", "--paths", "5"],
        "hh": ["--algo", "sgm", "--paths", "8"], "3way": ["--algo", "sgm", "--paths", "3"]}


def ours_time(binary, l, r, kind, nd, threads, runs):
    cmd = [binary, "bench", "stereo", "--left", l, "--right", r, *OURS[kind], "--ndisp", str(nd),
           "--repeat", str(runs), "--threads", str(threads), "--json", "-"]
    out = subprocess.run(cmd, check=True, capture_output=True, text=True).stdout
    return json.loads(out[out.index("{"):])["median_ms"]


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--bin", required=True)
    ap.add_argument("--pair-dir", required=True)
    ap.add_argument("--widths", default="640,1280,1920")
    ap.add_argument("--ndisp", default="64,128")
    ap.add_argument("--threads", default="1,2")
    ap.add_argument("--kinds", default="bm,sgbm,3way,hh")
    ap.add_argument("--hh-widths", default="640", help="MODE_HH is slow: only these widths")
    ap.add_argument("--runs", type=int, default=5)
    ap.add_argument("--rounds", type=int, default=1,
                    help="alternate OpenCV and ours this many times per cell and keep each side's "
                         "best median (a shared, noisy host slows whole stretches of runs)")
    ap.add_argument("--md")
    a = ap.parse_args()
    rows = []
    for w in map(int, a.widths.split(",")):
        l, r = f"{a.pair_dir}/l{w}.png", f"{a.pair_dir}/r{w}.png"
        L, R = cv2.imread(l, 0), cv2.imread(r, 0)
        for nd in map(int, a.ndisp.split(",")):
            for th in map(int, a.threads.split(",")):
                cv2.setNumThreads(th)
                for kind in a.kinds.split(","):
                    if kind == "hh" and str(w) not in a.hh_widths.split(","):
                        continue
                    cv, us = float("inf"), float("inf")
                    for _ in range(a.rounds):
                        cv = min(cv, cv_time(cv_matcher(kind, nd), L, R, a.runs))
                        us = min(us, ours_time(a.bin, l, r, kind, nd, th, a.runs))
                    row = dict(size=f"{w}x{SIZES[w]}", ndisp=nd, threads=th, kind=kind, opencv_ms=cv,
                               ours_ms=us, speedup=cv / us)
                    rows.append(row)
                    print(f"{row['size']:>9} nd {nd:3d} th {th} {kind:5s} opencv {cv:8.1f} ms  ours {us:8.1f} ms  x{cv/us:5.2f}", flush=True)
    if a.md:
        with open(a.md, "w") as f:
            f.write("| size | ndisp | threads | OpenCV mode | ours | OpenCV ms | ours ms | speed-up |\n|---|---|---|---|---|---|---|---|\n")
            for r in rows:
                f.write(f"| {r['size']} | {r['ndisp']} | {r['threads']} | {r['kind']} | {' '.join(OURS[r['kind']])} | {r['opencv_ms']:.1f} | {r['ours_ms']:.1f} | {r['speedup']:.2f}× |\n")


if __name__ == "__main__":
    main()
