#!/usr/bin/env python3
"""Kalibr AprilGrid detection through a 200° rig (issue 28): fisheye-stereo's detector against
OpenCV's cv2.aruco.ArucoDetector (DICT_APRILTAG_36h11, markerBorderBits = 2, corners refined
by its contour method, the most precise of its refinements on these images) on the same
rendered images, with exact corners.

The images come from `examples/charuco_views.rs` with an AprilGrid (half of the boards cut by
the image circle or the frame). For each detector: recall (corners found among those that lie
in the frame and inside the lens' field) within 1.5 px of the truth, corners with the right
id at any error (the nearest true corner is their own), mislabelled corners (the nearest
true corner is another id's), the error of the right ones (median, 95th percentile), whole
and cut views apart. OpenCV's marker corners are numbered as Kalibr numbers the tag's corners: the
tag Kalibr prints is OpenCV's marker of that id turned by 180°, so OpenCV's corner 0 (its
marker's top left) is the tag's bottom right.
Not a dependency of the project: a measuring tool (pip install opencv-python-headless).

usage: aprilgrid_vs_opencv.py FISHEYE_STEREO_BINARY CHARUCO_VIEWS_BINARY [--board B] [--views N] [--seed S] [--near MM] [--far MM] [--dir D]
  e.g. cargo build --release --examples && \
       python3 benches/aprilgrid_vs_opencv.py target/release/fisheye-stereo target/release/examples/charuco_views
"""
import argparse, json, subprocess, sys, tempfile, time
from pathlib import Path
import cv2
import numpy as np

sys.path.insert(0, str(Path(__file__).parent))
from charuco_vs_opencv import detect_with_cli  # noqa: E402



def score(found, visible):
    """found, visible: {id: (x, y)}. A found corner is right when its own true corner is the
    nearest true corner (any distance), mislabelled when another id's is; right corners within
    1.5 px are hits (the recall of the ChArUco bench)."""
    ids = list(visible)
    pts = np.array([visible[k] for k in ids]) if ids else np.zeros((0, 2))
    hits, right, wrong, errors = 0, 0, 0, []
    for k, p in found.items():
        if not ids:
            continue
        d = np.hypot(pts[:, 0] - p[0], pts[:, 1] - p[1])
        nearest = ids[int(np.argmin(d))]
        if nearest != k:
            wrong += 1
            continue
        right += 1
        errors.append(float(d.min()))
        hits += int(d.min() < 1.5)
    return hits, right, wrong, errors


def summary(name, rows):
    out = {}
    for label, sel in (("all", lambda r: True), ("whole", lambda r: not r["cut"]), ("cut", lambda r: r["cut"])):
        rs = [r for r in rows if sel(r)]
        vis = sum(r["visible"] for r in rs)
        errs = sorted(e for r in rs for e in r["errors"])
        out[label] = dict(recall=sum(r["hits"] for r in rs) / max(vis, 1), visible=vis, found=sum(r["hits"] for r in rs),
                          right=sum(r["right"] for r in rs), wrong=sum(r["wrong"] for r in rs),
                          median=errs[len(errs) // 2] if errs else float("nan"),
                          p95=errs[len(errs) * 95 // 100] if errs else float("nan"))
    a = out["all"]
    print(f"| {name} | {100 * a['recall']:.1f} % ({a['found']} of {a['visible']}) | {100 * out['whole']['recall']:.1f} % "
          f"| {100 * out['cut']['recall']:.1f} % | {100 * a['right'] / max(a['visible'], 1):.1f} % | {a['wrong']} "
          f"| {a['median']:.3f} | {a['p95']:.3f} |")
    return out


def kalibr_index(tag_cols, tag_id, c, r):
    tx, ty = tag_id % tag_cols, tag_id // tag_cols
    return (2 * ty + r) * (2 * tag_cols) + 2 * tx + c


# OpenCV's marker corners (TL, TR, BR, BL of its upright marker) → Kalibr's (c, r) of the tag
OPENCV_TO_KALIBR = [(1, 0), (0, 0), (0, 1), (1, 1)]


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("binary")
    ap.add_argument("views_binary")
    ap.add_argument("--board", default="aprilgrid:6x6:88mm:0.3")
    ap.add_argument("--views", type=int, default=12)
    ap.add_argument("--seed", type=int, default=7)
    ap.add_argument("--near", type=float, default=700.0, help="closest board distance, mm")
    ap.add_argument("--far", type=float, default=1200.0, help="farthest board distance, mm")
    ap.add_argument("--model", default="equidistant")
    ap.add_argument("--dir")
    a = ap.parse_args()
    work = Path(a.dir or tempfile.mkdtemp(prefix="aprilgrid-"))
    subprocess.run([a.views_binary, str(work), str(a.views), str(a.views // 2), str(a.seed), str(a.near), str(a.far),
                    a.model, a.board], check=True)
    truth = json.loads((work / "truth.json").read_text())
    spec = truth["board"]
    tag_cols, tag_rows = (int(v) for v in spec.split(":")[1].lower().split("x"))

    ours, ours_s, _ = detect_with_cli(a.binary, work, spec)

    params = cv2.aruco.DetectorParameters()
    params.markerBorderBits = 2
    params.cornerRefinementMethod = cv2.aruco.CORNER_REFINE_CONTOUR  # the best of NONE/SUBPIX/CONTOUR here
    detector = cv2.aruco.ArucoDetector(cv2.aruco.getPredefinedDictionary(cv2.aruco.DICT_APRILTAG_36h11), params)
    rows = {"fisheye-stereo": [], "OpenCV ArucoDetector": []}
    t_cv, foreign = 0.0, 0
    for im in truth["images"]:
        visible = {int(c[0]): (c[1], c[2]) for c in im["visible"]}
        gray = cv2.imread(str(work / im["image"]), cv2.IMREAD_GRAYSCALE)
        t0 = time.perf_counter()
        corners, ids, _ = detector.detectMarkers(gray)
        t_cv += time.perf_counter() - t0
        cv = {}
        for quad, tag in zip(corners, [] if ids is None else ids.reshape(-1)):
            if tag >= tag_cols * tag_rows:
                foreign += 1  # an id that is not on the board: a misread
                continue
            for k, (c, r) in enumerate(OPENCV_TO_KALIBR):
                x, y = quad.reshape(4, 2)[k]
                cv[kalibr_index(tag_cols, int(tag), c, r)] = (float(x), float(y))
        for name, found in (("fisheye-stereo", ours.get(im["image"], {})), ("OpenCV ArucoDetector", cv)):
            hits, right, wrong, errors = score(found, visible)
            rows[name].append(dict(cut=im["cut"], visible=len(visible), hits=hits, right=right, wrong=wrong,
                                   errors=errors))

    print(f"{len(truth['images'])} rendered images of {spec} through a {2 * truth['field_deg']:.0f}° {truth['model']} rig, boards "
          f"{a.near:.0f}–{a.far:.0f} mm away ({sum(im['cut'] for im in truth['images'])} cut), OpenCV {cv2.__version__}\n")
    print("| detector | recall within 1.5 px (all) | whole views | cut views | right id, any error | mislabelled "
          "| median error (px) | p95 (px) |")
    print("|---|---:|---:|---:|---:|---:|---:|---:|")
    results = {name: summary(name, r) for name, r in rows.items()}
    print(f"\nOpenCV ids not on the board: {foreign}")
    print(f"time: fisheye-stereo detect (CLI, both folders, incl. start-up) {ours_s:.2f} s; OpenCV detectMarkers {t_cv:.2f} s")
    (work / "comparison.json").write_text(json.dumps(dict(results=results, opencv_foreign_ids=foreign), indent=1))
    ok = results["fisheye-stereo"]["all"]["wrong"] == 0
    sys.exit(0 if ok else 1)


if __name__ == "__main__":
    main()
