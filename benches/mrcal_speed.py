#!/usr/bin/env python3
"""mrcal's calibration time on the same observations as `fisheye-stereo calibrate`.

    fisheye-stereo synth --seed 7 --views 30 --out obs.json     # bench --calibration's set
    python3 benches/mrcal_speed.py obs.json [LENSMODEL] [FOCAL]  # Debian: apt-get install mrcal
    time fisheye-stereo calibrate obs.json --out cal.json        # ours, for the ratio

Writes the observations@1 file's corners as mrcal's corners cache (one row per board corner
in the target's order, '-' where a corner was not seen; the target must be a planar grid with
x fastest), runs mrcal-calibrate-cameras on it (LENSMODEL_OPENCV8 by default, FOCAL 350 px as
the seed) and prints its wall time and RMS. Not part of the test suite: a side-by-side check.
"""
import json
import subprocess
import sys
import tempfile
import time

obs = json.load(open(sys.argv[1]))
model = sys.argv[2] if len(sys.argv) > 2 else "LENSMODEL_OPENCV8"
focal = sys.argv[3] if len(sys.argv) > 3 else "350"
points = obs["target"]["points"]
xs, ys = sorted({p[0] for p in points}), sorted({p[1] for p in points})
if len(xs) * len(ys) != len(points) or any(p[2] != 0 for p in points):
    sys.exit("the target is not a planar grid")
spacing = xs[1] - xs[0]
work = tempfile.mkdtemp(prefix="mrcal-speed-")
with open(f"{work}/corners.vnl", "w") as f:
    f.write("# filename x y level\n")
    for k, view in enumerate(obs["views"]):
        for side in ("left", "right"):
            seen = {i: (x, y) for i, x, y in view[side]}
            for i in range(len(points)):
                x, y = seen.get(i, ("-", "-"))
                f.write(f"{side}-{k:03d}.png {x} {y} {'0' if i in seen else '-'}\n")
size = obs["cameras"]["left"]["image_size"]
command = ["mrcal-calibrate-cameras", "--corners-cache", f"{work}/corners.vnl", "--lensmodel", model,
           "--focal", focal, "--imagersize", str(size[0]), str(size[1]), "--object-spacing", str(spacing),
           "--object-width-n", str(len(xs)), "--object-height-n", str(len(ys)), "--outdir", work,
           "left-*.png", "right-*.png"]
start = time.perf_counter()
run = subprocess.run(command, capture_output=True, text=True)
seconds = time.perf_counter() - start
rms = [l for l in (run.stdout + run.stderr).splitlines() if l.startswith("RMS reprojection error")]
print(f"mrcal {model}: {seconds:.2f} s wall (exit {run.returncode}); {rms[0] if rms else 'no RMS printed'}")
