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
mod phong;
mod plastic;
pub mod principled;
mod roughconductor;
mod roughdielectric;
mod roughdiffuse;
mod roughplastic;

pub use conductor::Conductor;
pub use dielectric::{Dielectric, ThinDielectric};
pub use diffuse::Diffuse;
pub use flags::BsdfFlags;
pub use phong::Phong;
pub use plastic::Plastic;
pub use principled::Principled;
pub use roughconductor::RoughConductor;
pub use roughdielectric::RoughDielectric;
pub use roughdiffuse::RoughDiffuse;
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
        self.flags.is_singular()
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
    RoughDiffuse(RoughDiffuse),
    Phong(Phong),
    Conductor(Conductor),
    RoughConductor(RoughConductor),
    Plastic(Plastic),
    RoughPlastic(RoughPlastic),
    Dielectric(Dielectric),
    RoughDielectric(RoughDielectric),
    ThinDielectric(ThinDielectric),
    Principled(Principled),
}

/// The two faces of a surface.
#[derive(Clone, Copy, Debug)]
pub enum Sides {
    /// One-sided (or, for dielectrics, naturally two-sided).
    Single(Bxdf),
    /// Mitsuba's `twosided`: the back face shows `back` (usually the same model) mirrored.
    TwoSided { front: Bxdf, back: Bxdf },
}

/// A surface's scattering: its faces and, for Mitsuba's `mask`, an opacity α. With α < 1 the
/// surface is a mixture: α times the model, and 1 − α of a null event that lets the ray pass
/// unchanged (eval and pdf are scaled by α; `sample` chooses the null event with
/// probability 1 − α and weight 1), as Mitsuba's mask does.
#[derive(Clone, Copy, Debug)]
pub struct Bsdf {
    pub sides: Sides,
    pub opacity: f32,
    /// Under a normal map ([`Perturbed`]).
    pub guard: Option<Perturbed>,
}

/// What a BSDF under a normal map keeps of the unperturbed frame: directions wi on different
/// sides of the two normals are refused (eval, pdf 0; no sample), and the response is scaled
/// by the shadowing term of Estevez et al. (2019) for wi, as Mitsuba 3's `normalmap` does.
#[derive(Clone, Copy, Debug)]
pub struct Perturbed {
    /// The unperturbed shading normal in the perturbed frame.
    pub n0: Vec3,
    /// The shadowing term's α² = min(tan²θ(perturbed normal)/8, 1); None without it.
    pub alpha2: Option<f32>,
}

impl Perturbed {
    /// The shadowing term for wi (cos θ measured against the unperturbed normal).
    #[inline]
    fn shadowing(&self, wi: Vec3) -> f32 {
        let Some(a2) = self.alpha2 else { return 1.0 };
        let c = self.n0.dot(wi);
        let c2 = c * c;
        if c2 <= 0.0 {
            return 0.0;
        }
        let tan2 = ((1.0 - c2) / c2).max(0.0);
        2.0 / (1.0 + (1.0 + a2 * tan2).sqrt())
    }
}
impl Bxdf {
    fn flags(&self) -> BsdfFlags {
        match self {
            Bxdf::Diffuse(_) | Bxdf::RoughDiffuse(_) => BsdfFlags::DIFFUSE_REFLECTION,
            Bxdf::Conductor(_) => BsdfFlags::DELTA_REFLECTION,
            Bxdf::RoughConductor(_) => BsdfFlags::GLOSSY_REFLECTION,
            Bxdf::Plastic(_) => BsdfFlags::DELTA_REFLECTION | BsdfFlags::DIFFUSE_REFLECTION,
            Bxdf::RoughPlastic(_) | Bxdf::Phong(_) => BsdfFlags::GLOSSY_REFLECTION | BsdfFlags::DIFFUSE_REFLECTION,
            Bxdf::Dielectric(_) | Bxdf::ThinDielectric(_) => BsdfFlags::DELTA,
            Bxdf::RoughDielectric(_) => BsdfFlags::GLOSSY,
            Bxdf::Principled(b) => b.flags(),
        }
    }
    fn eval(&self, wo: Vec3, wi: Vec3) -> Color {
        match self {
            Bxdf::Diffuse(b) => b.eval(wo, wi),
            Bxdf::RoughDiffuse(b) => b.eval(wo, wi),
            Bxdf::Phong(b) => b.eval(wo, wi),
            Bxdf::RoughConductor(b) => b.eval(wo, wi),
            Bxdf::Plastic(b) => b.eval(wo, wi),
            Bxdf::RoughPlastic(b) => b.eval(wo, wi),
            Bxdf::RoughDielectric(b) => b.eval(wo, wi),
            Bxdf::Principled(b) => b.eval(wo, wi),
            Bxdf::Conductor(_) | Bxdf::Dielectric(_) | Bxdf::ThinDielectric(_) => Color::ZERO,
        }
    }
    fn pdf(&self, wo: Vec3, wi: Vec3) -> f32 {
        match self {
            Bxdf::Diffuse(b) => b.pdf(wo, wi),
            Bxdf::RoughDiffuse(b) => b.pdf(wo, wi),
            Bxdf::Phong(b) => b.pdf(wo, wi),
            Bxdf::RoughConductor(b) => b.pdf(wo, wi),
            Bxdf::Plastic(b) => b.pdf(wo, wi),
            Bxdf::RoughPlastic(b) => b.pdf(wo, wi),
            Bxdf::RoughDielectric(b) => b.pdf(wo, wi),
            Bxdf::Principled(b) => b.pdf(wo, wi),
            Bxdf::Conductor(_) | Bxdf::Dielectric(_) | Bxdf::ThinDielectric(_) => 0.0,
        }
    }
    fn sample(&self, wo: Vec3, u1: f32, u2: Vec2) -> Option<BsdfSample> {
        match self {
            Bxdf::Diffuse(b) => b.sample(wo, u2),
            Bxdf::RoughDiffuse(b) => b.sample(wo, u2),
            Bxdf::Phong(b) => b.sample(wo, u1, u2),
            Bxdf::RoughConductor(b) => b.sample(wo, u2),
            Bxdf::Plastic(b) => b.sample(wo, u1, u2),
            Bxdf::RoughPlastic(b) => b.sample(wo, u1, u2),
            Bxdf::RoughDielectric(b) => b.sample(wo, u1, u2),
            Bxdf::Principled(b) => b.sample(wo, u1, u2),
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
            Bxdf::Diffuse(_)
            | Bxdf::RoughDiffuse(_)
            | Bxdf::Phong(_)
            | Bxdf::RoughConductor(_)
            | Bxdf::Plastic(_)
            | Bxdf::RoughPlastic(_)
            | Bxdf::RoughDielectric(_)
            | Bxdf::Principled(_) => [DeltaLobe::NONE; 2],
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
            Bxdf::RoughDiffuse(b) => b.albedo(wo),
            Bxdf::Phong(b) => b.albedo(wo),
            Bxdf::RoughConductor(b) => b.albedo(wo),
            Bxdf::Plastic(b) => b.albedo(wo),
            Bxdf::RoughPlastic(b) => b.albedo(wo),
            Bxdf::RoughDielectric(b) => b.albedo(wo),
            Bxdf::Principled(b) => b.albedo(wo),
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
        match &self.sides {
            Sides::Single(b) => (b, false),
            Sides::TwoSided { front, back } => {
                if wo.z < 0.0 {
                    (back, true)
                } else {
                    (front, false)
                }
            }
        }
    }

    pub fn single(b: Bxdf) -> Bsdf {
        Bsdf { sides: Sides::Single(b), opacity: 1.0, guard: None }
    }

    pub fn two_sided(front: Bxdf, back: Bxdf) -> Bsdf {
        Bsdf { sides: Sides::TwoSided { front, back }, opacity: 1.0, guard: None }
    }

    /// Whether some rays pass through (a mask with opacity below 1 here).
    #[inline]
    fn masked(&self) -> bool {
        self.opacity < 1.0
    }

    /// Whether wi is on the same side of the unperturbed and the perturbed normal.
    #[inline]
    fn guarded(&self, wi: Vec3) -> bool {
        self.guard.is_none_or(|g| g.n0.dot(wi) * wi.z > 0.0)
    }

    #[inline]
    fn shadowing(&self, wi: Vec3) -> f32 {
        self.guard.map_or(1.0, |g| g.shadowing(wi))
    }

    #[inline]
    pub fn eval(&self, wo: Vec3, wi: Vec3) -> Color {
        if !self.guarded(wi) {
            return Color::ZERO;
        }
        let f = match self.side(wo) {
            (b, false) => b.eval(wo, wi),
            (b, true) => b.eval(flip(wo), flip(wi)),
        };
        let f = f * self.shadowing(wi);
        if self.masked() {
            f * self.opacity
        } else {
            f
        }
    }

    #[inline]
    pub fn pdf(&self, wo: Vec3, wi: Vec3) -> f32 {
        if !self.guarded(wi) {
            return 0.0;
        }
        let p = match self.side(wo) {
            (b, false) => b.pdf(wo, wi),
            (b, true) => b.pdf(flip(wo), flip(wi)),
        };
        if self.masked() {
            p * self.opacity
        } else {
            p
        }
    }

    /// Samples a direction with u1 choosing a lobe and u2 the direction within it.
    #[inline]
    pub fn sample(&self, wo: Vec3, mut u1: f32, u2: Vec2) -> Option<BsdfSample> {
        let a = self.opacity;
        if self.masked() {
            // u1 < α: the model, with u1 rescaled to [0, 1); else the null event.
            if u1 >= a {
                return Some(BsdfSample {
                    wi: -wo,
                    weight: Color::ONE,
                    pdf: 1.0 - a,
                    eta: 1.0,
                    flags: BsdfFlags::NULL,
                });
            }
            u1 = (u1 / a).min(1.0 - f32::EPSILON);
        }
        let mut s = match self.side(wo) {
            (b, false) => b.sample(wo, u1, u2),
            (b, true) => b.sample(flip(wo), u1, u2).map(|mut s| {
                s.wi = flip(s.wi);
                s
            }),
        }?;
        if self.masked() {
            s.pdf *= a;
        }
        if !self.guarded(s.wi) {
            return None;
        }
        s.weight *= self.shadowing(s.wi);
        Some(s)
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
        let f = match &self.sides {
            Sides::Single(b) => b.flags(),
            Sides::TwoSided { front, back } => front.flags() | back.flags(),
        };
        if self.masked() {
            f | BsdfFlags::NULL
        } else {
            f
        }
    }

    /// Directional albedo: the expected sample weight ∫ f |cos| dωi for viewing direction wo.
    pub fn albedo(&self, wo: Vec3) -> Color {
        let a = match self.side(wo) {
            (b, false) => b.albedo(wo),
            (b, true) => b.albedo(flip(wo)),
        };
        if self.masked() {
            // What passes through is kept whole.
            a * self.opacity + Color::splat(1.0 - self.opacity)
        } else {
            a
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

/// A BSDF parameter that a texture can drive (the ones Mitsuba 3 accepts a texture for).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum TexParam {
    /// `reflectance` of diffuse, `diffuse_reflectance` of the plastics.
    Reflectance,
    SpecularReflectance,
    SpecularTransmittance,
    /// `alpha`: both roughnesses.
    Alpha,
    AlphaU,
    AlphaV,
    /// The principled BSDF's parameters (`base_color` is [`TexParam::Reflectance`]).
    Roughness,
    Anisotropic,
    Metallic,
    SpecTrans,
    SpecTint,
    Sheen,
    SheenTint,
    Flatness,
    Clearcoat,
    ClearcoatGloss,
}

impl TexParam {
    /// Scalar parameters read the texture's luminance.
    pub fn is_scalar(self) -> bool {
        !matches!(self, TexParam::Reflectance | TexParam::SpecularReflectance | TexParam::SpecularTransmittance)
    }
}

/// Which side of a `twosided` BSDF a texture binding drives.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Side {
    Front,
    Back,
    Both,
}

impl Bxdf {
    /// Sets a textured parameter to its value at a hit; false when this model has no such
    /// parameter (checked once when the scene is built).
    pub fn set_param(&mut self, p: TexParam, v: Color) -> bool {
        let alpha = |m: &mut microfacet::Microfacet, u: bool, w: bool| {
            let a = v.x.max(1e-4);
            if u {
                m.alpha_u = a;
            }
            if w {
                m.alpha_v = a;
            }
        };
        match (self, p) {
            (Bxdf::Diffuse(b), TexParam::Reflectance) => b.reflectance = v,
            (Bxdf::RoughDiffuse(b), TexParam::Reflectance) => b.reflectance = v,
            (Bxdf::Phong(b), TexParam::Reflectance) => b.diffuse_reflectance = v,
            (Bxdf::Phong(b), TexParam::SpecularReflectance) => b.specular_reflectance = v,
            (Bxdf::RoughDiffuse(b), TexParam::Alpha) => b.alpha = v.x.max(0.0),
            (Bxdf::Plastic(b), TexParam::Reflectance) => b.diffuse_reflectance = v,
            (Bxdf::RoughPlastic(b), TexParam::Reflectance) => b.diffuse_reflectance = v,
            (Bxdf::Plastic(b), TexParam::SpecularReflectance) => b.specular_reflectance = v,
            (Bxdf::RoughPlastic(b), TexParam::SpecularReflectance) => b.specular_reflectance = v,
            (Bxdf::Conductor(b), TexParam::SpecularReflectance) => b.specular_reflectance = v,
            (Bxdf::RoughConductor(b), TexParam::SpecularReflectance) => b.specular_reflectance = v,
            (Bxdf::Dielectric(b), TexParam::SpecularReflectance) => b.specular_reflectance = v,
            (Bxdf::ThinDielectric(b), TexParam::SpecularReflectance) => b.specular_reflectance = v,
            (Bxdf::RoughDielectric(b), TexParam::SpecularReflectance) => b.specular_reflectance = v,
            (Bxdf::RoughDielectric(b), TexParam::SpecularTransmittance) => b.specular_transmittance = v,
            (Bxdf::Dielectric(b), TexParam::SpecularTransmittance) => b.specular_transmittance = v,
            (Bxdf::ThinDielectric(b), TexParam::SpecularTransmittance) => b.specular_transmittance = v,
            (Bxdf::RoughConductor(b), TexParam::Alpha) => alpha(&mut b.distr, true, true),
            (Bxdf::RoughConductor(b), TexParam::AlphaU) => alpha(&mut b.distr, true, false),
            (Bxdf::RoughConductor(b), TexParam::AlphaV) => alpha(&mut b.distr, false, true),
            (Bxdf::RoughDielectric(b), TexParam::Alpha) => alpha(&mut b.distr, true, true),
            (Bxdf::RoughDielectric(b), TexParam::AlphaU) => alpha(&mut b.distr, true, false),
            (Bxdf::RoughDielectric(b), TexParam::AlphaV) => alpha(&mut b.distr, false, true),
            (Bxdf::Principled(b), TexParam::Reflectance) => b.base_color = v,
            (Bxdf::Principled(b), TexParam::Roughness) => b.roughness = v.x,
            (Bxdf::Principled(b), TexParam::Anisotropic) => b.anisotropic = v.x,
            (Bxdf::Principled(b), TexParam::Metallic) => b.metallic = v.x,
            (Bxdf::Principled(b), TexParam::SpecTrans) => b.spec_trans = v.x,
            (Bxdf::Principled(b), TexParam::SpecTint) => b.spec_tint = v.x,
            (Bxdf::Principled(b), TexParam::Sheen) => b.sheen = v.x,
            (Bxdf::Principled(b), TexParam::SheenTint) => b.sheen_tint = v.x,
            (Bxdf::Principled(b), TexParam::Flatness) => b.flatness = v.x,
            (Bxdf::Principled(b), TexParam::Clearcoat) => b.clearcoat = v.x,
            (Bxdf::Principled(b), TexParam::ClearcoatGloss) => b.clearcoat_gloss = v.x,
            (
                Bxdf::Diffuse(_)
                | Bxdf::RoughDiffuse(_)
                | Bxdf::Phong(_)
                | Bxdf::Conductor(_)
                | Bxdf::RoughConductor(_)
                | Bxdf::Plastic(_)
                | Bxdf::RoughPlastic(_)
                | Bxdf::Dielectric(_)
                | Bxdf::RoughDielectric(_)
                | Bxdf::ThinDielectric(_)
                | Bxdf::Principled(_),
                _,
            ) => return false,
        }
        true
    }
}

impl Bsdf {
    /// Sets a textured parameter on one side, or both (see [`Bxdf::set_param`]).
    pub fn set_param(&mut self, side: Side, p: TexParam, v: Color) -> bool {
        match &mut self.sides {
            Sides::Single(b) => b.set_param(p, v),
            Sides::TwoSided { front, back } => match side {
                Side::Front => front.set_param(p, v),
                Side::Back => back.set_param(p, v),
                Side::Both => front.set_param(p, v) & back.set_param(p, v),
            },
        }
    }
}

/// A texture driving one BSDF parameter.
#[derive(Clone, Debug)]
pub struct TexBinding {
    pub side: Side,
    pub param: TexParam,
    pub texture: crate::texture::Texture,
}

/// What a shape's surface is made of, evaluated at each hit ([`Material::bsdf_at`]): a BSDF
/// whose textured parameters are looked up at the hit's uv.
#[derive(Clone, Debug)]
pub struct Material {
    pub bsdf: Bsdf,
    pub textures: Vec<TexBinding>,
    /// A `mask`'s textured opacity (a constant one is `bsdf.opacity`).
    pub opacity: Option<crate::texture::Texture>,
    /// A `normalmap` or `bumpmap` ([`Material::shade`]).
    pub perturb: Option<Perturbation>,
    /// Mitsuba's `blendbsdf`: the two halves, shown with probabilities 1 − weight and weight
    /// ([`Material::choose`]); the material's own fields are then unused.
    pub blend: Option<Box<Blend>>,
}

/// The halves of a `blendbsdf` and its weight (a float or a texture's scalar).
#[derive(Clone, Debug)]
pub struct Blend {
    pub first: Material,
    pub second: Material,
    pub weight: f32,
    pub weight_texture: Option<crate::texture::Texture>,
}

/// Mitsuba's `normalmap` and `bumpmap`, with their two options.
#[derive(Clone, Debug)]
pub struct Perturbation {
    pub kind: PerturbKind,
    pub flip_invalid: bool,
    pub shadowing: bool,
}

#[derive(Clone, Debug)]
pub enum PerturbKind {
    /// Tangent-space normals 2·rgb − 1 in the shading frame.
    Normal(crate::texture::Texture),
    /// A height field (its scalar) times `scale`.
    Bump { texture: crate::texture::Texture, scale: f32 },
}

impl Material {
    pub fn constant(bsdf: Bsdf) -> Material {
        Material { bsdf, textures: Vec::new(), opacity: None, perturb: None, blend: None }
    }

    /// Whether every hit shows `bsdf` as it is (nothing textured, masked by a texture,
    /// perturbed or blended): then [`Material::shade`] need not run.
    #[inline]
    pub fn is_constant(&self) -> bool {
        self.textures.is_empty() && self.opacity.is_none() && self.perturb.is_none() && self.blend.is_none()
    }

    /// Whether shading a hit needs a random number ([`Material::choose`]).
    #[inline]
    pub fn needs_choice(&self) -> bool {
        self.blend.is_some()
    }

    /// The material that a hit shows: for a `blendbsdf`, one of its two halves chosen with
    /// probability (1 − weight, weight) by `u`. Choosing per hit, as pbrt-v4's MixMaterial does,
    /// has the expectation of Mitsuba's blend (f = (1 − w) f0 + w f1, pdf the same mixture):
    /// next-event estimation and BSDF sampling of the chosen half are each unbiased for it,
    /// and the choice's weights cancel the probabilities. `u` is used up: nested blends get a
    /// rescaled copy.
    pub fn choose(&self, si: &crate::geometry::SurfaceInteraction, mut u: f32) -> &Material {
        let mut m = self;
        while let Some(b) = &m.blend {
            let w = b.weight_texture.as_ref().map_or(b.weight, |t| t.eval_1(si.uv)).clamp(0.0, 1.0);
            if u < w {
                u /= w;
                m = &b.second;
            } else {
                u = if w < 1.0 { (u - w) / (1.0 - w) } else { 0.0 };
                m = &b.first;
            }
        }
        m
    }

    #[inline]
    pub fn bsdf_at(&self, si: &crate::geometry::SurfaceInteraction) -> Bsdf {
        let mut b = self.bsdf;
        for t in &self.textures {
            let v = if t.param.is_scalar() { Color::splat(t.texture.eval_1(si.uv)) } else { t.texture.eval(si.uv) };
            b.set_param(t.side, t.param, v);
        }
        if let Some(o) = &self.opacity {
            b.opacity = o.eval_1(si.uv).clamp(0.0, 1.0);
        }
        b
    }

    /// The BSDF at a hit seen from world direction `wo` and, under a normal or bump map, the
    /// hit's shading frame perturbed as Mitsuba 3.9's `normalmap` and `bumpmap` perturb it
    /// (`shape` gives a bump map its surface derivatives).
    ///
    /// The perturbed normal n (in the shading frame: 2·rgb − 1 for a normal map; for a bump
    /// map the normal of ∂p/∂u + n₀(s·∂h/∂u − n₀·∂p/∂u) and its v twin, h the height texture
    /// and s its `scale`, turned to the geometric normal's side) is mirrored about the
    /// unperturbed one ((x, y, z) → (−x, −y, z)) when wo lies behind it (`flip_invalid_normals`);
    /// the frame's first tangent is (1, 0, 0) made orthogonal to it; the shadowing term applies
    /// unless `use_shadowing_function` is false.
    #[inline]
    pub fn shade(
        &self,
        si: &mut crate::geometry::SurfaceInteraction,
        wo: Vec3,
        shape: &crate::geometry::shape::Shape,
    ) -> Bsdf {
        let mut b = self.bsdf_at(si);
        let Some(pm) = &self.perturb else { return b };
        let base = si.frame;
        let n = match &pm.kind {
            PerturbKind::Normal(t) => t.eval(si.uv) * 2.0 - Color::ONE,
            PerturbKind::Bump { texture, scale } => {
                let g = texture.eval_1_grad(si.uv) * *scale;
                let (du, dv) = shape.dp_duv(si.prim, si.p);
                let n0 = base.n;
                let du = du + n0 * (g.x - n0.dot(du));
                let dv = dv + n0 * (g.y - n0.dot(dv));
                let mut c = du.cross(dv);
                if si.ng.dot(c) < 0.0 {
                    c = -c;
                }
                base.to_local(c)
            }
        };
        let wo_l = base.to_local(wo);
        let n = if pm.flip_invalid && wo_l.z * wo_l.dot(n) <= 0.0 { Vec3::new(-n.x, -n.y, n.z) } else { n };
        let n = n.try_normalize().unwrap_or(Vec3::Z);
        let s = (Vec3::X - n * n.x).try_normalize().unwrap_or(Vec3::Y);
        let t = n.cross(s);
        si.frame = crate::math::Frame { s: base.to_world(s), t: base.to_world(t), n: base.to_world(n) };
        let alpha2 = pm.shadowing.then(|| {
            let c2 = n.z * n.z;
            if c2 > 0.0 {
                (0.125 * (1.0 - c2) / c2).min(1.0)
            } else {
                1.0
            }
        });
        // The unperturbed normal in the perturbed frame: the third row of [s t n].
        b.guard = Some(Perturbed { n0: Vec3::new(s.z, t.z, n.z), alpha2 });
        b
    }

    /// Whether the shading frame's orientation about the normal matters: an anisotropic lobe
    /// (or a textured roughness along one axis), a normal or bump map. Otherwise hits may use
    /// any frame around the shading normal.
    pub fn needs_tangent(&self) -> bool {
        let aniso = |b: &Bxdf| match b {
            Bxdf::RoughConductor(r) => r.distr.alpha_u != r.distr.alpha_v,
            Bxdf::RoughDielectric(r) => r.distr.alpha_u != r.distr.alpha_v,
            Bxdf::Principled(p) => p.has & principled::has::ANISOTROPIC != 0,
            Bxdf::Diffuse(_)
            | Bxdf::RoughDiffuse(_)
            | Bxdf::Phong(_)
            | Bxdf::Conductor(_)
            | Bxdf::Plastic(_)
            | Bxdf::RoughPlastic(_)
            | Bxdf::Dielectric(_)
            | Bxdf::ThinDielectric(_) => false,
        };
        let sides = match &self.bsdf.sides {
            Sides::Single(b) => aniso(b),
            Sides::TwoSided { front, back } => aniso(front) || aniso(back),
        };
        sides
            || self.perturb.is_some()
            || self.textures.iter().any(|t| matches!(t.param, TexParam::AlphaU | TexParam::AlphaV))
            || self.blend.as_ref().is_some_and(|b| b.first.needs_tangent() || b.second.needs_tangent())
    }

    /// Whether `bsdf_at` reads the interaction's uv (then hits on its shapes compute it).
    pub fn reads_uv(&self) -> bool {
        !self.textures.is_empty()
            || self.opacity.is_some()
            || self.perturb.is_some()
            || self
                .blend
                .as_ref()
                .is_some_and(|b| b.weight_texture.is_some() || b.first.reads_uv() || b.second.reads_uv())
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
