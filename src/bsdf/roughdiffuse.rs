//! Rough diffuse reflection (Mitsuba 0.6's `roughdiffuse`, which Mitsuba 3 does not have): the
//! Oren–Nayar model with its interreflection term, or with `use_fast_approx` the qualitative
//! two-term model, as Mitsuba 0.6 evaluates them. `alpha` is a Beckmann-style RMS slope,
//! converted to Oren–Nayar's σ = α/√2 (Mitsuba's fit). With θ the polar angles, a = max θ,
//! b = min θ and Δφ the azimuth difference:
//!
//! ```text
//! f·cos θi = cos θi / π · [ ρ (C1 + cos Δφ · C2 · tan b + (1 − |cos Δφ|) C3 tan((a + b)/2))
//!                         + ρ² C4 (1 − cos Δφ (2b/π)²) ]
//! C1 = 1 − σ²/(2(σ² + 0.33)),  C2 = 0.45 σ²/(σ² + 0.09) · (sin a, or sin a − (2b/π)³ if cos Δφ ≤ 0),
//! C3 = σ²/(8(σ² + 0.09)) (4ab/π²)²,  C4 = 0.17 σ²/(σ² + 0.13)
//! ```
//!
//! Sampling is cosine-weighted (weight = f·cos/pdf). One-sided. The directional albedo (for
//! `rr:albedo`) is ρ·A1 + ρ²·A2, with A1 and A2 tabulated over cos θo and α by quadrature.

use super::{BsdfFlags, BsdfSample};
use crate::math::{square_to_cosine_hemisphere, Color, Vec2, Vec3, INV_PI};
use std::sync::OnceLock;

#[derive(Clone, Copy, Debug)]
pub struct RoughDiffuse {
    pub reflectance: Color,
    pub alpha: f32,
    pub fast_approx: bool,
}

impl RoughDiffuse {
    /// The single- and double-scattering factors (of ρ and ρ²) of f·cos θi.
    fn terms(&self, wo: Vec3, wi: Vec3) -> (f32, f32) {
        let sigma = self.alpha * std::f32::consts::FRAC_1_SQRT_2;
        let s2 = sigma * sigma;
        let (ci, co) = (wi.z, wo.z);
        let sin_i = (1.0 - ci * ci).max(0.0).sqrt();
        let sin_o = (1.0 - co * co).max(0.0).sqrt();
        let cos_dphi = if sin_i > 1e-4 && sin_o > 1e-4 { (wi.x * wo.x + wi.y * wo.y) / (sin_i * sin_o) } else { 0.0 };
        let cos_dphi = cos_dphi.clamp(-1.0, 1.0);
        // a = max θ (the direction nearer the horizon), b = min θ.
        let (sin_a, sin_b, tan_b) = if ci > co { (sin_o, sin_i, sin_i / ci) } else { (sin_i, sin_o, sin_o / co) };
        if self.fast_approx {
            let a = 1.0 - 0.5 * s2 / (s2 + 0.33);
            let b = 0.45 * s2 / (s2 + 0.09);
            return (INV_PI * ci * (a + b * cos_dphi.max(0.0) * sin_a * tan_b), 0.0);
        }
        let theta_i = ci.clamp(-1.0, 1.0).acos();
        let theta_o = co.clamp(-1.0, 1.0).acos();
        let (a, b) = (theta_i.max(theta_o), theta_i.min(theta_o));
        let tmp = s2 / (s2 + 0.09);
        let tmp2 = 4.0 * INV_PI * INV_PI * a * b;
        let tmp3 = 2.0 * b * INV_PI;
        let c1 = 1.0 - 0.5 * s2 / (s2 + 0.33);
        let c2 = 0.45 * tmp * if cos_dphi > 0.0 { sin_a } else { sin_a - tmp3 * tmp3 * tmp3 };
        let c3 = 0.125 * tmp * tmp2 * tmp2;
        let c4 = 0.17 * s2 / (s2 + 0.13);
        // tan((a + b)/2) by the half-angle formula.
        let cos_a = (1.0 - sin_a * sin_a).max(0.0).sqrt();
        let cos_b = (1.0 - sin_b * sin_b).max(0.0).sqrt();
        let tan_half = (sin_a + sin_b) / (cos_a + cos_b);
        let single = c1 + cos_dphi * c2 * tan_b + (1.0 - cos_dphi.abs()) * c3 * tan_half;
        let double = c4 * (1.0 - cos_dphi * tmp3 * tmp3);
        (INV_PI * ci * single, INV_PI * ci * double)
    }

    pub fn eval(&self, wo: Vec3, wi: Vec3) -> Color {
        if wo.z <= 0.0 || wi.z <= 0.0 {
            return Color::ZERO;
        }
        let (s, d) = self.terms(wo, wi);
        let rho = self.reflectance;
        (rho * s + rho * rho * d).max(Color::ZERO)
    }

    pub fn pdf(&self, wo: Vec3, wi: Vec3) -> f32 {
        if wo.z <= 0.0 || wi.z <= 0.0 {
            return 0.0;
        }
        wi.z * INV_PI
    }

    pub fn sample(&self, wo: Vec3, u: Vec2) -> Option<BsdfSample> {
        if wo.z <= 0.0 {
            return None;
        }
        let wi = square_to_cosine_hemisphere(u);
        let pdf = wi.z * INV_PI;
        if pdf <= 0.0 {
            return None;
        }
        let weight = self.eval(wo, wi) / pdf;
        Some(BsdfSample { wi, weight, pdf, eta: 1.0, flags: BsdfFlags::DIFFUSE_REFLECTION })
    }

    /// ∫ f cos θi dωi = ρ·A1(cos θo, α) + ρ²·A2(cos θo, α).
    pub fn albedo(&self, wo: Vec3) -> Color {
        if wo.z <= 0.0 {
            return Color::ZERO;
        }
        let (a1, a2) = albedo_terms(wo.z, self.alpha, self.fast_approx);
        let rho = self.reflectance;
        rho * a1 + rho * rho * a2
    }
}

const MU_N: usize = 33;
const ALPHA_N: usize = 41;
/// The table covers α in [0, ALPHA_MAX]; rougher surfaces are integrated directly.
const ALPHA_MAX: f32 = 2.0;
/// Quadrature resolution per dimension.
const QUAD: usize = 64;

/// (A1, A2) by quadrature: a midpoint rule in (θi, φi) over the half hemisphere φ ∈ [0, π]
/// (the model is symmetric about the plane of wo), doubled. (A midpoint rule over the
/// cosine-warped square converges badly here: the model has creases where cos Δφ changes sign
/// and where θi = θo.)
fn integrate(mu: f32, alpha: f32, fast_approx: bool) -> (f32, f32) {
    let b = RoughDiffuse { reflectance: Color::ONE, alpha, fast_approx };
    let wo = Vec3::new((1.0 - mu * mu).max(0.0).sqrt(), 0.0, mu);
    let (mut s1, mut s2) = (0.0f64, 0.0f64);
    let (dt, dp) = (std::f64::consts::FRAC_PI_2 / QUAD as f64, std::f64::consts::PI / QUAD as f64);
    for i in 0..QUAD {
        let th = (i as f64 + 0.5) * dt;
        let dw = 2.0 * th.sin() * dt * dp;
        for j in 0..QUAD {
            let ph = (j as f64 + 0.5) * dp;
            let wi = Vec3::new((th.sin() * ph.cos()) as f32, (th.sin() * ph.sin()) as f32, th.cos() as f32);
            let (t1, t2) = b.terms(wo, wi);
            s1 += t1 as f64 * dw;
            s2 += t2 as f64 * dw;
        }
    }
    (s1 as f32, s2 as f32)
}

fn albedo_terms(mu: f32, alpha: f32, fast_approx: bool) -> (f32, f32) {
    if alpha > ALPHA_MAX {
        return integrate(mu, alpha, fast_approx);
    }
    static TABLES: [OnceLock<Vec<(f32, f32)>>; 2] = [OnceLock::new(), OnceLock::new()];
    let table = TABLES[fast_approx as usize].get_or_init(|| {
        let mut t = Vec::with_capacity(MU_N * ALPHA_N);
        for ia in 0..ALPHA_N {
            let alpha = ALPHA_MAX * ia as f32 / (ALPHA_N - 1) as f32;
            for im in 0..MU_N {
                // cos θo from 0.01 (grazing) to 1.
                let mu = 0.01 + 0.99 * im as f32 / (MU_N - 1) as f32;
                t.push(integrate(mu, alpha, fast_approx));
            }
        }
        t
    });
    let x = ((mu - 0.01) / 0.99).clamp(0.0, 1.0) * (MU_N - 1) as f32;
    let y = (alpha / ALPHA_MAX).clamp(0.0, 1.0) * (ALPHA_N - 1) as f32;
    let (i, j) = ((x as usize).min(MU_N - 2), (y as usize).min(ALPHA_N - 2));
    let (fx, fy) = (x - i as f32, y - j as f32);
    let at = |j: usize, i: usize| table[j * MU_N + i];
    let lerp = |a: (f32, f32), b: (f32, f32), t: f32| (a.0 + (b.0 - a.0) * t, a.1 + (b.1 - a.1) * t);
    let lo = lerp(at(j, i), at(j, i + 1), fx);
    let hi = lerp(at(j + 1, i), at(j + 1, i + 1), fx);
    lerp(lo, hi, fy)
}
