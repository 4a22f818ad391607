#!/usr/bin/env python3
"""OpenCV StereoSGBM on the rectified demo pair, for `fisheye-stereo bench --stereo`.

usage: fisheye-stereo bench --stereo --inputs-out DIR; python3 benches/opencv_sgbm.py DIR
Times cv2.StereoSGBM (64 disparities, 7×7 block, MODE_SGBM = 5 directions, and MODE_SGBM_3WAY)
on the same 1184×1206 rectified pair, 2 threads. A measuring tool, not a dependency.
"""
import sys, time
import cv2, numpy as np
d = sys.argv[1]
cv2.setNumThreads(2)
l = cv2.imread(d + "/rectified_left.png", cv2.IMREAD_GRAYSCALE)
r = cv2.imread(d + "/rectified_right.png", cv2.IMREAD_GRAYSCALE)
print(f"OpenCV {cv2.__version__}, {l.shape[1]}×{l.shape[0]}, threads {cv2.getNumThreads()}")
for name, mode in (("MODE_SGBM (5 paths)", cv2.STEREO_SGBM_MODE_SGBM), ("MODE_SGBM_3WAY", cv2.STEREO_SGBM_MODE_SGBM_3WAY), ("MODE_HH (8 paths)", cv2.STEREO_SGBM_MODE_HH)):
    s = cv2.StereoSGBM_create(minDisparity=0, numDisparities=64, blockSize=7, P1=8 * 49, P2=32 * 49, disp12MaxDiff=1, mode=mode)
    s.compute(l, r)
    t = []
    for _ in range(3):
        t0 = time.perf_counter(); disp = s.compute(l, r); t.append(time.perf_counter() - t0)
    valid = (disp >= 0).mean()
    print(f"StereoSGBM {name}: median {1e3 * sorted(t)[1]:.0f} ms, {100 * valid:.1f} % of pixels with a disparity")
