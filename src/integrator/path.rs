//! The path tracer: next-event estimation and BSDF sampling combined by multiple importance
//! sampling (power heuristic), structured like Mitsuba 3's `path` integrator so that images
//! agree in expectation: at each vertex, emission, then (if another bounce is allowed) light
//! sampling and BSDF sampling; before every ray leaves, the termination policy's factor q
//! (roulette below 1, splitting above; see [`super::termination`]), and for a policy that
//! decides at hits, another after a vertex's emission, whose copies each do their own light
//! sampling and bounce there.
//!
//! Depth follows Mitsuba: vertex 0 is the first surface the camera sees; `max_depth = 1`
//! shows emitters only, `max_depth = 2` adds direct light, −1 is unbounded.
//!
//! Branches created by splitting wait on a stack and each draws from its own random stream,
//! so a branch's numbers do not depend on how many branches came before it.

use super::settings::{PathSettings, Sampling};
use super::stats::{End, PathStats, PATH_STATS};
use super::termination::{branch_count, Classic, Policy, Scatter, Termination, Vertex, VertexRecord};
use super::{Integrator, SampleCtx};
use crate::bsdf::{Bsdf, BsdfFlags};
use crate::geometry::{spawn_ray_to, Ray, SurfaceInteraction};
use crate::lights::LightCtx;
use crate::math::{is_finite3, max_comp, power_heuristic, Color, Vec3};
use crate::sampler::Sampler;
use crate::scene::Scene;
use std::sync::Arc;

/// Where the previous vertex was, for MIS when a BSDF-sampled ray finds an emitter.
#[derive(Clone, Copy)]
struct Prev {
    p: Vec3,
    bsdf_pdf: f32,
    delta: bool,
}

/// The intersection of a branch's ray: still to be traced, or traced already (copies made by
/// splitting share it).
#[derive(Clone, Copy)]
enum Arrival {
    Pending,
    Hit(SurfaceInteraction),
    Miss,
    /// A copy made by a decision at the hit (a policy that decides at hits): the vertex's
    /// emission is gathered and its decision made; the copy shades it again (`si` as the ray
    /// found it, and the number that chose a blend's half, so that every copy sees the BSDF
    /// the decision saw) and goes on with its own light sample and bounce.
    Decided {
        si: SurfaceInteraction,
        u: f32,
    },
}

const NO_RECORD: u32 = u32::MAX;

/// Stream indices of lobe branches (continuation copies use 1, 2, …).
const LOBE_BRANCH: u32 = 1 << 31;

/// Stream indices of the copies made by a decision at a hit.
const HIT_BRANCH: u32 = 1 << 30;

/// One path (or one branch of a split path) in flight.
#[derive(Clone)]
struct Branch {
    ray: Ray,
    tmax: f32,
    throughput: Color,
    eta2: f32,
    /// The vertex this branch's ray reaches.
    depth: u32,
    prev: Option<Prev>,
    /// Vertices of this path where delta lobes were split.
    lobe_splits: u32,
    /// Product of the factors q of this path's decisions so far.
    breadth: f32,
    sampler: Sampler,
    /// The decision record this branch contributes to (learning only).
    record: u32,
    /// Extinction of the absorbing medium the ray travels in (zero: none).
    sigma_t: Color,
}

/// Beer–Lambert transmittance over distance `t` (infinite: 0 where σ > 0).
#[inline]
fn transmittance(sigma_t: Color, t: f32) -> Color {
    let f = |s: f32| if s > 0.0 { (-s * t).exp() } else { 1.0 };
    Color::new(f(sigma_t.x), f(sigma_t.y), f(sigma_t.z))
}

/// A decision record while its sample is in flight.
#[derive(Clone, Copy)]
struct OpenRecord {
    rec: VertexRecord,
    parent: u32,
    /// Absolute radiance gathered by the branches of this record itself, then (after the
    /// sample) by its whole subtree.
    gathered: Color,
}

/// Scratch space reused across samples: the stack of pending branches (with their ray's
/// intersection when split copies share it) and open records.
#[derive(Default)]
pub struct Scratch {
    stack: Vec<(Branch, Arrival)>,
    records: Vec<OpenRecord>,
}

pub struct PathIntegrator {
    pub settings: PathSettings,
    /// Vertex index at which paths stop (Mitsuba's max_depth, combined with any cutoff).
    max_depth: u32,
    termination: Termination,
    /// The policy also decides at the vertices rays reach ([`Termination::at_hit`]).
    at_hit: bool,
}

impl PathIntegrator {
    /// The path tracer with the classic rule of `settings.termination`.
    pub fn new(settings: PathSettings) -> Self {
        let classic = Classic::new(settings.termination.clone(), settings.rr_depth, settings.dielectric);
        Self::with_termination(settings, Termination::Classic(classic))
    }

    /// The path tracer with any policy (`settings.termination` and `dielectric` are then unused).
    pub fn with_policy(settings: PathSettings, policy: Arc<dyn Policy>) -> Self {
        Self::with_termination(settings, Termination::Custom(policy))
    }

    fn with_termination(settings: PathSettings, termination: Termination) -> Self {
        let mitsuba = settings.max_depth.unwrap_or(u32::MAX);
        // N scattering events allowed = vertices 0..N reachable = Mitsuba max_depth N + 1.
        let cut = termination.max_bounces().map_or(u32::MAX, |n| n.saturating_add(1));
        let at_hit = termination.at_hit();
        PathIntegrator { settings, max_depth: mitsuba.min(cut), termination, at_hit }
    }

    pub fn termination(&self) -> &Termination {
        &self.termination
    }

    /// MIS weight of emission found by a BSDF-sampled (non-delta) ray.
    #[inline]
    fn bsdf_hit_weight(&self, bsdf_pdf: f32, light_pdf: f32) -> f32 {
        match self.settings.sampling {
            Sampling::Mis => power_heuristic(bsdf_pdf, light_pdf),
            Sampling::Bsdf => 1.0,
            // Light sampling already counted it, unless the light can't be sampled at all.
            Sampling::Light => {
                if light_pdf > 0.0 {
                    0.0
                } else {
                    1.0
                }
            }
        }
    }

    /// Applies the policy to the ray `b` is about to trace from `from`. None: the path ends
    /// (recorded in the stats). Otherwise `b` carries the 1/q, any further copies are on the
    /// stack, and the result says whether the ray still has to be traced (`Pending`) or was
    /// traced already for the copies to share.
    #[inline(always)]
    fn decide(&self, scene: &Scene, b: &mut Branch, from: Option<Scatter>, cx: &mut SampleCtx) -> Option<Arrival> {
        let v = Vertex {
            depth: b.depth,
            throughput: b.throughput,
            eta2: b.eta2,
            pixel: cx.pixel,
            direction: b.ray.d,
            breadth: b.breadth,
            from,
        };
        let (q, key) = self.termination.factor_keyed(&v, cx.records.is_some());
        // With decisions at hits, the counters count those.
        if b.depth >= 1 && !self.at_hit {
            cx.stats.decisions += 1;
            cx.stats.decision_q_sum += q as f64;
        }
        let n = branch_count(q, &mut b.sampler);
        // A policy that decides at hits records there.
        let record = cx.records.is_some() && !self.at_hit;
        if n == 0 {
            cx.stats.end(End::Roulette, b.depth);
            if record {
                self.open_record(b, &v, q, 0, key, cx);
            }
            return None;
        }
        if !self.survive(b, q, cx) {
            return None;
        }
        if record {
            self.open_record(b, &v, q, n, key, cx);
        }
        if n > 1 {
            return Some(self.split(scene, b, n, cx));
        }
        Some(Arrival::Pending)
    }

    /// A decision at the vertex `at` describes, which `b`'s ray reached (a policy that decides
    /// at hits): false, the path ends there; otherwise `b` carries the 1/q and n − 1 copies
    /// that shade `found` again (with the blend number `u`) are on the stack.
    #[inline(never)]
    fn decide_at_hit(
        &self,
        b: &mut Branch,
        at: Scatter,
        found: &SurfaceInteraction,
        u: f32,
        cx: &mut SampleCtx,
    ) -> bool {
        let v = Vertex {
            depth: b.depth,
            throughput: b.throughput,
            eta2: b.eta2,
            pixel: cx.pixel,
            direction: b.ray.d,
            breadth: b.breadth,
            from: Some(at),
        };
        let (q, key) = self.termination.hit_factor_keyed(&v);
        cx.stats.decisions += 1;
        cx.stats.decision_q_sum += q as f64;
        let n = branch_count(q, &mut b.sampler);
        let record = cx.records.is_some();
        if n == 0 {
            cx.stats.end(End::Roulette, b.depth);
            if record {
                self.open_record(b, &v, q, 0, key, cx);
            }
            return false;
        }
        if !self.survive(b, q, cx) {
            return false;
        }
        if record {
            self.open_record(b, &v, q, n, key, cx);
        }
        for j in 1..n {
            let copy = self.copy(b, j, b.sampler.branch(b.depth, HIT_BRANCH + j), cx);
            cx.scratch.stack.push((copy, Arrival::Decided { si: *found, u }));
        }
        if PATH_STATS {
            cx.stats.splits += (n - 1) as u64;
        }
        true
    }

    /// A surviving decision's weight: `b` carries the 1/q (false: its throughput is zero, and
    /// the path ends, recorded in the stats).
    #[inline(always)]
    fn survive(&self, b: &mut Branch, q: f32, cx: &mut SampleCtx) -> bool {
        b.breadth *= q;
        if q != 1.0 {
            b.throughput /= q;
            if PATH_STATS && q < 1.0 {
                let w = 1.0 / q as f64;
                cx.stats.roulette_survivals += 1;
                cx.stats.roulette_weight_sum += w;
                cx.stats.roulette_weight_max = cx.stats.roulette_weight_max.max(w);
            }
        }
        if max_comp(b.throughput) <= 0.0 {
            cx.stats.end(End::Absorb, b.depth);
            return false;
        }
        true
    }

    /// Opens the record of `b`'s continuation (the first of the decision's n), which its
    /// subtree will fill (at the vertex `v.from` describes: the one the ray leaves, or with
    /// decisions at hits the one it reached).
    #[cold]
    fn open_record(&self, b: &mut Branch, v: &Vertex, q: f32, n: u32, key: u32, cx: &mut SampleCtx) {
        let (position, normal) = match &v.from {
            Some(f) => (f.si.p, f.si.frame.n),
            None => (b.ray.o, Vec3::ZERO),
        };
        let rec = VertexRecord {
            pixel: cx.pixel,
            depth: b.depth,
            position,
            normal,
            direction: b.ray.d,
            throughput: v.throughput,
            q,
            n,
            branch: 0,
            radiance: Color::ZERO,
            rays: 0,
            key,
        };
        cx.scratch.records.push(OpenRecord { rec, parent: b.record, gathered: Color::ZERO });
        b.record = (cx.scratch.records.len() - 1) as u32;
    }

    /// Traces `b`'s ray once and pushes n − 1 copies that share its intersection, each with
    /// its own stream.
    #[inline(never)]
    fn split(&self, scene: &Scene, b: &Branch, n: u32, cx: &mut SampleCtx) -> Arrival {
        self.count_ray(b, cx);
        let arrival = match scene.intersect(&b.ray, b.tmax) {
            Some(si) => Arrival::Hit(si),
            None => Arrival::Miss,
        };
        for j in 1..n {
            let copy = self.copy(b, j, b.sampler.branch(b.depth, j), cx);
            cx.scratch.stack.push((copy, arrival));
        }
        if PATH_STATS {
            cx.stats.splits += (n - 1) as u64;
        }
        arrival
    }

    /// The `j`-th copy of `b` made by a decision, drawing from `sampler`. Each copy fills a
    /// record of its own (what it brings back, what it costs), right after the decision's
    /// first (the trainer reads a decision's copies together).
    fn copy(&self, b: &Branch, j: u32, sampler: Sampler, cx: &mut SampleCtx) -> Branch {
        let mut copy = Branch { sampler, ..b.clone() };
        if b.record != NO_RECORD {
            let mut r = cx.scratch.records[b.record as usize];
            r.rec.branch = j;
            r.rec.rays = 0;
            r.gathered = Color::ZERO;
            cx.scratch.records.push(r);
            copy.record = (cx.scratch.records.len() - 1) as u32;
        }
        copy
    }

    #[inline]
    fn count_ray(&self, b: &Branch, cx: &mut SampleCtx) {
        cx.stats.rays += 1;
        if b.record != NO_RECORD {
            cx.scratch.records[b.record as usize].rec.rays += 1;
        }
    }

    #[inline]
    fn gather(&self, result: &mut Color, c: Color, b: &Branch, cx: &mut SampleCtx) {
        *result += c;
        if b.record != NO_RECORD {
            cx.scratch.records[b.record as usize].gathered += c;
        }
    }

    /// Follows one branch to its end; new branches from splitting go onto the stack.
    fn trace(&self, scene: &Scene, mut b: Branch, mut arrival: Arrival, cx: &mut SampleCtx) -> Color {
        let mut result = Color::ZERO;
        loop {
            // A copy of a decision at this hit has the hit's emission, and its blend number.
            let (si, decided) = match arrival {
                Arrival::Decided { si, u } => (si, Some(u)),
                Arrival::Pending | Arrival::Hit(_) | Arrival::Miss => {
                    let hit = match arrival {
                        Arrival::Pending => {
                            self.count_ray(&b, cx);
                            scene.intersect(&b.ray, b.tmax)
                        }
                        // Every way through the loop below sets `arrival` again or returns.
                        Arrival::Hit(si) => Some(si),
                        Arrival::Miss | Arrival::Decided { .. } => None,
                    };
                    if b.sigma_t != Color::ZERO {
                        b.throughput *= transmittance(b.sigma_t, hit.as_ref().map_or(f32::INFINITY, |si| si.t));
                    }
                    let Some(si) = hit else {
                        let c = b.throughput * self.environment(scene, &b);
                        self.gather(&mut result, c, &b, cx);
                        cx.stats.end(End::Escape, b.depth);
                        return result;
                    };
                    let c = b.throughput * self.emission(scene, &b, &si, -b.ray.d);
                    self.gather(&mut result, c, &b, cx);
                    if b.depth + 1 >= self.max_depth {
                        cx.stats.end(End::Cutoff, b.depth);
                        return result;
                    }
                    (si, None)
                }
            };
            let wo = -b.ray.d;
            // The hit as found, for the copies of a decision at it (shading changes `si`).
            let found = if self.at_hit && decided.is_none() { Some(si) } else { None };
            let mut si = si;
            let material = scene.material(&si);
            // A blend shows one of its halves, chosen here (a random number only for blends).
            let mut u_blend = 0.0;
            let material = if material.needs_choice() {
                u_blend = decided.unwrap_or_else(|| b.sampler.next_1d());
                material.choose(&si, u_blend)
            } else {
                material
            };
            let shape = &scene.shapes[si.shape as usize];
            // A constant material's BSDF is used where it lies; others are evaluated here.
            let shaded;
            let bsdf: &Bsdf = if material.is_constant() {
                &material.bsdf
            } else {
                shaded = material.shade(&mut si, wo, shape);
                &shaded
            };
            let flags = bsdf.flags();
            let wo_local = si.frame.to_local(wo);
            if let Some(found) = &found {
                if flags.has_smooth() {
                    let at = Scatter { si: &si, wo, flags, sampled: BsdfFlags::NONE, bsdf, wo_local };
                    if !self.decide_at_hit(&mut b, at, found, u_blend, cx) {
                        return result;
                    }
                }
            }
            if flags.has_smooth() && self.settings.sampling != Sampling::Bsdf {
                let rays = cx.stats.rays;
                let c = b.throughput * self.direct(scene, &si, bsdf, wo_local, b.sigma_t, &mut b.sampler, cx.stats);
                if b.record != NO_RECORD {
                    cx.scratch.records[b.record as usize].rec.rays += (cx.stats.rays - rays) as u32;
                }
                self.gather(&mut result, c, &b, cx);
            }

            // Delta lobes traced by count instead of chosen at random (`--dielectric split`).
            if flags.is_delta_only() {
                let at = Scatter { si: &si, wo, flags, sampled: BsdfFlags::NONE, bsdf, wo_local };
                if let Some(counts) = self.termination.lobe_counts(&at, b.depth, b.lobe_splits) {
                    let lobes = at.delta_lobes();
                    let mut children = 0u32;
                    for (l, &c) in lobes.iter().zip(&counts) {
                        if c.is_nan() || c <= 0.0 || l.prob <= 0.0 || l.weight == Color::ZERO {
                            continue;
                        }
                        for _ in 0..branch_count(c, &mut b.sampler) {
                            let sampler = match children {
                                0 => b.sampler.clone(),
                                k => b.sampler.branch(b.depth, LOBE_BRANCH + k),
                            };
                            if children > 0 && PATH_STATS {
                                cx.stats.splits += 1;
                            }
                            children += 1;
                            let wi = si.frame.to_world(l.wi);
                            let mut child = Branch {
                                sigma_t: scene.medium_after(b.sigma_t, &si, wi),
                                ray: si.spawn_ray(wi),
                                tmax: f32::INFINITY,
                                throughput: b.throughput * l.weight / c,
                                eta2: b.eta2 * l.eta * l.eta,
                                depth: b.depth + 1,
                                prev: Some(Prev { p: si.p, bsdf_pdf: l.prob, delta: true }),
                                lobe_splits: b.lobe_splits + 1,
                                breadth: b.breadth,
                                sampler,
                                record: b.record,
                            };
                            let from = Scatter { sampled: l.flags, ..at };
                            if let Some(a) = self.decide(scene, &mut child, Some(from), cx) {
                                cx.scratch.stack.push((child, a));
                            }
                        }
                    }
                    if children == 0 {
                        cx.stats.end(End::Absorb, b.depth);
                    }
                    return result;
                }
            }

            // BSDF sampling.
            let u1 = b.sampler.next_1d();
            let u2 = b.sampler.next_2d();
            let Some(bs) = bsdf.sample(wo_local, u1, u2) else {
                cx.stats.end(End::Absorb, b.depth);
                return result;
            };
            let wi = si.frame.to_world(bs.wi);
            b.throughput *= bs.weight;
            b.eta2 *= bs.eta * bs.eta;
            b.prev = Some(Prev { p: si.p, bsdf_pdf: bs.pdf, delta: bs.is_delta() });
            b.ray = si.spawn_ray(wi);
            b.sigma_t = scene.medium_after(b.sigma_t, &si, wi);
            b.tmax = f32::INFINITY;
            b.depth += 1;
            let from = Scatter { si: &si, wo, flags, sampled: bs.flags, bsdf, wo_local };
            match self.decide(scene, &mut b, Some(from), cx) {
                Some(a) => arrival = a,
                None => return result,
            }
        }
    }

    /// Radiance of the infinite lights along an escaped ray, MIS-weighted against light sampling.
    fn environment(&self, scene: &Scene, b: &Branch) -> Color {
        if scene.infinite_lights.is_empty() || (self.settings.hide_emitters && b.depth == 0) {
            return Color::ZERO;
        }
        let mut total = Color::ZERO;
        for &l in &scene.infinite_lights {
            let light = &scene.lights[l as usize];
            let le = light.le(&b.ray);
            if le == Color::ZERO {
                continue;
            }
            let w = match b.prev {
                Some(p) if !p.delta => {
                    let pdf = light.pdf_li(&scene.shapes, &LightCtx::at(p.p), b.ray.d, None);
                    self.bsdf_hit_weight(p.bsdf_pdf, scene.light_pmf(l) * pdf)
                }
                _ => 1.0,
            };
            total += le * w;
        }
        total
    }

    /// Emission of an area light hit at `si`, MIS-weighted against light sampling.
    fn emission(&self, scene: &Scene, b: &Branch, si: &SurfaceInteraction, wo: Vec3) -> Color {
        let Some(l) = scene.shapes[si.shape as usize].light else { return Color::ZERO };
        if self.settings.hide_emitters && b.depth == 0 {
            return Color::ZERO;
        }
        let light = &scene.lights[l as usize];
        let le = light.emitted(si.frame.n, wo);
        if le == Color::ZERO {
            return le;
        }
        let w = match b.prev {
            Some(p) if !p.delta => {
                let em = scene.light_pmf(l) * light.pdf_li(&scene.shapes, &LightCtx::at(p.p), -wo, Some((si.p, si.ng)));
                self.bsdf_hit_weight(p.bsdf_pdf, em)
            }
            _ => 1.0,
        };
        le * w
    }

    /// Next-event estimation at a vertex with smooth lobes (not yet multiplied by throughput).
    #[allow(clippy::too_many_arguments)]
    fn direct(
        &self,
        scene: &Scene,
        si: &SurfaceInteraction,
        bsdf: &Bsdf,
        wo_local: Vec3,
        sigma_t: Color,
        sampler: &mut Sampler,
        stats: &mut PathStats,
    ) -> Color {
        let Some(distr) = &scene.light_distr else { return Color::ZERO };
        let (l, _) = distr.sample(sampler.next_1d());
        let u = sampler.next_2d();
        let light = &scene.lights[l];
        let Some(ls) = light.sample_li(&scene.shapes, &LightCtx::at(si.p), u) else { return Color::ZERO };
        if ls.li == Color::ZERO || ls.pdf <= 0.0 {
            return Color::ZERO;
        }
        let wi_local = si.frame.to_local(ls.wi);
        let f = bsdf.eval(wo_local, wi_local);
        if f == Color::ZERO {
            return Color::ZERO;
        }
        let (sray, stmax) = if ls.infinite {
            (si.spawn_ray(ls.wi), f32::INFINITY)
        } else {
            spawn_ray_to(si.p, si.p_error, si.ng, ls.p, ls.p_error, ls.n)
        };
        stats.shadow_rays += 1;
        stats.rays += 1;
        if scene.occluded(&sray, stmax) {
            return Color::ZERO;
        }
        // The shadow ray crosses no surface, so it stays in the medium it starts in.
        let sigma = scene.medium_after(sigma_t, si, ls.wi);
        let tr = if sigma == Color::ZERO {
            Color::ONE
        } else {
            transmittance(sigma, if ls.infinite { f32::INFINITY } else { (ls.p - si.p).length() })
        };
        let light_pdf = ls.pdf * distr.pmf(l);
        let w = if ls.delta || self.settings.sampling == Sampling::Light {
            1.0
        } else {
            power_heuristic(light_pdf, bsdf.pdf(wo_local, wi_local))
        };
        f * ls.li * tr * (w / light_pdf)
    }

    /// Closes the sample's decision records: each gets its subtree's radiance, relative to
    /// its branches' throughput, and its subtree's ray count.
    fn close_records(&self, cx: &mut SampleCtx) {
        let recs = &mut cx.scratch.records;
        for i in (0..recs.len()).rev() {
            let r = recs[i];
            if r.parent != NO_RECORD {
                let p = &mut recs[r.parent as usize];
                p.gathered += r.gathered;
                p.rec.rays += r.rec.rays;
            }
        }
        if let Some(out) = cx.records.as_deref_mut() {
            for r in recs.iter() {
                let mut rec = r.rec;
                // The continuation carried throughput T/q: L = gathered · q / T, per channel.
                for c in 0..3 {
                    let t = rec.throughput[c];
                    rec.radiance[c] = if t > 0.0 { r.gathered[c] * rec.q / t } else { 0.0 };
                }
                out.push(rec);
            }
        }
        recs.clear();
    }
}

impl Integrator for PathIntegrator {
    fn sampler_kind(&self) -> crate::sampler::SamplerKind {
        self.settings.sampler
    }

    fn li(&self, scene: &Scene, ray: Ray, tmax: f32, sampler: &mut Sampler, cx: &mut SampleCtx) -> Color {
        let mut result = Color::ZERO;
        cx.scratch.stack.clear();
        cx.scratch.records.clear();
        let mut root = Branch {
            ray,
            tmax,
            throughput: Color::ONE,
            eta2: 1.0,
            depth: 0,
            prev: None,
            lobe_splits: 0,
            breadth: 1.0,
            sampler: sampler.clone(),
            record: NO_RECORD,
            sigma_t: Color::ZERO,
        };
        if let Some(a) = self.decide(scene, &mut root, None, cx) {
            result += self.trace(scene, root, a, cx);
        }
        while let Some((b, a)) = cx.scratch.stack.pop() {
            result += self.trace(scene, b, a, cx);
        }
        if cx.records.is_some() {
            self.close_records(cx);
        }
        if !is_finite3(result) {
            cx.stats.nonfinite += 1;
        }
        result
    }

    fn learns(&self) -> bool {
        self.termination.wants_records()
    }

    fn end_pass(&self, records: &[VertexRecord]) {
        if let Some(l) = self.termination.learner() {
            l.end_pass(records);
        }
    }
}
