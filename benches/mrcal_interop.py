#!/usr/bin/env python3
"""Side-by-side check of the mrcal converter against mrcal itself (Debian: apt-get install
mrcal python3-mrcal). Not a dependency of the build.

  benches/mrcal_interop.py read DIR     # DIR/left.cameramodel, right.cameramodel written by
                                        # `convert --to mrcal`: mrcal reads them; prints
                                        # mrcal.project of the test rays as Rust rows
  benches/mrcal_interop.py write DIR    # writes mrcal-made pairs (OPENCV5, STEREOGRAPHIC)
                                        # into DIR with mrcal.project of the test rays
"""
import sys

import mrcal
import numpy as np

RAYS = np.array([[0.0, 0.0, 1.0], [0.3, -0.2, 1.0], [-0.9, 0.4, 0.8], [0.5, 0.45, 0.6], [-0.7, -0.2, 0.5]])


def rows(px):
    return ", ".join(f"[{u:.12f}, {v:.12f}]" for u, v in px)


mode, folder = sys.argv[1], sys.argv[2]
if mode == "read":
    for side in ("left", "right"):
        m = mrcal.cameramodel(f"{folder}/{side}.cameramodel")
        print(f"// mrcal {side}: {m.intrinsics()[0]} {list(m.intrinsics()[1])}, rt {list(m.extrinsics_rt_fromref())}")
        print(f"const MRCAL_{side.upper()}: [[f64; 2]; {len(RAYS)}] = [{rows(mrcal.project(RAYS, *m.intrinsics()))}];")
else:
    pairs = {
        "opencv5": ("LENSMODEL_OPENCV5", [700.5, 701.2, 640.3, 479.1, -0.27, 0.07, 2e-4, -1e-4, -0.01],
                    [698.1, 699.0, 642.9, 481.5, -0.26, 0.065, -1e-4, 3e-4, -0.008]),
        "stereographic": ("LENSMODEL_STEREOGRAPHIC", [320.0, 321.5, 639.5, 479.5], [318.7, 319.9, 641.2, 477.8]),
        "opencv8": ("LENSMODEL_OPENCV8", [700.5, 701.2, 640.3, 479.1, 0.12, 0.015, 2e-4, -1e-4, 0.001, 0.1, 0.012, 0.0008],
                    [698.1, 699.0, 642.9, 481.5, 0.11, 0.014, -1e-4, 3e-4, 0.0009, 0.095, 0.011, 0.0007]),
    }
    rt_right = np.array([0.011, -0.032, 0.007, -0.1202, 0.0011, 0.0023])
    for name, (model, left, right) in pairs.items():
        for side, intr, rt in (("left", left, np.zeros(6)), ("right", right, rt_right)):
            m = mrcal.cameramodel(intrinsics=(model, np.array(intr)), imagersize=(1280, 960), extrinsics_rt_fromref=rt)
            m.write(f"{folder}/{name}-{side}.cameramodel")
            px = mrcal.project(RAYS, *m.intrinsics())
            print(f"const {name.upper()}_{side.upper()}: [[f64; 2]; {len(RAYS)}] = [{rows(px)}];")
