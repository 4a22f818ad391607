"""Shared fixtures: the CLI binary the bindings are compared with, and a synthetic rig.

The CLI is `target/debug/fisheye-stereo` of this checkout (what `.ci/run` builds), or the
binary named by FISHEYE_STEREO_BIN. Its absence fails the tests: a comparison that cannot
run is not passed.
"""
import os
import pathlib
import subprocess

import numpy as np
import pytest

ROOT = pathlib.Path(__file__).resolve().parents[2]


@pytest.fixture(scope="session")
def cli():
    path = pathlib.Path(os.environ.get("FISHEYE_STEREO_BIN", ROOT / "target" / "debug" / "fisheye-stereo"))
    if not path.is_file():
        pytest.fail(f"the CLI to compare with is not built: {path} (cargo build, or set FISHEYE_STEREO_BIN)")

    def run(*args, check=True):
        result = subprocess.run([str(path), *map(str, args)], capture_output=True, text=True)
        if check and result.returncode != 0:
            raise AssertionError(f"fisheye-stereo {' '.join(map(str, args))} failed:\n{result.stderr}")
        return result

    return run


@pytest.fixture(scope="session")
def synthetic(cli, tmp_path_factory):
    """A synthetic equidistant rig with decentering (calibration@1 truth), its observations,
    its default virtual camera made by the CLI, and a textured pair of its image size."""
    d = tmp_path_factory.mktemp("synthetic")
    cli("synth", "--out", d / "obs.json", "--truth", d / "truth.json", "--model", "equidistant", "--views", "12")
    cli("virtual", "--calibration", d / "truth.json", "--out", d / "rectification.json")
    rng = np.random.default_rng(7)
    # smooth texture (block noise, upsampled), so that bilinear sampling is well defined
    coarse = rng.integers(0, 256, size=(960 // 8, 1280 // 8, 3), dtype=np.uint8)
    left = np.repeat(np.repeat(coarse, 8, axis=0), 8, axis=1)
    right = np.roll(left, -6, axis=1)
    import cv2

    left = cv2.GaussianBlur(left, (0, 0), 2.0)
    right = cv2.GaussianBlur(right, (0, 0), 2.0)
    cv2.imwrite(str(d / "left.png"), left[:, :, ::-1])
    cv2.imwrite(str(d / "right.png"), right[:, :, ::-1])
    return {"dir": d, "left": left, "right": right}


def read_pfm(path):
    """A PFM file (FORMATS.md: rows bottom to top, little endian for a negative scale)."""
    data = pathlib.Path(path).read_bytes()
    header = []
    pos = 0
    while len(header) < 3:
        end = data.index(b"\n", pos)
        header.append(data[pos:end].decode())
        pos = end + 1
    kind, (w, h), scale = header[0], map(int, header[1].split()), float(header[2])
    assert kind == "Pf", f"{path}: one-channel PFM expected, got {kind}"
    dtype = "<f4" if scale < 0 else ">f4"
    return np.frombuffer(data[pos:], dtype=dtype, count=w * h).reshape(h, w)[::-1].astype(np.float32)
