#!/usr/bin/env python3
"""The OpenCV baseline of `fisheye-stereo bench`, on the same pair and maps, same machine.

    fisheye-stereo bench --inputs-out /tmp/fs-bench        # writes the pair and the maps
    python3 benches/opencv_baseline.py /tmp/fs-bench [THREADS]  # needs opencv-python-headless

`fisheye-stereo bench` runs this text itself (python3 -c) after its own rows and prints the
ratios. Not part of the test suite and not a dependency of the project: a side-by-side check.
"""
import sys, time
import cv2
import numpy as np

def median_ms(f, runs=15):
    f()
    t = []
    for _ in range(runs):
        s = time.perf_counter(); f(); t.append((time.perf_counter() - s) * 1e3)
    return sorted(t)[len(t) // 2]

d = sys.argv[1]
cv2.setNumThreads(int(sys.argv[2]) if len(sys.argv) > 2 else 2)
imgs = [cv2.imread(f"{d}/fisheye_{s}.png", cv2.IMREAD_COLOR) for s in ("left", "right")]
grays = [cv2.cvtColor(i, cv2.COLOR_BGR2GRAY) for i in imgs]
maps = [(cv2.imread(f"{d}/{s}_map_x.pfm", cv2.IMREAD_UNCHANGED), cv2.imread(f"{d}/{s}_map_y.pfm", cv2.IMREAD_UNCHANGED)) for s in ("left", "right")]
fixed = [cv2.convertMaps(mx, my, cv2.CV_16SC2) for mx, my in maps]
rows = [
    ("OpenCV remap RGB pair, float maps", lambda: [cv2.remap(i, mx, my, cv2.INTER_LINEAR) for i, (mx, my) in zip(imgs, maps)]),
    ("OpenCV remap RGB pair, 16SC2 maps", lambda: [cv2.remap(i, m1, m2, cv2.INTER_LINEAR) for i, (m1, m2) in zip(imgs, fixed)]),
    ("OpenCV remap gray pair, float maps", lambda: [cv2.remap(i, mx, my, cv2.INTER_LINEAR) for i, (mx, my) in zip(grays, maps)]),
    ("OpenCV remap gray pair, 16SC2 maps", lambda: [cv2.remap(i, m1, m2, cv2.INTER_LINEAR) for i, (m1, m2) in zip(grays, fixed)]),
]
K = np.array([[300.0, 0, 640], [0, 300.0, 480], [0, 0, 1]])
D = np.array([0.01, -0.004, 0.0, 0.0])
rows.append(("OpenCV fisheye.initUndistortRectifyMap, one camera",
             lambda: cv2.fisheye.initUndistortRectifyMap(K, D, np.eye(3), K, (1280, 960), cv2.CV_32FC1)))
print(f"OpenCV {cv2.__version__}, {cv2.getNumThreads()} threads")
print("| what | median ms |\n|---|---:|")
for name, f in rows:
    print(f"| {name} | {median_ms(f):.2f} |")
