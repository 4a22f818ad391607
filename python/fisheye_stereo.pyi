"""Fish-eye stereo calibration, epipolar rectification, dense matching and triangulation
(Abraham & Förstner), with numpy arrays in and out.

Every call forwards to the Rust library function the `fisheye-stereo` CLI uses: results
equal the CLI's, errors carry its messages (OSError for files, ValueError for bad input,
RuntimeError for the GPU). Outputs are numpy arrays that own the Rust buffers (no copy);
calls that compute release the GIL.
"""

import os
from typing import Any, Dict, List, Literal, Optional, Sequence, Tuple, Union

import numpy as np
import numpy.typing as npt

_Path = Union[str, os.PathLike]
_Side = Literal["left", "right"]
_Backend = Literal["auto", "gpu", "cpu"]

__version__: str
DISPARITY_SIGMA_PX: float
"""The disparity standard deviation `triangulate` assumes by default (pixels), measured on
rendered rooms (1.4826 × median absolute disparity error within 3 m)."""

class Calibration:
    """A stereo rig (calibration@1): both cameras' interior orientation and the relative
    orientation. From `load_calibration` or `calibrate`."""

    @property
    def baseline(self) -> float:
        """Length of the baseline (target units; mm for calibration@1)."""
    @property
    def models(self) -> Tuple[str, str]:
        """The projection models of the left and right camera."""
    @property
    def image_sizes(self) -> Tuple[List[int], List[int]]:
        """([w, h], [w, h]) of the left and right camera."""
    @property
    def quality(self) -> Optional[Dict[str, Any]]:
        """calibration@1's `quality` block (None for a calibration made elsewhere)."""
    def save(
        self,
        path: _Path,
        format: Literal["calibration", "opencv", "kalibr", "basalt", "mrcal", "ros"] = "calibration",
        units: Literal["mm", "cm", "m"] = "mm",
        overwrite: bool = False,
        max_refit_error: float = 0.05,
    ) -> List[str]:
        """Write the rig as `format` (what `convert --to` writes; mrcal and ros: `path` is a
        folder for left/right.cameramodel or left/right.yaml). Returns the files written. OSError where a file exists
        and `overwrite` is False; ValueError where the target tool cannot hold the model
        within `max_refit_error` px."""
    def to_dict(self) -> Dict[str, Any]:
        """The rig as calibration@1 (FORMATS.md)."""
    def project(self, side: _Side, rays: npt.ArrayLike) -> npt.NDArray[np.float64]:
        """(N, 3) points or rays in the camera's coordinates → (N, 2) pixels; NaN outside
        the camera's trusted field."""
    def unproject(self, side: _Side, uv: npt.ArrayLike) -> npt.NDArray[np.float64]:
        """(N, 2) pixels → (N, 3) unit rays; NaN where a pixel has no ray."""

class VirtualCamera:
    """The virtual stereo camera (rectification@1) in which epipolar lines are rows."""

    @property
    def model(self) -> str:
        """The rectification model, e.g. "epipolar-equidistant"."""
    @property
    def size(self) -> List[int]:
        """[width, height] of both virtual images."""
    @property
    def interior(self) -> Tuple[float, float, float, float]:
        """(c_x, c_y, x_H, y_H) in pixels."""
    def save(self, path: _Path, overwrite: bool = False) -> None:
        """Write rectification@1."""
    def to_dict(self) -> Dict[str, Any]:
        """rectification@1 (FORMATS.md)."""

def load_calibration(
    path: Union[_Path, Sequence[_Path]],
    units: Optional[Literal["mm", "cm", "m"]] = None,
    image_size: Optional[Tuple[int, int]] = None,
    limit_to_observed: bool = False,
) -> Calibration:
    """A calibration in any format `--calibration` accepts (calibration@1, OpenCV YAML/XML,
    Kalibr, basalt; the format from the content), or a pair given as a list:
    [left.cameramodel, right.cameramodel] (mrcal), [left.yaml, right.yaml] (ROS camera_info),
    [intrinsics.yml, extrinsics.yml] (OpenCV's stereo sample). `units` and `image_size` stand in where an
    OpenCV file gives none. Notes come as UserWarnings."""

def virtual_camera(
    cal: Calibration,
    model: str = "epipolar-equidistant",
    width: Optional[int] = None,
    height: Optional[int] = None,
    cx: Optional[float] = None,
    cy: Optional[float] = None,
    xh: Optional[float] = None,
    yh: Optional[float] = None,
) -> VirtualCamera:
    """The default virtual camera of `cal` for `model` (as the `virtual` command makes it),
    with any of size (both or neither), principal distances and principal point fixed."""

def load_virtual(path: _Path) -> VirtualCamera:
    """Read rectification@1."""

def rectification_maps(cal: Calibration, v: VirtualCamera) -> Dict[str, npt.NDArray[np.float32]]:
    """left_x, left_y, right_x, right_y: float32 (h, w) real-image pixel coordinates per
    virtual pixel, −1 where none; `cv2.remap(img, m["left_x"], m["left_y"],
    cv2.INTER_LINEAR)` rectifies. Equal bit for bit to `rectify`'s PFM maps."""

def rectify(
    cal: Calibration,
    v: VirtualCamera,
    left: npt.NDArray[np.uint8],
    right: npt.NDArray[np.uint8],
    backend: _Backend = "auto",
    mode: Literal["lut", "on-the-fly"] = "lut",
) -> Tuple[npt.NDArray[np.uint8], npt.NDArray[np.uint8]]:
    """Rectify a pair ((h, w) gray or (h, w, 3|4) colour, each its camera's size) into the
    virtual images: gray when both are gray, else RGB."""

def match(
    left: npt.NDArray[np.uint8],
    right: npt.NDArray[np.uint8],
    max_disparity: int = 64,
    backend: _Backend = "cpu",
    paths: Literal["downward", "cross"] = "downward",
) -> npt.NDArray[np.float32]:
    """Disparities x_left − x_right of a rectified pair (census + SGM, left-right check,
    sub-pixel): float32 (h, w), inf where unknown. As `match` writes disparity.pfm.
    paths: downward (←, →, ↓, ↘, ↙ in one sweep) or cross (←, →, ↓, ↑)."""

def triangulate(
    cal: Calibration,
    v: VirtualCamera,
    disparity: npt.ArrayLike,
    disparity_sigma: Optional[float] = None,
    max_depth_error: float = 0.02,
) -> Dict[str, npt.NDArray[Any]]:
    """points (N, 3) float32 (left-camera coordinates, target units), sigma (N,) float32
    (standard deviation of each point's distance: for the measured disparity σ `stereo`
    uses — DISPARITY_SIGMA_PX, more where the virtual image upsamples its source — or for
    `disparity_sigma` px everywhere), pixel (N, 2) uint32 (column, row in the left virtual
    image). Points whose σ exceeds `max_depth_error` × their distance are dropped
    (float("inf") keeps all)."""

def calibrate(
    observations: Optional[_Path] = None,
    *,
    left_dir: Optional[_Path] = None,
    right_dir: Optional[_Path] = None,
    board: Optional[str] = None,
    model: str = "auto",
    distortion: Literal["auto", "none", "radial", "radial-k4", "radtan", "radtan-k4"] = "auto",
    significance: float = 0.01,
    refine_target: bool = False,
    max_outlier_fraction: float = 0.05,
) -> Tuple[Calibration, Dict[str, Any]]:
    """Calibrate from an observations@1 file or from two folders of board images (board
    e.g. "chessboard:9x6:24.23", or "charuco:11x8:30:22:DICT_5X5_100" whose partial views
    count), as the `calibrate` command does: (rig, quality)."""
