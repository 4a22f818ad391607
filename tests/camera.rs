//! Table 1 models: round trips, the edge of the field of view, rays with Z ≤ 0, and the
//! analytic Jacobians against central differences — one generic test over every model
//! and every sample parameter set.

use fisheye_stereo::camera::{Camera, ProjectionModel, N_INTRINSICS};
use glam::{DVec2, DVec3};

fn ray(phi_deg: f64, alpha_deg: f64) -> DVec3 {
    let (p, a) = (phi_deg.to_radians(), alpha_deg.to_radians());
    DVec3::new(p.sin() * a.cos(), p.sin() * a.sin(), p.cos())
}

/// Largest off-axis angle the tests use for a model (100° where the model allows).
fn test_max_angle(model: ProjectionModel) -> f64 {
    match model {
        ProjectionModel::Perspective => 70.0,
        ProjectionModel::Orthogonal => 89.0,
        _ => 100.0,
    }
}

fn all_cameras() -> Vec<Camera> {
    ProjectionModel::EVERY.iter().flat_map(|m| m.sample_cameras()).collect()
}

#[test]
fn ray_pixel_ray_round_trip_within_1e12() {
    let mut count = 0;
    for cam in all_cameras() {
        let max = test_max_angle(cam.model);
        let mut phi = 0.0;
        while phi <= max + 1e-9 {
            for alpha in (0..360).step_by(15) {
                let r = ray(phi, alpha as f64);
                let px = cam.project(r).unwrap_or_else(|| panic!("{}: no image at φ={phi}", cam.model));
                let back = cam.unproject(px).unwrap_or_else(|| panic!("{}: no ray for {px} (φ={phi})", cam.model));
                let err = (back - r).length();
                assert!(err < 1e-12, "{} φ={phi} α={alpha}: round-trip error {err:e}", cam.model);
                count += 1;
            }
            phi += 2.5;
        }
    }
    assert!(count > 1000);
}

#[test]
fn pixel_ray_pixel_round_trip() {
    for cam in all_cameras() {
        for &(u, v) in &[(cam.xh, cam.yh), (cam.xh + 100.0, cam.yh - 50.0), (cam.xh - 123.4, cam.yh + 77.7)] {
            let px = DVec2::new(u, v);
            let r = cam.unproject(px).expect("ray");
            assert!((r.length() - 1.0).abs() < 1e-14);
            let back = cam.project(r).expect("pixel");
            assert!((back - px).length() < 1e-9, "{}: {px} -> {back}", cam.model);
        }
    }
}

#[test]
fn rays_at_100_degrees_project_for_wide_models() {
    for model in [ProjectionModel::Stereographic, ProjectionModel::Equidistant, ProjectionModel::Equisolid] {
        for cam in model.sample_cameras() {
            let px = cam.project(ray(100.0, 30.0)).expect("a 200° lens images rays at 100°");
            // Farther off axis than a ray at 80°, on the same side.
            let inner = cam.project(ray(80.0, 30.0)).unwrap();
            let c = DVec2::new(cam.xh, cam.yh);
            assert!((px - c).length() > (inner - c).length());
        }
    }
}

#[test]
fn rays_outside_the_domain_have_no_image() {
    for cam in all_cameras() {
        // straight behind the camera: no model images it
        assert!(cam.project(DVec3::new(0.0, 0.0, -1.0)).is_none(), "{}", cam.model);
        assert!(cam.project(DVec3::ZERO).is_none());
        assert!(cam.project(DVec3::new(f64::NAN, 0.0, 1.0)).is_none());
        match cam.model {
            ProjectionModel::Perspective => {
                assert!(cam.project(ray(90.0, 10.0)).is_none());
                assert!(cam.project(ray(120.0, 10.0)).is_none());
            }
            ProjectionModel::Orthogonal => {
                assert!(cam.project(ray(90.0, 10.0)).is_some(), "orthogonal images Z = 0");
                assert!(cam.project(ray(91.0, 10.0)).is_none());
            }
            ProjectionModel::Ucm | ProjectionModel::Eucm | ProjectionModel::Ds => {
                // the domain's edge depends on the shape (INTEROP.md)
                let edge = cam.domain_angle().to_degrees();
                assert!(edge > 90.0 && edge <= 180.0, "{} edge {edge}°", cam.model);
                assert!(cam.project(ray(edge - 0.5, 10.0)).is_some(), "{} {edge}°", cam.model);
                assert!(cam.project(ray((edge + 0.5).min(180.0), 10.0)).is_none(), "{} {edge}°", cam.model);
            }
            _ => {
                assert!(cam.project(ray(179.0, 10.0)).is_some());
                assert!(cam.project(ray(180.0, 10.0)).is_none());
            }
        }
    }
}

#[test]
fn unproject_outside_the_model_gives_none() {
    // Orthogonal and equisolid images are discs of radius c (r* ≤ 1).
    for model in [ProjectionModel::Orthogonal, ProjectionModel::Equisolid] {
        let cam = model.sample_cameras()[0];
        assert!(cam.unproject(DVec2::new(cam.xh + 1.01 * cam.cx, cam.yh)).is_none(), "{model}");
        assert!(cam.unproject(DVec2::new(cam.xh + 0.99 * cam.cx, cam.yh)).is_some(), "{model}");
    }
    // Equidistant: r* < π.
    let cam = ProjectionModel::Equidistant.sample_cameras()[0];
    assert!(cam.unproject(DVec2::new(cam.xh + 3.2 * cam.cx, cam.yh)).is_none());
    assert!(cam.unproject(DVec2::new(f64::NAN, 1.0)).is_none());
}

#[test]
fn jacobians_match_central_differences() {
    for cam in all_cameras() {
        let max = test_max_angle(cam.model);
        for &(phi, alpha) in &[(0.0, 0.0), (5.0, 40.0), (45.0, 200.0), (max * 0.9, 123.0), (max, 300.0)] {
            let r = ray(phi, alpha) * 1.7;
            let (px, j) = cam.project_with_jacobians(r).expect("in domain");
            assert!((px - cam.project(r).unwrap()).length() < 1e-12);
            let h = 1e-6;
            for k in 0..3 {
                let mut d = DVec3::ZERO;
                d[k] = h;
                let num = (cam.project(r + d).unwrap() - cam.project(r - d).unwrap()) / (2.0 * h);
                for row in 0..2 {
                    let (a, n) = (j.ray[row][k], num[row]);
                    assert!(
                        (a - n).abs() <= 1e-5 * (1.0 + n.abs()),
                        "{} φ={phi}: ∂{row}/∂ray{k}: {a} vs {n}",
                        cam.model
                    );
                }
            }
            let p = cam.intrinsics();
            for k in 0..N_INTRINSICS {
                let step = 1e-6 * (1.0 + p[k].abs());
                let (mut hi, mut lo) = (p, p);
                hi[k] += step;
                lo[k] -= step;
                let num = (cam.with_intrinsics(hi).project(r).unwrap() - cam.with_intrinsics(lo).project(r).unwrap())
                    / (2.0 * step);
                for row in 0..2 {
                    let (a, n) = (j.intrinsics[row][k], num[row]);
                    assert!((a - n).abs() <= 1e-5 * (1.0 + n.abs()), "{} φ={phi}: ∂{row}/∂p{k}: {a} vs {n}", cam.model);
                }
            }
        }
    }
}

#[test]
fn closed_forms_of_table_1() {
    // r* at φ = 60° per model, against the closed forms of Table 1 / ERRATA.md.
    let phi = 60f64.to_radians();
    let expect = [
        (ProjectionModel::Perspective, 3f64.sqrt()),
        (ProjectionModel::Stereographic, (30f64.to_radians()).tan()),
        (ProjectionModel::Equidistant, phi),
        (ProjectionModel::Orthogonal, 3f64.sqrt() / 2.0),
        (ProjectionModel::Equisolid, 0.5),
    ];
    for (model, r) in expect {
        let cam = Camera::new(model, [100, 100], 1.0, 1.0, 0.0, 0.0, Default::default());
        let px = cam.project(ray(60.0, 0.0)).unwrap();
        assert!((px.x - r).abs() < 1e-15 && px.y.abs() < 1e-15, "{model}: {px} vs {r}");
    }
}

#[test]
fn closed_form_radial_scale_equals_the_angle_form() {
    for cam in ProjectionModel::EVERY.iter().flat_map(|m| m.sample_cameras()) {
        let (model, shape) = (cam.model, cam.shape);
        for i in 1..=179 {
            let phi = (i as f64).to_radians();
            if !model.in_domain(phi, shape) {
                assert!(model.radial_scale(phi.sin(), phi.cos(), 1.0, shape).is_none(), "{model} {i}°");
                continue;
            }
            let (rho, z) = (phi.sin() * 2.5, phi.cos() * 2.5);
            let s = model.radial_scale(rho, z, 2.5, shape).unwrap();
            let expect = model.radius(phi, shape) / rho;
            assert!((s - expect).abs() <= 1e-13 * expect.abs().max(1.0), "{model} {i}°: {s} vs {expect}");
            // and the inverse
            let back = model.angle(model.radius(phi, shape), shape).unwrap();
            assert!((back - phi).abs() < 1e-12, "{model} {i}°: angle(radius) = {back}");
        }
    }
}

#[test]
fn closed_form_radial_derivatives_equal_the_angle_forms() {
    // the Jacobians' radial law from ρ, Z and |X| against r*(φ), dr*/dφ and ∂r*/∂shape at
    // φ = atan2(ρ, Z), over rays of two lengths, and None exactly outside the domain
    for cam in ProjectionModel::EVERY.iter().flat_map(|m| m.sample_cameras()) {
        let (model, shape) = (cam.model, cam.shape);
        for i in 1..=1790 {
            let phi = (i as f64 * 0.1).to_radians();
            for n in [0.4, 3.0] {
                let (rho, z) = (phi.sin() * n, phi.cos() * n);
                let got = model.radius_with_derivatives(rho, z, n, shape);
                // 1e-9 rad of the domain's edge, where the two forms may round differently
                if (phi - model.max_angle(shape)).abs() < 1e-9 {
                    continue;
                }
                if !model.in_domain(phi, shape) {
                    assert!(got.is_none(), "{model} {shape:?} {:.1}°: {got:?} outside the domain", i as f64 * 0.1);
                    continue;
                }
                let (r, dr, ds) =
                    got.unwrap_or_else(|| panic!("{model} {shape:?} {:.1}°: None in the domain", i as f64 * 0.1));
                let expect = [model.radius(phi, shape), model.radius_derivative(phi, shape)]
                    .into_iter()
                    .chain(model.radius_shape_derivative(phi, shape));
                for (k, (v, e)) in [r, dr].into_iter().chain(ds).zip(expect).enumerate() {
                    assert!(
                        (v - e).abs() <= 1e-12 * e.abs().max(1.0),
                        "{model} {shape:?} {:.1}° term {k}: {v} vs {e}",
                        i as f64 * 0.1
                    );
                }
            }
        }
    }
}

#[test]
fn a_binned_camera_sees_each_ray_at_the_binned_pixel() {
    for model in ProjectionModel::EVERY {
        for cam in model.sample_cameras() {
            let small = cam.binned(4);
            assert_eq!(small.image_size, cam.image_size.map(|n| n / 4));
            for ray in [DVec3::new(0.1, -0.2, 1.0), DVec3::new(-0.4, 0.3, 0.8)] {
                let (Some(a), Some(b)) = (cam.project(ray), small.project(ray)) else { continue };
                let expected = (a + DVec2::splat(0.5)) / 4.0 - DVec2::splat(0.5);
                assert!((b - expected).length() < 1e-9, "{model}: {b} vs {expected}");
            }
        }
    }
}
