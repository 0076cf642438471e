//! A χ² goodness-of-fit test of a direction sampler against its own pdf, after Mitsuba's
//! `ChiSquareTest`: the sphere is cut into cells of equal solid angle in (cos θ, φ), the pdf
//! is integrated over each cell numerically, cells with an expected count below 5 are pooled,
//! and the statistic is compared with the χ² distribution (regularised incomplete gamma).

use crate::math::Vec3;
use std::f64::consts::PI;

pub struct Chi2Result {
    pub statistic: f64,
    pub dof: usize,
    pub p_value: f64,
    /// ∫ pdf over the sphere, as integrated numerically (should be ≤ 1, = 1 for full samplers).
    pub pdf_integral: f64,
    /// Fraction of sample calls that returned a direction.
    pub success: f64,
}

/// Runs `n` samples. `sample` returns a unit direction (or None), `pdf` the solid-angle density.
/// Cells are equal in (cos θ, φ).
pub fn chi2_sphere(
    n: usize,
    theta_res: usize,
    phi_res: usize,
    sub: usize,
    sample: impl FnMut(usize) -> Option<Vec3>,
    pdf: impl Fn(Vec3) -> f64,
) -> Chi2Result {
    chi2_grid(false, n, theta_res, phi_res, sub, sample, pdf)
}

/// As [`chi2_sphere`] with cells equal in (θ, φ): fine near the pole, where the lobes of
/// smooth microfacet BSDFs put their mass.
pub fn chi2_sphere_theta(
    n: usize,
    theta_res: usize,
    phi_res: usize,
    sub: usize,
    sample: impl FnMut(usize) -> Option<Vec3>,
    pdf: impl Fn(Vec3) -> f64,
) -> Chi2Result {
    chi2_grid(true, n, theta_res, phi_res, sub, sample, pdf)
}

fn chi2_grid(
    by_theta: bool,
    n: usize,
    theta_res: usize,
    phi_res: usize,
    sub: usize,
    mut sample: impl FnMut(usize) -> Option<Vec3>,
    pdf: impl Fn(Vec3) -> f64,
) -> Chi2Result {
    let cells = theta_res * phi_res;
    let mut observed = vec![0f64; cells];
    let mut ok = 0usize;
    let mut zero_pdf = 0usize;
    // Row coordinate t ∈ [0, 1] of a direction: (z + 1)/2, or θ/π.
    let row = |z: f64| if by_theta { z.clamp(-1.0, 1.0).acos() / PI } else { (z.clamp(-1.0, 1.0) + 1.0) * 0.5 };
    let cell_of = |d: Vec3| {
        let mut phi = (d.y as f64).atan2(d.x as f64);
        if phi < 0.0 {
            phi += 2.0 * PI;
        }
        let i = ((row(d.z as f64) * theta_res as f64) as usize).min(theta_res - 1);
        let j = ((phi / (2.0 * PI) * phi_res as f64) as usize).min(phi_res - 1);
        i * phi_res + j
    };
    for k in 0..n {
        if let Some(d) = sample(k) {
            ok += 1;
            // A sample where the pdf is zero is an outright failure.
            if pdf(d) <= 0.0 {
                zero_pdf += 1;
            }
            observed[cell_of(d)] += 1.0;
        }
    }
    // Expected counts: N · ∫_cell pdf, by a sub×sub midpoint rule in (z, φ) (dω = dz dφ), or
    // in (θ, φ) (dω = sin θ dθ dφ).
    let dz = 2.0 / theta_res as f64;
    let dtheta = PI / theta_res as f64;
    let dphi = 2.0 * PI / phi_res as f64;
    let mut expected = vec![0f64; cells];
    let mut integral = 0.0;
    for i in 0..theta_res {
        for j in 0..phi_res {
            let mut acc = 0.0;
            for a in 0..sub {
                for b in 0..sub {
                    let t = i as f64 + (a as f64 + 0.5) / sub as f64;
                    let (z, jac) = if by_theta {
                        let theta = t * dtheta;
                        (theta.cos(), theta.sin() * dtheta)
                    } else {
                        (-1.0 + t * dz, dz)
                    };
                    let phi = (j as f64 + (b as f64 + 0.5) / sub as f64) * dphi;
                    let r = (1.0 - z * z).max(0.0).sqrt();
                    let d = Vec3::new((r * phi.cos()) as f32, (r * phi.sin()) as f32, z as f32);
                    acc += pdf(d) * jac;
                }
            }
            let p = acc * dphi / (sub * sub) as f64;
            integral += p;
            expected[i * phi_res + j] = p * n as f64;
        }
    }
    // Pool small cells (sorted by expected count) as Mitsuba does.
    let mut idx: Vec<usize> = (0..cells).collect();
    idx.sort_by(|&a, &b| expected[a].partial_cmp(&expected[b]).unwrap());
    let (mut pool_e, mut pool_o, mut stat, mut dof) = (0.0, 0.0, 0.0, 0usize);
    if zero_pdf > 0 {
        stat = f64::INFINITY;
    }
    for &c in &idx {
        // Cells whose numerical integral is zero but that hold samples of positive pdf (a pdf
        // support boundary that the midpoint rule missed) are pooled like any small cell.
        if expected[c] < 5.0 || pool_e > 0.0 && pool_e < 5.0 {
            pool_e += expected[c];
            pool_o += observed[c];
            if pool_e >= 5.0 {
                stat += (pool_o - pool_e).powi(2) / pool_e;
                dof += 1;
                pool_e = 0.0;
                pool_o = 0.0;
            }
            continue;
        }
        stat += (observed[c] - expected[c]).powi(2) / expected[c];
        dof += 1;
    }
    if pool_e > 0.0 {
        stat += (pool_o - pool_e).powi(2) / pool_e;
        dof += 1;
    }
    let dof = dof.saturating_sub(1).max(1);
    Chi2Result {
        statistic: stat,
        dof,
        p_value: if stat.is_finite() { gamma_q(dof as f64 / 2.0, stat / 2.0) } else { 0.0 },
        pdf_integral: integral,
        success: ok as f64 / n as f64,
    }
}

/// Upper regularised incomplete gamma Q(a, x) (Numerical Recipes: series / continued fraction).
pub fn gamma_q(a: f64, x: f64) -> f64 {
    if x <= 0.0 {
        return 1.0;
    }
    let gln = ln_gamma(a);
    if x < a + 1.0 {
        let mut sum = 1.0 / a;
        let mut del = sum;
        let mut ap = a;
        for _ in 0..10_000 {
            ap += 1.0;
            del *= x / ap;
            sum += del;
            if del.abs() < sum.abs() * 1e-15 {
                break;
            }
        }
        1.0 - sum * (-x + a * x.ln() - gln).exp()
    } else {
        let tiny = 1e-300;
        let mut b = x + 1.0 - a;
        let mut c = 1.0 / tiny;
        let mut d = 1.0 / b;
        let mut h = d;
        for i in 1..10_000 {
            let an = -(i as f64) * (i as f64 - a);
            b += 2.0;
            d = an * d + b;
            if d.abs() < tiny {
                d = tiny;
            }
            c = b + an / c;
            if c.abs() < tiny {
                c = tiny;
            }
            d = 1.0 / d;
            let del = d * c;
            h *= del;
            if (del - 1.0).abs() < 1e-15 {
                break;
            }
        }
        (-x + a * x.ln() - gln).exp() * h
    }
}

fn ln_gamma(x: f64) -> f64 {
    // Lanczos approximation (g = 7, n = 9).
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
        return (PI / (PI * x).sin()).ln() - ln_gamma(1.0 - x);
    }
    let x = x - 1.0;
    let mut a = C[0];
    let t = x + 7.5;
    for (i, &c) in C.iter().enumerate().skip(1) {
        a += c / (x + i as f64);
    }
    0.5 * (2.0 * PI).ln() + (x + 0.5) * t.ln() - t + a.ln()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn gamma_q_known_values() {
        // Q(1, x) = e^-x; Q(k/2, x/2) for chi2 with k=2 dof at x=2 is e^-1.
        assert!((gamma_q(1.0, 2.0) - (-2.0f64).exp()).abs() < 1e-10);
        assert!((gamma_q(0.5, 0.5) - 0.317_310_507_862_914).abs() < 1e-9);
        assert!((gamma_q(5.0, 3.0) - 0.815_263_244_523_772).abs() < 1e-9);
    }

    #[test]
    fn detects_a_wrong_pdf() {
        // Uniform sphere samples tested against a cosine-lobe pdf must fail.
        let mut s = crate::sampler::Sampler::new(1, 0, 0);
        let r = chi2_sphere(
            100_000,
            10,
            20,
            8,
            |_| Some(crate::math::square_to_uniform_sphere(s.next_2d())),
            |d| if d.z > 0.0 { d.z as f64 / PI } else { 0.0 },
        );
        assert!(r.p_value < 1e-6);
    }
}
