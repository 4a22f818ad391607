#!/usr/bin/env python3
"""Writes tests/fixtures/writers/: calibration files as real writers emit them, and what
those tools compute from them (tests/interop.rs reads both). Not a dependency of the build:
`pip install opencv-python-headless numpy`.

- python-fisheye.yml / .xml: a cv2.fisheye.stereoCalibrate script saving with
  cv2.FileStorage.write and 1-D numpy arrays (D.ravel(), T.ravel()): `!!opencv-nd-matrix`
  in YAML, `type_id="opencv-nd-matrix"` in XML.
- python-pinhole.yml: the same with the pinhole model (D of 5, 1-D), imageSize as a tuple.
- stereo-sample/intrinsics.yml + extrinsics.yml: OpenCV's samples/cpp/stereo_calib.cpp
  layout (M1 D1 M2 D2; R T R1 R2 P1 P2 Q from cv2.stereoRectify), D of 5.
- ros-equidistant/, ros-plumb_bob/: left.yaml + right.yaml exactly as ROS camera_calibration's
  stereo calibrator writes them (its lryaml: K and P to 5 decimals, R to 8, D as %8f), with
  R1 R2 P1 P2 from cv2.fisheye.stereoRectify / cv2.stereoRectify.
- ros-plumb_bob-17-digits/: the same layout with every number to 17 digits (as `convert
  --to ros` writes), where the relative pose must come back exactly.
- expected.json: per fixture cv2's projections of fixed rays (cv2.fisheye.projectPoints or
  cv2.projectPoints on the numbers as written), and for the ROS pairs the rectification maps
  (cv2.fisheye.initUndistortRectifyMap / cv2.initUndistortRectifyMap with the file's K D R P)
  at fixed rectified pixels, as stereo_image_proc would rectify.

usage: benches/real_writers.py [OUT_DIR]   (default tests/fixtures/writers)
"""
import json
import os
import sys

import cv2
import numpy as np

OUT = sys.argv[1] if len(sys.argv) > 1 else os.path.join(os.path.dirname(__file__), "..", "tests", "fixtures", "writers")
os.makedirs(OUT, exist_ok=True)
SIZE = (960, 600)
RAYS = np.array(
    [[0.0, 0.0, 1.0], [0.3, -0.2, 1.0], [-0.9, 0.4, 0.8], [0.5, 0.45, 0.6], [-0.7, -0.2, 0.5], [0.2, 0.6, 0.9]]
)
# rectified pixels at which the ROS maps are compared
RECT_PIXELS = [(480.0, 300.0), (100.0, 80.0), (850.0, 520.0), (300.0, 450.0), (700.0, 150.0), (20.0, 590.0)]

R_TRUE = cv2.Rodrigues(np.array([0.004, -0.012, 0.003]))[0]
T_M = np.array([-0.1099, 0.00043, 0.00101])  # metres: X_right = R X_left + T
KB = {
    "K1": np.array([[227.5, 0.0, 472.4], [0.0, 227.0, 307.4], [0.0, 0.0, 1.0]]),
    "D1": np.array([0.0128599, 0.00266015, -0.00586913, 0.00125781]),
    "K2": np.array([[226.9, 0.0, 477.8], [0.0, 226.0, 296.2], [0.0, 0.0, 1.0]]),
    "D2": np.array([0.0201358, -0.0154765, 0.0200509, -0.00980797]),
}
PIN = {
    "K1": np.array([[520.5, 0.0, 481.0], [0.0, 519.8, 297.5], [0.0, 0.0, 1.0]]),
    "D1": np.array([-0.28, 0.09, 1.2e-4, -3.1e-4, -0.012]),
    "K2": np.array([[521.2, 0.0, 476.5], [0.0, 520.4, 303.1], [0.0, 0.0, 1.0]]),
    "D2": np.array([-0.27, 0.085, -2.2e-4, 1.7e-4, -0.010]),
}
expected = {"rays": RAYS.tolist(), "R": R_TRUE.tolist(), "T_m": T_M.tolist(), "files": {}}


def project(K, D, rays):
    zero = np.zeros(3)
    r = rays.reshape(-1, 1, 3)
    if D.size == 4:
        px, _ = cv2.fisheye.projectPoints(r, zero, zero, K, D.reshape(1, 4))
    else:
        px, _ = cv2.projectPoints(r, zero, zero, K, D)
    return px.reshape(-1, 2).tolist()


def cameras_of(fs, keys):
    return [(fs.getNode(k).mat(), fs.getNode(d).mat().reshape(-1)) for k, d in keys]


def record(name, cams):
    expected["files"][name] = {"left": project(*cams[0], RAYS), "right": project(*cams[1], RAYS)}


# cv2 from Python, 1-D arrays: fisheye YAML and XML, pinhole YAML
for name, model, size_style in [
    ("python-fisheye.yml", KB, "wh"),
    ("python-fisheye.xml", KB, "tuple"),
    ("python-pinhole.yml", PIN, "tuple"),
]:
    fs = cv2.FileStorage(os.path.join(OUT, name), cv2.FILE_STORAGE_WRITE)
    if size_style == "wh":
        fs.write("image_width", SIZE[0])
        fs.write("image_height", SIZE[1])
    else:
        fs.write("imageSize", SIZE)
    for k in ("K1", "D1", "K2", "D2"):
        fs.write(k, model[k].ravel() if k.startswith("D") else model[k])
    fs.write("R", R_TRUE)
    fs.write("T", T_M.ravel())
    fs.release()
    fs = cv2.FileStorage(os.path.join(OUT, name), cv2.FILE_STORAGE_READ)
    record(name, cameras_of(fs, [("K1", "D1"), ("K2", "D2")]))
    fs.release()

# OpenCV's stereo_calib.cpp: intrinsics.yml and extrinsics.yml
sample = os.path.join(OUT, "stereo-sample")
os.makedirs(sample, exist_ok=True)
R1, R2, P1, P2, Q, _, _ = cv2.stereoRectify(PIN["K1"], PIN["D1"], PIN["K2"], PIN["D2"], SIZE, R_TRUE, T_M.reshape(3, 1), alpha=-1)
fs = cv2.FileStorage(os.path.join(sample, "intrinsics.yml"), cv2.FILE_STORAGE_WRITE)
for k, v in [("M1", PIN["K1"]), ("D1", PIN["D1"].reshape(1, 5)), ("M2", PIN["K2"]), ("D2", PIN["D2"].reshape(1, 5))]:
    fs.write(k, v)
fs.release()
fs = cv2.FileStorage(os.path.join(sample, "extrinsics.yml"), cv2.FILE_STORAGE_WRITE)
for k, v in [("R", R_TRUE), ("T", T_M.reshape(3, 1)), ("R1", R1), ("R2", R2), ("P1", P1), ("P2", P2), ("Q", Q)]:
    fs.write(k, v)
fs.release()
fs = cv2.FileStorage(os.path.join(sample, "intrinsics.yml"), cv2.FILE_STORAGE_READ)
record("stereo-sample", cameras_of(fs, [("M1", "D1"), ("M2", "D2")]))
fs.release()


# ROS camera_calibration (image_pipeline camera_calibration/calibrator.py, lryaml)
def format_mat(x, precision):
    return "[%s]" % (
        np.array2string(x, precision=precision, suppress_small=True, separator=", ")
        .replace("[", "")
        .replace("]", "")
        .replace("\n", "\n        ")
    )


def lryaml(name, d, k, r, p, size, dist_model, digits=None):
    # digits: every number to that many significant digits (a careful script's file in the
    # same layout); None: camera_calibration's own precision
    def mat(x, precision):
        return "[%s]" % ", ".join("%.*g" % (digits, v) for v in x.flat) if digits else format_mat(x, precision)

    d_text = ", ".join(("%.*g" % (digits, x)) if digits else ("%8f" % x) for x in d.flat)
    return "\n".join(
        [
            "image_width: %d" % size[0],
            "image_height: %d" % size[1],
            "camera_name: " + name,
            "camera_matrix:",
            "  rows: 3",
            "  cols: 3",
            "  data: " + mat(k, 5),
            "distortion_model: " + dist_model,
            "distortion_coefficients:",
            "  rows: 1",
            "  cols: %d" % d.size,
            "  data: [%s]" % d_text,
            "rectification_matrix:",
            "  rows: 3",
            "  cols: 3",
            "  data: " + mat(r, 8),
            "projection_matrix:",
            "  rows: 3",
            "  cols: 4",
            "  data: " + mat(p, 5),
            "",
        ]
    )


def read_ros(path):
    # the numbers as written (PyYAML would do; plain parsing keeps the script to cv2 + numpy)
    text = open(path).read()
    out = {}
    for key in ("camera_matrix", "distortion_coefficients", "rectification_matrix", "projection_matrix"):
        body = text.split(key + ":", 1)[1].split("data:", 1)[1]
        out[key] = np.array([float(v) for v in body.split("[", 1)[1].split("]", 1)[0].split(",")])
    return out


for dist_model, model, digits in [("equidistant", KB, None), ("plumb_bob", PIN, None), ("plumb_bob", PIN, 17)]:
    name = "ros-" + dist_model + ("-17-digits" if digits else "")
    folder = os.path.join(OUT, name)
    os.makedirs(folder, exist_ok=True)
    if dist_model == "equidistant":
        D1, D2 = model["D1"].reshape(1, 4), model["D2"].reshape(1, 4)
        R1, R2, P1, P2, Q = cv2.fisheye.stereoRectify(
            model["K1"], D1, model["K2"], D2, SIZE, R_TRUE, T_M.reshape(3, 1), flags=cv2.CALIB_ZERO_DISPARITY, balance=0.0,
            fov_scale=1.1
        )
        # OpenCV 5.1's new camera matrix for a lens this wide is degenerate (f' ≈ 1e-3: the image
        # corners lie beyond 90°), so the projections are set as a user would: f' = 210, the
        # centre of the image, P2's Tx = f' · (R2 T)_x as CALIB_ZERO_DISPARITY gives
        f_new, rt = 210.0, R2 @ T_M
        P1 = np.array([[f_new, 0.0, 480.0, 0.0], [0.0, f_new, 300.0, 0.0], [0.0, 0.0, 1.0, 0.0]])
        P2 = P1.copy()
        P2[0, 3] = f_new * rt[0]
    else:
        D1, D2 = model["D1"].reshape(1, 5), model["D2"].reshape(1, 5)
        R1, R2, P1, P2, Q, _, _ = cv2.stereoRectify(model["K1"], D1, model["K2"], D2, SIZE, R_TRUE, T_M.reshape(3, 1), alpha=0)
    entry = {}
    for side, k, d, r, p in [("left", model["K1"], D1, R1, P1), ("right", model["K2"], D2, R2, P2)]:
        path = os.path.join(folder, side + ".yaml")
        with open(path, "w") as f:
            f.write(lryaml("narrow_stereo/" + side, d, k, r, p, SIZE, dist_model, digits))
        m = read_ros(path)
        K, D = m["camera_matrix"].reshape(3, 3), m["distortion_coefficients"]
        R, P = m["rectification_matrix"].reshape(3, 3), m["projection_matrix"].reshape(3, 4)
        if dist_model == "equidistant":
            mx, my = cv2.fisheye.initUndistortRectifyMap(K, D.reshape(1, 4), R, P, SIZE, cv2.CV_32FC1)
        else:
            mx, my = cv2.initUndistortRectifyMap(K, D, R, P, SIZE, cv2.CV_32FC1)
        # the exact map at integer pixels (the float map is the same numbers in f32)
        maps = [[float(mx[int(v), int(u)]), float(my[int(v), int(u)])] for u, v in RECT_PIXELS]
        entry[side] = project(K, D, RAYS)
        entry[side + "_map"] = maps
    entry["rect_pixels"] = RECT_PIXELS
    expected["files"][name] = entry

with open(os.path.join(OUT, "expected.json"), "w") as f:
    json.dump({"cv2": cv2.__version__, **expected}, f, indent=1)
    f.write("\n")
print("wrote", os.path.abspath(OUT))
