//! The path tracer: next-event estimation and BSDF sampling combined by multiple importance
//! sampling (power heuristic), structured like Mitsuba 3's `path` integrator so that images
//! agree in expectation: emission at a vertex, then (if another bounce is allowed) light
//! sampling, BSDF sampling, and the termination decision.
//!
//! Depth follows Mitsuba: vertex 0 is the first surface the camera sees; `max_depth = 1`
//! shows emitters only, `max_depth = 2` adds direct light, −1 is unbounded.

pub mod termination;

use crate::geometry::{spawn_ray_to, Ray};
use crate::math::{is_finite3, max_comp, power_heuristic, Color};
use crate::sampler::Sampler;
use crate::scene::{Sampling, Scene};
use termination::{MitsubaRoulette, PathState};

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
    pub roulette_weight_sum: f64,
    pub roulette_weight_max: f64,
    pub roulette_survivals: u64,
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
            roulette_weight_sum: 0.0,
            roulette_weight_max: 0.0,
            roulette_survivals: 0,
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
        self.roulette_weight_sum += o.roulette_weight_sum;
        self.roulette_weight_max = self.roulette_weight_max.max(o.roulette_weight_max);
        self.roulette_survivals += o.roulette_survivals;
    }

    #[inline]
    fn end(&mut self, why: End, bounces: u32) {
        self.ended[why as usize] += 1;
        self.length_hist[(bounces as usize).min(HIST_BINS - 1)] += 1;
    }

    pub fn paths(&self) -> u64 {
        self.ended.iter().sum()
    }

    pub fn mean_path_length(&self) -> f64 {
        let n = self.paths().max(1) as f64;
        self.length_hist.iter().enumerate().map(|(i, &c)| i as f64 * c as f64).sum::<f64>() / n
    }
}

/// Where the previous vertex was, for MIS when a BSDF-sampled ray finds an emitter.
#[derive(Clone, Copy)]
struct Prev {
    p: crate::math::Vec3,
    bsdf_pdf: f32,
    delta: bool,
}

pub struct PathIntegrator<'a> {
    pub scene: &'a Scene,
    pub max_depth: u32,
    pub hide_emitters: bool,
    pub sampling: Sampling,
    pub roulette: MitsubaRoulette,
}

impl<'a> PathIntegrator<'a> {
    pub fn new(scene: &'a Scene) -> Self {
        let s = &scene.integrator;
        PathIntegrator {
            scene,
            max_depth: s.max_depth.unwrap_or(u32::MAX),
            hide_emitters: s.hide_emitters,
            sampling: s.sampling,
            roulette: MitsubaRoulette { rr_depth: s.rr_depth },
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
        let scene = self.scene;
        let mut ray = camera_ray;
        let mut tmax = tmax;
        let mut throughput = Color::ONE;
        let mut eta2 = 1.0f32;
        let mut result = Color::ZERO;
        let mut prev: Option<Prev> = None;
        let mut depth = 0u32;
        loop {
            stats.rays += 1;
            let Some(si) = scene.intersect(&ray, tmax) else {
                if let Some(env) = scene.environment {
                    if !(self.hide_emitters && depth == 0) {
                        let le = match scene.lights[env as usize] {
                            crate::lights::Light::Constant { radiance } => radiance,
                            _ => Color::ZERO,
                        };
                        let w = match prev {
                            Some(p) if !p.delta => {
                                self.bsdf_hit_weight(p.bsdf_pdf, scene.light_pmf(env) * crate::math::INV_4PI)
                            }
                            _ => 1.0,
                        };
                        result += throughput * le * w;
                    }
                }
                stats.end(End::Escape, depth);
                break;
            };
            let wo = -ray.d;
            let shape = &scene.shapes[si.shape as usize];
            if let Some(l) = shape.light {
                if !(self.hide_emitters && depth == 0) {
                    let light = &scene.lights[l as usize];
                    let le = light.emitted(si.frame.n, wo);
                    if le != Color::ZERO {
                        let w = match prev {
                            Some(p) if !p.delta => {
                                let em = scene.light_pmf(l) * light.pdf(&scene.shapes, p.p, si.p, si.ng);
                                self.bsdf_hit_weight(p.bsdf_pdf, em)
                            }
                            _ => 1.0,
                        };
                        result += throughput * le * w;
                    }
                }
            }
            if depth + 1 >= self.max_depth {
                stats.end(End::Cutoff, depth);
                break;
            }
            let bsdf = scene.bsdf_of(&si);
            let wo_local = si.frame.to_local(wo);

            // Next-event estimation.
            if !bsdf.is_delta() && self.sampling != Sampling::Bsdf {
                if let Some(distr) = &scene.light_distr {
                    let (l, _) = distr.sample(sampler.next_1d());
                    let u = sampler.next_2d();
                    let light = &scene.lights[l];
                    if let Some(ls) = light.sample(&scene.shapes, si.p, u) {
                        let wi_local = si.frame.to_local(ls.wi);
                        let f = bsdf.eval(wo_local, wi_local);
                        if ls.li != Color::ZERO && ls.pdf > 0.0 && f != Color::ZERO {
                            let (sray, stmax) = if ls.infinite {
                                (si.spawn_ray(ls.wi), f32::INFINITY)
                            } else {
                                spawn_ray_to(si.p, si.p_error, si.ng, ls.p, ls.p_error, ls.n)
                            };
                            stats.shadow_rays += 1;
                            stats.rays += 1;
                            if !scene.occluded(&sray, stmax) {
                                let light_pdf = ls.pdf * distr.pmf(l);
                                let w = if ls.delta || self.sampling == Sampling::Light {
                                    1.0
                                } else {
                                    power_heuristic(light_pdf, bsdf.pdf(wo_local, wi_local))
                                };
                                result += throughput * f * ls.li * (w / light_pdf);
                            }
                        }
                    }
                }
            }

            // BSDF sampling.
            let u1 = sampler.next_1d();
            let u2 = sampler.next_2d();
            let Some(bs) = bsdf.sample(wo_local, u1, u2) else {
                stats.end(End::Absorb, depth);
                break;
            };
            let wi = si.frame.to_world(bs.wi);
            throughput *= bs.weight;
            eta2 *= bs.eta * bs.eta;
            prev = Some(Prev { p: si.p, bsdf_pdf: bs.pdf, delta: bs.delta });
            ray = si.spawn_ray(wi);
            tmax = f32::INFINITY;

            // Termination.
            let q = self.roulette.factor(&PathState { depth, throughput, eta2 });
            if q < 1.0 {
                if sampler.next_1d() >= q {
                    stats.end(End::Roulette, depth + 1);
                    break;
                }
                throughput /= q;
                let w = 1.0 / q as f64;
                stats.roulette_survivals += 1;
                stats.roulette_weight_sum += w;
                stats.roulette_weight_max = stats.roulette_weight_max.max(w);
            }
            if max_comp(throughput) <= 0.0 {
                stats.end(End::Absorb, depth + 1);
                break;
            }
            depth += 1;
        }
        if !is_finite3(result) {
            stats.nonfinite += 1;
        }
        result
    }
}
