//! Surface scattering models. All directions are in the local shading frame (z = shading
//! normal); `wo` points toward the viewer, `wi` toward the light, as in pbrt.
//!
//! `eval` returns f(wo, wi)·|cos θi| and `pdf` the solid-angle density of `sample`;
//! `sample` returns the weight f·|cos θi| / pdf. Delta lobes have eval = pdf = 0 and are only
//! reached by sampling. One-sided models are black when wo is below the surface, as in Mitsuba.

// A new variant must be handled everywhere: no catch-all arms over enums here.
#![deny(clippy::wildcard_enum_match_arm)]

mod conductor;
pub mod conductors;
mod dielectric;
mod diffuse;
mod flags;
pub mod microfacet;
mod plastic;
mod roughconductor;
mod roughplastic;

pub use conductor::Conductor;
pub use dielectric::{Dielectric, ThinDielectric};
pub use diffuse::Diffuse;
pub use flags::BsdfFlags;
pub use plastic::Plastic;
pub use roughconductor::RoughConductor;
pub use roughplastic::RoughPlastic;

use crate::math::{Color, Vec2, Vec3};

#[derive(Clone, Copy, Debug)]
pub struct BsdfSample {
    pub wi: Vec3,
    /// f · |cos θi| / pdf (for a chosen delta lobe: its weight divided by its probability).
    pub weight: Color,
    /// Solid-angle pdf; for delta lobes, the discrete probability of the chosen lobe.
    pub pdf: f32,
    /// Relative index of refraction crossed (n_t / n_i); 1 for reflection.
    pub eta: f32,
    /// The lobe that was sampled.
    pub flags: BsdfFlags,
}

impl BsdfSample {
    #[inline]
    pub fn is_delta(&self) -> bool {
        self.flags.intersects(BsdfFlags::DELTA)
    }
}

/// One deterministic lobe of a smooth (delta) BSDF: used to choose or to split.
#[derive(Clone, Copy, Debug)]
pub struct DeltaLobe {
    pub wi: Vec3,
    /// f · |cos θi| integrated over the delta: the lobe's full contribution weight.
    pub weight: Color,
    /// The probability with which `sample` picks this lobe.
    pub prob: f32,
    pub eta: f32,
    pub flags: BsdfFlags,
}

/// A BSDF that is not itself a `twosided` wrapper.
#[derive(Clone, Copy, Debug)]
pub enum Bxdf {
    Diffuse(Diffuse),
    Conductor(Conductor),
    RoughConductor(RoughConductor),
    Plastic(Plastic),
    RoughPlastic(RoughPlastic),
    Dielectric(Dielectric),
    ThinDielectric(ThinDielectric),
}

#[derive(Clone, Copy, Debug)]
pub enum Bsdf {
    /// One-sided (or, for dielectrics, naturally two-sided).
    Single(Bxdf),
    /// Mitsuba's `twosided`: the back face shows `back` (usually the same model) mirrored.
    TwoSided { front: Bxdf, back: Bxdf },
}

impl Bxdf {
    fn flags(&self) -> BsdfFlags {
        match self {
            Bxdf::Diffuse(_) => BsdfFlags::DIFFUSE_REFLECTION,
            Bxdf::Conductor(_) => BsdfFlags::DELTA_REFLECTION,
            Bxdf::RoughConductor(_) => BsdfFlags::GLOSSY_REFLECTION,
            Bxdf::Plastic(_) => BsdfFlags::DELTA_REFLECTION | BsdfFlags::DIFFUSE_REFLECTION,
            Bxdf::RoughPlastic(_) => BsdfFlags::GLOSSY_REFLECTION | BsdfFlags::DIFFUSE_REFLECTION,
            Bxdf::Dielectric(_) | Bxdf::ThinDielectric(_) => BsdfFlags::DELTA,
        }
    }
    fn eval(&self, wo: Vec3, wi: Vec3) -> Color {
        match self {
            Bxdf::Diffuse(b) => b.eval(wo, wi),
            Bxdf::RoughConductor(b) => b.eval(wo, wi),
            Bxdf::Plastic(b) => b.eval(wo, wi),
            Bxdf::RoughPlastic(b) => b.eval(wo, wi),
            Bxdf::Conductor(_) | Bxdf::Dielectric(_) | Bxdf::ThinDielectric(_) => Color::ZERO,
        }
    }
    fn pdf(&self, wo: Vec3, wi: Vec3) -> f32 {
        match self {
            Bxdf::Diffuse(b) => b.pdf(wo, wi),
            Bxdf::RoughConductor(b) => b.pdf(wo, wi),
            Bxdf::Plastic(b) => b.pdf(wo, wi),
            Bxdf::RoughPlastic(b) => b.pdf(wo, wi),
            Bxdf::Conductor(_) | Bxdf::Dielectric(_) | Bxdf::ThinDielectric(_) => 0.0,
        }
    }
    fn sample(&self, wo: Vec3, u1: f32, u2: Vec2) -> Option<BsdfSample> {
        match self {
            Bxdf::Diffuse(b) => b.sample(wo, u2),
            Bxdf::RoughConductor(b) => b.sample(wo, u2),
            Bxdf::Plastic(b) => b.sample(wo, u1, u2),
            Bxdf::RoughPlastic(b) => b.sample(wo, u1, u2),
            Bxdf::Conductor(_) | Bxdf::Dielectric(_) | Bxdf::ThinDielectric(_) => {
                let lobes = self.delta_lobes(wo);
                let [a, b] = lobes;
                let l = if u1 < a.prob { a } else { b };
                if l.prob <= 0.0 {
                    return None;
                }
                let weight = l.weight / l.prob;
                if weight == Color::ZERO {
                    return None;
                }
                Some(BsdfSample { wi: l.wi, weight, pdf: l.prob, eta: l.eta, flags: l.flags })
            }
        }
    }
    fn delta_lobes(&self, wo: Vec3) -> [DeltaLobe; 2] {
        match self {
            // Mixed lobes are never split by lobe: their delta part is sampled.
            Bxdf::Diffuse(_) | Bxdf::RoughConductor(_) | Bxdf::Plastic(_) | Bxdf::RoughPlastic(_) => {
                [DeltaLobe::NONE; 2]
            }
            Bxdf::Conductor(b) => [b.lobe(wo), DeltaLobe::NONE],
            Bxdf::Dielectric(b) => b.lobes(wo),
            Bxdf::ThinDielectric(b) => b.lobes(wo),
        }
    }
    fn albedo(&self, wo: Vec3) -> Color {
        match self {
            Bxdf::Diffuse(b) => {
                if wo.z > 0.0 {
                    b.reflectance
                } else {
                    Color::ZERO
                }
            }
            Bxdf::RoughConductor(b) => b.albedo(wo),
            Bxdf::Plastic(b) => b.albedo(wo),
            Bxdf::RoughPlastic(b) => b.albedo(wo),
            Bxdf::Conductor(_) | Bxdf::Dielectric(_) | Bxdf::ThinDielectric(_) => {
                // Energy leaving, not the radiance weight: a refracted lobe's 1/η² is undone.
                let [a, b] = self.delta_lobes(wo);
                a.weight * (a.eta * a.eta) + b.weight * (b.eta * b.eta)
            }
        }
    }
}

impl DeltaLobe {
    pub const NONE: DeltaLobe =
        DeltaLobe { wi: Vec3::Z, weight: Color::ZERO, prob: 0.0, eta: 1.0, flags: BsdfFlags::NONE };
}

#[inline]
fn flip(v: Vec3) -> Vec3 {
    Vec3::new(v.x, v.y, -v.z)
}

impl Bsdf {
    /// Picks the side: for twosided, a back-facing wo uses the back model in a mirrored frame.
    #[inline]
    fn side(&self, wo: Vec3) -> (&Bxdf, bool) {
        match self {
            Bsdf::Single(b) => (b, false),
            Bsdf::TwoSided { front, back } => {
                if wo.z < 0.0 {
                    (back, true)
                } else {
                    (front, false)
                }
            }
        }
    }

    pub fn eval(&self, wo: Vec3, wi: Vec3) -> Color {
        match self.side(wo) {
            (b, false) => b.eval(wo, wi),
            (b, true) => b.eval(flip(wo), flip(wi)),
        }
    }

    pub fn pdf(&self, wo: Vec3, wi: Vec3) -> f32 {
        match self.side(wo) {
            (b, false) => b.pdf(wo, wi),
            (b, true) => b.pdf(flip(wo), flip(wi)),
        }
    }

    /// Samples a direction with u1 choosing a lobe and u2 the direction within it.
    pub fn sample(&self, wo: Vec3, u1: f32, u2: Vec2) -> Option<BsdfSample> {
        match self.side(wo) {
            (b, false) => b.sample(wo, u1, u2),
            (b, true) => b.sample(flip(wo), u1, u2).map(|mut s| {
                s.wi = flip(s.wi);
                s
            }),
        }
    }

    /// The deterministic lobes of a delta BSDF (unused entries have prob 0 and weight 0).
    pub fn delta_lobes(&self, wo: Vec3) -> [DeltaLobe; 2] {
        match self.side(wo) {
            (b, false) => b.delta_lobes(wo),
            (b, true) => b.delta_lobes(flip(wo)).map(|mut l| {
                l.wi = flip(l.wi);
                l
            }),
        }
    }

    /// The lobes this BSDF has (on either side, for `twosided`).
    pub fn flags(&self) -> BsdfFlags {
        match self {
            Bsdf::Single(b) => b.flags(),
            Bsdf::TwoSided { front, back } => front.flags() | back.flags(),
        }
    }

    /// Directional albedo: the expected sample weight ∫ f |cos| dωi for viewing direction wo.
    pub fn albedo(&self, wo: Vec3) -> Color {
        match self.side(wo) {
            (b, false) => b.albedo(wo),
            (b, true) => b.albedo(flip(wo)),
        }
    }
}

/// The probability of choosing the specular lobe of a coated BSDF (plastic, roughplastic)
/// from the two lobes' unnormalised weights, as Mitsuba chooses it (0 when both vanish).
#[inline]
fn normalized_lobe_prob(specular: f32, diffuse: f32) -> f32 {
    if specular + diffuse > 0.0 {
        specular / (specular + diffuse)
    } else {
        0.0
    }
}

/// What a shape's surface is made of, evaluated at each hit ([`Material::bsdf_at`]): today a
/// fixed BSDF; textured parameters will be looked up here from the interaction's uv.
#[derive(Clone, Debug)]
pub struct Material {
    pub bsdf: Bsdf,
}

impl Material {
    #[inline]
    pub fn bsdf_at(&self, _si: &crate::geometry::SurfaceInteraction) -> Bsdf {
        self.bsdf
    }

    /// Whether `bsdf_at` reads the interaction's uv (then hits on its shapes compute it).
    pub fn reads_uv(&self) -> bool {
        false
    }
}

/// Mitsuba's named indices of refraction (`int_ior="bk7"`, `ext_ior="air"`, …).
pub fn named_ior(name: &str) -> Option<f32> {
    Some(match name {
        "vacuum" => 1.0,
        "helium" => 1.000036,
        "hydrogen" => 1.000132,
        "air" => 1.000277,
        "carbon dioxide" => 1.00045,
        "water" => 1.3330,
        "acetone" => 1.36,
        "ethanol" => 1.361,
        "carbon tetrachloride" => 1.461,
        "glycerol" => 1.4729,
        "benzene" => 1.501,
        "silicone oil" => 1.52045,
        "bromine" => 1.661,
        "water ice" => 1.31,
        "fused quartz" => 1.458,
        "pyrex" => 1.470,
        "acrylic glass" => 1.49,
        "polypropylene" => 1.49,
        "bk7" => 1.5046,
        "sodium chloride" => 1.544,
        "amber" => 1.55,
        "pet" => 1.575,
        "diamond" => 2.419,
        _ => return None,
    })
}

#[cfg(test)]
mod tests;
