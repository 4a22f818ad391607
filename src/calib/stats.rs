//! The F distribution, for the test that chooses the distortion terms (is the drop of Ω
//! from a smaller to a larger set of parameters more than the noise explains?), and the χ²
//! distribution, for the test of the residual field (is it more than zero-mean noise?).

/// ln Γ(x) for x > 0 (Lanczos, g = 7, 9 terms; relative error ~1e-15).
pub fn ln_gamma(x: f64) -> f64 {
    const G: f64 = 7.0;
    const C: [f64; 9] = [
        0.999_999_999_999_809_9,
        676.520_368_121_885_1,
        -1_259.139_216_722_402_8,
        771.323_428_777_653_1,
        -176.615_029_162_140_6,
        12.507_343_278_686_905,
        -0.138_571_095_265_720_12,
        9.984_369_578_019_572e-6,
        1.505_632_735_149_311_6e-7,
    ];
    if x < 0.5 {
        // reflection: Γ(x) Γ(1 − x) = π / sin(πx)
        let pi = std::f64::consts::PI;
        return (pi / (pi * x).sin()).ln() - ln_gamma(1.0 - x);
    }
    let x = x - 1.0;
    let mut a = C[0];
    let t = x + G + 0.5;
    for (i, c) in C.iter().enumerate().skip(1) {
        a += c / (x + i as f64);
    }
    0.5 * (2.0 * std::f64::consts::PI).ln() + (x + 0.5) * t.ln() - t + a.ln()
}

/// Continued fraction of the incomplete beta function (modified Lentz).
fn beta_fraction(a: f64, b: f64, x: f64) -> f64 {
    const TINY: f64 = 1e-300;
    let (qab, qap, qam) = (a + b, a + 1.0, a - 1.0);
    let mut c = 1.0;
    let mut d = 1.0 - qab * x / qap;
    if d.abs() < TINY {
        d = TINY;
    }
    d = 1.0 / d;
    let mut h = d;
    for m in 1..100_000 {
        let m = m as f64;
        let m2 = 2.0 * m;
        let aa = m * (b - m) * x / ((qam + m2) * (a + m2));
        d = 1.0 + aa * d;
        d = if d.abs() < TINY { TINY } else { d };
        c = 1.0 + aa / c;
        c = if c.abs() < TINY { TINY } else { c };
        d = 1.0 / d;
        h *= d * c;
        let aa = -(a + m) * (qab + m) * x / ((a + m2) * (qap + m2));
        d = 1.0 + aa * d;
        d = if d.abs() < TINY { TINY } else { d };
        c = 1.0 + aa / c;
        c = if c.abs() < TINY { TINY } else { c };
        d = 1.0 / d;
        let delta = d * c;
        h *= delta;
        if (delta - 1.0).abs() < 1e-15 {
            break;
        }
    }
    h
}

/// The regularised incomplete beta function I_x(a, b) for a, b > 0 and x in [0, 1].
pub fn incomplete_beta(a: f64, b: f64, x: f64) -> f64 {
    if x <= 0.0 {
        return 0.0;
    }
    if x >= 1.0 {
        return 1.0;
    }
    let ln_front = ln_gamma(a + b) - ln_gamma(a) - ln_gamma(b) + a * x.ln() + b * (1.0 - x).ln();
    let front = ln_front.exp();
    // the fraction converges fast for x < (a + 1)/(a + b + 2); use the symmetry beyond
    if x < (a + 1.0) / (a + b + 2.0) {
        front * beta_fraction(a, b, x) / a
    } else {
        1.0 - front * beta_fraction(b, a, 1.0 - x) / b
    }
}

/// P(F > f) for F ~ F(d1, d2): the p-value of an F statistic.
pub fn f_upper_tail(f: f64, d1: f64, d2: f64) -> f64 {
    if f.is_nan() || f <= 0.0 {
        return 1.0;
    }
    // P(F > f) = I_{d2/(d2 + d1 f)}(d2/2, d1/2)
    incomplete_beta(0.5 * d2, 0.5 * d1, d2 / (d2 + d1 * f)).clamp(0.0, 1.0)
}

/// P(X > x) for X ~ χ²(k): the regularised upper incomplete gamma Q(k/2, x/2) (series
/// below a + 1, Lentz's continued fraction above).
pub fn chi2_upper_tail(x: f64, k: f64) -> f64 {
    if x.is_nan() || x <= 0.0 {
        return 1.0;
    }
    let (a, x) = (0.5 * k, 0.5 * x);
    let front = (-x + a * x.ln() - ln_gamma(a)).exp();
    if x < a + 1.0 {
        let (mut term, mut sum) = (1.0 / a, 1.0 / a);
        for n in 1..10_000 {
            term *= x / (a + n as f64);
            sum += term;
            if term.abs() < sum.abs() * 1e-15 {
                break;
            }
        }
        (1.0 - front * sum).clamp(0.0, 1.0)
    } else {
        const TINY: f64 = 1e-300;
        let mut b = x + 1.0 - a;
        let mut c = 1.0 / TINY;
        let mut d = 1.0 / b;
        let mut h = d;
        for i in 1..10_000 {
            let an = -(i as f64) * (i as f64 - a);
            b += 2.0;
            d = an * d + b;
            if d.abs() < TINY {
                d = TINY;
            }
            c = b + an / c;
            if c.abs() < TINY {
                c = TINY;
            }
            d = 1.0 / d;
            let step = d * c;
            h *= step;
            if (step - 1.0).abs() < 1e-15 {
                break;
            }
        }
        (front * h).clamp(0.0, 1.0)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn chi2_tail_matches_closed_forms() {
        for &x in &[0.01f64, 0.5, 1.0, 3.0, 10.0, 40.0, 120.0] {
            // k = 2: exp(−x/2); k = 4: (1 + x/2) exp(−x/2)
            let two = (-0.5 * x).exp();
            assert!((chi2_upper_tail(x, 2.0) - two).abs() < 1e-12 * (1.0 + two), "χ²(2) at {x}");
            let four = (1.0 + 0.5 * x) * (-0.5 * x).exp();
            assert!((chi2_upper_tail(x, 4.0) - four).abs() < 1e-12 * (1.0 + four), "χ²(4) at {x}");
        }
        // and the F distribution's limit: χ²(4) tail at 13.277 is 0.01
        assert!((chi2_upper_tail(13.2767, 4.0) - 0.01).abs() < 1e-5);
        // a large k: the median of χ²(200) is about 199.33
        assert!((chi2_upper_tail(199.3349, 200.0) - 0.5).abs() < 1e-4);
    }

    #[test]
    fn ln_gamma_matches_factorials() {
        let mut fact = 1.0f64;
        for n in 1..30 {
            assert!((ln_gamma(n as f64) - fact.ln()).abs() < 1e-12 * (1.0 + fact.ln()), "n = {n}");
            fact *= n as f64;
        }
        // Γ(1/2) = √π
        assert!((ln_gamma(0.5) - std::f64::consts::PI.sqrt().ln()).abs() < 1e-14);
    }

    #[test]
    fn f_tail_matches_closed_forms() {
        for &d2 in &[1.0f64, 5.0, 40.0, 1000.0, 25_000.0] {
            for &f in &[0.01, 0.3, 1.0, 2.5, 7.0, 30.0] {
                // d1 = 2: P(F > f) = (1 + 2f/d2)^(−d2/2)
                let exact = (1.0 + 2.0 * f / d2).powf(-0.5 * d2);
                let got = f_upper_tail(f, 2.0, d2);
                assert!((got - exact).abs() < 1e-10 * (1.0 + exact), "F(2, {d2}) at {f}: {got} vs {exact}");
            }
        }
        for &f in &[0.01f64, 0.3, 1.0, 2.5, 7.0] {
            // d1 = d2 = 1: P(F > f) = 1 − (2/π) atan √f
            let exact = 1.0 - std::f64::consts::FRAC_2_PI * f.sqrt().atan();
            assert!((f_upper_tail(f, 1.0, 1.0) - exact).abs() < 1e-10);
        }
        // d2 → ∞: d1 F → χ²(d1); χ²(4) tail at 13.277 is 0.01
        assert!((f_upper_tail(13.2767 / 4.0, 4.0, 1e7) - 0.01).abs() < 1e-4);
    }
}
