//! A procedural 3D scene with depth, for dense-stereo tests and the demo: a 6 m room with a
//! floor, boxes and spheres around the camera (also behind it, for > 180° lenses), every
//! surface covered by a solid texture (so every pixel has something to match).
//! World coordinates are the left camera's (mm): x right, y down, z forward.

use crate::camera::Camera;
use crate::io::image_io::Image8;
use crate::rig::StereoRig;
use glam::{DMat3, DVec2, DVec3};
use rayon::prelude::*;

/// One object of the scene.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Shape {
    Sphere {
        centre: DVec3,
        radius: f64,
    },
    /// Axis-aligned box seen from outside.
    Cuboid {
        min: DVec3,
        max: DVec3,
    },
    /// Axis-aligned room seen from inside.
    Room {
        min: DVec3,
        max: DVec3,
    },
}

/// The scene: shapes with a base colour each.
#[derive(Debug, Clone, PartialEq)]
pub struct Scene {
    pub shapes: Vec<(Shape, [f64; 3])>,
    /// Per shape (missing: false), whether its surface is plain: one uniform shade instead
    /// of the solid texture (the textureless walls stereo cannot match).
    pub plain: Vec<bool>,
}

impl Default for Scene {
    fn default() -> Self {
        Scene {
            shapes: vec![
                (
                    Shape::Room { min: DVec3::new(-3000.0, -1600.0, -3000.0), max: DVec3::new(3000.0, 1200.0, 3000.0) },
                    [0.9, 0.85, 0.75],
                ),
                (
                    Shape::Cuboid { min: DVec3::new(-1300.0, 400.0, 1300.0), max: DVec3::new(-500.0, 1200.0, 2100.0) },
                    [0.9, 0.5, 0.3],
                ),
                (
                    Shape::Cuboid { min: DVec3::new(700.0, 600.0, 900.0), max: DVec3::new(1400.0, 1200.0, 1500.0) },
                    [0.3, 0.6, 0.9],
                ),
                (Shape::Sphere { centre: DVec3::new(300.0, -100.0, 2000.0), radius: 450.0 }, [0.4, 0.9, 0.4]),
                (Shape::Sphere { centre: DVec3::new(-1500.0, 200.0, -1200.0), radius: 500.0 }, [0.9, 0.9, 0.3]),
                (
                    Shape::Cuboid { min: DVec3::new(1200.0, -300.0, -900.0), max: DVec3::new(1900.0, 1200.0, -200.0) },
                    [0.8, 0.4, 0.8],
                ),
                // near the camera, in front of the green sphere: occlusions for the left-right check
                (Shape::Sphere { centre: DVec3::new(-250.0, 150.0, 1150.0), radius: 220.0 }, [0.9, 0.3, 0.5]),
            ],
            plain: Vec::new(),
        }
    }
}

impl Scene {
    /// The default room with textureless surfaces: both boxes in front, the yellow sphere
    /// and the tall box behind are plain (about a fifth of what the rig sees).
    pub fn with_plain_surfaces() -> Scene {
        let mut scene = Scene::default();
        scene.plain = (0..scene.shapes.len()).map(|i| [1, 2, 4, 5].contains(&i)).collect();
        scene
    }

    /// Whether shape `i` is plain.
    pub fn is_plain(&self, i: usize) -> bool {
        self.plain.get(i).copied().unwrap_or(false)
    }
}

/// Smallest t > ε where origin + t·dir leaves/enters an axis-aligned box.
fn box_hit(origin: DVec3, dir: DVec3, min: DVec3, max: DVec3, inside: bool) -> Option<f64> {
    let inv = dir.recip();
    let (a, b) = ((min - origin) * inv, (max - origin) * inv);
    let (lo, hi) = (a.min(b), a.max(b));
    let (t0, t1) = (lo.max_element(), hi.min_element());
    if t0 > t1 {
        return None;
    }
    let t = if inside { t1 } else { t0 };
    (t > 1e-6 && t.is_finite()).then_some(t)
}

impl Shape {
    fn hit(&self, origin: DVec3, dir: DVec3) -> Option<f64> {
        match *self {
            Shape::Sphere { centre, radius } => {
                let oc = origin - centre;
                let b = oc.dot(dir);
                let disc = b * b - (oc.length_squared() - radius * radius);
                if disc < 0.0 {
                    return None;
                }
                let t = -b - disc.sqrt();
                (t > 1e-6).then_some(t)
            }
            Shape::Cuboid { min, max } => box_hit(origin, dir, min, max, false),
            Shape::Room { min, max } => box_hit(origin, dir, min, max, true),
        }
    }
}

/// A solid texture in [0, 1]: several octaves of smooth waves in 3D, wavelengths 35–300 mm.
pub fn texture(p: DVec3) -> f64 {
    const WAVES: [([f64; 3], f64); 6] = [
        ([0.8, 0.5, 0.33], 35.0),
        ([-0.3, 0.9, 0.3], 55.0),
        ([0.5, -0.2, 0.84], 80.0),
        ([0.6, 0.6, -0.52], 120.0),
        ([-0.7, 0.1, 0.7], 190.0),
        ([0.1, -0.8, 0.59], 300.0),
    ];
    let mut s = 0.0;
    for (k, (d, wl)) in WAVES.iter().enumerate() {
        let phase = DVec3::from_array(*d).dot(p) * std::f64::consts::TAU / wl + k as f64;
        s += phase.sin() * (1.0 + 0.25 * k as f64);
    }
    // a sharper second layer: the sign of a product of waves (edges to lock onto)
    let cells = ((p.x / 97.0).sin() * (p.y / 89.0).sin() * (p.z / 83.0).sin()).signum();
    (0.5 + s / 14.0 + 0.12 * cells).clamp(0.0, 1.0)
}

impl Scene {
    /// The first surface along a unit ray: (distance, colour 0–255).
    pub fn trace(&self, origin: DVec3, dir: DVec3) -> Option<(f64, [f64; 3])> {
        let mut best: Option<(f64, [f64; 3], usize)> = None;
        for (i, (shape, colour)) in self.shapes.iter().enumerate() {
            if let Some(t) = shape.hit(origin, dir) {
                if best.is_none_or(|b| t < b.0) {
                    best = Some((t, *colour, i));
                }
            }
        }
        best.map(|(t, c, i)| {
            let g = if self.is_plain(i) { 130.0 } else { 30.0 + 200.0 * texture(origin + dir * t) };
            (t, c.map(|k| g * k))
        })
    }

    /// Render through `cam` (axes `cam_to_world`, centre `centre`), 2×2 sub-samples per
    /// pixel; also the distance from the centre at the pixel centre (∞ without a ray).
    pub fn render(&self, cam: &Camera, cam_to_world: DMat3, centre: DVec3) -> (Image8, Vec<f32>) {
        let [w, h] = cam.image_size;
        let mut img = Image8::new(w, h, 3);
        let mut depth = vec![f32::INFINITY; (w * h) as usize];
        img.data.par_chunks_mut(w as usize * 3).zip(depth.par_chunks_mut(w as usize)).enumerate().for_each(
            |(y, (row, drow))| {
                for x in 0..w as usize {
                    let px = DVec2::new(x as f64, y as f64);
                    if let Some(ray) = cam.unproject(px) {
                        if let Some((t, _)) = self.trace(centre, cam_to_world * ray) {
                            drow[x] = t as f32;
                        }
                    } else {
                        continue;
                    }
                    let mut sum = [0.0; 3];
                    let mut n = 0.0;
                    for (dx, dy) in [(-0.25, -0.25), (0.25, -0.25), (-0.25, 0.25), (0.25, 0.25)] {
                        let Some(ray) = cam.unproject(px + DVec2::new(dx, dy)) else { continue };
                        if let Some((_, c)) = self.trace(centre, cam_to_world * ray) {
                            for k in 0..3 {
                                sum[k] += c[k];
                            }
                            n += 1.0;
                        }
                    }
                    if n > 0.0 {
                        for k in 0..3 {
                            row[3 * x + k] = (sum[k] / n).round().clamp(0.0, 255.0) as u8;
                        }
                    }
                }
            },
        );
        (img, depth)
    }

    /// Render both cameras of a rig, the left camera at the world origin; the left image's
    /// true distances come along.
    pub fn render_pair(&self, rig: &StereoRig) -> ([Image8; 2], Vec<f32>) {
        let (left, depth) = self.render(&rig.left, DMat3::IDENTITY, DVec3::ZERO);
        let (right, _) = self.render(&rig.right, rig.relative.rotation.transpose(), rig.relative.translation);
        ([left, right], depth)
    }
}
