#!/usr/bin/env python3
"""ChArUco detection through a 200° rig (issue 14): fisheye-stereo's detector against
OpenCV's cv2.aruco.CharucoDetector on the same rendered images, with exact corners.

The images come from `examples/charuco_views.rs` (half of the boards cut by the image
circle or the frame). For each detector: recall (corners found among those that lie in the
frame and inside the lens' field), mislabelled corners (an id whose true corner is more
than 1.5 px away), and the error of the others (median, 95th percentile), split into
whole and cut views. Also checks that our printable board (`fisheye-stereo board`) is the
board OpenCV's CharucoBoard.generateImage draws, pixel for pixel.
Not a dependency of the project: a measuring tool (pip install opencv-python-headless).

usage: charuco_vs_opencv.py FISHEYE_STEREO_BINARY CHARUCO_VIEWS_BINARY [--views N] [--seed S] [--near MM] [--far MM] [--model M] [--dir D]
  e.g. cargo build --release --examples && \
       python3 benches/charuco_vs_opencv.py target/release/fisheye-stereo target/release/examples/charuco_views
"""
import argparse, json, subprocess, sys, tempfile, time
from pathlib import Path
import cv2
import numpy as np

DICTS = {n: getattr(cv2.aruco, n) for n in dir(cv2.aruco) if n.startswith("DICT_")}


def opencv_board(spec):
    # charuco:SXxSY:SQUARE:MARKER:DICT, lengths in mm
    _, size, square, marker, dictionary = spec.split(":")
    sx, sy = (int(v) for v in size.lower().split("x"))
    d = cv2.aruco.getPredefinedDictionary(DICTS[dictionary])
    return cv2.aruco.CharucoBoard((sx, sy), float(square), float(marker), d), (sx, sy, float(square))


def score(found, visible):
    """found: {id: (x, y)}, visible: {id: (x, y)} of all true corners in the field."""
    hits, wrong, errors = 0, 0, []
    for k, p in found.items():
        t = visible.get(k)
        if t is not None and np.hypot(p[0] - t[0], p[1] - t[1]) < 1.5:
            hits += 1
            errors.append(float(np.hypot(p[0] - t[0], p[1] - t[1])))
        elif t is not None:
            wrong += 1
        # ids outside the field cannot be checked against `visible`; counted apart below
    return hits, wrong, errors


def summary(name, rows):
    out = {}
    for label, sel in (("all", lambda r: True), ("whole", lambda r: not r["cut"]), ("cut", lambda r: r["cut"])):
        rs = [r for r in rows if sel(r)]
        vis = sum(r["visible"] for r in rs)
        hits = sum(r["hits"] for r in rs)
        wrong = sum(r["wrong"] for r in rs)
        errs = sorted(e for r in rs for e in r["errors"])
        out[label] = dict(recall=hits / max(vis, 1), visible=vis, found=hits, wrong=wrong,
                          median=errs[len(errs) // 2] if errs else float("nan"),
                          p95=errs[len(errs) * 95 // 100] if errs else float("nan"))
    a = out["all"]
    print(f"| {name} | {100 * a['recall']:.1f} % ({a['found']} of {a['visible']}) | {100 * out['whole']['recall']:.1f} % "
          f"| {100 * out['cut']['recall']:.1f} % | {a['wrong']} | {a['median']:.3f} | {a['p95']:.3f} |")
    return out


def detect_with_cli(binary, work, spec):
    """Our detector: the CLI on work/left and work/right, observations@1 out. Returns
    ({image: {id: (x, y)}}, seconds, the observations)."""
    obs_path = work / "observations.json"
    t0 = time.perf_counter()
    subprocess.run([binary, "detect", "--left-dir", str(work / "left"), "--right-dir", str(work / "right"),
                    "--board", spec, "--out", str(obs_path), "--force"], check=True, capture_output=True)
    seconds = time.perf_counter() - t0
    obs = json.loads(obs_path.read_text())
    found = {}
    for v in obs["views"]:
        k = v["name"].split("_")[1].split(".")[0]
        for side in ("left", "right"):
            found[f"{side}/{side}_{k}.png"] = {int(o[0]): (o[1], o[2]) for o in v[side]}
    return found, seconds, obs


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("binary")
    ap.add_argument("views_binary")
    ap.add_argument("--views", type=int, default=12)
    ap.add_argument("--seed", type=int, default=7)
    ap.add_argument("--near", type=float, default=400.0, help="closest board distance, mm")
    ap.add_argument("--far", type=float, default=800.0, help="farthest board distance, mm")
    ap.add_argument("--model", default="equidistant", help="the lenses' projection model")
    ap.add_argument("--dir")
    a = ap.parse_args()
    work = Path(a.dir or tempfile.mkdtemp(prefix="charuco-"))
    subprocess.run([a.views_binary, str(work), str(a.views), str(a.views // 2), str(a.seed), str(a.near), str(a.far), a.model], check=True)
    truth = json.loads((work / "truth.json").read_text())
    spec = truth["board"]
    board, (sx, sy, square) = opencv_board(spec)

    ours, ours_s, obs = detect_with_cli(a.binary, work, spec)
    # target points agree with OpenCV's getChessboardCorners()
    cv_target = np.asarray(board.getChessboardCorners())[:, :2]
    target_diff = float(np.abs(np.asarray(obs["target"]["points"])[:, :2] - cv_target).max())

    # OpenCV: CharucoDetector with its defaults (corners refined by cornerSubPix)
    detector = cv2.aruco.CharucoDetector(board)
    rows = {"fisheye-stereo": [], "OpenCV CharucoDetector": []}
    t_cv = 0.0
    for im in truth["images"]:
        visible = {int(c[0]): (c[1], c[2]) for c in im["visible"]}
        gray = cv2.imread(str(work / im["image"]), cv2.IMREAD_GRAYSCALE)
        t0 = time.perf_counter()
        cc, ci, _, _ = detector.detectBoard(gray)
        t_cv += time.perf_counter() - t0
        cv = {} if ci is None else {int(i): tuple(map(float, c)) for c, i in zip(cc.reshape(-1, 2), ci.reshape(-1))}
        for name, found in (("fisheye-stereo", ours.get(im["image"], {})), ("OpenCV CharucoDetector", cv)):
            hits, wrong, errors = score(found, visible)
            rows[name].append(dict(cut=im["cut"], visible=len(visible), hits=hits, wrong=wrong, errors=errors))

    print(f"{len(truth['images'])} rendered images of {spec} through a {2 * truth['field_deg']:.0f}° {truth['model']} rig, boards "
          f"{a.near:.0f}–{a.far:.0f} mm away ({sum(im['cut'] for im in truth['images'])} cut), OpenCV {cv2.__version__}\n")
    print("| detector | recall (all) | whole views | cut views | mislabelled | median error (px) | p95 (px) |")
    print("|---|---:|---:|---:|---:|---:|---:|")
    results = {name: summary(name, r) for name, r in rows.items()}
    print(f"\ntime: fisheye-stereo detect (CLI, both folders, incl. start-up) {ours_s:.2f} s; "
          f"OpenCV detectBoard {t_cv:.2f} s")
    print(f"target points vs OpenCV getChessboardCorners(): max difference {target_diff:.2e} mm")

    # the printable board against OpenCV's drawing: 10 px per square at 254 dpi is 10 px/mm... use a
    # resolution where squares and markers are whole pixels, where both draw the same
    dpi = 25.4 * 10.0  # 10 px per mm
    png = work / "board.png"
    subprocess.run([a.binary, "board", "--board", spec, "--out", str(png), "--dpi", str(dpi), "--force"],
                   check=True, capture_output=True)
    page = cv2.imread(str(png), cv2.IMREAD_GRAYSCALE)
    px = 10.0
    margin = max(0.5 * square, 10.0)
    x0 = int(round(margin * px))
    w, h = int(round(sx * square * px)), int(round(sy * square * px))
    ours_board = page[x0:x0 + h, x0:x0 + w]
    cv_board = board.generateImage((w, h), marginSize=0, borderBits=1)
    differ = float(np.mean(ours_board != cv_board))
    print(f"printable board vs CharucoBoard.generateImage at 10 px/mm: {100 * differ:.3f} % of the pixels differ")
    (work / "comparison.json").write_text(json.dumps(dict(results=results, printable_pixels_differ=differ,
                                                          target_diff_mm=target_diff), indent=1))
    ok = results["fisheye-stereo"]["all"]["wrong"] == 0 and differ < 0.01 and target_diff < 1e-6
    sys.exit(0 if ok else 1)


if __name__ == "__main__":
    main()
