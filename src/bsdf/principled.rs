//! Mitsuba 3's `principled` BSDF (Burley's "Disney" BSDF, 2012/2015, as Mitsuba 3.9 writes
//! it): a diffuse lobe with retro-reflection and, with `flatness`, Hanrahan–Krueger's fake
//! subsurface; sheen; a GGX specular reflection lobe whose Fresnel mixes the dielectric one
//! with Schlick terms tinted by the base colour (`metallic`, `spec_tint`); GGX specular
//! transmission (`spec_trans`); and a GTR1 clearcoat. The formulas, down to Mitsuba's own
//! choices (sheen without 1/π and off where the diffuse weight is 0, a clearcoat without
//! 1/(4 cos cos) and with its Smith term at α = 0.25, α = max(0.001, roughness²), the back
//! side black without transmission), are Mitsuba 3.9's, checked point by point against it
//! (`tests.rs`) and on a scene (`tests/mitsuba_plugins.rs`).
//!
//! Mitsuba names the viewer's direction wi; here it is `wo` (pbrt's convention, as in every
//! model of this module), and the internal functions keep Mitsuba's names: `v` toward the
//! viewer, `l` the other direction.
//!
//! Sampling differs from Mitsuba's in one respect, on purpose. Mitsuba draws a specular
//! microfacet normal first and chooses the lobe with the Fresnel term at that normal, then
//! reuses the same two numbers for the diffuse or clearcoat direction: with `spec_trans` and
//! a diffuse or clearcoat lobe, the density it samples is not the pdf it reports, a small
//! bias. Here the lobe is chosen in two stages: diffuse, clearcoat or specular with
//! Fresnel-free weights (brdf·rate, ¼·clearcoat·rate, rate), then, for specular, reflection or
//! transmission by the Fresnel term at the sampled normal. Its density is exactly Mitsuba's
//! `pdf()` (whose normalisation is Fresnel-free for the same reason), so eval and pdf are
//! Mitsuba's and the estimator is unbiased.

use super::microfacet::{Distribution, Microfacet};
use super::roughdielectric::{refract, sign};
use super::{BsdfFlags, BsdfSample};
use crate::math::{fresnel_dielectric, square_to_cosine_hemisphere, Color, Vec2, Vec3, INV_PI};
use std::f32::consts::PI;

/// Which features a scene gave (as a texture or a non-zero value): Mitsuba skips the others,
/// and a few formulas depend on the flag itself (the anisotropic mapping, whether the
/// transmission lobe exists).
pub mod has {
    pub const ANISOTROPIC: u16 = 1;
    pub const SPEC_TRANS: u16 = 2;
    pub const SHEEN: u16 = 4;
    pub const SHEEN_TINT: u16 = 8;
    pub const FLATNESS: u16 = 16;
    pub const SPEC_TINT: u16 = 32;
    pub const METALLIC: u16 = 64;
    pub const CLEARCOAT: u16 = 128;
}

#[derive(Clone, Copy, Debug)]
pub struct Principled {
    pub base_color: Color,
    pub roughness: f32,
    pub anisotropic: f32,
    pub metallic: f32,
    pub spec_trans: f32,
    pub spec_tint: f32,
    pub sheen: f32,
    pub sheen_tint: f32,
    pub flatness: f32,
    pub clearcoat: f32,
    pub clearcoat_gloss: f32,
    /// Interior over exterior index (from `eta`, or from `specular`).
    pub eta: f32,
    /// Sampling weights of the specular, clearcoat and diffuse lobes.
    pub rate_spec: f32,
    pub rate_clearcoat: f32,
    pub rate_diffuse: f32,
    /// [`has`] flags.
    pub has: u16,
}

/// Schlick's weight (1 − c)⁵, c clamped to [0, 1].
#[inline]
fn sw(c: f32) -> f32 {
    let t = (1.0 - c).clamp(0.0, 1.0);
    let t2 = t * t;
    t2 * t2 * t
}

#[inline]
fn luminance(c: Color) -> f32 {
    0.212671 * c.x + 0.715160 * c.y + 0.072169 * c.z
}

/// ((η − 1)/(η + 1))².
#[inline]
fn r0_of_eta(e: f32) -> f32 {
    let r = (e - 1.0) / (e + 1.0);
    r * r
}

/// Schlick's approximation with reflectance `r0` at cosine `c` (signed: below 0 the ray is
/// inside); toward the less dense side it uses the transmitted angle, as Mitsuba does.
#[inline]
fn schlick(r0: Color, c: f32, eta: f32) -> Color {
    let eta_it = if c >= 0.0 { eta } else { 1.0 / eta };
    let eta_ti = 1.0 / eta_it;
    let ct = (1.0 - (1.0 - c * c) * eta_ti * eta_ti).max(0.0).sqrt();
    let w = if eta_it > 1.0 { sw(c.abs()) } else { sw(ct) };
    r0 + (Color::ONE - r0) * w
}

#[inline]
fn reflect(v: Vec3, m: Vec3) -> Vec3 {
    m * (2.0 * v.dot(m)) - v
}

/// Whether microfacet m can take v to l (by reflection or by transmission) as seen from
/// v's side of the macro surface.
#[inline]
fn compatible(m: Vec3, v: Vec3, l: Vec3, cos_v: f32, reflection: bool) -> bool {
    let m = m * sign(cos_v);
    if reflection {
        v.dot(m) > 0.0 && l.dot(m) > 0.0
    } else {
        v.dot(m) > 0.0 && l.dot(m) < 0.0
    }
}

/// Smith's G1 of the GGX distribution with α = `a` (the clearcoat's fixed masking).
#[inline]
fn smith_ggx1(v: Vec3, m: Vec3, a: f32) -> f32 {
    if v.dot(m) * v.z <= 0.0 {
        return 0.0;
    }
    let c = v.z.abs();
    if c >= 1.0 {
        return 1.0;
    }
    let tan2 = (1.0 - c * c) / (c * c);
    2.0 / (1.0 + (1.0 + a * a * tan2).sqrt())
}

/// Burley's GTR1 distribution with roughness `a` (the clearcoat's).
#[inline]
fn gtr1_d(m: Vec3, a: f32) -> f32 {
    let a2 = a * a;
    let d = (a2 - 1.0) / (PI * a2.ln() * (1.0 + (a2 - 1.0) * m.z * m.z));
    if d * m.z > 1e-20 {
        d
    } else {
        0.0
    }
}

#[inline]
fn gtr1_sample(u: Vec2, a: f32) -> Vec3 {
    let a2 = a * a;
    let phi = 2.0 * PI * u.x;
    let cos2 = (1.0 - a2.powf(1.0 - u.y)) / (1.0 - a2);
    let sin_t = (1.0 - cos2).max(0.0).sqrt();
    let cos_t = cos2.max(0.0).sqrt();
    Vec3::new(phi.cos() * sin_t, phi.sin() * sin_t, cos_t)
}

impl Principled {
    #[inline]
    fn on(&self, flag: u16) -> bool {
        self.has & flag != 0
    }

    /// Weights of the diffuse-type lobes and of the transmissive dielectric part.
    #[inline]
    fn weights(&self) -> (f32, f32) {
        let m = self.metallic;
        ((1.0 - m) * (1.0 - self.spec_trans), (1.0 - m) * self.spec_trans)
    }

    /// The GGX distribution of the specular lobes.
    #[inline]
    pub fn distr(&self) -> Microfacet {
        let r2 = self.roughness * self.roughness;
        let (au, av) = if self.on(has::ANISOTROPIC) {
            let aspect = (1.0 - 0.9 * self.anisotropic).sqrt();
            ((r2 / aspect).max(0.001), (r2 * aspect).max(0.001))
        } else {
            (r2.max(0.001), r2.max(0.001))
        };
        Microfacet::new(Distribution::Ggx, au, av, true)
    }

    #[inline]
    fn clearcoat_alpha(&self) -> f32 {
        0.1 - 0.099 * self.clearcoat_gloss
    }

    /// The base colour over its luminance (white when black).
    #[inline]
    fn tint(&self) -> Color {
        let l = luminance(self.base_color);
        if l > 0.0 {
            self.base_color / l
        } else {
            Color::ONE
        }
    }

    /// The main specular lobe's Fresnel term at v·m = `c`, given the dielectric one `fd`.
    #[inline]
    fn fresnel(&self, fd: f32, c: f32, front: bool) -> Color {
        let m = self.metallic;
        if !front {
            return Color::splat(self.weights().1 * fd);
        }
        let mut f = Color::splat((1.0 - m) * (1.0 - self.spec_tint) * fd);
        if self.on(has::METALLIC) {
            f += schlick(self.base_color, c, self.eta) * m;
        }
        if self.on(has::SPEC_TINT) {
            let eta_it = if c >= 0.0 { self.eta } else { 1.0 / self.eta };
            f += schlick(self.tint() * r0_of_eta(eta_it), c, self.eta) * ((1.0 - m) * self.spec_tint);
        }
        f
    }

    /// The half vector of (v, l) turned to +z, or None when there is none.
    #[inline]
    fn half(&self, v: Vec3, l: Vec3, reflect: bool, eta_path: f32) -> Option<Vec3> {
        let h = (v + l * if reflect { 1.0 } else { eta_path }).try_normalize()?;
        Some(h * sign(h.z))
    }

    /// f(v, l)·|cos θl|, v toward the viewer (Mitsuba's `eval(wi = v, wo = l)`).
    fn eval_vl(&self, v: Vec3, l: Vec3) -> Color {
        let (ci, co) = (v.z, l.z);
        let reflect = ci * co > 0.0;
        let refract = ci * co < 0.0;
        if !(reflect || refract) {
            return Color::ZERO;
        }
        let (brdf, bsdf) = self.weights();
        let front = ci > 0.0;
        let eta_path = if front { self.eta } else { 1.0 / self.eta };
        let Some(h) = self.half(v, l, reflect, eta_path) else { return Color::ZERO };
        let (fd, ..) = fresnel_dielectric(v.dot(h), self.eta);
        let mut value = Color::ZERO;
        let distr = self.distr();
        if reflect && compatible(h, v, l, ci, true) {
            if fd > 0.0 {
                let dg = distr.d(h) * distr.g(v, l, h);
                value += self.fresnel(fd, v.dot(h), front) * (dg / (4.0 * ci.abs()));
            }
            if front && self.on(has::CLEARCOAT) && self.clearcoat > 0.0 {
                let fcc = schlick(Color::splat(0.04), v.dot(h), self.eta).x;
                let g = smith_ggx1(v, h, 0.25) * smith_ggx1(l, h, 0.25);
                value += Color::splat(0.25 * self.clearcoat * fcc * gtr1_d(h, self.clearcoat_alpha()) * g * co.abs());
            }
        }
        if refract && self.on(has::SPEC_TRANS) && bsdf > 0.0 && fd < 1.0 && compatible(h, v, l, ci, false) {
            // Radiance transport: Mitsuba's η²·(1/η²) factors cancel.
            let (vh, lh) = (v.dot(h), l.dot(h));
            let denom = vh + eta_path * lh;
            let t = ((1.0 - fd) * distr.d(h) * distr.g(v, l, h) * vh * lh / (ci * denom * denom)).abs();
            let sqrt_base = Color::new(self.base_color.x.sqrt(), self.base_color.y.sqrt(), self.base_color.z.sqrt());
            value += sqrt_base * (bsdf * t);
        }
        if reflect && front && brdf > 0.0 {
            let (fo, fi) = (sw(co.abs()), sw(ci.abs()));
            let f_diff = (1.0 - 0.5 * fi) * (1.0 - 0.5 * fo);
            let cos_d = h.dot(l);
            let rr = 2.0 * self.roughness * cos_d * cos_d;
            let f_retro = rr * (fo + fi + fo * fi * (rr - 1.0));
            let f = if self.on(has::FLATNESS) {
                let fss90 = 0.5 * rr;
                let fss = (1.0 + (fss90 - 1.0) * fo) * (1.0 + (fss90 - 1.0) * fi);
                let f_ss = 1.25 * (fss * (1.0 / (co.abs() + ci.abs()) - 0.5) + 0.5);
                let base = f_diff + f_retro;
                base + (f_ss - base) * self.flatness
            } else {
                f_diff + f_retro
            };
            value += self.base_color * (brdf * co.abs() * INV_PI * f);
            if self.on(has::SHEEN) && self.sheen > 0.0 && self.metallic < 1.0 {
                let tint = if self.on(has::SHEEN_TINT) {
                    Color::ONE + (self.tint() - Color::ONE) * self.sheen_tint
                } else {
                    Color::ONE
                };
                value += tint * (self.sheen * (1.0 - self.metallic) * sw(cos_d.abs()) * co.abs());
            }
        }
        value
    }

    /// The unnormalised lobe probabilities (specular reflection, specular transmission,
    /// clearcoat, diffuse) at Fresnel `fd`; their sum does not depend on `fd`.
    #[inline]
    fn lobe_probs(&self, fd: f32, front: bool) -> [f32; 4] {
        let (brdf, bsdf) = self.weights();
        let st = self.on(has::SPEC_TRANS);
        if front {
            let bsdf = if st { bsdf } else { 0.0 };
            [
                self.rate_spec * (1.0 - bsdf * (1.0 - fd)),
                if st { self.rate_spec * bsdf * (1.0 - fd) } else { 0.0 },
                if self.on(has::CLEARCOAT) { 0.25 * self.clearcoat * self.rate_clearcoat } else { 0.0 },
                brdf * self.rate_diffuse,
            ]
        } else {
            [fd, if st { 1.0 - fd } else { 0.0 }, 0.0, 0.0]
        }
    }

    /// The density of [`Principled::sample`] (Mitsuba's `pdf(wi = v, wo = l)`).
    fn pdf_vl(&self, v: Vec3, l: Vec3) -> f32 {
        let (ci, co) = (v.z, l.z);
        let reflect = ci * co > 0.0;
        let refract = ci * co < 0.0;
        if !(reflect || refract) {
            return 0.0;
        }
        let front = ci > 0.0;
        let eta_path = if front { self.eta } else { 1.0 / self.eta };
        let Some(h) = self.half(v, l, reflect, eta_path) else { return 0.0 };
        let (fd, ..) = fresnel_dielectric(v.dot(h), self.eta);
        let p = self.lobe_probs(fd, front);
        let total: f32 = p.iter().sum();
        if total <= 0.0 || total.is_nan() {
            return 0.0;
        }
        let jacobian = if reflect || !self.on(has::SPEC_TRANS) {
            (1.0 / (4.0 * l.dot(h))).abs()
        } else {
            let denom = v.dot(h) + eta_path * l.dot(h);
            (eta_path * eta_path * l.dot(h) / (denom * denom)).abs()
        };
        let v_up = v * sign(ci);
        let distr = self.distr();
        let mut pdf = 0.0;
        if reflect {
            if compatible(h, v, l, ci, true) {
                pdf += p[0] * distr.pdf(v_up, h) * jacobian;
                if self.on(has::CLEARCOAT) {
                    pdf += p[2] * gtr1_d(h, self.clearcoat_alpha()) * h.z * jacobian;
                }
            }
            pdf += p[3] * co.max(0.0) * INV_PI;
        } else if self.on(has::SPEC_TRANS) && compatible(h, v, l, ci, false) {
            pdf += p[1] * distr.pdf(v_up, h) * jacobian;
        }
        pdf / total
    }

    /// Samples l from v: `u1` picks the lobe (then, rescaled, reflection or transmission),
    /// `u2` the direction (see the module's note on how this differs from Mitsuba).
    fn sample_vl(&self, v: Vec3, u1: f32, u2: Vec2) -> Option<BsdfSample> {
        let ci = v.z;
        if ci == 0.0 {
            return None;
        }
        let front = ci > 0.0;
        let (brdf, bsdf) = self.weights();
        let bsdf = if self.on(has::SPEC_TRANS) { bsdf } else { 0.0 };
        if !front && bsdf <= 0.0 {
            return None;
        }
        // Stage 1, Fresnel-free: diffuse, clearcoat, specular.
        let (q_d, q_cc, q_spec) = if front {
            let cc = if self.on(has::CLEARCOAT) { 0.25 * self.clearcoat * self.rate_clearcoat } else { 0.0 };
            (brdf * self.rate_diffuse, cc, self.rate_spec)
        } else {
            (0.0, 0.0, 1.0)
        };
        let total = q_d + q_cc + q_spec;
        if total <= 0.0 || total.is_nan() {
            return None;
        }
        let x = u1 * total;
        let (l, flags, eta) = if x < q_d {
            (square_to_cosine_hemisphere(u2), BsdfFlags::DIFFUSE_REFLECTION, 1.0)
        } else if x < q_d + q_cc {
            let m = gtr1_sample(u2, self.clearcoat_alpha());
            let l = reflect(v, m);
            if !compatible(m, v, l, ci, true) {
                return None;
            }
            (l, BsdfFlags::GLOSSY_REFLECTION, 1.0)
        } else {
            // Stage 2: reflection or transmission by the Fresnel term at the sampled normal.
            let u = ((x - q_d - q_cc) / q_spec).clamp(0.0, 1.0);
            let (m, _) = self.distr().sample(v * sign(ci), u2);
            let (fd, cos_t, eta_it, eta_ti) = fresnel_dielectric(v.dot(m), self.eta);
            let p_t = if front { bsdf * (1.0 - fd) } else { 1.0 - fd };
            if u < p_t {
                let l = refract(v, m, cos_t, eta_ti);
                if !compatible(m, v, l, ci, false) {
                    return None;
                }
                (l, BsdfFlags::GLOSSY_TRANSMISSION, eta_it)
            } else {
                let l = reflect(v, m);
                if !compatible(m, v, l, ci, true) {
                    return None;
                }
                (l, BsdfFlags::GLOSSY_REFLECTION, 1.0)
            }
        };
        let same_side = ci * l.z > 0.0;
        if same_side == flags.intersects(BsdfFlags::TRANSMISSION) || !l.is_finite() {
            return None;
        }
        let pdf = self.pdf_vl(v, l);
        if pdf <= 0.0 || pdf.is_nan() {
            return None;
        }
        let weight = self.eval_vl(v, l) / pdf;
        if !weight.is_finite() {
            return None;
        }
        Some(BsdfSample { wi: l, weight, pdf, eta, flags })
    }

    pub fn flags(&self) -> BsdfFlags {
        let f = BsdfFlags::DIFFUSE_REFLECTION | BsdfFlags::GLOSSY_REFLECTION;
        if self.on(has::SPEC_TRANS) {
            f | BsdfFlags::GLOSSY_TRANSMISSION
        } else {
            f
        }
    }

    /// f(wo, wi)·|cos θi| (wo toward the viewer).
    #[inline]
    pub fn eval(&self, wo: Vec3, wi: Vec3) -> Color {
        self.eval_vl(wo, wi)
    }

    #[inline]
    pub fn pdf(&self, wo: Vec3, wi: Vec3) -> f32 {
        self.pdf_vl(wo, wi)
    }

    #[inline]
    pub fn sample(&self, wo: Vec3, u1: f32, u2: Vec2) -> Option<BsdfSample> {
        self.sample_vl(wo, u1, u2)
    }

    /// The directional albedo ∫ f |cos| dωi (energy leaving: a transmitted sample's radiance
    /// factor 1/η² undone), estimated with 16 fixed stratified samples of the BSDF itself:
    /// a smooth function of wo, which is what `rr:albedo` needs (any survival probability in
    /// (0, 1] is unbiased); the `albedo` output variable shows it too.
    pub fn albedo(&self, wo: Vec3) -> Color {
        const N: u32 = 16;
        let mut sum = Color::ZERO;
        for k in 0..N {
            // A (0, 2)-net for the direction, and a third, shuffled stratification for the lobe.
            let u2 = Vec2::new((k as f32 + 0.5) / N as f32, ((k.reverse_bits() >> 28) as f32 + 0.5) / N as f32);
            let u1 = (((k * 7 + 3) % N) as f32 + 0.5) / N as f32;
            if let Some(s) = self.sample_vl(wo, u1, u2) {
                sum += s.weight * (s.eta * s.eta);
            }
        }
        sum / N as f32
    }
}
