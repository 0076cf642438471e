//! Path termination: the one place that decides how paths end or multiply.
//!
//! Before a ray leaves a vertex (or the camera), the policy looks at the [`Vertex`] and
//! returns a factor q. The integrator traces n = ⌊q⌋ + \[ξ < q − ⌊q⌋\] copies of the ray
//! (E\[n\] = q), each weighted 1/q: q < 1 is Russian roulette (survive with probability q),
//! q > 1 is splitting, q = 1 continues. Since E[n/q · X] = X, any q > 0 keeps the estimator
//! unbiased; q trades variance against time. Everything a copy gathers from the vertex the ray
//! reaches on (its emission, light sampling, further bounces) carries the 1/q; what was
//! gathered before the decision (the emission of the vertex the ray leaves) does not. Copies
//! share the ray's intersection and draw their numbers from their own streams
//! ([`crate::sampler::Sampler::branch`]).
//!
//! A policy may also decide at the vertex a ray reached ([`Policy::at_hit`], EARS's authors'
//! place): after the vertex's emission is gathered, where its BSDF has a smooth lobe; the n
//! copies then share the vertex (and a blend's chosen half) and each does its own light
//! sample and bounce, weighted 1/q.
//!
//! At a vertex whose lobes are all deltas (glass, mirrors), the policy may instead give each
//! delta lobe an expected count c (traced ⌊c⌋ + \[ξ < frac c\] times, each weighted
//! lobe weight / c) in place of the BSDF's own random choice of one lobe: `--dielectric split`
//! is c = 1 for both lobes of a dielectric.
//!
//! A cutoff (`cutoff:N`, the `depth=N` modifier or a finite `max_depth`) stops after N
//! scattering events: it drops every longer path and is biased (too dark).
//!
//! The rules of [`spec`] are the [`Classic`] policy; other policies implement [`Policy`], and
//! one that learns gets, after each pass, the [`VertexRecord`]s of every decision (what its
//! subtree returned and what it cost), gathered per tile and concatenated in tile order, so
//! that training is deterministic.

pub mod cache;
pub mod learned;
pub mod spec;

use crate::bsdf::{Bsdf, BsdfFlags, DeltaLobe};
use crate::geometry::SurfaceInteraction;
use crate::integrator::settings::DielectricMode;
use crate::math::{luminance, max_comp, Color, Vec3};
use crate::sampler::Sampler;
use spec::{Reduce, Rule, Spec};
use std::sync::Arc;

/// The vertex a ray is about to leave, as a policy sees it.
#[derive(Clone, Copy)]
pub struct Scatter<'a> {
    pub si: &'a SurfaceInteraction,
    /// World direction toward where the path came from.
    pub wo: Vec3,
    /// The lobes of the BSDF at this vertex.
    pub flags: BsdfFlags,
    /// The lobe the ray was sampled from (NONE for a lobe decision, made before sampling).
    pub sampled: BsdfFlags,
    pub(crate) bsdf: &'a Bsdf,
    pub(crate) wo_local: Vec3,
}

impl Scatter<'_> {
    /// Directional albedo of the BSDF for the direction the path arrived from, ∫ f |cos| dωi
    /// (computed only when asked).
    pub fn albedo(&self) -> Color {
        self.bsdf.albedo(self.wo_local)
    }

    /// The deterministic lobes of an all-delta BSDF (directions in the local shading frame),
    /// each with its weight and the probability the BSDF would choose it with (computed only
    /// when asked).
    pub fn delta_lobes(&self) -> [DeltaLobe; 2] {
        self.bsdf.delta_lobes(self.wo_local)
    }
}

/// What a policy sees when a ray is about to be traced.
#[derive(Clone, Copy)]
pub struct Vertex<'a> {
    /// Index of the vertex the ray will reach (0 = the first surface the camera sees).
    pub depth: u32,
    /// Throughput of the path so far, including the sampled bounce's weight and every earlier
    /// 1/q, not yet this decision's.
    pub throughput: Color,
    /// Product of squared relative indices of refraction crossed so far.
    pub eta2: f32,
    /// The pixel (index y·width + x) of the camera sample.
    pub pixel: u64,
    /// World direction of the ray.
    pub direction: Vec3,
    /// Product of the factors q of the decisions before this one on the path: the expected
    /// number of branches like this one per camera sample (a policy caps splitting by it).
    pub breadth: f32,
    /// The vertex the ray leaves; None for the camera ray.
    pub from: Option<Scatter<'a>>,
}

/// A termination policy: any rule that decides per vertex. Classic rules are [`Classic`].
pub trait Policy: Send + Sync {
    /// The factor q ≥ 0 for the ray about to be traced (see the module documentation).
    fn factor(&self, v: &Vertex) -> f32;
    /// The factor, and a key for the decision's [`VertexRecord`] (a learner's cache cell, or
    /// [`NO_KEY`]): called instead of [`Policy::factor`] when records are collected, so that
    /// a policy that looks the vertex up anyway names where it looked. Must give the factor
    /// [`Policy::factor`] gives.
    fn factor_keyed(&self, v: &Vertex) -> (f32, u32) {
        (self.factor(v), NO_KEY)
    }
    /// Whether the policy decides at the vertex a ray reaches instead (EARS's authors' design):
    /// after the vertex's emission is gathered, before its light sample and bounce, where the
    /// lobes have a smooth part. The factors before rays ([`Policy::factor`]) are then still
    /// applied, and records are taken at those vertices only ([`Policy::hit_factor_keyed`]).
    fn at_hit(&self) -> bool {
        false
    }
    /// With [`Policy::at_hit`]: the factor at the vertex the ray `v.direction` reached, which
    /// `v.from` then describes (its `sampled` is NONE), and the key for its record.
    fn hit_factor_keyed(&self, _v: &Vertex) -> (f32, u32) {
        (1.0, NO_KEY)
    }
    /// At a vertex whose lobes are all deltas: an expected count for each of
    /// [`Scatter::delta_lobes`], or None to let the BSDF choose one lobe by its own
    /// probabilities. `lobe_splits` counts the earlier vertices of the path where lobe counts
    /// were used.
    fn lobe_counts(&self, _at: &Scatter, _depth: u32, _lobe_splits: u32) -> Option<[f32; 2]> {
        None
    }
    /// Paths are cut off after this many scattering events (biased), if any.
    fn max_bounces(&self) -> Option<u32> {
        None
    }
    /// A policy that learns: it receives each pass's records.
    fn learner(&self) -> Option<&dyn Learner> {
        None
    }
    /// Whether the renderer should collect [`VertexRecord`]s (for a learner, or for a driver
    /// that trains between passes and builds a new policy).
    fn wants_records(&self) -> bool {
        self.learner().is_some()
    }
    /// A name for reports.
    fn name(&self) -> String;
}

/// A policy that is trained between passes.
pub trait Learner: Send + Sync {
    /// The records of one pass, in tile order (and, within a tile, in pixel and sample order).
    fn end_pass(&self, records: &[VertexRecord]);
}

/// One continuation of a decision (the `branch`-th of its n), and what it returned; a
/// decision that ended the path (n = 0) gives one record with `branch` 0 and nothing returned.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct VertexRecord {
    pub pixel: u64,
    /// The vertex the ray reached (0: the camera ray).
    pub depth: u32,
    /// Where the ray left from (the camera position for the camera ray), its shading normal
    /// (zero for the camera) and direction. With a policy that decides at hits
    /// ([`Policy::at_hit`]): the vertex `depth` itself, where the ray arrived along `direction`.
    pub position: Vec3,
    pub normal: Vec3,
    pub direction: Vec3,
    /// Throughput before the decision, the factor and the number of continuations.
    pub throughput: Color,
    pub q: f32,
    pub n: u32,
    /// Which continuation this is (0..n; 0 for n = 0).
    pub branch: u32,
    /// The radiance this continuation brought back along the ray (its estimate of L arriving
    /// there, before any weighting by throughput or 1/q; at a hit, the radiance the vertex
    /// reflects back along the ray, its own emission excluded).
    pub radiance: Color,
    /// Rays (camera, BSDF and shadow) traced in this continuation's subtree (the ray itself
    /// included; copies made by splitting share one traced ray, counted by the first).
    pub rays: u32,
    /// What [`Policy::factor_keyed`] named for the decision ([`NO_KEY`]: nothing).
    pub key: u32,
}

/// A [`VertexRecord::key`] that names nothing.
pub const NO_KEY: u32 = u32::MAX;

/// The classic rules of [`spec`], with the dielectric mode; statically dispatched.
#[derive(Clone, Debug)]
pub struct Classic {
    pub spec: Spec,
    /// The start in force (resolved from rr_depth when the spec gives none).
    pub start: u32,
    pub dielectric: DielectricMode,
}

impl Classic {
    pub fn new(spec: Spec, rr_depth: u32, dielectric: DielectricMode) -> Classic {
        let start = spec.resolved_start(rr_depth);
        Classic { spec, start, dielectric }
    }

    #[inline]
    pub fn factor(&self, v: &Vertex) -> f32 {
        let Some(from) = &v.from else {
            // The camera ray: primary-hit splitting.
            return self.spec.split.unwrap_or(1.0);
        };
        // The rule plays after the bounce at vertex depth − 1.
        if v.depth - 1 < self.start {
            return 1.0;
        }
        if v.throughput.is_nan() {
            return 0.0;
        }
        let q = match self.spec.rule {
            Rule::None => return 1.0,
            Rule::Constant(p) => p,
            Rule::Albedo(Reduce::Max) => max_comp(from.albedo()),
            Rule::Albedo(Reduce::Luminance) => luminance(from.albedo()),
            Rule::Throughput => {
                let m = max_comp(v.throughput) * v.eta2;
                if m >= 1.0 {
                    return 1.0;
                }
                m
            }
            Rule::Mitsuba => (max_comp(v.throughput) * v.eta2).min(0.95),
            Rule::Cycles => max_comp(v.throughput).max(0.0).sqrt().min(1.0),
        };
        // NaN (from a degenerate state) is treated as 0: the path ends.
        let q = if q.is_nan() { 0.0 } else { q };
        q.clamp(self.spec.min, self.spec.max)
    }

    #[inline]
    pub fn lobe_counts(&self, at: &Scatter, lobe_splits: u32) -> Option<[f32; 2]> {
        match self.dielectric {
            DielectricMode::Split(k) if lobe_splits < k && at.flags.is_delta_interface() => Some([1.0, 1.0]),
            DielectricMode::Split(_) | DielectricMode::Select => None,
        }
    }
}

/// The policy an integrator runs: a classic rule (inlined in the hot loop) or any other.
#[derive(Clone)]
pub enum Termination {
    Classic(Classic),
    Custom(Arc<dyn Policy>),
}

impl Termination {
    #[inline]
    pub fn factor(&self, v: &Vertex) -> f32 {
        match self {
            Termination::Classic(c) => c.factor(v),
            Termination::Custom(p) => p.factor(v),
        }
    }

    /// The factor and, with `keyed` (records are collected), the key the policy names for
    /// the decision's record ([`Policy::factor_keyed`]; classic rules name none).
    #[inline]
    pub fn factor_keyed(&self, v: &Vertex, keyed: bool) -> (f32, u32) {
        match self {
            Termination::Classic(c) => (c.factor(v), NO_KEY),
            Termination::Custom(p) if keyed => p.factor_keyed(v),
            Termination::Custom(p) => (p.factor(v), NO_KEY),
        }
    }

    /// Whether the policy also decides at the vertices rays reach ([`Policy::at_hit`]).
    pub fn at_hit(&self) -> bool {
        match self {
            Termination::Classic(_) => false,
            Termination::Custom(p) => p.at_hit(),
        }
    }

    /// The factor at a vertex a ray reached, and its record's key ([`Policy::hit_factor_keyed`]).
    #[inline]
    pub fn hit_factor_keyed(&self, v: &Vertex) -> (f32, u32) {
        match self {
            Termination::Classic(_) => (1.0, NO_KEY),
            Termination::Custom(p) => p.hit_factor_keyed(v),
        }
    }

    #[inline]
    pub fn lobe_counts(&self, at: &Scatter, depth: u32, lobe_splits: u32) -> Option<[f32; 2]> {
        match self {
            Termination::Classic(c) => c.lobe_counts(at, lobe_splits),
            Termination::Custom(p) => p.lobe_counts(at, depth, lobe_splits),
        }
    }

    pub fn max_bounces(&self) -> Option<u32> {
        match self {
            Termination::Classic(c) => c.spec.max_bounces,
            Termination::Custom(p) => p.max_bounces(),
        }
    }

    pub fn learner(&self) -> Option<&dyn Learner> {
        match self {
            Termination::Classic(_) => None,
            Termination::Custom(p) => p.learner(),
        }
    }

    pub fn wants_records(&self) -> bool {
        match self {
            Termination::Classic(_) => false,
            Termination::Custom(p) => p.wants_records(),
        }
    }

    pub fn name(&self) -> String {
        match self {
            Termination::Classic(c) => c.spec.to_string(),
            Termination::Custom(p) => p.name(),
        }
    }
}

/// n = ⌊q⌋ + \[ξ < q − ⌊q⌋\]: E\[n\] = q. A number is drawn only when q has a fractional part,
/// so q = 1 (and integer splitting) leave the stream untouched; q ≤ 0 or NaN gives 0.
#[inline]
pub fn branch_count(q: f32, sampler: &mut Sampler) -> u32 {
    if q == 1.0 {
        return 1;
    }
    if q.is_nan() || q <= 0.0 {
        return 0;
    }
    if q >= 16_777_216.0 {
        // 2^24 and above every f32 is an integer (and +∞ saturates, as before).
        return q as u32;
    }
    // ⌊q⌋ by truncation (q > 0), exact below 2^24: no call to libm's floorf where the
    // target has no SSE4.1.
    let whole = q as u32;
    let frac = q - whole as f32;
    whole + u32::from(frac > 0.0 && sampler.next_1d() < frac)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::bsdf::{Bxdf, Diffuse};
    use crate::math::Frame;

    /// A hit at `p` with normal +z (for the policies' tests here and in the submodules).
    pub(super) fn si_at(p: Vec3) -> SurfaceInteraction {
        SurfaceInteraction {
            p,
            p_error: Vec3::ZERO,
            ng: Vec3::Z,
            frame: Frame::from_normal(Vec3::Z),
            uv: crate::math::Vec2::ZERO,
            t: 1.0,
            shape: 0,
            prim: 0,
        }
    }

    /// The camera ray of pixel 0 along +z (for the policies' tests here and in the submodules).
    pub(super) fn camera_vertex() -> Vertex<'static> {
        Vertex { depth: 0, throughput: Color::ONE, eta2: 1.0, pixel: 0, direction: Vec3::Z, breadth: 1.0, from: None }
    }

    /// The vertex `si` seen from +z, its BSDF sampled diffusely.
    pub(super) fn diffuse_scatter<'a>(si: &'a SurfaceInteraction, bsdf: &'a Bsdf) -> Scatter<'a> {
        Scatter {
            si,
            wo: Vec3::Z,
            flags: bsdf.flags(),
            sampled: BsdfFlags::DIFFUSE_REFLECTION,
            bsdf,
            wo_local: Vec3::Z,
        }
    }

    fn q(t: &Classic, depth: u32, tp: f32, albedo: f32) -> f32 {
        let s = si_at(Vec3::ZERO);
        let bsdf = Bsdf::single(Bxdf::Diffuse(Diffuse { reflectance: Color::splat(albedo) }));
        let from = diffuse_scatter(&s, &bsdf);
        let v = Vertex {
            depth: depth + 1,
            throughput: Color::splat(tp),
            eta2: 1.0,
            pixel: 0,
            direction: Vec3::Z,
            breadth: 1.0,
            from: Some(from),
        };
        t.factor(&v)
    }

    fn rule(s: &str, rr_depth: u32) -> Classic {
        Classic::new(s.parse().unwrap(), rr_depth, DielectricMode::Select)
    }

    #[test]
    fn rules_give_the_documented_probabilities() {
        // `depth` here is the vertex just scattered at, as in the documentation's table.
        // rr_depth 5 as Mitsuba counts it: the first decision follows the fifth bounce, at
        // vertex 4 (Mitsuba's depth is 5 there, after its increment).
        let m = rule("rr:mitsuba", 5);
        assert_eq!(q(&m, 3, 0.1, 0.5), 1.0);
        assert_eq!(q(&m, 4, 0.1, 0.5), 0.1);
        assert_eq!(q(&m, 4, 3.0, 0.5), 0.95);
        assert_eq!(q(&rule("rr:mitsuba", 2), 1, 0.1, 0.5), 0.1);
        assert_eq!(q(&rule("rr:mitsuba", 2), 0, 0.1, 0.5), 1.0);
        assert_eq!(q(&rule("rr:mitsuba,start=5", 2), 4, 0.1, 0.5), 1.0);
        let p = rule("rr:throughput", 5);
        assert_eq!(q(&p, 0, 0.3, 0.5), 1.0);
        assert_eq!(q(&p, 1, 0.3, 0.5), 0.3);
        assert_eq!(q(&p, 1, 2.0, 0.5), 1.0);
        let c = rule("rr:cycles", 5);
        assert!((q(&c, 2, 0.25, 0.5) - 0.5).abs() < 1e-6);
        let a = rule("rr:albedo,start=0,min=0.6", 5);
        assert_eq!(q(&a, 0, 1.0, 0.5), 0.6);
        assert_eq!(q(&a, 0, 1.0, 0.8), 0.8);
        assert_eq!(q(&rule("rr:albedo", 3), 2, 1.0, 0.5), 0.5);
        assert_eq!(q(&rule("rr:albedo", 3), 1, 1.0, 0.5), 1.0);
        let k = rule("rr:constant:0.9", 5);
        assert_eq!(q(&k, 4, 1.0, 0.1), 0.9);
        assert_eq!(q(&k, 3, 1.0, 0.1), 1.0);
        assert_eq!(q(&m, 9, f32::NAN, 0.5), 0.0);
        assert_eq!(q(&rule("cutoff:3", 5), 9, 0.01, 0.5), 1.0);
    }

    #[test]
    fn camera_ray_gets_the_primary_split() {
        let t = rule("split:2.5+rr:albedo", 5);
        let v = camera_vertex();
        assert_eq!(t.factor(&v), 2.5);
        assert_eq!(rule("rr:albedo", 5).factor(&v), 1.0);
    }

    #[test]
    fn branch_counts_have_mean_q() {
        // Mean of n over 100k draws is q within 5 standard errors (Var n = f(1 − f)).
        for qv in [0.0f32, 0.3, 1.0, 2.0, 2.5, 7.25] {
            let n = 100_000;
            let mut s = Sampler::new(3, 0, 0);
            let sum: u64 = (0..n).map(|_| branch_count(qv, &mut s) as u64).sum();
            let f = (qv - qv.floor()) as f64;
            let se = (f * (1.0 - f) / n as f64).sqrt();
            assert!((sum as f64 / n as f64 - qv as f64).abs() <= 5.0 * se + 1e-12, "q {qv}");
        }
        let mut s = Sampler::new(3, 0, 0);
        branch_count(1.0, &mut s);
        branch_count(3.0, &mut s);
        assert_eq!(s.dimension(), 0, "integer factors draw no number");
    }
}
