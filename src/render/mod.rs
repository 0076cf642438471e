//! The render driver: passes over 16×16 tiles, tiles in parallel with rayon, no locks in the
//! per-ray path. Each tile accumulates into its own buffer and tiles are merged in a fixed
//! order, and every random number is a function of (seed, pixel, sample, dimension), so the
//! image is bit-identical for any thread count. An interrupt stops at the next tile; every
//! pixel keeps the samples it has (the film counts samples per pixel).

pub mod progress;

use crate::film::Film;
use crate::integrator::{PathIntegrator, PathStats, Scratch};
use crate::math::{is_finite3, Vec2};
use crate::sampler::Sampler;
use crate::scene::Scene;
use rayon::prelude::*;
use std::sync::atomic::{AtomicBool, AtomicU64, Ordering};
use std::time::Instant;

pub const TILE: u32 = 16;

#[cfg(test)]
mod tests {
    #[test]
    fn passes_cover_every_sample_once_starting_small() {
        for spp in [1u32, 2, 3, 7, 8, 64, 100, 1000, 1 << 20] {
            let p = super::passes(spp);
            assert_eq!(p[0], (0, 1));
            assert!(p.windows(2).all(|w| w[0].1 == w[1].0), "{spp}: {p:?}");
            assert_eq!(p.last().unwrap().1, spp);
            let chunk = spp.div_ceil(8);
            assert!(p.iter().all(|&(a, b)| b > a && b - a <= chunk.max(1)));
            assert!(p.len() <= 8 + 1 + chunk.max(1).ilog2() as usize, "{spp}: {} passes", p.len());
        }
    }
}

#[derive(Clone, Debug, Default)]
pub struct RenderOptions {
    pub spp: u32,
    pub seed: u64,
    /// Worker threads (None: all cores).
    pub threads: Option<usize>,
    /// Show progress on stderr.
    pub progress: bool,
}

pub struct RenderOutput {
    pub film: Film,
    pub stats: PathStats,
    pub seconds: f64,
    pub interrupted: bool,
    /// Samples per pixel requested.
    pub spp: u32,
}

/// Set by the Ctrl-C handler; a render polls it between tiles.
pub static INTERRUPT: AtomicBool = AtomicBool::new(false);

struct TileResult {
    idx: Vec<usize>,
    sum: Vec<[f64; 3]>,
    sum_sq: Vec<[f64; 3]>,
    count: Vec<u32>,
    stats: PathStats,
}

/// Splits spp into passes of 1, 2, 4, … samples per pixel, then chunks of spp/8: few large
/// passes keep the idle tail at the end of each pass small, and the small first ones give
/// every pixel samples early, so that an interrupted render has a whole image.
fn passes(spp: u32) -> Vec<(u32, u32)> {
    let chunk = spp.div_ceil(8).max(1);
    let mut v = Vec::new();
    let (mut s, mut n) = (0u32, 1u32);
    while s < spp {
        let k = n.min(chunk).min(spp - s);
        v.push((s, s + k));
        s += k;
        n = n.saturating_mul(2);
    }
    v
}

pub fn render(scene: &Scene, opts: &RenderOptions) -> RenderOutput {
    let run = || render_inner(scene, opts);
    match opts.threads {
        Some(t) => rayon::ThreadPoolBuilder::new()
            .num_threads(t)
            .build()
            .map(|pool| pool.install(run))
            .unwrap_or_else(|_| run()),
        None => run(),
    }
}

fn render_inner(scene: &Scene, opts: &RenderOptions) -> RenderOutput {
    let mut acc = Accumulator::new(scene);
    let total = scene.camera.width as u64 * scene.camera.height as u64 * opts.spp as u64;
    let progress = progress::Progress::new(total, opts.progress);
    let start = Instant::now();
    let mut interrupted = false;
    for (s0, s1) in passes(opts.spp) {
        if !acc.pass(opts.seed, s0, s1, Some(&progress)) {
            interrupted = true;
            break;
        }
    }
    progress.finish();
    RenderOutput {
        film: acc.film,
        stats: acc.stats,
        seconds: start.elapsed().as_secs_f64(),
        interrupted,
        spp: opts.spp,
    }
}

/// A film being filled pass by pass: `render` uses it for its passes, `roulette study` for
/// its power-of-two schedule. Runs on the current rayon pool.
pub struct Accumulator<'a> {
    scene: &'a Scene,
    integrator: PathIntegrator<'a>,
    tiles: Vec<(u32, u32)>,
    done: AtomicU64,
    pub film: Film,
    pub stats: PathStats,
    /// Samples per pixel accumulated so far (the next pass starts at this sample index).
    pub spp: u32,
}

impl<'a> Accumulator<'a> {
    pub fn new(scene: &'a Scene) -> Self {
        let (w, h) = (scene.camera.width, scene.camera.height);
        let tiles: Vec<(u32, u32)> =
            (0..h.div_ceil(TILE)).flat_map(|ty| (0..w.div_ceil(TILE)).map(move |tx| (tx * TILE, ty * TILE))).collect();
        Accumulator {
            scene,
            integrator: PathIntegrator::new(scene),
            tiles,
            done: AtomicU64::new(0),
            film: Film::new(w, h),
            stats: PathStats::default(),
            spp: 0,
        }
    }

    /// Adds `n` more samples per pixel (sample indices continue from the last pass, so the
    /// passes together equal one render of the total). False if interrupted.
    pub fn add(&mut self, seed: u64, n: u32) -> bool {
        let s0 = self.spp;
        self.pass(seed, s0, s0.saturating_add(n), None)
    }

    fn pass(&mut self, seed: u64, s0: u32, s1: u32, progress: Option<&progress::Progress>) -> bool {
        let (scene, integrator, done) = (self.scene, &self.integrator, &self.done);
        let results: Vec<Option<TileResult>> = self
            .tiles
            .par_iter()
            .map(|&(x0, y0)| {
                if INTERRUPT.load(Ordering::Relaxed) {
                    return None;
                }
                let r = render_tile(scene, integrator, seed, x0, y0, s0, s1);
                if let Some(p) = progress {
                    let n = r.count.iter().map(|&c| c as u64).sum::<u64>() + r.stats.nonfinite;
                    p.update(done.fetch_add(n, Ordering::Relaxed) + n);
                }
                Some(r)
            })
            .collect();
        for r in results.into_iter().flatten() {
            self.film.merge(&r.idx, &r.sum, &r.sum_sq, &r.count);
            self.stats.merge(&r.stats);
        }
        self.spp = s1;
        !INTERRUPT.load(Ordering::Relaxed)
    }
}

fn render_tile(
    scene: &Scene,
    integrator: &PathIntegrator,
    seed: u64,
    x0: u32,
    y0: u32,
    s0: u32,
    s1: u32,
) -> TileResult {
    let cam = &scene.camera;
    let x1 = (x0 + TILE).min(cam.width);
    let y1 = (y0 + TILE).min(cam.height);
    let n = ((x1 - x0) * (y1 - y0)) as usize;
    let mut r = TileResult {
        idx: Vec::with_capacity(n),
        sum: vec![[0.0; 3]; n],
        sum_sq: vec![[0.0; 3]; n],
        count: vec![0; n],
        stats: PathStats::default(),
    };
    let mut k = 0;
    let mut scratch = Scratch::default();
    for y in y0..y1 {
        for x in x0..x1 {
            // An interrupt stops within a pixel's samples of this pass: the pixels done keep
            // them, the rest keep what earlier passes gave them.
            if INTERRUPT.load(Ordering::Relaxed) {
                r.idx.push((y * cam.width + x) as usize);
                k += 1;
                continue;
            }
            let pixel = y as u64 * cam.width as u64 + x as u64;
            r.idx.push(pixel as usize);
            for s in s0..s1 {
                let mut sampler = Sampler::new(seed, pixel, s as u64);
                let (offset, fw) = scene.filter.sample(sampler.next_2d());
                let pos = Vec2::new(x as f32 + 0.5, y as f32 + 0.5) + offset;
                let (ray, tmax) = cam.generate_ray(pos);
                let l = integrator.li_with(ray, tmax, &mut sampler, &mut r.stats, &mut scratch) * fw;
                r.stats.samples += 1;
                if !is_finite3(l) {
                    // Counted in stats.nonfinite by the integrator; never written to the image.
                    continue;
                }
                for c in 0..3 {
                    let v = l[c] as f64;
                    r.sum[k][c] += v;
                    r.sum_sq[k][c] += v * v;
                }
                r.count[k] += 1;
            }
            k += 1;
        }
    }
    r
}
