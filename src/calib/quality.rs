//! calibration@1's `quality` and `model_selection` (FORMATS.md) of a calibration.

use super::bundle::{Fit, State};
use super::calibrate::{CalibrationOptions, DistortionTerms, ModelCandidate, Outlier};
use super::linalg::log_so3;
use crate::camera::{ProjectionModel, INTRINSIC_NAMES};
use glam::DVec3;
use serde_json::{json, Value};

/// `quality.views_skipped` (FORMATS.md): `[{name, reason}, …]`.
pub(super) fn skipped_json(skipped: &[(String, String)]) -> Value {
    Value::Array(skipped.iter().map(|(n, r)| json!({ "name": n, "reason": r })).collect())
}

/// calibration@1's `model_selection`: per projection model its σ̂0, its distortion terms and
/// every distortion candidate with Ω, redundancy, σ̂0, the F-test and the verdict.
pub(super) fn selection_json(
    selection: &[ModelCandidate],
    chosen: ProjectionModel,
    options: &CalibrationOptions,
) -> Value {
    Value::Array(
        selection
            .iter()
            .map(|m| {
                let mut v = match &m.sigma0 {
                    Ok(s) => json!({ "model": m.model.name(), "sigma0_px": s }),
                    Err(e) => json!({ "model": m.model.name(), "error": e }),
                };
                if let Some(t) = m.terms {
                    v["distortion"] = json!(t.name());
                }
                if let Some(b) = m.distortion_rms_px {
                    v["distortion_rms_px"] = json!(b);
                }
                v["selected"] = json!(m.model == chosen && m.sigma0.is_ok());
                if !m.candidates.is_empty() {
                    v["significance"] = json!(options.significance);
                    v["candidates"] = Value::Array(
                        m.candidates
                            .iter()
                            .map(|c| {
                                let mut e = json!({ "distortion": c.terms.name(), "verdict": c.verdict });
                                match &c.fit {
                                    Ok((omega, r, s0)) => {
                                        e["omega_px2"] = json!(omega);
                                        e["redundancy"] = json!(r);
                                        e["sigma0_px"] = json!(s0);
                                    }
                                    Err(why) => e["error"] = json!(why),
                                }
                                if let Some((f, p)) = c.test {
                                    e["f_statistic"] = json!(f);
                                    e["p_value"] = json!(p);
                                }
                                e
                            })
                            .collect(),
                    );
                }
                v
            })
            .collect(),
    )
}

pub(super) fn quality_json(
    state: &State,
    fit: &Fit,
    terms: DistortionTerms,
    options: &CalibrationOptions,
    views_used: &[String],
    views_skipped: &[(String, String)],
    outliers: &[Outlier],
) -> Value {
    let sd = |i: usize| fit.covariance.at(i, i).max(0.0).sqrt();
    let model = state.cameras[0].model;
    let free = terms.free_for(model);
    let mut std = serde_json::Map::new();
    for (c, side) in ["left", "right"].iter().enumerate() {
        let mut m = serde_json::Map::new();
        for (k, &p) in free.iter().enumerate() {
            // the shape parameters under their calibration@1 names (xi, alpha, beta)
            let name = match p.checked_sub(crate::camera::SHAPE_START) {
                Some(s) => model.shape_names()[s],
                None => INTRINSIC_NAMES[p],
            };
            m.insert(name.to_string(), json!(sd(fit.layout.camera_start[c] + k)));
        }
        std.insert(side.to_string(), Value::Object(m));
    }
    if let Some(s) = fit.layout.relative_start {
        std.insert(
            "relative".into(),
            json!({
                "rotation_vector_deg": [sd(s).to_degrees(), sd(s + 1).to_degrees(), sd(s + 2).to_degrees()],
                "translation": [sd(s + 3), sd(s + 4), sd(s + 5)],
            }),
        );
    }
    let rv = state.relative.map(|r| log_so3(r.rotation)).unwrap_or(DVec3::ZERO);
    let mut q = json!({
        "sigma0_px": fit.sigma0,
        "redundancy": fit.redundancy,
        "rms_px": fit.rms,
        "iterations": fit.iterations,
        "relative_rotation_vector_deg": [rv.x.to_degrees(), rv.y.to_degrees(), rv.z.to_degrees()],
        "std": std,
        "views_used": views_used.len(),
        "views_skipped": skipped_json(views_skipped),
        "outliers": outliers.iter().map(|o| json!({ "view": o.view, "camera": o.camera, "point": o.point, "residual_px": o.residual_px })).collect::<Vec<_>>(),
    });
    if options.refine_target {
        q["target"] = Value::Array(state.target.iter().map(|p| json!([p.x, p.y, p.z])).collect());
    }
    q
}
