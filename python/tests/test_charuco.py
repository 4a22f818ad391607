"""ChArUco boards against OpenCV (issue 14): the printable board is the board OpenCV draws and
reads, with the same ids and target points; a board photographed head-on (the printed page
itself) gives the same corners and ids through the CLI and through OpenCV's CharucoDetector."""
import json

import cv2
import numpy as np

SPEC = "charuco:7x5:30:22:DICT_4X4_50"


def opencv_board():
    d = cv2.aruco.getPredefinedDictionary(cv2.aruco.DICT_4X4_50)
    return cv2.aruco.CharucoBoard((7, 5), 30.0, 22.0, d)


def test_printable_board_is_opencvs_board(cli, tmp_path):
    png = tmp_path / "board.png"
    out = cli("board", "--board", SPEC, "--out", png, "--dpi", 254).stdout  # 10 px per mm
    assert "7×5 squares of 30 mm" in out and "DICT_4X4_50" in out
    page = cv2.imread(str(png), cv2.IMREAD_GRAYSCALE)
    # the margin is max(10 mm, half a square) = 15 mm = 150 px; the board 210 × 150 mm
    ours = page[150:150 + 1500, 150:150 + 2100]
    theirs = opencv_board().generateImage((2100, 1500), marginSize=0, borderBits=1)
    differ = np.mean(ours != theirs)
    assert differ < 0.01, f"{100 * differ:.2f} % of the pixels differ from CharucoBoard.generateImage"
    # the PNG carries its resolution (pHYs: 10000 px per metre)
    data = png.read_bytes()
    at = data.index(b"pHYs")
    assert int.from_bytes(data[at + 4:at + 8], "big") == 10000


def test_cli_and_opencv_read_the_same_ids_and_corners(cli, tmp_path):
    png = tmp_path / "board.png"
    cli("board", "--board", SPEC, "--out", png, "--dpi", 127)  # 5 px per mm
    page = cv2.imread(str(png), cv2.IMREAD_GRAYSCALE)
    page = cv2.GaussianBlur(page, (0, 0), 1.0)
    for side in ("left", "right"):
        (tmp_path / side).mkdir()
        cv2.imwrite(str(tmp_path / side / f"{side}_0.png"), page)
    obs = tmp_path / "obs.json"
    cli("detect", "--left-dir", tmp_path / "left", "--right-dir", tmp_path / "right", "--board", SPEC, "--out", obs)
    o = json.loads(obs.read_text())
    ours = {int(p[0]): (p[1], p[2]) for p in o["views"][0]["left"]}
    board = opencv_board()
    assert np.allclose(np.asarray(o["target"]["points"]), np.asarray(board.getChessboardCorners()))
    corners, ids, _, _ = cv2.aruco.CharucoDetector(board).detectBoard(page)
    theirs = {int(i): tuple(c) for c, i in zip(corners.reshape(-1, 2), ids.reshape(-1))}
    assert len(ours) == len(theirs) == 24, (len(ours), len(theirs))
    assert ours.keys() == theirs.keys()
    # the true corners: 5 px per mm from the 15 mm margin, pixel centres at integers
    for k, (x, y) in ours.items():
        tx, ty = (15 + 30 * (k % 6 + 1)) * 5 - 0.5, (15 + 30 * (k // 6 + 1)) * 5 - 0.5
        assert abs(x - tx) < 0.05 and abs(y - ty) < 0.05, (k, x, y, tx, ty)
        assert abs(theirs[k][0] - tx) < 0.5 and abs(theirs[k][1] - ty) < 0.5


def test_python_calibrate_from_charuco_folders_equals_the_cli(cli, tmp_path):
    """Partial ChArUco views through the bindings: the rendered 200° set of
    examples/charuco_views.rs (built by `cargo test`), 10 pairs of which 5 are cut."""
    import os
    import pathlib
    import subprocess

    import fisheye_stereo as fs

    root = pathlib.Path(__file__).resolve().parents[2]
    views = pathlib.Path(os.environ.get("FISHEYE_CHARUCO_VIEWS_BIN", root / "target" / "debug" / "examples" / "charuco_views"))
    assert views.is_file(), f"{views} is not built (cargo test builds it, or set FISHEYE_CHARUCO_VIEWS_BIN)"
    subprocess.run([str(views), str(tmp_path), "10", "5", "7"], check=True, capture_output=True)
    board = "charuco:11x8:30:22:DICT_5X5_100"
    cli("calibrate", "--left-dir", tmp_path / "left", "--right-dir", tmp_path / "right", "--board", board,
        "--model", "equidistant", "--out", tmp_path / "cli.json")
    cal, quality = fs.calibrate(left_dir=tmp_path / "left", right_dir=tmp_path / "right", board=board,
                                model="equidistant")
    theirs = json.loads((tmp_path / "cli.json").read_text())
    ours = cal.to_dict()
    for side in ("left", "right"):
        for key in ("cx", "cy", "xh", "yh"):
            assert np.allclose(ours[side][key], theirs[side][key], rtol=1e-9, atol=1e-9), (side, key)
    assert np.allclose(ours["relative"]["translation"], theirs["relative"]["translation"], rtol=1e-9, atol=1e-9)
    assert quality["views_used"] == 10
    truth = json.loads((tmp_path / "truth.json").read_text())["rig"]
    baseline_error = np.linalg.norm(np.subtract(ours["relative"]["translation"], truth["relative"]["translation"]))
    print(f"ChArUco folders through the bindings: 10 views (5 cut), baseline error {baseline_error:.3f} mm")
    assert baseline_error < 1.0


def test_python_calibrate_from_aprilgrid_folders_and_a_kalibr_yaml(tmp_path):
    """Kalibr's AprilGrid through the bindings, given as Kalibr's aprilgrid.yaml: 8 rendered
    pairs through the 200° rig of examples/charuco_views.rs, 4 of them cut."""
    import os
    import pathlib
    import subprocess

    import fisheye_stereo as fs

    root = pathlib.Path(__file__).resolve().parents[2]
    views = pathlib.Path(os.environ.get("FISHEYE_CHARUCO_VIEWS_BIN", root / "target" / "debug" / "examples" / "charuco_views"))
    assert views.is_file(), f"{views} is not built (cargo test builds it, or set FISHEYE_CHARUCO_VIEWS_BIN)"
    subprocess.run([str(views), str(tmp_path), "8", "4", "11", "500", "1000", "equidistant", "aprilgrid:6x6:88mm:0.3"],
                   check=True, capture_output=True)
    yaml = tmp_path / "aprilgrid.yaml"
    yaml.write_text("target_type: 'aprilgrid'\ntagCols: 6\ntagRows: 6\ntagSize: 0.088\ntagSpacing: 0.3\n")
    cal, quality = fs.calibrate(left_dir=tmp_path / "left", right_dir=tmp_path / "right", board=str(yaml),
                                model="equidistant")
    truth = json.loads((tmp_path / "truth.json").read_text())["rig"]
    baseline_error = np.linalg.norm(np.subtract(cal.to_dict()["relative"]["translation"], truth["relative"]["translation"]))
    print(f"AprilGrid folders through the bindings: 8 views (4 cut), baseline error {baseline_error:.3f} mm")
    assert quality["views_used"] == 8
    assert baseline_error < 0.3
