//! basalt calibration.json (cereal): under `value0`, `T_imu_cam` (per camera
//! {px py pz qx qy qz qw}: X_imu = R_i X_ci + p_i, Hamilton quaternion, metres), `intrinsics`
//! ({camera_type, intrinsics{…}}: kb4, pinhole here), `resolution`; the IMU fields are ignored
//! on read and written as zeros (the left camera at the IMU origin).

use super::{checked_rotation, Lens, ToolCamera};
use crate::error::{Error, Result};
use crate::io::json::{self, Obj};
use crate::rig::{RelativeOrientation, Side, StereoRig};
use glam::{DMat3, DQuat, DVec3};
use serde_json::{json, Value};

fn camera(intr: &Obj<'_>, size: [u32; 2], key: &str, label: &str) -> Result<crate::Camera> {
    let kind = intr.str("camera_type")?;
    let p = intr.obj("intrinsics")?;
    let (f, c) = ([p.f64("fx")?, p.f64("fy")?], [p.f64("cx")?, p.f64("cy")?]);
    let lens = match kind {
        "kb4" => Lens::KannalaBrandt([p.f64("k1")?, p.f64("k2")?, p.f64("k3")?, p.f64("k4")?]),
        "pinhole" => Lens::RadTan { k1: 0.0, k2: 0.0, p1: 0.0, p2: 0.0, k3: 0.0 },
        "eucm" => Lens::Eucm { alpha: p.f64("alpha")?, beta: p.f64("beta")? },
        "ds" => Lens::Ds { xi: p.f64("xi")?, alpha: p.f64("alpha")? },
        other => return Err(intr.err("camera_type", format!("unknown camera_type `{other}` (kb4, ds, eucm, pinhole)"))),
    };
    ToolCamera { f, c, size, lens }.to_camera(label, key)
}

fn pose(o: &Obj<'_>, key: &str, label: &str) -> Result<(DMat3, DVec3)> {
    let q = DQuat::from_xyzw(o.f64("qx")?, o.f64("qy")?, o.f64("qz")?, o.f64("qw")?);
    let n = q.length();
    if !(n > 0.5 && n < 2.0) {
        return Err(Error::field(label, key, format!("the quaternion has length {n}, expected 1")));
    }
    let r = checked_rotation(DMat3::from_quat(q.normalize()), label, key)?;
    Ok((r, DVec3::new(o.f64("px")?, o.f64("py")?, o.f64("pz")?)))
}

pub fn read(text: &str, label: &str) -> Result<StereoRig> {
    let value = json::parse_text(label, text)?;
    let root = json::parse_root(label, &value)?;
    let v = root.obj("value0")?;
    let list = |k: &str| -> Result<&Vec<Value>> {
        match v.get(k)? {
            Value::Array(a) if a.len() >= 2 => Ok(a),
            Value::Array(a) => Err(v.err(k, format!("{} camera(s): a stereo calibration has two", a.len()))),
            _ => Err(v.err(k, "expected a list")),
        }
    };
    let obj_at = |k: &str, i: usize| -> Result<Obj<'_>> {
        let item = &list(k)?[i];
        match item {
            Value::Object(map) => Ok(Obj { path: label, prefix: format!("value0.{k}[{i}]"), map }),
            _ => Err(v.err(&format!("{k}[{i}]"), "expected an object")),
        }
    };
    let sizes = list("resolution")?;
    let size = |i: usize| -> Result<[u32; 2]> {
        let bad = || v.err(&format!("resolution[{i}]"), "expected [width, height] (1 to 65536)");
        let a = sizes[i].as_array().filter(|a| a.len() == 2).ok_or_else(bad)?;
        let w = a[0].as_u64().filter(|&n| (1..=65536).contains(&n)).ok_or_else(bad)?;
        let h = a[1].as_u64().filter(|&n| (1..=65536).contains(&n)).ok_or_else(bad)?;
        Ok([w as u32, h as u32])
    };
    let left = camera(&obj_at("intrinsics", 0)?, size(0)?, "value0.intrinsics[0]", label)?;
    let right = camera(&obj_at("intrinsics", 1)?, size(1)?, "value0.intrinsics[1]", label)?;
    let (r0, p0) = pose(&obj_at("T_imu_cam", 0)?, "value0.T_imu_cam[0]", label)?;
    let (r1, p1) = pose(&obj_at("T_imu_cam", 1)?, "value0.T_imu_cam[1]", label)?;
    // INTEROP.md: rotation = R_1ᵀ R_0, translation = R_0ᵀ (p_1 − p_0), metres → mm
    let translation = r0.transpose() * (p1 - p0) * 1000.0;
    if translation.length() == 0.0 {
        return Err(Error::field(label, "value0.T_imu_cam", "both cameras at one place: zero baseline"));
    }
    Ok(StereoRig::new(left, right, RelativeOrientation { rotation: r1.transpose() * r0, translation }))
}

/// The rig as a basalt calibration.json (kb4 or pinhole cameras, the left at the IMU origin).
pub fn write(rig: &StereoRig) -> Result<String> {
    let accepts = |l: &Lens| match l {
        Lens::KannalaBrandt(_) | Lens::Eucm { .. } | Lens::Ds { .. } => true,
        Lens::RadTan { k1, k2, p1, p2, k3 } => [k1, k2, p1, p2, k3].iter().all(|v| **v == 0.0),
        _ => false,
    };
    let cams = [
        ToolCamera::from_camera(&rig.left, Side::Left, "basalt", accepts)?,
        ToolCamera::from_camera(&rig.right, Side::Right, "basalt", accepts)?,
    ];
    let intrinsics: Vec<Value> = cams
        .iter()
        .map(|c| match c.lens {
            Lens::KannalaBrandt(k) => json!({ "camera_type": "kb4", "intrinsics": {
                "fx": c.f[0], "fy": c.f[1], "cx": c.c[0], "cy": c.c[1], "k1": k[0], "k2": k[1], "k3": k[2], "k4": k[3] } }),
            Lens::Eucm { alpha, beta } => json!({ "camera_type": "eucm", "intrinsics": {
                "fx": c.f[0], "fy": c.f[1], "cx": c.c[0], "cy": c.c[1], "alpha": alpha, "beta": beta } }),
            Lens::Ds { xi, alpha } => json!({ "camera_type": "ds", "intrinsics": {
                "fx": c.f[0], "fy": c.f[1], "cx": c.c[0], "cy": c.c[1], "xi": xi, "alpha": alpha } }),
            _ => json!({ "camera_type": "pinhole", "intrinsics": { "fx": c.f[0], "fy": c.f[1], "cx": c.c[0], "cy": c.c[1] } }),
        })
        .collect();
    // X_L = R_1 X_R + p_1 with X_R = rotation (X_L − t): R_1 = rotationᵀ, p_1 = t (metres)
    let q = DQuat::from_mat3(&rig.relative.rotation.transpose());
    let p = rig.relative.translation / 1000.0;
    let v = json!({ "value0": {
        "T_imu_cam": [
            { "px": 0.0, "py": 0.0, "pz": 0.0, "qx": 0.0, "qy": 0.0, "qz": 0.0, "qw": 1.0 },
            { "px": p.x, "py": p.y, "pz": p.z, "qx": q.x, "qy": q.y, "qz": q.z, "qw": q.w },
        ],
        "intrinsics": intrinsics,
        "resolution": [cams[0].size, cams[1].size],
        "vignette": [],
        "calib_accel_bias": vec![0.0; 9],
        "calib_gyro_bias": vec![0.0; 12],
        "imu_update_rate": 200.0,
        "accel_noise_std": 0.0,
        "gyro_noise_std": 0.0,
        "accel_bias_std": 0.0,
        "gyro_bias_std": 0.0,
        "cam_time_offset_ns": 0,
    } });
    Ok(serde_json::to_string_pretty(&v).expect("JSON of finite numbers"))
}
