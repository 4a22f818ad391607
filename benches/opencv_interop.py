#!/usr/bin/env python3
"""Side-by-side check of `fisheye-stereo convert --to opencv` against OpenCV itself.

Reads a FileStorage YAML written by `fisheye-stereo convert … --to opencv` with
cv2.FileStorage, and prints cv2's own projections (cv2.fisheye.projectPoints for D of 4
values, cv2.projectPoints for 5) of fixed test rays for both cameras, as Rust array rows for
tests/interop.rs. Not a dependency of the build: `pip install opencv-python-headless`.

usage: benches/opencv_interop.py FILE.yml
"""
import sys

import cv2
import numpy as np

fs = cv2.FileStorage(sys.argv[1], cv2.FILE_STORAGE_READ)
assert fs.isOpened(), "cv2.FileStorage cannot open the file"
rays = np.array(
    [[0.0, 0.0, 1.0], [0.3, -0.2, 1.0], [-0.9, 0.4, 0.8], [1.5, 1.1, 0.6], [-2.0, -0.7, 0.5], [0.05, 3.0, 0.4]],
    dtype=np.float64,
).reshape(-1, 1, 3)
print(f"// cv2 {cv2.__version__}: image_width {int(fs.getNode('image_width').real())}, "
      f"units {fs.getNode('units').string()}")
for side, (k, d) in {"left": ("K1", "D1"), "right": ("K2", "D2")}.items():
    K = fs.getNode(k).mat()
    D = fs.getNode(d).mat().reshape(-1)
    zero = np.zeros(3)
    if D.size == 4:
        px, _ = cv2.fisheye.projectPoints(rays, zero, zero, K, D)
    else:
        px, _ = cv2.projectPoints(rays, zero, zero, K, D)
    rows = ", ".join(f"[{u:.12f}, {v:.12f}]" for u, v in px.reshape(-1, 2))
    print(f"// {side}: K {K.reshape(-1).tolist()} D {D.tolist()}")
    print(f"const CV2_{side.upper()}: [[f64; 2]; {len(rays)}] = [{rows}];")
R = fs.getNode("R").mat()
T = fs.getNode("T").mat().reshape(-1)
print(f"// R {R.reshape(-1).tolist()}\n// T {T.tolist()}")
