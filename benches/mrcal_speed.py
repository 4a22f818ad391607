#!/usr/bin/env python3
"""mrcal's calibration time on the same observations as `fisheye-stereo calibrate`.

    fisheye-stereo synth --seed 7 --views 30 --out obs.json     # bench --calibration's set
    python3 benches/mrcal_speed.py obs.json [LENSMODEL] [FOCAL] [--ours BINARY] [--rounds N]
                                                                # Debian: apt-get install mrcal

Writes the observations@1 file's corners as mrcal's corners cache (one row per board corner
in the target's order, '-' where a corner was not seen; the target must be a planar grid with
x fastest), runs mrcal-calibrate-cameras on it (LENSMODEL_OPENCV8 by default, FOCAL 350 px as
the seed) and prints its wall time and RMS; with --ours, each round also times
`BINARY calibrate` on the same file (the default --model auto, --distortion radial, and the
model the default chose given with --model, its terms still chosen: one model, as mrcal fits
one), alternating with mrcal in one run. Not part of the test suite: a side-by-side check.
"""
import json
import subprocess
import sys
import tempfile
import time

argv = sys.argv[1:]
ours = argv[argv.index("--ours") + 1] if "--ours" in argv else None
rounds = int(argv[argv.index("--rounds") + 1]) if "--rounds" in argv else 1
positional = [a for k, a in enumerate(argv) if not a.startswith("--") and (k == 0 or argv[k - 1] not in ("--ours", "--rounds"))]
obs = json.load(open(positional[0]))
model = positional[1] if len(positional) > 1 else "LENSMODEL_OPENCV8"
focal = positional[2] if len(positional) > 2 else "350"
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
            seen = {c[0]: (c[1], c[2]) for c in view[side]}  # a fourth number (the corner's σ) is left out
            for i in range(len(points)):
                x, y = seen.get(i, ("-", "-"))
                f.write(f"{side}-{k:03d}.png {x} {y} {'0' if i in seen else '-'}\n")
size = obs["cameras"]["left"]["image_size"]
command = ["mrcal-calibrate-cameras", "--corners-cache", f"{work}/corners.vnl", "--lensmodel", model,
           "--focal", focal, "--imagersize", str(size[0]), str(size[1]), "--object-spacing", str(spacing),
           "--object-width-n", str(len(xs)), "--object-height-n", str(len(ys)), "--outdir", work,
           "left-*.png", "right-*.png"]
def timed(cmd):
    start = time.perf_counter()
    run = subprocess.run(cmd, capture_output=True, text=True)
    return time.perf_counter() - start, run


def ours_timed(name, *extra):
    t, r = timed([ours, "calibrate", positional[0], "--out", f"{work}/{name}.json", "--force", *extra])
    return f"{t:.2f}" + ("" if r.returncode == 0 else f" (exit {r.returncode})"), r.returncode == 0


print("| round | mrcal " + model + " s | its RMS | ours default s | ours --distortion radial s "
      "| ours, the default's model alone s |")
print("|---|---:|---|---:|---:|---:|")
for k in range(rounds):
    seconds, run = timed(command)
    rms = [l for l in (run.stdout + run.stderr).splitlines() if l.startswith("RMS reprojection error")]
    row = [f"{seconds:.2f}" + ("" if run.returncode == 0 else f" (exit {run.returncode})"),
           rms[0].split(":")[1].strip() if rms else "–"]
    if ours:
        default, ok = ours_timed("default")
        row += [default, ours_timed("radial", "--distortion", "radial")[0]]
        if ok:
            chosen = json.load(open(f"{work}/default.json"))["left"]["model"]
            row.append(ours_timed("alone", "--model", chosen)[0] + f" ({chosen})")
    print(f"| {k + 1} | " + " | ".join(row + ["–"] * (5 - len(row))) + " |")
