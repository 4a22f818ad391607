#!/usr/bin/env python3
"""`fisheye-stereo match --backend cpu` against OpenCV's StereoSGBM, side by side in one run.

usage: python3 benches/match_vs_opencv.py [BINARY] [--runs N]

Writes the rectified demo pair (1184×1206, epipolar-equidistant) with `bench --stereo
--inputs-out`, converts it to gray once with OpenCV (both matchers get the same gray pixels:
ours as gray PNGs), then alternates, N times: `fisheye-stereo match` on it (64 disparities; the
time it prints is the matching alone, without reading and writing files; with the default
downward paths and with `--paths cross`) and cv2.StereoSGBM compute() in MODE_SGBM_3WAY and
MODE_SGBM (64 disparities, 7×7 block, 2 threads), plain and with the invalidation ours runs by
default (uniquenessRatio 10, speckle filter 100 px / 1 px: what `match` does unless told
otherwise). Ours twice: the one-shot time of a fresh process (its buffers made and first
touched in the timed call), and, with `--repeat`, the 3 frames after it with the matcher
kept; OpenCV's objects are warmed up once before timing and then timed 3 times per run.
Also the whole runs: a `match` process from start to exit (reading the PNGs and writing its
outputs into a new folder, with and without the PNG preview, and writing over the files of the
run before) against OpenCV's imread of both PNGs plus one compute(). Prints the medians and
each matcher's peak memory (the CLI's peak resident set as `match` prints it, else from wait4
of each child; OpenCV's from the growth of this process's). Needs
`pip install opencv-python-headless`; a measuring tool, not a dependency of the build.
"""
import os
import re
import resource
import shutil
import subprocess
import sys
import tempfile
import time

import cv2

args = [a for a in sys.argv[1:] if not a.startswith("--")]
binary = args[0] if args else "target/release/fisheye-stereo"
runs = int(sys.argv[sys.argv.index("--runs") + 1]) if "--runs" in sys.argv else 7
# frames matched again by each `match --repeat` process after its first (one-shot) frame,
# the matcher kept: like OpenCV's, whose StereoSGBM object is warmed up once before timing
KEPT = 3
work = tempfile.mkdtemp(prefix="match-vs-opencv-")
subprocess.run([binary, "bench", "--stereo", "--cpu-only", "--runs", "1", "--inputs-out", work],
               check=True, capture_output=True)
colour = [os.path.join(work, f"rectified_{side}.png") for side in ("left", "right")]
l, r = (cv2.imread(path, cv2.IMREAD_GRAYSCALE) for path in colour)
# both matchers get the same gray pair: OpenCV's arrays, and ours as gray PNGs of them (a
# colour PNG would add our own luma conversion to our time, which OpenCV's does not include)
left, right = os.path.join(work, "gray_left.png"), os.path.join(work, "gray_right.png")
cv2.imwrite(left, l)
cv2.imwrite(right, r)
cv2.setNumThreads(2)
print(f"pair {l.shape[1]}×{l.shape[0]}, 64 disparities; OpenCV {cv2.__version__} with {cv2.getNumThreads()} threads; "
      f"{os.cpu_count()} cores")

rss_before = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss
modes = (("MODE_SGBM_3WAY", cv2.STEREO_SGBM_MODE_SGBM_3WAY), ("MODE_SGBM", cv2.STEREO_SGBM_MODE_SGBM))
sgbm = {}
for name, mode in modes:
    for extra, kw in (("", {}), (" + uniqueness 10, speckles 100", dict(uniquenessRatio=10, speckleWindowSize=100,
                                                                          speckleRange=1))):
        sgbm[name + extra] = cv2.StereoSGBM_create(minDisparity=0, numDisparities=64, blockSize=7, P1=8 * 49,
                                                   P2=32 * 49, disp12MaxDiff=1, mode=mode, **kw)
for s in sgbm.values():
    s.compute(l, r)  # warm up
opencv_rss_mb = (resource.getrusage(resource.RUSAGE_SELF).ru_maxrss - rss_before) / 1024

ours = {"fisheye-stereo match --backend cpu": ["--repeat", str(KEPT + 1)],
        "fisheye-stereo match --backend cpu --paths cross": ["--paths", "cross"]}
KEPT_NAME = "fisheye-stereo match --backend cpu, matcher kept (--repeat)"
times = {**{n: [] for n in ours}, KEPT_NAME: [], **{f"OpenCV {n}": [] for n in sgbm}}
ours_rss = {n: 0 for n in ours}
# each run of a process writes into a new folder, as a run over a folder of pairs does; the
# last row writes over the outputs of the run before (`--force`): on ext4 replacing a file by a
# rename makes the rename start the new file's writeback first (its `auto_da_alloc`)
PROCESS = {"fisheye-stereo match process (read PNGs, match, write disparity.pfm + .png)": [],
           "fisheye-stereo match --no-preview process (write disparity.pfm)": ["--no-preview"],
           "fisheye-stereo match process, writing over the last run's files (--force)": ["--force"]}
OPENCV_PROCESS = "OpenCV imread both + MODE_SGBM_3WAY compute (in-process)"
whole = {**{n: [] for n in PROCESS}, OPENCV_PROCESS: []}
for run in range(runs):
    for name, extra in ours.items():
        child = subprocess.Popen([binary, "match", "--left", left, "--right", right, "--max-disparity", "64",
                                  "--out", os.path.join(work, "ours"), "--backend", "cpu", "--force", *extra],
                                 stdout=subprocess.PIPE, stderr=subprocess.DEVNULL, text=True)
        out = child.stdout.read()
        # this child's resources (wait4), not the maximum over all children
        _, status, usage = os.wait4(child.pid, 0)
        assert status == 0, f"{name} failed"
        # its own peak (VmHWM, printed by `match`): wait4's ru_maxrss also counts this Python
        # process, which the child was between fork and exec
        peak = re.search(r"peak resident memory so far: (\d+) MB", out)
        ours_rss[name] = max(ours_rss[name], 1024 * int(peak.group(1)) if peak else usage.ru_maxrss)
        ms = float(re.search(r"matched in (\d+(?:\.\d+)?) ms", out).group(1))
        times[name].append(ms)
        kept = re.search(r"with the matcher kept: ([\d., ]+) ms", out)
        if kept:
            times[KEPT_NAME] += [float(t) for t in kept.group(1).split(", ")]
    # whole processes: ours from fork to exit (read the PNGs, match, write the outputs), OpenCV's
    # imread of both PNGs and one compute() of the warmed-up 3WAY object, in this process
    for k, (name, extra) in enumerate(PROCESS.items()):
        folder = os.path.join(work, "ours-process" if "--force" in extra else f"ours-process-{run}-{k}")
        start = time.perf_counter()
        subprocess.run([binary, "match", "--left", left, "--right", right, "--max-disparity", "64",
                        "--out", folder, "--backend", "cpu", *extra], check=True, capture_output=True)
        whole[name].append(1e3 * (time.perf_counter() - start))
        if "--force" not in extra:
            shutil.rmtree(folder)
    start = time.perf_counter()
    sgbm["MODE_SGBM_3WAY"].compute(cv2.imread(left, cv2.IMREAD_GRAYSCALE), cv2.imread(right, cv2.IMREAD_GRAYSCALE))
    whole[OPENCV_PROCESS].append(1e3 * (time.perf_counter() - start))
    for name, s in sgbm.items():
        for _ in range(KEPT):
            start = time.perf_counter()
            s.compute(l, r)
            times[f"OpenCV {name}"].append(1e3 * (time.perf_counter() - start))

print("\n| matcher | median ms | min ms | peak memory |")
print("|---|---:|---:|---:|")
for name, t in times.items():
    t = sorted(t)
    mem = (f"{ours_rss[name] / 1024:.0f} MB (process)" if name in ours
           else "as above" if name == KEPT_NAME else f"+{opencv_rss_mb:.0f} MB (all modes)")
    print(f"| {name} | {t[len(t) // 2]:.0f} | {t[0]:.0f} | {mem} |")

print("\n| whole run | median ms | min ms |")
print("|---|---:|---:|")
for name, t in whole.items():
    t = sorted(t)
    print(f"| {name} | {t[len(t) // 2]:.0f} | {t[0]:.0f} |")
