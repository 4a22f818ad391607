//! Python bindings of fisheye-stereo: a thin layer over the crate's public API with numpy
//! arrays in and out. No logic lives here: every call forwards to the library function the
//! CLI uses, so results equal the CLI's (python/tests check it) and errors carry the CLI's
//! messages (`OSError` for files, `ValueError` for bad input, `RuntimeError` for the GPU).
//!
//! Outputs are handed to numpy without a copy (the Rust `Vec` becomes the array's buffer).
//! Inputs: rays and pixels are read in place when they are C-contiguous float64; images and
//! disparity maps are copied once into the library's owned image types. Every call that
//! computes releases the GIL.

#![forbid(unsafe_code)]

use fisheye_stereo::backend::{self, Backend};
use fisheye_stereo::calib::calibrate::{CalibrationOptions, DistortionTerms};
use fisheye_stereo::io::pfm::FloatImage;
use fisheye_stereo::pipeline;
use fisheye_stereo::{
    Error, Image8, ProjectionModel, RectificationModel, Side, StereoRig, VirtualOptions, VirtualStereo,
};
use glam::{DVec2, DVec3};
use numpy::ndarray::{Array2, Array3};
use numpy::{AllowTypeChange, IntoPyArray, PyArrayLike2, PyReadonlyArrayDyn, PyUntypedArrayMethods};
use pyo3::exceptions::{PyOSError, PyRuntimeError, PyUserWarning, PyValueError};
use pyo3::prelude::*;
use pyo3::types::{PyDict, PyList};
use std::path::PathBuf;

/// The library's error as the Python exception a caller expects, with the CLI's message.
fn py_err(e: Error) -> PyErr {
    match e {
        Error::Io { .. } | Error::WouldOverwrite { .. } | Error::Output { .. } => PyOSError::new_err(e.to_string()),
        Error::NoAdapter(_) | Error::Gpu(_) => PyRuntimeError::new_err(e.to_string()),
        e => PyValueError::new_err(e.to_string()),
    }
}

fn value_err(name: &str, message: impl std::fmt::Display) -> PyErr {
    PyValueError::new_err(format!("invalid argument `{name}`: {message}"))
}

/// Issue `notes` as Python `UserWarning`s (what the CLI prints to stderr).
fn warn_all(py: Python<'_>, notes: &[String]) -> PyResult<()> {
    for note in notes {
        let text = std::ffi::CString::new(note.replace('\0', " ")).expect("no NUL left");
        PyErr::warn(py, &py.get_type::<PyUserWarning>(), &text, 1)?;
    }
    Ok(())
}

/// A calibration@1 / rectification@1 JSON value as Python objects (through `json.loads`, so
/// the dict is exactly the file's content).
fn json_to_py(py: Python<'_>, value: &serde_json::Value) -> PyResult<Py<PyAny>> {
    let text = serde_json::to_string(value).map_err(|e| PyValueError::new_err(e.to_string()))?;
    Ok(py.import("json")?.call_method1("loads", (text,))?.unbind())
}

fn side_of(side: &str) -> PyResult<Side> {
    match side {
        "left" => Ok(Side::Left),
        "right" => Ok(Side::Right),
        other => Err(value_err("side", format!("`{other}`: use \"left\" or \"right\""))),
    }
}

/// `"auto"`: the GPU where a hardware adapter is found, else the CPU (as `--backend auto`).
fn backend_of(name: &str) -> PyResult<Backend> {
    match name {
        "auto" => Ok(backend::auto_backend().0),
        "gpu" => Ok(Backend::Gpu),
        "cpu" => Ok(Backend::Cpu),
        other => Err(value_err("backend", format!("`{other}`: use \"auto\", \"gpu\" or \"cpu\""))),
    }
}

/// A (h, w) or (h, w, c) uint8 array (c = 1, 3 or 4) as an image; `name` names the argument.
fn image_of(array: &PyReadonlyArrayDyn<'_, u8>, name: &str) -> PyResult<Image8> {
    let shape = array.shape();
    let (h, w, c) = match *shape {
        [h, w] => (h, w, 1),
        [h, w, c] if [1, 3, 4].contains(&c) => (h, w, c),
        _ => {
            return Err(value_err(
                name,
                format!("an image is a (h, w) or (h, w, 1|3|4) uint8 array, got shape {shape:?}"),
            ))
        }
    };
    if w == 0 || h == 0 || w > u32::MAX as usize || h > u32::MAX as usize {
        return Err(value_err(name, format!("an image of {w}×{h} pixels")));
    }
    let data = match array.as_slice() {
        Ok(s) => s.to_vec(),
        Err(_) => array.as_array().iter().copied().collect(),
    };
    Ok(Image8 { width: w as u32, height: h as u32, channels: c as u32, data })
}

/// An image as a (h, w) or (h, w, c) uint8 array, its buffer handed over.
fn image_to_py(py: Python<'_>, img: Image8) -> PyResult<Py<PyAny>> {
    let (h, w, c) = (img.height as usize, img.width as usize, img.channels as usize);
    let err = |e: numpy::ndarray::ShapeError| PyRuntimeError::new_err(e.to_string());
    Ok(if c == 1 {
        Array2::from_shape_vec((h, w), img.data).map_err(err)?.into_pyarray(py).into_any().unbind()
    } else {
        Array3::from_shape_vec((h, w, c), img.data).map_err(err)?.into_pyarray(py).into_any().unbind()
    })
}

fn float_image_to_py(py: Python<'_>, img: FloatImage) -> PyResult<Py<PyAny>> {
    let (h, w) = (img.height as usize, img.width as usize);
    let a = Array2::from_shape_vec((h, w), img.data).map_err(|e| PyRuntimeError::new_err(e.to_string()))?;
    Ok(a.into_pyarray(py).into_any().unbind())
}

/// A (N, k) float64 array's rows (`name` names the argument in errors).
fn rows_of<const K: usize>(array: &PyArrayLike2<'_, f64, AllowTypeChange>, name: &str) -> PyResult<Vec<[f64; K]>> {
    let shape = array.shape();
    if shape.len() != 2 || shape[1] != K {
        return Err(value_err(name, format!("expected an (N, {K}) array, got shape {shape:?}")));
    }
    Ok(match array.as_slice() {
        Ok(s) => s.chunks_exact(K).map(|c| std::array::from_fn(|i| c[i])).collect(),
        Err(_) => array.as_array().rows().into_iter().map(|r| std::array::from_fn(|i| r[i])).collect(),
    })
}

/// A stereo rig: both cameras' interior orientation and the relative orientation
/// (calibration@1), from `load_calibration` or `calibrate`.
#[pyclass(name = "Calibration", module = "fisheye_stereo", frozen)]
struct Calibration {
    rig: StereoRig,
}

#[pymethods]
impl Calibration {
    /// Write the rig as `format` (calibration, opencv, kalibr, basalt, mrcal — what
    /// `convert --to` writes; mrcal: `path` is a folder for left/right.cameramodel). Lengths
    /// in `units` (mm, cm, m) where the format has none of its own. Models without an exact
    /// counterpart in the target tool are refitted and refused above `max_refit_error` px.
    /// Returns the files written; refuses to replace a file unless `overwrite`.
    #[pyo3(signature = (path, format = "calibration", units = "mm", overwrite = false, max_refit_error = 0.05))]
    fn save(
        &self,
        py: Python<'_>,
        path: PathBuf,
        format: &str,
        units: &str,
        overwrite: bool,
        max_refit_error: f64,
    ) -> PyResult<Vec<String>> {
        use fisheye_stereo::interop::{self, Format, Units, WriteOptions};
        let format = Format::from_name(format).ok_or_else(|| {
            value_err("format", format!("`{format}`: use calibration, opencv, kalibr, basalt, mrcal or ros"))
        })?;
        let units = Units::from_name(units).ok_or_else(|| value_err("units", format!("`{units}`: use mm, cm or m")))?;
        if !(max_refit_error.is_finite() && max_refit_error > 0.0) {
            return Err(value_err(
                "max_refit_error",
                format!("must be a positive number of pixels, got {max_refit_error}"),
            ));
        }
        let options = WriteOptions { units, overwrite, max_refit_error };
        let (files, notes) = py.detach(|| interop::write(&self.rig, format, &path, &options)).map_err(py_err)?;
        warn_all(py, &notes)?;
        Ok(files.iter().map(|f| f.display().to_string()).collect())
    }

    /// The rig as calibration@1 (FORMATS.md), a dict.
    fn to_dict(&self, py: Python<'_>) -> PyResult<Py<PyAny>> {
        json_to_py(py, &self.rig.to_json())
    }

    /// Project points or rays (N, 3), in `side`'s camera coordinates, to pixels (N, 2); NaN
    /// where a ray lies outside the camera's (trusted) field.
    fn project<'py>(
        &self,
        py: Python<'py>,
        side: &str,
        rays: PyArrayLike2<'py, f64, AllowTypeChange>,
    ) -> PyResult<Bound<'py, PyAny>> {
        let cam = self.rig.camera(side_of(side)?);
        let rays = rows_of::<3>(&rays, "rays")?;
        let out: Vec<f64> = py.detach(|| {
            rays.iter()
                .flat_map(|r| cam.project(DVec3::from_array(*r)).map_or([f64::NAN; 2], |p| p.to_array()))
                .collect()
        });
        let n = out.len() / 2;
        Ok(Array2::from_shape_vec((n, 2), out).expect("N×2").into_pyarray(py).into_any())
    }

    /// Unit rays (N, 3) in `side`'s camera coordinates of pixels (N, 2); NaN where a pixel
    /// has no ray (outside the image circle or the trusted field).
    fn unproject<'py>(
        &self,
        py: Python<'py>,
        side: &str,
        uv: PyArrayLike2<'py, f64, AllowTypeChange>,
    ) -> PyResult<Bound<'py, PyAny>> {
        let cam = self.rig.camera(side_of(side)?);
        let uv = rows_of::<2>(&uv, "uv")?;
        let out: Vec<f64> = py.detach(|| {
            uv.iter()
                .flat_map(|p| cam.unproject(DVec2::from_array(*p)).map_or([f64::NAN; 3], |r| r.normalize().to_array()))
                .collect()
        });
        let n = out.len() / 3;
        Ok(Array2::from_shape_vec((n, 3), out).expect("N×3").into_pyarray(py).into_any())
    }

    /// Length of the baseline (target units, mm for calibration@1).
    #[getter]
    fn baseline(&self) -> f64 {
        self.rig.baseline()
    }

    /// The two cameras' projection models, (left, right).
    #[getter]
    fn models(&self) -> (String, String) {
        (self.rig.left.model.name().to_string(), self.rig.right.model.name().to_string())
    }

    /// The two cameras' image sizes, ((w, h), (w, h)).
    #[getter]
    fn image_sizes(&self) -> ([u32; 2], [u32; 2]) {
        (self.rig.left.image_size, self.rig.right.image_size)
    }

    /// calibration@1's `quality` (None for a calibration made elsewhere).
    #[getter]
    fn quality(&self, py: Python<'_>) -> PyResult<Option<Py<PyAny>>> {
        self.rig.quality.as_ref().map(|q| json_to_py(py, q)).transpose()
    }

    fn __repr__(&self) -> String {
        format!("Calibration({})", self.rig.summary())
    }
}

/// The virtual stereo camera of a rig (rectification@1): model, interior orientation and the
/// rotations of both virtual cameras, from `virtual_camera` or `load_virtual`.
#[pyclass(name = "VirtualCamera", module = "fisheye_stereo", frozen)]
struct VirtualCamera {
    rect: VirtualStereo,
}

#[pymethods]
impl VirtualCamera {
    /// Write rectification@1; refuses to replace a file unless `overwrite`.
    #[pyo3(signature = (path, overwrite = false))]
    fn save(&self, path: PathBuf, overwrite: bool) -> PyResult<()> {
        self.rect.save(&path, overwrite).map_err(py_err)
    }

    /// rectification@1 (FORMATS.md), a dict.
    fn to_dict(&self, py: Python<'_>) -> PyResult<Py<PyAny>> {
        json_to_py(py, &self.rect.to_json())
    }

    #[getter]
    fn model(&self) -> String {
        self.rect.model.name().to_string()
    }

    /// (width, height) of both virtual images.
    #[getter]
    fn size(&self) -> [u32; 2] {
        self.rect.size
    }

    /// Virtual principal distances (c_x, c_y) and principal point (x_H, y_H), pixels.
    #[getter]
    fn interior(&self) -> (f64, f64, f64, f64) {
        (self.rect.cx, self.rect.cy, self.rect.xh, self.rect.yh)
    }

    fn __repr__(&self) -> String {
        format!("VirtualCamera({} {}×{})", self.rect.model, self.rect.size[0], self.rect.size[1])
    }
}

/// Read a calibration: calibration@1, OpenCV (YAML/XML), Kalibr or basalt (a path, the format
/// from its content), or a pair as a list: mrcal's left and right .cameramodel, ROS
/// camera_info left.yaml and right.yaml, OpenCV's stereo sample intrinsics.yml and extrinsics.yml.
/// `units` (mm, cm, m) and `image_size` (w, h) stand in where an OpenCV file gives none;
/// `limit_to_observed` trusts no ray beyond the angle the calibration saw target points at.
/// Notes (a lens polynomial folding inside the image, converted values) come as warnings.
#[pyfunction]
#[pyo3(signature = (path, units = None, image_size = None, limit_to_observed = false))]
fn load_calibration(
    py: Python<'_>,
    path: &Bound<'_, PyAny>,
    units: Option<&str>,
    image_size: Option<[u32; 2]>,
    limit_to_observed: bool,
) -> PyResult<Calibration> {
    let paths: Vec<PathBuf> = if path.is_instance_of::<PyList>() || path.is_instance_of::<pyo3::types::PyTuple>() {
        path.extract()?
    } else {
        vec![path.extract()?]
    };
    let units = units
        .map(|u| {
            fisheye_stereo::interop::Units::from_name(u)
                .ok_or_else(|| value_err("units", format!("`{u}`: use mm, cm or m")))
        })
        .transpose()?;
    let options = pipeline::LoadOptions { units, image_size, limit_to_observed };
    let (rig, notes) = py.detach(|| pipeline::load_calibration(&paths, &options)).map_err(py_err)?;
    warn_all(py, &notes)?;
    Ok(Calibration { rig })
}

/// The virtual stereo camera of `cal` for `model` (epipolar-equidistant,
/// epipolar-stereographic, perspective, cylindrical, …) by the default rule of the paper's
/// section 3 (`virtual` command), with any of size, principal distances and principal point
/// fixed.
#[pyfunction]
#[pyo3(signature = (cal, model = "epipolar-equidistant", width = None, height = None, cx = None, cy = None, xh = None, yh = None))]
#[allow(clippy::too_many_arguments)]
fn virtual_camera(
    py: Python<'_>,
    cal: &Calibration,
    model: &str,
    width: Option<u32>,
    height: Option<u32>,
    cx: Option<f64>,
    cy: Option<f64>,
    xh: Option<f64>,
    yh: Option<f64>,
) -> PyResult<VirtualCamera> {
    let model = RectificationModel::from_name(model).ok_or_else(|| {
        let names: Vec<&str> = RectificationModel::ALL.iter().map(|m| m.name()).collect();
        value_err("model", format!("`{model}`: one of {}", names.join(", ")))
    })?;
    let options = VirtualOptions::from_values(width, height, cx, cy, xh, yh).map_err(py_err)?;
    let rect = py.detach(|| VirtualStereo::for_rig(&cal.rig, model, &options)).map_err(py_err)?;
    if let Some(note) = rect.extrapolation_note(&cal.rig) {
        warn_all(py, &[note])?;
    }
    Ok(VirtualCamera { rect })
}

/// Read rectification@1.
#[pyfunction]
fn load_virtual(path: PathBuf) -> PyResult<VirtualCamera> {
    Ok(VirtualCamera { rect: VirtualStereo::load(&path).map_err(py_err)? })
}

/// A warning where `v` was not made for `cal` (as `rectify --virtual` warns).
fn check_pair(py: Python<'_>, cal: &Calibration, v: &VirtualCamera) -> PyResult<()> {
    if let Some(note) = v.rect.mismatch_with(&cal.rig) {
        warn_all(py, &[format!("the virtual camera was not made for this calibration: {note}")])?;
    }
    Ok(())
}

/// The rectification maps of both cameras: a dict with left_x, left_y, right_x, right_y,
/// float32 (h, w) arrays of real-image pixel coordinates per virtual pixel (pixel centres
/// at integers, as cv2.remap takes them), −1 where a virtual pixel has no source. Equal bit
/// for bit to the `rectify` command's PFM maps.
#[pyfunction]
fn rectification_maps<'py>(py: Python<'py>, cal: &Calibration, v: &VirtualCamera) -> PyResult<Bound<'py, PyDict>> {
    check_pair(py, cal, v)?;
    let maps =
        py.detach(|| Side::BOTH.map(|s| fisheye_stereo::rectify::cpu::rectify_map(cal.rig.camera(s), &v.rect, s)));
    let dict = PyDict::new(py);
    for (side, map) in Side::BOTH.iter().zip(maps) {
        dict.set_item(format!("{}_x", side.name()), float_image_to_py(py, map.map_x())?)?;
        dict.set_item(format!("{}_y", side.name()), float_image_to_py(py, map.map_y())?)?;
    }
    Ok(dict)
}

/// Rectify a pair of fish-eye images (uint8 (h, w) or (h, w, 3|4), each its camera's
/// calibrated size): two uint8 arrays of the virtual size, gray when both inputs are gray,
/// else RGB. `backend`: auto (the GPU where a hardware adapter is found), gpu (RuntimeError
/// without an adapter), cpu. `mode`: lut (a look-up table per camera) or on-the-fly.
#[pyfunction]
#[pyo3(signature = (cal, v, left, right, backend = "auto", mode = "lut"))]
fn rectify(
    py: Python<'_>,
    cal: &Calibration,
    v: &VirtualCamera,
    left: PyReadonlyArrayDyn<'_, u8>,
    right: PyReadonlyArrayDyn<'_, u8>,
    backend: &str,
    mode: &str,
) -> PyResult<(Py<PyAny>, Py<PyAny>)> {
    use fisheye_stereo::gpu::SamplingMode;
    let mode = match mode {
        "lut" => SamplingMode::Lut,
        "on-the-fly" => SamplingMode::OnTheFly,
        other => return Err(value_err("mode", format!("`{other}`: use \"lut\" or \"on-the-fly\""))),
    };
    check_pair(py, cal, v)?;
    let backend = backend_of(backend)?;
    let (l, r) = (image_of(&left, "left")?, image_of(&right, "right")?);
    let pair = py.detach(|| pipeline::rectify_pair(&cal.rig, &v.rect, &l, &r, backend, mode)).map_err(py_err)?;
    let [a, b] = pair.images;
    Ok((image_to_py(py, a)?, image_to_py(py, b)?))
}

/// Dense disparities of a rectified pair (uint8, same shape): census + semi-global matching
/// with a left-right check and sub-pixel refinement, disparities 0..max_disparity. A
/// float32 (h, w) array of x_left − x_right in pixels, inf where unknown (as `match` writes
/// disparity.pfm). `backend`: cpu or gpu (the same result bit for bit), or auto. `paths`:
/// downward (←, →, ↓, ↘, ↙ in one sweep, as `match --paths downward`) or cross (←, →, ↓, ↑).
#[pyfunction(name = "match")]
#[pyo3(signature = (left, right, max_disparity = 64, backend = "cpu", paths = "downward"))]
fn match_pair(
    py: Python<'_>,
    left: PyReadonlyArrayDyn<'_, u8>,
    right: PyReadonlyArrayDyn<'_, u8>,
    max_disparity: usize,
    backend: &str,
    paths: &str,
) -> PyResult<Py<PyAny>> {
    let backend = backend_of(backend)?;
    let paths = match paths {
        "downward" => fisheye_stereo::stereo::SgmPaths::Downward,
        "cross" => fisheye_stereo::stereo::SgmPaths::Cross,
        other => return Err(PyValueError::new_err(format!("paths {other:?}: use \"downward\" or \"cross\""))),
    };
    let (l, r) = (image_of(&left, "left")?, image_of(&right, "right")?);
    let params = fisheye_stereo::stereo::SgmParams { max_disparity, paths, ..Default::default() };
    let d = py.detach(|| fisheye_stereo::matcher::match_images(&l, &r, &params, backend)).map_err(py_err)?;
    float_image_to_py(py, d)
}

/// 3D points of a disparity map of `v` (float32 (h, w), inf or NaN where unknown): a dict
/// with points (N, 3) float32 in left-camera coordinates (target units), sigma (N,)
/// float32, the standard deviation of each point's distance from the left centre,
/// propagated exactly through the triangulation, and pixel (N, 2) uint32, the (column, row)
/// of each point in the left virtual image. The disparity σ: by default the measured model
/// `stereo` uses (DISPARITY_SIGMA_PX virtual px, more where the virtual image upsamples its
/// source: the same σ as `stereo` writes); a number: that many px everywhere. Points
/// whose σ exceeds `max_depth_error` times their distance are dropped (as `stereo
/// --max-depth-error` does; float("inf") keeps all).
#[pyfunction]
#[pyo3(signature = (cal, v, disparity, disparity_sigma = None, max_depth_error = fisheye_stereo::stereo::cpu::sgm::DEFAULT_MAX_DEPTH_ERROR))]
fn triangulate<'py>(
    py: Python<'py>,
    cal: &Calibration,
    v: &VirtualCamera,
    disparity: PyArrayLike2<'py, f32, AllowTypeChange>,
    disparity_sigma: Option<f64>,
    max_depth_error: f64,
) -> PyResult<Bound<'py, PyDict>> {
    check_pair(py, cal, v)?;
    let shape = disparity.shape();
    let data = match disparity.as_slice() {
        Ok(s) => s.to_vec(),
        Err(_) => disparity.as_array().iter().copied().collect(),
    };
    let map = FloatImage::new(shape[1] as u32, shape[0] as u32, data);
    let cloud = py
        .detach(|| {
            use fisheye_stereo::stereo::{point_cloud, DisparitySigma};
            match disparity_sigma {
                Some(px) => point_cloud(&v.rect, &map, &DisparitySigma::uniform(px)?, max_depth_error),
                None => {
                    let maps =
                        Side::BOTH.map(|s| fisheye_stereo::rectify::cpu::rectify_map(cal.rig.camera(s), &v.rect, s));
                    point_cloud(&v.rect, &map, &DisparitySigma::of_maps(&maps), max_depth_error)
                }
            }
        })
        .map_err(py_err)?;
    let n = cloud.points.len();
    let points: Vec<f32> = cloud.points.into_iter().flatten().collect();
    let pixel: Vec<u32> = cloud.pixel.into_iter().flatten().collect();
    let dict = PyDict::new(py);
    dict.set_item("points", Array2::from_shape_vec((n, 3), points).expect("N×3").into_pyarray(py))?;
    dict.set_item("sigma", cloud.sigma.into_pyarray(py))?;
    dict.set_item("pixel", Array2::from_shape_vec((n, 2), pixel).expect("N×2").into_pyarray(py))?;
    Ok(dict)
}

/// Calibrate a rig, as the `calibrate` command does: from an observations@1 file, or from
/// two folders of board images (`left_dir`, `right_dir`, `board` such as
/// "chessboard:9x6:24.23", "charuco:11x8:30:22:DICT_5X5_100" or "aprilgrid:6x6:88mm:0.3", or the path of a
/// Kalibr target .yaml; partial views of ChArUco boards and AprilGrids count). `model`: auto (every model, the smallest σ̂0 wins) or a model
/// name; `distortion`: auto (chosen by an F-test at level `significance`), none, radial,
/// radial-k4, radtan, radtan-k4; `max_outlier_fraction`: beyond that fraction of outliers the
/// residual field decides whether a model fits (systematic: refused). Corners found in
/// image folders carry their own σ, by which the fit weighs them. Returns (Calibration,
/// quality dict); warnings for skipped views and files (and for a common σ the corners' own
/// do not explain).
#[pyfunction]
#[pyo3(signature = (observations = None, *, left_dir = None, right_dir = None, board = None, model = "auto", distortion = "auto", significance = 0.01, refine_target = false, max_outlier_fraction = 0.05))]
#[allow(clippy::too_many_arguments)]
fn calibrate(
    py: Python<'_>,
    observations: Option<PathBuf>,
    left_dir: Option<PathBuf>,
    right_dir: Option<PathBuf>,
    board: Option<&str>,
    model: &str,
    distortion: &str,
    significance: f64,
    refine_target: bool,
    max_outlier_fraction: f64,
) -> PyResult<(Calibration, Py<PyAny>)> {
    use fisheye_stereo::detect::{detect_folders, pair_folders, Board, DetectOptions};
    let model = match model {
        "auto" => None,
        name => Some(ProjectionModel::from_name(name).ok_or_else(|| {
            let names: Vec<&str> = ProjectionModel::EVERY.iter().map(|m| m.name()).collect();
            value_err("model", format!("`{name}`: auto or one of {}", names.join(", ")))
        })?),
    };
    let distortion = match distortion {
        "auto" => None,
        name => Some(DistortionTerms::from_name(name).ok_or_else(|| {
            value_err("distortion", format!("`{name}`: auto, none, radial, radial-k4, radtan or radtan-k4"))
        })?),
    };
    let options = CalibrationOptions {
        model,
        distortion,
        significance,
        refine_target,
        max_outlier_fraction,
        ..Default::default()
    };
    let (obs, source, skipped, notes) = match (observations, left_dir, right_dir, board) {
        (Some(path), None, None, None) => {
            let obs = py.detach(|| fisheye_stereo::calib::Observations::load(&path)).map_err(py_err)?;
            (obs, path.display().to_string(), Vec::new(), Vec::new())
        }
        (None, Some(l), Some(r), Some(board)) => {
            let board: Board = board.parse().map_err(py_err)?;
            let found = py.detach(|| {
                let (pairs, mut notes) = pair_folders(&l, &r)?;
                let found = detect_folders(&pairs, &board, &DetectOptions::default(), &|| {})?;
                notes.extend(found.warnings.iter().cloned());
                notes.extend(found.skipped.iter().map(|(name, why)| format!("view `{name}` skipped: {why}")));
                Ok::<_, Error>((found, notes))
            });
            let (found, notes) = found.map_err(py_err)?;
            (found.observations, format!("the images of {}", l.display()), found.skipped, notes)
        }
        _ => {
            return Err(value_err(
                "observations",
                "give an observations@1 file, or left_dir, right_dir and board (and not both)",
            ))
        }
    };
    warn_all(py, &notes)?;
    let cal = py.detach(|| pipeline::calibrate_observations(&obs, &options, &source, &skipped)).map_err(py_err)?;
    let mut notes: Vec<String> =
        cal.views_skipped[skipped.len()..].iter().map(|(name, why)| format!("view `{name}` left out: {why}")).collect();
    notes.extend(cal.warnings.iter().cloned());
    warn_all(py, &notes)?;
    let quality = match &cal.rig.quality {
        Some(q) => json_to_py(py, q)?,
        None => PyDict::new(py).into_any().unbind(),
    };
    Ok((Calibration { rig: cal.rig }, quality))
}

/// Fish-eye stereo calibration, epipolar rectification, dense matching and triangulation
/// (Abraham & Förstner), with numpy arrays in and out.
#[pymodule(name = "fisheye_stereo")]
fn fisheye_stereo_module(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add_class::<Calibration>()?;
    m.add_class::<VirtualCamera>()?;
    m.add_function(wrap_pyfunction!(load_calibration, m)?)?;
    m.add_function(wrap_pyfunction!(virtual_camera, m)?)?;
    m.add_function(wrap_pyfunction!(load_virtual, m)?)?;
    m.add_function(wrap_pyfunction!(rectification_maps, m)?)?;
    m.add_function(wrap_pyfunction!(rectify, m)?)?;
    m.add_function(wrap_pyfunction!(match_pair, m)?)?;
    m.add_function(wrap_pyfunction!(triangulate, m)?)?;
    m.add_function(wrap_pyfunction!(calibrate, m)?)?;
    m.add("DISPARITY_SIGMA_PX", fisheye_stereo::stereo::triangulate::DISPARITY_SIGMA_PX)?;
    m.add("__version__", env!("CARGO_PKG_VERSION"))?;
    Ok(())
}
