#!/usr/bin/env python3
"""OpenCV comparison for `fisheye-stereo calibrate --left-dir/--right-dir` (issue 4).

Runs findChessboardCorners + cornerSubPix + cv2.fisheye.stereoCalibrate on the same
image folders (the source's flags, SOURCE.md of the sourishg set) and prints the
reprojection RMS per observed point, sqrt(Σ(du² + dv²) / N) over both cameras: the
definition of calibration@1's `rms_px`. With --observations OBS.json it also calibrates
OpenCV's model on *our* detected corners (same views), to separate detector from model.
Not a dependency of the project: a measuring tool (pip install opencv-python-headless).

usage: opencv_calibration.py LEFT_DIR RIGHT_DIR COLS ROWS SQUARE [--observations OBS.json] [--skip NAME,NAME]
(--skip leaves out pairs by left file name, e.g. the views our calibration rejected)
"""
import json, re, sys, time
from pathlib import Path
import cv2
import numpy as np

def natural(p):
    return [int(t) if t.isdigit() else t for t in re.split(r'(\d+)', p.name)]

def images(d):
    return sorted([p for p in Path(d).iterdir() if p.suffix.lower() in ('.png', '.jpg', '.jpeg', '.tif', '.tiff')], key=natural)

def stereo(obj, left, right, size):
    K = np.array([[230.0, 0, size[0] / 2], [0, 230.0, size[1] / 2], [0, 0, 1]])
    K1, K2, D1, D2 = K.copy(), K.copy(), np.zeros((4, 1)), np.zeros((4, 1))
    flags = cv2.fisheye.CALIB_RECOMPUTE_EXTRINSIC | cv2.fisheye.CALIB_CHECK_COND | cv2.fisheye.CALIB_FIX_SKEW | cv2.fisheye.CALIB_USE_INTRINSIC_GUESS
    # The source's criteria (3, 12, 0) stop after 12 iterations; also run to convergence.
    out = {}
    for label, crit in (("source criteria (12 iterations)", (3, 12, 0)), ("converged (200 iterations)", (3, 200, 1e-12))):
        try:
            r = cv2.fisheye.stereoCalibrate(obj, left, right, K1.copy(), D1.copy(), K2.copy(), D2.copy(), size, flags=flags, criteria=crit)
        except cv2.error as e:
            out[label] = f"failed: {str(e).splitlines()[-1][:120]}"
            continue
        rms, k1, d1, k2, d2, R, T = r[:7]
        # OpenCV's fisheye RMS is per observed point over both cameras, as calibration@1's rms_px
        out[label] = dict(opencv_rms=rms, K1=k1.tolist(), D1=d1.ravel().tolist(), K2=k2.tolist(), D2=d2.ravel().tolist(),
                          R=R.tolist(), T=np.ravel(T).tolist(), baseline=float(np.linalg.norm(T)))
    return out

def main():
    a = sys.argv[1:]
    ld, rd, cols, rows, square = a[0], a[1], int(a[2]), int(a[3]), float(a[4])
    L, R = images(ld), images(rd)
    objp = np.zeros((1, cols * rows, 3), np.float64)
    objp[0, :, :2] = np.mgrid[0:cols, 0:rows].T.reshape(-1, 2) * square
    obj, left, right, names, found = [], [], [], [], 0
    t0 = time.time()
    skip = a[a.index("--skip") + 1].split(",") if "--skip" in a else []
    for lp, rp in zip(L, R):
        if lp.name in skip:
            continue
        cs = []
        for p in (lp, rp):
            g = cv2.imread(str(p), cv2.IMREAD_GRAYSCALE)
            ok, c = cv2.findChessboardCorners(g, (cols, rows), flags=cv2.CALIB_CB_ADAPTIVE_THRESH | cv2.CALIB_CB_FILTER_QUADS)
            if ok:
                found += 1
                c = cv2.cornerSubPix(g, c, (5, 5), (-1, -1), (cv2.TERM_CRITERIA_EPS | cv2.TERM_CRITERIA_MAX_ITER, 30, 0.1))
            cs.append(c if ok else None)
        if cs[0] is not None and cs[1] is not None:
            obj.append(objp.copy()); left.append(cs[0].reshape(1, -1, 2).astype(np.float64)); right.append(cs[1].reshape(1, -1, 2).astype(np.float64)); names.append(lp.name)
    size = g.shape[::-1]
    print(f"OpenCV {cv2.__version__}: board in {found}/{2 * len(L)} images, {len(obj)} pairs used, detection {1e3 * (time.time() - t0) / (2 * len(L)):.1f} ms/image")
    res = {"opencv_detection": stereo(obj, left, right, size)}
    if "--observations" in a:
        o = json.load(open(a[a.index("--observations") + 1]))
        ol, orr, oo = [], [], []
        for v in o["views"]:
            if v["name"] in skip:
                continue
            if len(v["left"]) == cols * rows and len(v["right"]) == cols * rows:
                ol.append(np.array([[p[1], p[2]] for p in sorted(v["left"])], np.float64).reshape(1, -1, 2))
                orr.append(np.array([[p[1], p[2]] for p in sorted(v["right"])], np.float64).reshape(1, -1, 2))
                oo.append(objp.copy())
        res["our_detection"] = stereo(oo, ol, orr, size)
        res["our_detection_views"] = len(oo)
    print(json.dumps(res, indent=1))

main()
