//! A procedural scene for tests and the demo: the inside of a textured room rendered
//! through a real camera model (for every pixel: unproject with distortion → ray → the
//! wall it hits → the wall's texture).

use crate::camera::Camera;
use crate::io::image_io::Image8;
use crate::rig::StereoRig;
use glam::{DMat3, DVec3};
use rayon::prelude::*;

/// An axis-aligned room `[-half, half]³` (target units, e.g. mm) with a chequered,
/// colour-coded texture on every wall, floor and ceiling.
#[derive(Debug, Clone, Copy)]
pub struct Room {
    pub half_size: f64,
    /// Side of a chequer square, target units.
    pub square: f64,
}

impl Default for Room {
    fn default() -> Self {
        Room { half_size: 4000.0, square: 250.0 }
    }
}

impl Room {
    /// Colour seen along `dir` from `origin` (inside the room).
    pub fn shade(&self, origin: DVec3, dir: DVec3) -> [u8; 3] {
        // Distance to the first wall along dir.
        let mut t_hit = f64::INFINITY;
        let mut axis = 0;
        for k in 0..3 {
            if dir[k] != 0.0 {
                let wall = self.half_size * dir[k].signum();
                let t = (wall - origin[k]) / dir[k];
                if t > 0.0 && t < t_hit {
                    t_hit = t;
                    axis = k;
                }
            }
        }
        if !t_hit.is_finite() {
            return [0, 0, 0];
        }
        let p = origin + dir * t_hit;
        let (u, v) = match axis {
            0 => (p.y, p.z),
            1 => (p.x, p.z),
            _ => (p.x, p.y),
        };
        let face = axis * 2 + usize::from(dir[axis] > 0.0);
        let base = [[200, 80, 70], [70, 170, 90], [80, 110, 210], [210, 190, 70], [170, 90, 190], [80, 190, 200]][face];
        let (cu, cv) = ((u / self.square).floor() as i64, (v / self.square).floor() as i64);
        let checker = (cu + cv).rem_euclid(2) == 0;
        // A smooth in-square gradient gives matching something to lock onto.
        let fu = u / self.square - cu as f64;
        let fv = v / self.square - cv as f64;
        let shade = 0.55 + 0.45 * (0.5 + 0.5 * (std::f64::consts::TAU * fu).sin() * (std::f64::consts::TAU * fv).cos());
        let k = if checker { shade } else { 0.35 * shade };
        base.map(|c| (c as f64 * k).round().clamp(0.0, 255.0) as u8)
    }

    /// Render the room through `cam`, whose axes are `cam_to_world` (columns) and whose
    /// centre is `centre` (world coordinates). Pixels without a ray are black.
    pub fn render(&self, cam: &Camera, cam_to_world: DMat3, centre: DVec3) -> Image8 {
        let [w, h] = cam.image_size;
        let mut img = Image8::new(w, h, 3);
        img.data.par_chunks_mut(w as usize * 3).enumerate().for_each(|(y, row)| {
            for (x, px) in row.chunks_exact_mut(3).enumerate() {
                if let Some(ray) = cam.unproject(glam::DVec2::new(x as f64, y as f64)) {
                    px.copy_from_slice(&self.shade(centre, cam_to_world * ray));
                }
            }
        });
        img
    }

    /// Render both cameras of a rig, the left camera at the room's centre with its axes
    /// as world axes (X_L = world).
    pub fn render_pair(&self, rig: &StereoRig) -> [Image8; 2] {
        let left = self.render(&rig.left, DMat3::IDENTITY, DVec3::ZERO);
        // X_R = R (X_L − t) ⇒ right-camera axes in world = Rᵀ, centre = t.
        let right = self.render(&rig.right, rig.relative.rotation.transpose(), rig.relative.translation);
        [left, right]
    }
}
