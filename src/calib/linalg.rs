//! The few dense linear-algebra pieces the calibration needs (small matrices, f64):
//! Cholesky solves, inverses of SPD matrices, a symmetric eigen-solver (Jacobi) and the
//! polar decomposition of a 3×3 matrix.

// Index loops read like the matrix algebra they implement.
#![allow(clippy::needless_range_loop)]

use glam::{DMat3, DVec3};

/// A dense row-major square matrix.
#[derive(Debug, Clone, PartialEq)]
pub struct Mat {
    pub n: usize,
    pub a: Vec<f64>,
}

impl Mat {
    pub fn zeros(n: usize) -> Self {
        Mat { n, a: vec![0.0; n * n] }
    }
    #[inline]
    pub fn at(&self, i: usize, j: usize) -> f64 {
        self.a[i * self.n + j]
    }
    #[inline]
    pub fn add(&mut self, i: usize, j: usize, v: f64) {
        self.a[i * self.n + j] += v;
    }

    /// Cholesky factor L (lower, row-major) of an SPD matrix; `None` if not positive definite.
    pub fn cholesky(&self) -> Option<Mat> {
        let n = self.n;
        let mut l = Mat::zeros(n);
        for i in 0..n {
            for j in 0..=i {
                let mut s = self.at(i, j);
                for k in 0..j {
                    s -= l.at(i, k) * l.at(j, k);
                }
                if i == j {
                    if s.is_nan() || s <= 0.0 || !s.is_finite() {
                        return None;
                    }
                    l.a[i * n + i] = s.sqrt();
                } else {
                    l.a[i * n + j] = s / l.at(j, j);
                }
            }
        }
        Some(l)
    }

    /// Solve A x = b with A's Cholesky factor `self`.
    pub fn cholesky_solve(&self, b: &[f64]) -> Vec<f64> {
        let mut y = b.to_vec();
        self.cholesky_solve_in_place(&mut y);
        y
    }

    /// [`Self::cholesky_solve`] in place: `y` holds b and then x.
    pub fn cholesky_solve_in_place(&self, y: &mut [f64]) {
        let n = self.n;
        for i in 0..n {
            for k in 0..i {
                y[i] -= self.at(i, k) * y[k];
            }
            y[i] /= self.at(i, i);
        }
        for i in (0..n).rev() {
            for k in i + 1..n {
                y[i] -= self.at(k, i) * y[k];
            }
            y[i] /= self.at(i, i);
        }
    }

    /// Inverse of an SPD matrix from its Cholesky factor `self`.
    pub fn cholesky_inverse(&self) -> Mat {
        let n = self.n;
        let mut inv = Mat::zeros(n);
        let mut col = vec![0.0; n];
        for j in 0..n {
            col.iter_mut().for_each(|v| *v = 0.0);
            col[j] = 1.0;
            self.cholesky_solve_in_place(&mut col);
            for i in 0..n {
                inv.a[i * n + j] = col[i];
            }
        }
        inv
    }
}

/// [`Mat::cholesky`] then [`Mat::cholesky_inverse`] of a 6×6 SPD matrix on the stack: the same
/// operations in the same order (the same bits), without the heap (the bundle's per-view
/// pose blocks, once per view and damping).
pub fn spd_inverse6(m: &[[f64; 6]; 6]) -> Option<[[f64; 6]; 6]> {
    let mut l = [[0.0; 6]; 6];
    for i in 0..6 {
        for j in 0..=i {
            let mut s = m[i][j];
            for k in 0..j {
                s -= l[i][k] * l[j][k];
            }
            if i == j {
                if s.is_nan() || s <= 0.0 || !s.is_finite() {
                    return None;
                }
                l[i][i] = s.sqrt();
            } else {
                l[i][j] = s / l[j][j];
            }
        }
    }
    let mut inv = [[0.0; 6]; 6];
    for j in 0..6 {
        let mut y = [0.0; 6];
        y[j] = 1.0;
        for i in 0..6 {
            for k in 0..i {
                y[i] -= l[i][k] * y[k];
            }
            y[i] /= l[i][i];
        }
        for i in (0..6).rev() {
            for k in i + 1..6 {
                y[i] -= l[k][i] * y[k];
            }
            y[i] /= l[i][i];
        }
        for i in 0..6 {
            inv[i][j] = y[i];
        }
    }
    Some(inv)
}

/// Eigen-decomposition of a symmetric matrix by cyclic Jacobi rotations: (eigenvalues,
/// eigenvectors as columns of a row-major matrix), unsorted.
pub fn symmetric_eigen(m: &Mat) -> (Vec<f64>, Mat) {
    let n = m.n;
    let mut a = m.clone();
    let mut v = Mat::zeros(n);
    for i in 0..n {
        v.a[i * n + i] = 1.0;
    }
    for _sweep in 0..100 {
        let off: f64 = (0..n)
            .flat_map(|i| (0..n).filter(move |&j| j != i).map(move |j| (i, j)))
            .map(|(i, j)| a.at(i, j).powi(2))
            .sum();
        let diag: f64 = (0..n).map(|i| a.at(i, i).powi(2)).sum();
        if off <= 1e-30 * diag.max(1e-300) {
            break;
        }
        for p in 0..n {
            for q in p + 1..n {
                let apq = a.at(p, q);
                if apq.abs() < 1e-300 {
                    continue;
                }
                let theta = (a.at(q, q) - a.at(p, p)) / (2.0 * apq);
                let t = theta.signum() / (theta.abs() + (theta * theta + 1.0).sqrt());
                let t = if theta == 0.0 { 1.0 } else { t };
                let c = 1.0 / (t * t + 1.0).sqrt();
                let s = t * c;
                for k in 0..n {
                    let (akp, akq) = (a.at(k, p), a.at(k, q));
                    a.a[k * n + p] = c * akp - s * akq;
                    a.a[k * n + q] = s * akp + c * akq;
                }
                for k in 0..n {
                    let (apk, aqk) = (a.at(p, k), a.at(q, k));
                    a.a[p * n + k] = c * apk - s * aqk;
                    a.a[q * n + k] = s * apk + c * aqk;
                }
                for k in 0..n {
                    let (vkp, vkq) = (v.at(k, p), v.at(k, q));
                    v.a[k * n + p] = c * vkp - s * vkq;
                    v.a[k * n + q] = s * vkp + c * vkq;
                }
            }
        }
    }
    ((0..n).map(|i| a.at(i, i)).collect(), v)
}

/// The unit vector x minimising |A x| for the rows of A (the DLT null vector): the
/// eigenvector of AᵀA with the smallest eigenvalue.
pub fn null_vector(rows: &[Vec<f64>]) -> Vec<f64> {
    let n = rows[0].len();
    let mut ata = Mat::zeros(n);
    for r in rows {
        for i in 0..n {
            for j in 0..n {
                ata.add(i, j, r[i] * r[j]);
            }
        }
    }
    let (vals, vecs) = symmetric_eigen(&ata);
    let k = (0..n).min_by(|&a, &b| vals[a].total_cmp(&vals[b])).unwrap();
    (0..n).map(|i| vecs.at(i, k)).collect()
}

/// The rotation nearest to M (polar decomposition, by the iteration R ← (R + R⁻ᵀ)/2).
pub fn nearest_rotation(m: DMat3) -> Option<DMat3> {
    let mut r = m;
    if r.determinant().abs() < 1e-12 {
        return None;
    }
    for _ in 0..50 {
        let next = (r + r.inverse().transpose()) * 0.5;
        let done = (next - r).to_cols_array().iter().map(|v| v.abs()).fold(0.0, f64::max) < 1e-14;
        r = next;
        if done {
            break;
        }
    }
    (r.determinant() > 0.0).then_some(r)
}

/// exp of a rotation vector.
pub fn exp_so3(w: DVec3) -> DMat3 {
    let a = w.length();
    if a < 1e-15 {
        return DMat3::IDENTITY + skew(w);
    }
    DMat3::from_axis_angle(w / a, a)
}

/// Rotation vector (axis × angle) of a rotation.
pub fn log_so3(r: DMat3) -> DVec3 {
    let q = glam::DQuat::from_mat3(&r).normalize();
    let (axis, angle) = q.to_axis_angle();
    let angle = if angle > std::f64::consts::PI { angle - std::f64::consts::TAU } else { angle };
    axis * angle
}

/// \[v\]× such that \[v\]× u = v × u.
pub fn skew(v: DVec3) -> DMat3 {
    DMat3::from_cols(DVec3::new(0.0, v.z, -v.y), DVec3::new(-v.z, 0.0, v.x), DVec3::new(v.y, -v.x, 0.0))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_stack_inverse_gives_the_heap_inverse_bit_for_bit() {
        // A = Bᵀ B + d I from a fixed pseudo-random B: SPD, conditioned from well to badly
        let mut seed = 0x9e37_79b9_7f4a_7c15_u64;
        let mut next = || {
            seed ^= seed << 13;
            seed ^= seed >> 7;
            seed ^= seed << 17;
            (seed >> 11) as f64 / (1u64 << 53) as f64 - 0.5
        };
        for d in [1.0, 1e-3, 1e-9] {
            for _ in 0..20 {
                let b: Vec<f64> = (0..36).map(|_| next()).collect();
                let mut a = [[0.0; 6]; 6];
                let mut heap = Mat::zeros(6);
                for i in 0..6 {
                    for j in 0..6 {
                        a[i][j] =
                            (0..6).map(|k| b[k * 6 + i] * b[k * 6 + j]).sum::<f64>() + if i == j { d } else { 0.0 };
                        heap.a[i * 6 + j] = a[i][j];
                    }
                }
                let want = heap.cholesky().unwrap().cholesky_inverse();
                let got = spd_inverse6(&a).unwrap();
                for i in 0..6 {
                    for j in 0..6 {
                        assert_eq!(got[i][j].to_bits(), want.at(i, j).to_bits(), "d = {d}, ({i}, {j})");
                    }
                }
            }
        }
        let mut indefinite = [[0.0; 6]; 6];
        (0..6).for_each(|i| indefinite[i][i] = if i == 4 { -1.0 } else { 1.0 });
        assert!(spd_inverse6(&indefinite).is_none());
        indefinite[4][4] = f64::NAN;
        assert!(spd_inverse6(&indefinite).is_none());
    }
}
