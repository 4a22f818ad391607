"""The Python bindings against the CLI (same files, same numbers), OpenCV and closed forms."""
import ast
import inspect
import json
import math
import os
import pathlib
import struct

import cv2
import numpy as np
import pytest

import fisheye_stereo as fs
from conftest import read_pfm

STUB = pathlib.Path(__file__).resolve().parents[1] / "fisheye_stereo.pyi"


def close(a, b, rel=1e-12, path="$"):
    """Equal JSON values, numbers within `rel` (the calibration sums in parallel)."""
    if isinstance(a, dict):
        assert isinstance(b, dict) and a.keys() == b.keys(), f"{path}: keys {sorted(a)} vs {sorted(b)}"
        for k in a:
            close(a[k], b[k], rel, f"{path}.{k}")
    elif isinstance(a, list):
        assert isinstance(b, list) and len(a) == len(b), f"{path}: lengths differ"
        for i, (x, y) in enumerate(zip(a, b)):
            close(x, y, rel, f"{path}[{i}]")
    elif isinstance(a, float) or isinstance(b, float):
        assert math.isclose(a, b, rel_tol=rel, abs_tol=rel), f"{path}: {a} vs {b}"
    else:
        assert a == b, f"{path}: {a!r} vs {b!r}"


def cli_rectify(cli, d, out):
    """The CLI's rectification of the synthetic pair with its virtual camera, into `out`."""
    cli("rectify", "--calibration", d / "truth.json", "--virtual", d / "rectification.json",
        "--left", d / "left.png", "--right", d / "right.png", "--out", out, "--backend", "cpu")


def test_the_module_has_exactly_the_stubs_names():
    tree = ast.parse(STUB.read_text())
    stub = {n.name for n in tree.body if isinstance(n, (ast.FunctionDef, ast.ClassDef))}
    stub |= {t.id for n in tree.body if isinstance(n, ast.AnnAssign) for t in [n.target] if not t.id.startswith("_")}
    # maturin's package re-exports the extension module, which shows as a submodule
    public = {n for n in dir(fs) if not n.startswith("_") and not inspect.ismodule(getattr(fs, n))}
    assert public == stub, f"only in the module: {public - stub}; only in the stub: {stub - public}"
    for name in ["Calibration", "VirtualCamera"]:
        cls = next(n for n in tree.body if isinstance(n, ast.ClassDef) and n.name == name)
        methods = {m.name for m in cls.body if isinstance(m, ast.FunctionDef) and not m.name.startswith("_")}
        actual = {m for m in dir(getattr(fs, name)) if not m.startswith("_")}
        assert methods == actual, f"{name}: module {actual}, stub {methods}"
    for name in public:
        assert getattr(fs, name).__doc__ or not callable(getattr(fs, name)), f"{name} has no docstring"


def test_maps_equal_the_clis_pfm_maps_bit_for_bit(cli, synthetic):
    d = synthetic["dir"]
    out = d / "rectified"
    cli_rectify(cli, d, out)
    cal = fs.load_calibration(d / "truth.json")
    maps = fs.rectification_maps(cal, fs.load_virtual(d / "rectification.json"))
    for key in ["left_x", "left_y", "right_x", "right_y"]:
        side, axis = key.split("_")
        expected = read_pfm(out / f"{side}_map_{axis}.pfm")
        got = maps[key]
        assert got.dtype == np.float32 and got.flags["C_CONTIGUOUS"]
        assert got.shape == expected.shape
        assert np.array_equal(got.view(np.uint32), expected.view(np.uint32)), key
        assert (got == -1).any() and (got >= 0).mean() > 0.5, f"{key}: no-source marks and sources both present"


def test_virtual_camera_equals_the_clis(synthetic):
    d = synthetic["dir"]
    cal = fs.load_calibration(str(d / "truth.json"))
    mine = fs.virtual_camera(cal, model="epipolar-equidistant")
    assert mine.to_dict() == json.loads((d / "rectification.json").read_text())
    assert mine.to_dict() == fs.load_virtual(d / "rectification.json").to_dict()
    fixed = fs.virtual_camera(cal, model="epipolar-stereographic", width=320, height=240)
    assert fixed.size == [320, 240] and fixed.model == "epipolar-stereographic"


def test_rectify_equals_the_cli_and_cv2_remap(cli, synthetic):
    d = synthetic["dir"]
    out = d / "rectified-cv2"
    cli_rectify(cli, d, out)
    cal = fs.load_calibration(d / "truth.json")
    v = fs.load_virtual(d / "rectification.json")
    left, right = fs.rectify(cal, v, synthetic["left"], synthetic["right"], backend="cpu")
    assert left.dtype == np.uint8 and left.shape == (v.size[1], v.size[0], 3)
    assert np.array_equal(left, cv2.imread(str(out / "left.png"))[:, :, ::-1])
    assert np.array_equal(right, cv2.imread(str(out / "right.png"))[:, :, ::-1])
    maps = fs.rectification_maps(cal, v)
    for side, mine, src in [("left", left, synthetic["left"]), ("right", right, synthetic["right"])]:
        mx, my = maps[f"{side}_x"], maps[f"{side}_y"]
        theirs = cv2.remap(src, mx, my, cv2.INTER_LINEAR, borderMode=cv2.BORDER_CONSTANT, borderValue=0)
        has_source = mx >= 0
        diff = np.abs(theirs.astype(int) - mine.astype(int))[has_source]
        print(f"{side}: |fs.rectify − cv2.remap| max {diff.max()}, mean {diff.mean():.3f} over {has_source.sum()} pixels")
        assert diff.max() <= 1
        assert (mine[~has_source] == 0).all()
    # gray in, gray out; a view of a larger array (not contiguous) is taken too
    gray_l = np.ascontiguousarray(synthetic["left"][:, :, 1])
    wide = np.zeros((960, 1280 * 2), np.uint8)
    wide[:, ::2] = synthetic["right"][:, :, 1]
    gl, gr = fs.rectify(cal, v, gray_l, wide[:, ::2], backend="cpu", mode="on-the-fly")
    assert gl.shape == (v.size[1], v.size[0]) and gr.shape == gl.shape


def test_match_and_triangulate_equal_the_cli(cli, synthetic):
    d = synthetic["dir"]
    out = d / "stereo"
    cli("stereo", "--calibration", d / "truth.json", "--left", d / "left.png", "--right", d / "right.png",
        "--out", out, "--backend", "cpu", "--max-disparity", "32")
    cli("match", "--left", out / "left.png", "--right", out / "right.png", "--max-disparity", "32",
        "--out", d / "matched", "--backend", "cpu")
    l, r = cv2.imread(str(out / "left.png"))[:, :, ::-1], cv2.imread(str(out / "right.png"))[:, :, ::-1]
    disparity = fs.match(np.ascontiguousarray(l), np.ascontiguousarray(r), max_disparity=32, backend="cpu")
    expected = read_pfm(d / "matched" / "disparity.pfm")
    assert disparity.dtype == np.float32 and disparity.shape == expected.shape
    assert np.array_equal(disparity, expected)
    assert np.isfinite(disparity).mean() > 0.2 and np.isinf(disparity).any()
    cli("match", "--left", out / "left.png", "--right", out / "right.png", "--max-disparity", "32",
        "--out", d / "matched_cross", "--backend", "cpu", "--paths", "cross")
    cross = fs.match(np.ascontiguousarray(l), np.ascontiguousarray(r), max_disparity=32, paths="cross")
    assert np.array_equal(cross, read_pfm(d / "matched_cross" / "disparity.pfm"))
    assert not np.array_equal(cross, disparity)

    # the stereo command's own disparities, triangulated here: its depth map and PLY points
    cal = fs.load_calibration(d / "truth.json")
    v = fs.load_virtual(out / "rectification.json")
    stereo_disparity = read_pfm(out / "disparity.pfm")
    cloud = fs.triangulate(cal, v, stereo_disparity)
    points, sigma, pixel = cloud["points"], cloud["sigma"], cloud["pixel"]
    assert points.dtype == np.float32 and points.shape[1] == 3 and sigma.shape == (len(points),)
    assert pixel.shape == (len(points), 2)
    ply = (out / "points.ply").read_bytes()
    header, body = ply.split(b"end_header\n", 1)
    n = int(header.split(b"element vertex ")[1].split(b"\n")[0])
    assert n == len(points) > 10_000
    assert b"property float sigma" in header
    rows = np.frombuffer(body, dtype=np.dtype([("xyz", "<f4", 3), ("rgb", "u1", 3), ("sigma", "<f4")]), count=n)
    assert np.array_equal(rows["xyz"], points)
    assert np.array_equal(rows["sigma"], sigma)
    np.testing.assert_array_equal(read_pfm(out / "depth_sigma.pfm")[pixel[:, 1], pixel[:, 0]], sigma)
    depth = read_pfm(out / "depth.pfm")
    assert np.isfinite(depth).sum() == n
    np.testing.assert_allclose(np.linalg.norm(points.astype(np.float64), axis=1),
                               depth[pixel[:, 1], pixel[:, 0]], rtol=1e-6)
    assert np.all(np.isfinite(sigma)) and np.all(sigma > 0)
    # σ scales with the disparity σ
    everything = fs.triangulate(cal, v, stereo_disparity, max_depth_error=float("inf"))
    assert len(everything["sigma"]) == n  # the stereo command's cut left only these
    single = fs.triangulate(cal, v, stereo_disparity, disparity_sigma=fs.DISPARITY_SIGMA_PX,
                            max_depth_error=float("inf"))
    doubled = fs.triangulate(cal, v, stereo_disparity, disparity_sigma=2 * fs.DISPARITY_SIGMA_PX,
                             max_depth_error=float("inf"))["sigma"]
    np.testing.assert_allclose(doubled, 2 * single["sigma"], rtol=1e-6)
    # the default model never assumes less than DISPARITY_SIGMA_PX, more where the virtual
    # image upsamples its source
    assert np.array_equal(single["pixel"], pixel)
    assert np.all(sigma >= single["sigma"] * (1 - 1e-6))
    # the cut: with half the allowed error fewer points, each within it
    strict = fs.triangulate(cal, v, stereo_disparity, max_depth_error=0.01)
    ranges = np.linalg.norm(strict["points"].astype(np.float64), axis=1)
    assert len(strict["sigma"]) < n and np.all(strict["sigma"] <= 0.01 * ranges * (1 + 1e-6))


def test_project_and_unproject_round_trip_and_match_opencv(synthetic, tmp_path):
    truth = json.loads((synthetic["dir"] / "truth.json").read_text())
    # a Kannala–Brandt camera pair (equidistant, k1..k4): what cv2.fisheye models exactly
    for side in ["left", "right"]:
        truth[side]["distortion"] = {"k1": 0.02, "k2": -0.004, "k3": 0.001, "k4": -0.0002, "p1": 0.0, "p2": 0.0}
        truth[side].pop("max_angle_deg", None)
    (tmp_path / "kb4.json").write_text(json.dumps(truth))
    cal = fs.load_calibration(tmp_path / "kb4.json")
    rng = np.random.default_rng(3)
    theta = rng.uniform(0, np.radians(100), 2000)
    az = rng.uniform(-np.pi, np.pi, 2000)
    rays = np.stack([np.sin(theta) * np.cos(az), np.sin(theta) * np.sin(az), np.cos(theta)], axis=1)
    files = cal.save(tmp_path / "kb4.yml", format="opencv")
    assert files == [str(tmp_path / "kb4.yml")]
    storage = cv2.FileStorage(str(tmp_path / "kb4.yml"), cv2.FILE_STORAGE_READ)
    for side, (k, dist) in {"left": ("K1", "D1"), "right": ("K2", "D2")}.items():
        uv = cal.project(side, rays)
        assert uv.shape == (2000, 2) and uv.dtype == np.float64 and np.isfinite(uv).all()
        back = cal.unproject(side, uv)
        assert np.abs(back - rays).max() < 1e-9
        np.testing.assert_allclose(np.linalg.norm(back, axis=1), 1.0, atol=1e-12)
        K, D = storage.getNode(k).mat(), storage.getNode(dist).mat().reshape(-1)
        # cv2.fisheye takes θ = atan(r/z): rays in front of the camera only
        front = theta < np.radians(85)
        theirs, _ = cv2.fisheye.projectPoints(rays[front].reshape(-1, 1, 3), np.zeros(3), np.zeros(3), K, D)
        err = np.abs(theirs.reshape(-1, 2) - uv[front]).max()
        print(f"{side}: |cal.project − cv2.fisheye.projectPoints| max {err:.2e} px")
        assert err < 1e-6
        # float32 and non-contiguous inputs are taken; outside the field gives NaN, no error
        assert np.allclose(cal.project(side, rays.astype(np.float32)[::2]), uv[::2], atol=1e-3)
        odd = cal.project(side, np.array([[0.0, 0.0, -1.0], [np.nan, 0.0, 1.0]]))
        assert np.isnan(odd).all()
        assert np.isnan(cal.unproject(side, np.array([[-1e6, -1e6]]))).all()
    # Kannala–Brandt is exact in OpenCV, Kalibr (pinhole-equi) and basalt (kb4): each file
    # reads back as the same rig
    cal.save(tmp_path / "camchain.yaml", format="kalibr")
    cal.save(tmp_path / "basalt.json", format="basalt")
    for name in ["kb4.yml", "camchain.yaml", "basalt.json"]:
        again = fs.load_calibration(tmp_path / name, image_size=(1280, 960))
        for side in ["left", "right"]:
            np.testing.assert_allclose(again.project(side, rays), cal.project(side, rays), atol=1e-8, err_msg=name)


def test_formats_round_trip(synthetic, tmp_path):
    cal = fs.load_calibration(synthetic["dir"] / "truth.json")
    cal.save(tmp_path / "rig.json")
    assert fs.load_calibration(tmp_path / "rig.json").to_dict() == cal.to_dict()
    assert cal.to_dict()["format"] == "fisheye-stereo/calibration@1"
    # mrcal cannot hold a 174° equidistant lens within 0.05 px: refused, nothing written
    with pytest.raises(ValueError, match="max_refit_error"):
        cal.save(tmp_path / "mrcal-refused", format="mrcal")
    assert not (tmp_path / "mrcal-refused").exists()
    # a stereographic pair is mrcal's LENSMODEL_STEREOGRAPHIC exactly; read back as a pair
    rig = cal.to_dict()
    for side in ["left", "right"]:
        rig[side].update(model="stereographic", distortion={k: 0.0 for k in ["k1", "k2", "k3", "k4", "p1", "p2"]})
        rig[side].pop("max_angle_deg", None)
        rig[side]["cy"] = rig[side]["cx"]
    (tmp_path / "stereographic.json").write_text(json.dumps(rig))
    stereographic = fs.load_calibration(tmp_path / "stereographic.json")
    files = stereographic.save(tmp_path / "mrcal", format="mrcal")
    assert [pathlib.Path(f).name for f in files] == ["left.cameramodel", "right.cameramodel"]
    pair = fs.load_calibration(files)
    uv = np.array([[640.0, 480.0], [100.0, 300.0], [1200.0, 900.0]])
    for side in ["left", "right"]:
        np.testing.assert_allclose(pair.unproject(side, uv), stereographic.unproject(side, uv), atol=1e-9)
    with pytest.raises(OSError, match="exists already"):
        cal.save(tmp_path / "rig.json")
    cal.save(tmp_path / "rig.json", overwrite=True)


def test_calibrate_equals_the_cli(cli, synthetic, tmp_path):
    d = synthetic["dir"]
    cli("calibrate", d / "obs.json", "--model", "equidistant", "--out", tmp_path / "cli.json")
    cal, quality = fs.calibrate(str(d / "obs.json"), model="equidistant")
    expected = json.loads((tmp_path / "cli.json").read_text())
    close(cal.to_dict(), expected)
    close(quality, expected["quality"])
    assert quality["views_used"] == 12 and quality["rms_px"] < 0.5


def test_calibrate_from_image_folders_equals_the_cli(cli, tmp_path):
    data = os.environ.get("FISHEYE_DATA")
    if not data or not pathlib.Path(data, "sourishg-fisheye-stereo").is_dir():
        pytest.skip("FISHEYE_DATA not set: calibration from real image folders NOT tested")
    root = pathlib.Path(data, "sourishg-fisheye-stereo")
    board = "chessboard:9x6:24.23"
    cli("calibrate", "--left-dir", root / "left", "--right-dir", root / "right", "--board", board,
        "--model", "equidistant", "--out", tmp_path / "cli.json")
    with pytest.warns(UserWarning):
        cal, quality = fs.calibrate(left_dir=root / "left", right_dir=root / "right", board=board, model="equidistant")
    close(cal.to_dict(), json.loads((tmp_path / "cli.json").read_text()), rel=1e-9)
    print(f"real folders: {quality['views_used']} views, RMS {quality['rms_px']:.3f} px")
    assert quality["rms_px"] < 1.0


def test_bad_input_raises_with_the_clis_message(synthetic, tmp_path):
    d = synthetic["dir"]
    (tmp_path / "bad.json").write_text('{"format": "fisheye-stereo/calibration@1", "left": 3}')
    with pytest.raises(ValueError, match=r"bad\.json"):
        fs.load_calibration(tmp_path / "bad.json")
    with pytest.raises(OSError, match="missing.json"):
        fs.load_calibration(tmp_path / "missing.json")
    with pytest.raises(OSError):
        fs.load_virtual(tmp_path / "missing.json")
    cal = fs.load_calibration(d / "truth.json")
    v = fs.load_virtual(d / "rectification.json")
    with pytest.raises(ValueError, match="`left`"):
        fs.rectify(cal, v, np.zeros((10, 10), np.uint8), np.zeros((10, 10), np.uint8), backend="cpu")
    with pytest.raises(ValueError, match="shape"):
        fs.rectify(cal, v, np.zeros((10, 10, 2), np.uint8), np.zeros((10, 10), np.uint8))
    with pytest.raises(TypeError):
        fs.rectify(cal, v, np.zeros((960, 1280), np.float64), np.zeros((960, 1280), np.uint8))
    with pytest.raises(ValueError, match="backend"):
        fs.rectify(cal, v, synthetic["left"], synthetic["right"], backend="cuda")
    with pytest.raises(ValueError, match="max_disparity"):
        fs.match(np.zeros((8, 8), np.uint8), np.zeros((8, 8), np.uint8), max_disparity=1)
    with pytest.raises(ValueError, match="one size"):
        fs.match(np.zeros((8, 8), np.uint8), np.zeros((8, 9), np.uint8))
    with pytest.raises(ValueError, match="paths"):
        fs.match(np.zeros((8, 8), np.uint8), np.zeros((8, 8), np.uint8), paths="up")
    with pytest.raises(ValueError, match="disparity"):
        fs.triangulate(cal, v, np.zeros((3, 3), np.float32))
    with pytest.raises(ValueError, match=r"\(N, 3\)"):
        cal.project("left", np.zeros((4, 2)))
    with pytest.raises(ValueError, match="side"):
        cal.project("middle", np.zeros((4, 3)))
    with pytest.raises(ValueError, match="`width`"):
        fs.virtual_camera(cal, width=0, height=10)
    with pytest.raises(ValueError, match="model"):
        fs.virtual_camera(cal, model="fisheye")
    with pytest.raises(ValueError, match="observations"):
        fs.calibrate()
    with pytest.raises(ValueError, match="significance"):
        fs.calibrate(str(d / "obs.json"), significance=2.0)
    with pytest.raises(ValueError, match="format"):
        cal.save(tmp_path / "x", format="matlab")
    (tmp_path / "few.json").write_text(json.dumps({
        "format": "fisheye-stereo/observations@1", "units": "mm",
        "target": [[0, 0, 0], [1, 0, 0]], "image_size": {"left": [100, 100], "right": [100, 100]},
        "views": []}))
    with pytest.raises(ValueError):
        fs.calibrate(str(tmp_path / "few.json"))
    # nothing was written by the refused calls
    assert not (tmp_path / "x").exists()


def test_the_readme_example_runs_on_the_real_pairs(tmp_path):
    data = os.environ.get("FISHEYE_DATA")
    if not data or not pathlib.Path(data, "sourishg-fisheye-stereo").is_dir():
        pytest.skip("FISHEYE_DATA not set: the README's Python example NOT tested")
    root = pathlib.Path(data, "sourishg-fisheye-stereo")
    readme = (pathlib.Path(__file__).resolve().parents[2] / "README.md").read_text()
    block = readme.split("## Python", 1)[1].split("```python\n", 1)[1].split("```", 1)[0]
    for side in ["left", "right"]:
        (tmp_path / side).symlink_to(root / side)
    cwd = os.getcwd()
    os.chdir(tmp_path)
    try:
        scope = {}
        with pytest.warns(UserWarning):
            exec(compile(block, "README.md", "exec"), scope)
    finally:
        os.chdir(cwd)
    assert (tmp_path / "rig.json").is_file() and (tmp_path / "rectified.png").is_file()
    cloud, v = scope["cloud"], scope["v"]
    assert len(cloud["points"]) > 10_000 and scope["d"].shape == (v.size[1], v.size[0])
    print(f"README example: {len(cloud['points'])} points, median σ {np.median(cloud['sigma']):.1f} mm")
