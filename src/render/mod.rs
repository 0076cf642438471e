//! The render driver: `render(&scene, &integrator, &job, &mut film)` traces the job's sample
//! range over 16×16 tiles in parallel (rayon, on the caller's pool), with no locks in the
//! per-ray path. Each tile fills its own [`FilmTile`] and counters, merged in a fixed tile order,
//! and every random number is a function of (seed, pixel, sample, dimension), so the image is
//! bit-identical for any thread count. The caller's cancel flag stops the job within a pixel;
//! every pixel keeps the samples it has (the film counts samples per pixel). Progress is
//! reported to the caller's callback; the library draws nothing.

pub mod aov;
pub mod denoise;
pub mod learned;

use crate::film::{Film, FilmTile};
use crate::integrator::termination::VertexRecord;
use crate::integrator::{Integrator, PathStats, SampleCtx, Scratch};
use crate::math::{is_finite3, Vec2};
use crate::sampler::Sampler;
use crate::scene::Scene;
use rayon::prelude::*;
use std::ops::Range;
use std::sync::atomic::{AtomicBool, Ordering};

pub const TILE: u32 = 16;

/// What to render: the sample indices of every pixel, the seed, and the caller's cancel flag
/// and progress callback (called with the number of samples each finished tile added).
pub struct RenderJob<'a> {
    pub samples: Range<u32>,
    pub seed: u64,
    pub cancel: &'a AtomicBool,
    pub progress: &'a (dyn Fn(u64) + Sync),
    /// A resumed render: per pixel, the first sample index it still lacks (its samples of
    /// this job below that index are skipped).
    pub resume: Option<&'a [u32]>,
    /// With `resume`: the samples below a pixel's first missing one are traced again (their
    /// vertex records and counters count, as a learner that lost them needs) but not added to
    /// the film, which has them already.
    pub retrace: bool,
}

/// What one call of [`render`] did.
pub struct PassOutput {
    pub stats: PathStats,
    /// False when the cancel flag stopped it.
    pub completed: bool,
    /// The integrator's vertex records in tile order (empty unless it learns).
    pub records: Vec<VertexRecord>,
}

/// Runs `f` on a pool of `threads` workers (None: rayon's global pool, one per core).
pub fn in_pool<R: Send>(threads: Option<usize>, f: impl FnOnce() -> R + Send) -> R {
    match threads.and_then(|t| rayon::ThreadPoolBuilder::new().num_threads(t).build().ok()) {
        Some(pool) => pool.install(f),
        None => f(),
    }
}

/// The tiles of a width×height film, in the order their results are merged.
fn tiles(width: u32, height: u32) -> Vec<(u32, u32)> {
    (0..height.div_ceil(TILE)).flat_map(|ty| (0..width.div_ceil(TILE)).map(move |tx| (tx * TILE, ty * TILE))).collect()
}

/// Adds the job's samples of every pixel to `film` (same size as the camera's image).
pub fn render(scene: &Scene, integrator: &dyn Integrator, job: &RenderJob, film: &mut Film) -> PassOutput {
    let (mut out, tiles) = render_digested(scene, integrator, job, film, &Vec::new, &|all, r| all.append(r));
    let total: usize = tiles.iter().map(Vec::len).sum();
    out.records.reserve_exact(total);
    for t in tiles {
        out.records.extend(t);
    }
    out
}

/// Records a tile hands to its digest at a time (after the sample that reaches it): the
/// records stay in the worker's cache instead of piling up for the whole tile.
const RECORD_CHUNK: usize = 4096;

/// [`render`], with each tile's vertex records folded into a digest on the worker that made
/// them (`init` makes a tile's digest; `fold` takes the records so far, in order, and leaves
/// the vector empty; records stay tile-local: a learner can reduce them in parallel);
/// returns the digests in tile order (tiles a cancel skipped have none) and no records.
pub fn render_digested<T: Send>(
    scene: &Scene,
    integrator: &dyn Integrator,
    job: &RenderJob,
    film: &mut Film,
    init: &(dyn Fn() -> T + Sync),
    fold: &(dyn Fn(&mut T, &mut Vec<VertexRecord>) + Sync),
) -> (PassOutput, Vec<T>) {
    let cam = &scene.camera;
    debug_assert_eq!((film.width, film.height), (cam.width, cam.height));
    let learns = integrator.learns();
    let results: Vec<Option<(FilmTile, PathStats, T)>> = tiles(cam.width, cam.height)
        .par_iter()
        .map(|&(x0, y0)| {
            if job.cancel.load(Ordering::Relaxed) {
                return None;
            }
            let mut d = init();
            let mut fold_into = |r: &mut Vec<VertexRecord>| fold(&mut d, r);
            let (tile, stats) = render_tile(scene, integrator, job, x0, y0, learns, &mut fold_into);
            (job.progress)(stats.samples);
            Some((tile, stats, d))
        })
        .collect();
    let mut out = PassOutput { stats: PathStats::default(), completed: true, records: Vec::new() };
    let mut digests = Vec::with_capacity(results.len());
    for r in results {
        match r {
            Some((tile, stats, d)) => {
                film.merge_tile(&tile);
                out.stats.merge(&stats);
                digests.push(d);
            }
            None => out.completed = false,
        }
    }
    out.completed &= !job.cancel.load(Ordering::Relaxed);
    (out, digests)
}

fn render_tile(
    scene: &Scene,
    integrator: &dyn Integrator,
    job: &RenderJob,
    x0: u32,
    y0: u32,
    learns: bool,
    fold: &mut dyn FnMut(&mut Vec<VertexRecord>),
) -> (FilmTile, PathStats) {
    let cam = &scene.camera;
    let x1 = (x0 + TILE).min(cam.width);
    let y1 = (y0 + TILE).min(cam.height);
    let mut tile = FilmTile::new(x0, y0, x1 - x0, y1 - y0);
    let mut stats = PathStats::default();
    let mut records = Vec::new();
    let mut scratch = Scratch::default();
    let kind = integrator.sampler_kind();
    for y in y0..y1 {
        for x in x0..x1 {
            // A cancel stops within a pixel's samples of this job: the pixels done keep them,
            // the rest keep what earlier jobs gave them.
            if job.cancel.load(Ordering::Relaxed) {
                if !records.is_empty() {
                    fold(&mut records);
                }
                return (tile, stats);
            }
            let pixel = y as u64 * cam.width as u64 + x as u64;
            let missing = job.resume.map_or(job.samples.start, |r| r[pixel as usize].max(job.samples.start));
            let first = if job.retrace { job.samples.start } else { missing };
            // The image relative to this pixel's centre (the filter stays inside it).
            let lo = Vec2::new(-(x as f32 + 0.5), -(y as f32 + 0.5));
            let hi = Vec2::new(cam.width as f32 - x as f32 - 0.5, cam.height as f32 - y as f32 - 0.5);
            for s in first..job.samples.end {
                let mut sampler = Sampler::of_kind(kind, job.seed, pixel, s as u64);
                let u = sampler.next_2d();
                let (offset, fw) = scene.filter.sample_within(u, lo, hi, || sampler.next_2d());
                let pos = Vec2::new(x as f32 + 0.5, y as f32 + 0.5) + offset;
                let (ray, tmax) = cam.generate_ray(pos);
                let mut cx = SampleCtx {
                    pixel,
                    stats: &mut stats,
                    scratch: &mut scratch,
                    records: if learns { Some(&mut records) } else { None },
                };
                let l = integrator.li(scene, ray, tmax, &mut sampler, &mut cx) * fw;
                stats.samples += 1;
                // A NaN or infinite sample (counted in stats.nonfinite by the integrator) counts
                // as a sample of 0, as in pbrt-v4: its value never reaches the image, and a
                // pixel's count is the number of samples it took (resumes and output variables
                // rely on that).
                if s >= missing {
                    tile.add(x, y, if is_finite3(l) { l } else { crate::math::Color::ZERO });
                }
                if records.len() >= RECORD_CHUNK {
                    fold(&mut records);
                }
            }
        }
    }
    if !records.is_empty() {
        fold(&mut records);
    }
    (tile, stats)
}

/// Splits a sample range into passes of 1, 2, 4, … samples per pixel, then chunks of 1/8 of
/// it: the small first passes give every pixel samples early (an interrupted render has a
/// whole image), the large later ones keep the idle tail of each pass short.
pub fn passes(samples: Range<u32>) -> Vec<Range<u32>> {
    let spp = samples.end.saturating_sub(samples.start);
    let chunk = spp.div_ceil(8).max(1);
    let mut v = Vec::new();
    let (mut s, mut n) = (samples.start, 1u32);
    while s < samples.end {
        let k = n.min(chunk).min(samples.end - s);
        v.push(s..s + k);
        s += k;
        n = n.saturating_mul(2);
    }
    v
}

/// Called with the film and the counters so far after every pass that completed (a live
/// preview's or a checkpoint's hook).
pub type PassObserver<'a> = &'a mut (dyn FnMut(&Film, &PathStats) + Send);

/// Renders `samples` on the [`passes`] schedule, giving a learning integrator its records
/// between passes and the observer, if any, the film after each. Returns the counters and
/// whether every pass completed.
#[allow(clippy::too_many_arguments)]
pub fn render_passes(
    scene: &Scene,
    integrator: &dyn Integrator,
    samples: Range<u32>,
    seed: u64,
    cancel: &AtomicBool,
    progress: &(dyn Fn(u64) + Sync),
    film: &mut Film,
    observe: Option<PassObserver>,
) -> (PathStats, bool) {
    let mut stats = PathStats::default();
    let done = render_passes_from(scene, integrator, samples, seed, cancel, progress, film, &mut stats, None, observe);
    (stats, done)
}

/// [`render_passes`] continuing a film and its counters: with `resume`, each pixel starts at
/// its first missing sample (see [`RenderJob::resume`]).
#[allow(clippy::too_many_arguments)]
pub fn render_passes_from(
    scene: &Scene,
    integrator: &dyn Integrator,
    samples: Range<u32>,
    seed: u64,
    cancel: &AtomicBool,
    progress: &(dyn Fn(u64) + Sync),
    film: &mut Film,
    stats: &mut PathStats,
    resume: Option<&[u32]>,
    mut observe: Option<PassObserver>,
) -> bool {
    for p in passes(samples) {
        let out =
            render(scene, integrator, &RenderJob { samples: p, seed, cancel, progress, resume, retrace: false }, film);
        stats.merge(&out.stats);
        if !out.completed {
            return false;
        }
        integrator.end_pass(&out.records);
        if let Some(f) = observe.as_mut() {
            f(film, stats);
        }
    }
    true
}

/// A whole image: the film, the counters, the render time and whether it was cancelled.
pub struct RenderOutput {
    pub film: Film,
    pub stats: PathStats,
    pub seconds: f64,
    pub interrupted: bool,
    /// Samples per pixel requested.
    pub spp: u32,
}

/// Renders `spp` samples per pixel on the [`passes`] schedule on a pool of `threads`.
pub fn render_image(
    scene: &Scene,
    integrator: &dyn Integrator,
    spp: u32,
    seed: u64,
    threads: Option<usize>,
    cancel: &AtomicBool,
    progress: &(dyn Fn(u64) + Sync),
) -> RenderOutput {
    let start = std::time::Instant::now();
    let mut film = Film::new(scene.camera.width, scene.camera.height);
    let (stats, completed) =
        in_pool(threads, || render_passes(scene, integrator, 0..spp, seed, cancel, progress, &mut film, None));
    RenderOutput { film, stats, seconds: start.elapsed().as_secs_f64(), interrupted: !completed, spp }
}

#[cfg(test)]
mod tests {
    #[test]
    fn passes_cover_every_sample_once_starting_small() {
        for spp in [1u32, 2, 3, 7, 8, 64, 100, 1000, 1 << 20] {
            let p = super::passes(0..spp);
            assert_eq!(p[0], 0..1);
            assert!(p.windows(2).all(|w| w[0].end == w[1].start), "{spp}: {p:?}");
            assert_eq!(p.last().unwrap().end, spp);
            let chunk = spp.div_ceil(8);
            assert!(p.iter().all(|r| r.end > r.start && r.end - r.start <= chunk.max(1)));
            assert!(p.len() <= 8 + 1 + chunk.max(1).ilog2() as usize, "{spp}: {} passes", p.len());
        }
        assert_eq!(super::passes(5..9), vec![5..6, 6..7].into_iter().chain([7..8, 8..9]).collect::<Vec<_>>());
        assert!(super::passes(3..3).is_empty());
    }
}
