//! The path tracer: next-event estimation and BSDF sampling combined by multiple importance
//! sampling (power heuristic), structured like Mitsuba 3's `path` integrator so that images
//! agree in expectation: emission at a vertex, then (if another bounce is allowed) light
//! sampling, BSDF sampling, and the termination decision.
//!
//! Depth follows Mitsuba: vertex 0 is the first surface the camera sees; `max_depth = 1`
//! shows emitters only, `max_depth = 2` adds direct light, −1 is unbounded.

pub mod termination;

use crate::geometry::SurfaceInteraction;
use crate::geometry::{spawn_ray_to, Ray};
use crate::math::{is_finite3, max_comp, power_heuristic, Color};
use crate::sampler::Sampler;
use crate::scene::DielectricMode;
use crate::scene::{Sampling, Scene};
use termination::{PathState, Termination};

/// Whether paths are counted (how they end, their lengths, roulette weights, splits). Only the
/// `no-path-stats` feature turns it off, to measure what the counting costs (BENCHMARKS.md).
pub const PATH_STATS: bool = !cfg!(feature = "no-path-stats");

/// Bins of the path-length histogram (the last collects everything longer).
pub const HIST_BINS: usize = 65;

/// Why a path ended.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum End {
    Escape,
    Absorb,
    Roulette,
    Cutoff,
}

/// Counters of one thread's work, merged at the end of a render.
#[derive(Clone, Debug)]
pub struct PathStats {
    pub samples: u64,
    pub rays: u64,
    pub shadow_rays: u64,
    pub nonfinite: u64,
    pub ended: [u64; 4],
    /// Number of scattering events per path.
    pub length_hist: [u64; HIST_BINS],
    /// Sum of scattering events over all paths (exact, unlike the capped histogram).
    pub length_sum: u64,
    pub roulette_weight_sum: f64,
    pub roulette_weight_max: f64,
    pub roulette_survivals: u64,
    /// Extra continuations created by splitting (primary-hit and dielectric).
    pub splits: u64,
}

impl Default for PathStats {
    fn default() -> Self {
        PathStats {
            samples: 0,
            rays: 0,
            shadow_rays: 0,
            nonfinite: 0,
            ended: [0; 4],
            length_hist: [0; HIST_BINS],
            length_sum: 0,
            roulette_weight_sum: 0.0,
            roulette_weight_max: 0.0,
            roulette_survivals: 0,
            splits: 0,
        }
    }
}

impl PathStats {
    pub fn merge(&mut self, o: &PathStats) {
        self.samples += o.samples;
        self.rays += o.rays;
        self.shadow_rays += o.shadow_rays;
        self.nonfinite += o.nonfinite;
        for i in 0..4 {
            self.ended[i] += o.ended[i];
        }
        for i in 0..HIST_BINS {
            self.length_hist[i] += o.length_hist[i];
        }
        self.length_sum += o.length_sum;
        self.roulette_weight_sum += o.roulette_weight_sum;
        self.roulette_weight_max = self.roulette_weight_max.max(o.roulette_weight_max);
        self.roulette_survivals += o.roulette_survivals;
        self.splits += o.splits;
    }

    #[inline]
    fn end(&mut self, why: End, bounces: u32) {
        if !PATH_STATS {
            return;
        }
        self.ended[why as usize] += 1;
        self.length_hist[(bounces as usize).min(HIST_BINS - 1)] += 1;
        self.length_sum += bounces as u64;
    }

    pub fn paths(&self) -> u64 {
        self.ended.iter().sum()
    }

    pub fn mean_path_length(&self) -> f64 {
        self.length_sum as f64 / self.paths().max(1) as f64
    }
}

/// Where the previous vertex was, for MIS when a BSDF-sampled ray finds an emitter.
#[derive(Clone, Copy)]
struct Prev {
    p: crate::math::Vec3,
    bsdf_pdf: f32,
    delta: bool,
}

/// One path (or one branch of a split path) in flight.
#[derive(Clone, Copy)]
pub struct Branch {
    ray: Ray,
    tmax: f32,
    throughput: Color,
    eta2: f32,
    depth: u32,
    prev: Option<Prev>,
    /// Dielectric events split so far on this branch.
    glass_splits: u32,
    /// A branch created by splitting at a vertex resumes there (after its emission).
    resume: Option<SurfaceInteraction>,
}

pub struct PathIntegrator<'a> {
    pub scene: &'a Scene,
    /// Vertex index at which paths stop (Mitsuba's max_depth, combined with any cutoff).
    pub max_depth: u32,
    pub hide_emitters: bool,
    pub sampling: Sampling,
    pub termination: Termination,
    pub dielectric: DielectricMode,
}

/// Scratch space reused across samples (the stack of pending branches).
#[derive(Default)]
pub struct Scratch {
    stack: Vec<Branch>,
}

impl<'a> PathIntegrator<'a> {
    pub fn new(scene: &'a Scene) -> Self {
        let s = &scene.integrator;
        let mitsuba = s.max_depth.unwrap_or(u32::MAX);
        // N scattering events allowed = vertices 0..N reachable = Mitsuba max_depth N + 1.
        let cut = s.termination.max_bounces.map_or(u32::MAX, |n| n.saturating_add(1));
        PathIntegrator {
            scene,
            max_depth: mitsuba.min(cut),
            hide_emitters: s.hide_emitters,
            sampling: s.sampling,
            termination: s.termination.clone(),
            dielectric: s.dielectric,
        }
    }

    /// MIS weight of emission found by a BSDF-sampled (non-delta) ray.
    #[inline]
    fn bsdf_hit_weight(&self, bsdf_pdf: f32, light_pdf: f32) -> f32 {
        match self.sampling {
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

    /// Radiance arriving along a camera ray.
    pub fn li(&self, camera_ray: Ray, tmax: f32, sampler: &mut Sampler, stats: &mut PathStats) -> Color {
        let mut scratch = Scratch::default();
        self.li_with(camera_ray, tmax, sampler, stats, &mut scratch)
    }

    pub fn li_with(
        &self,
        camera_ray: Ray,
        tmax: f32,
        sampler: &mut Sampler,
        stats: &mut PathStats,
        scratch: &mut Scratch,
    ) -> Color {
        let mut result = Color::ZERO;
        scratch.stack.clear();
        scratch.stack.push(Branch {
            ray: camera_ray,
            tmax,
            throughput: Color::ONE,
            eta2: 1.0,
            depth: 0,
            prev: None,
            glass_splits: 0,
            resume: None,
        });
        while let Some(b) = scratch.stack.pop() {
            result += self.trace(b, sampler, stats, &mut scratch.stack);
        }
        if !is_finite3(result) {
            stats.nonfinite += 1;
        }
        result
    }

    /// Follows one branch to its end; new branches from splitting go onto `stack`.
    fn trace(&self, mut b: Branch, sampler: &mut Sampler, stats: &mut PathStats, stack: &mut Vec<Branch>) -> Color {
        let scene = self.scene;
        let mut result = Color::ZERO;
        loop {
            let (si, resumed) = match b.resume.take() {
                Some(si) => (si, true),
                None => {
                    stats.rays += 1;
                    match scene.intersect(&b.ray, b.tmax) {
                        Some(si) => (si, false),
                        None => {
                            result += b.throughput * self.environment(&b);
                            stats.end(End::Escape, b.depth);
                            return result;
                        }
                    }
                }
            };
            let wo = -b.ray.d;
            if !resumed {
                result += b.throughput * self.emission(&b, &si, wo);
            }
            if b.depth + 1 >= self.max_depth {
                stats.end(End::Cutoff, b.depth);
                return result;
            }
            // Splitting before this vertex's work: n = ⌊q + ξ⌋ copies, each weighted 1/q.
            let q = self.termination.split_factor(b.depth);
            if q > 1.0 && !resumed {
                let n = (q + sampler.next_1d()).floor() as u32;
                if n == 0 {
                    stats.end(End::Roulette, b.depth);
                    return result;
                }
                b.throughput /= q;
                for _ in 1..n {
                    stack.push(Branch { resume: Some(si), ..b });
                }
                if PATH_STATS {
                    stats.splits += (n - 1) as u64;
                }
            }

            let bsdf = scene.bsdf_of(&si);
            let wo_local = si.frame.to_local(wo);
            if !bsdf.is_delta() && self.sampling != Sampling::Bsdf {
                result += b.throughput * self.direct(&si, bsdf, wo_local, sampler, stats);
            }

            // Dielectric splitting: both lobes, each with its full weight, no randomness.
            if let DielectricMode::Split(k) = self.dielectric {
                if b.glass_splits < k && is_dielectric(bsdf) {
                    let lobes = bsdf.delta_lobes(wo_local);
                    let mut first = true;
                    for l in lobes.iter().filter(|l| l.prob > 0.0 && l.weight != Color::ZERO) {
                        let wi = si.frame.to_world(l.wi);
                        let mut nb = Branch {
                            ray: si.spawn_ray(wi),
                            tmax: f32::INFINITY,
                            throughput: b.throughput * l.weight,
                            eta2: b.eta2 * l.eta * l.eta,
                            depth: b.depth,
                            prev: Some(Prev { p: si.p, bsdf_pdf: l.prob, delta: true }),
                            glass_splits: b.glass_splits + 1,
                            resume: None,
                        };
                        let state = PathState {
                            depth: b.depth,
                            throughput: nb.throughput,
                            eta2: nb.eta2,
                            albedo: self.albedo(bsdf, wo_local),
                            bsdf_weight: l.weight,
                        };
                        if !self.roulette(&state, &mut nb.throughput, sampler, stats) {
                            continue;
                        }
                        nb.depth += 1;
                        if first {
                            first = false;
                        } else if PATH_STATS {
                            stats.splits += 1;
                        }
                        stack.push(nb);
                    }
                    if first {
                        stats.end(End::Absorb, b.depth + 1);
                    }
                    return result;
                }
            }

            // BSDF sampling.
            let u1 = sampler.next_1d();
            let u2 = sampler.next_2d();
            let Some(bs) = bsdf.sample(wo_local, u1, u2) else {
                stats.end(End::Absorb, b.depth);
                return result;
            };
            let wi = si.frame.to_world(bs.wi);
            b.throughput *= bs.weight;
            b.eta2 *= bs.eta * bs.eta;
            b.prev = Some(Prev { p: si.p, bsdf_pdf: bs.pdf, delta: bs.delta });
            b.ray = si.spawn_ray(wi);
            b.tmax = f32::INFINITY;
            let state = PathState {
                depth: b.depth,
                throughput: b.throughput,
                eta2: b.eta2,
                albedo: self.albedo(bsdf, wo_local),
                bsdf_weight: bs.weight,
            };
            if !self.roulette(&state, &mut b.throughput, sampler, stats) {
                return result;
            }
            b.depth += 1;
        }
    }

    #[inline]
    fn albedo(&self, bsdf: &crate::bsdf::Bsdf, wo_local: crate::math::Vec3) -> Color {
        if self.termination.needs_albedo() {
            bsdf.albedo(wo_local)
        } else {
            Color::ZERO
        }
    }

    /// Plays the termination rule; false when the path ends (recorded in stats).
    #[inline]
    fn roulette(
        &self,
        state: &PathState,
        throughput: &mut Color,
        sampler: &mut Sampler,
        stats: &mut PathStats,
    ) -> bool {
        let q = self.termination.survival(state);
        if q < 1.0 {
            if sampler.next_1d() >= q {
                stats.end(End::Roulette, state.depth + 1);
                return false;
            }
            *throughput /= q;
            if PATH_STATS {
                let w = 1.0 / q as f64;
                stats.roulette_survivals += 1;
                stats.roulette_weight_sum += w;
                stats.roulette_weight_max = stats.roulette_weight_max.max(w);
            }
        }
        if max_comp(*throughput) <= 0.0 {
            stats.end(End::Absorb, state.depth + 1);
            return false;
        }
        true
    }

    /// Environment radiance for an escaped ray, MIS-weighted against light sampling.
    fn environment(&self, b: &Branch) -> Color {
        let scene = self.scene;
        let Some(env) = scene.environment else { return Color::ZERO };
        if self.hide_emitters && b.depth == 0 {
            return Color::ZERO;
        }
        let le = match scene.lights[env as usize] {
            crate::lights::Light::Constant { radiance } => radiance,
            _ => Color::ZERO,
        };
        let w = match b.prev {
            Some(p) if !p.delta => self.bsdf_hit_weight(p.bsdf_pdf, scene.light_pmf(env) * crate::math::INV_4PI),
            _ => 1.0,
        };
        le * w
    }

    /// Emission of an area light hit at `si`, MIS-weighted against light sampling.
    fn emission(&self, b: &Branch, si: &SurfaceInteraction, wo: crate::math::Vec3) -> Color {
        let scene = self.scene;
        let Some(l) = scene.shapes[si.shape as usize].light else { return Color::ZERO };
        if self.hide_emitters && b.depth == 0 {
            return Color::ZERO;
        }
        let light = &scene.lights[l as usize];
        let le = light.emitted(si.frame.n, wo);
        if le == Color::ZERO {
            return le;
        }
        let w = match b.prev {
            Some(p) if !p.delta => {
                let em = scene.light_pmf(l) * light.pdf(&scene.shapes, p.p, si.p, si.ng);
                self.bsdf_hit_weight(p.bsdf_pdf, em)
            }
            _ => 1.0,
        };
        le * w
    }

    /// Next-event estimation at a non-delta vertex (not yet multiplied by throughput).
    fn direct(
        &self,
        si: &SurfaceInteraction,
        bsdf: &crate::bsdf::Bsdf,
        wo_local: crate::math::Vec3,
        sampler: &mut Sampler,
        stats: &mut PathStats,
    ) -> Color {
        let scene = self.scene;
        let Some(distr) = &scene.light_distr else { return Color::ZERO };
        let (l, _) = distr.sample(sampler.next_1d());
        let u = sampler.next_2d();
        let light = &scene.lights[l];
        let Some(ls) = light.sample(&scene.shapes, si.p, u) else { return Color::ZERO };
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
        let light_pdf = ls.pdf * distr.pmf(l);
        let w = if ls.delta || self.sampling == Sampling::Light {
            1.0
        } else {
            power_heuristic(light_pdf, bsdf.pdf(wo_local, wi_local))
        };
        f * ls.li * (w / light_pdf)
    }
}

fn is_dielectric(b: &crate::bsdf::Bsdf) -> bool {
    matches!(b, crate::bsdf::Bsdf::Single(crate::bsdf::Bxdf::Dielectric(_) | crate::bsdf::Bxdf::ThinDielectric(_)))
}
