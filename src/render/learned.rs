//! The driver of the learned policies ([`crate::integrator::termination::learned`]): a render
//! in iterations, each with a frozen policy, trained between them, as in Rath et al.'s EARS.
//!
//! Every iteration's samples count toward the image. Per iteration i:
//! 1. render its samples in passes of 1 spp with the policy built after iteration i − 1 (the
//!    scene's classic rule for the first `pretrain` iterations); after each pass, every
//!    continuation's record adds its radiance and ray count to the cache (in tile order);
//! 2. image statistics: V_i, the mean over pixels of the per-sample squared relative error
//!    mean_c ((L − Ĩ)/(Ĩ + ε))², against the estimate Ĩ in force (the iteration's own estimate
//!    for the first), leaving out the `trim` fraction of pixels with the largest error; and
//!    C_i, rays per sample;
//! 3. the iteration's image joins the result with weight spp_i / V'_i, V'_i being V_i over
//!    every pixel (or spp_i with `combine=spp`); the estimate Ĩ is rebuilt from the result
//!    (non-local means guided by the variance of the result's pixels, known from the second
//!    iteration on and from 16 spp, [`super::denoise`]; a box filter before that and with
//!    `estimate=blur`, 5×5 from 11 spp and wider below, [`blur_radius`];
//!    the result as it is with `estimate=raw`; `estimate=FILE.exr` keeps the given image);
//! 4. the cache is rebuilt (splits, views) and F = √(C_i / V_i) set for the next iteration.
//!
//! Steps 1's records and 3's estimate and 4 run only while the policy trains: by default, in
//! the iterations that start before 40% of the budget is spent (`train=`), and with
//! `settle=X` (EARS's default 0.05) only until two consecutive learned iterations change F
//! and the mean factor by at most X ([`settled`]); the later ones render with the state the
//! last training iteration left (cache, Ĩ and F), which makes their rays cheaper.
//!
//! Schedules: with `--spp N`, iteration i has 2^⌊i/8⌋ spp (1 × 8, 2 × 8, 4 × 8, …), and the
//! last one takes the remainder once another full one would not fit: a pure function of N,
//! so the image is bit-identical for any thread count. With a time budget B, iteration i
//! lasts u·2^⌊i/8⌋ seconds with u = min(1 s, B/60) (the paper's 1 s doubling every 8 at
//! B ≥ 60 s), at least one pass each, and the last takes the remainder.

use super::{in_pool, render_digested, RenderJob, RenderOutput};
use crate::bytes::{Put, Reader};
use crate::film::Film;
use crate::integrator::termination::cache::{BlockViews, Blocks, KeyMap, Moments, Trainer, Views};
use crate::integrator::termination::learned::{Combine, Estimate, Learned, LearnedPolicy, LearnedSpec};
use crate::integrator::termination::{Classic, VertexRecord, NO_KEY};
use crate::integrator::{PathIntegrator, PathSettings, PathStats};
use crate::math::Color;
use crate::partial::PartStats;
use crate::scene::Scene;
use anyhow::{bail, Context, Result};
use std::sync::atomic::AtomicBool;
use std::sync::Arc;
use std::time::Instant;

/// How long a learned render runs.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum LearnedBudget {
    Spp(u32),
    Seconds(f64),
}

/// What one iteration did.
#[derive(Clone, Debug, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct Iteration {
    pub spp: u32,
    /// Render time (passes only).
    pub seconds: f64,
    /// Time spent on training, statistics, the estimate and the cache build after it.
    pub bookkeeping_seconds: f64,
    /// Whether it used the learned factors (false: the classic rule, pretraining).
    pub learned: bool,
    /// V_i: mean squared relative error per sample, outliers left out (sets F).
    pub rel_variance: f64,
    /// The same over every pixel (sets the weight; the first iteration's weight is set by the
    /// second iteration's V, since its own is measured against an estimate of its own samples).
    pub rel_variance_all: f64,
    /// C_i: rays per sample.
    pub rays_per_sample: f64,
    /// Weight of its image in the result.
    pub weight: f64,
    /// The factor F = √(C/V) the next iteration uses.
    pub image_factor: f64,
    /// Mean factor q of the decisions after the first hit (every decision, ended or not).
    pub mean_factor: f64,
    /// Whether it trained (false: the state was frozen, `train=`).
    #[serde(default = "yes")]
    pub trained: bool,
    /// Paths per camera sample (1 + splits per sample): the path tree's size.
    pub paths_per_sample: f64,
    /// Cache cells after the iteration's build.
    pub cells: usize,
}

fn yes() -> bool {
    true
}

/// A learned render: the image and its counters, and what the learning did.
pub struct LearnedRender {
    pub output: RenderOutput,
    pub iterations: Vec<Iteration>,
    pub cache_cells: usize,
    pub cache_bytes: usize,
    /// Time spent between passes: training, statistics, estimates and cache builds.
    pub bookkeeping_seconds: f64,
    /// Per pixel: the mean factor of the decisions at the ray leaving the first hit, over the
    /// learned iterations (0 where there were none).
    pub splitting: Vec<f32>,
    /// Per pixel: the size of the path tree, the rays traced after decisions (the camera
    /// ray, every bounce ray and every split copy) per camera sample, over all iterations.
    pub tree: Vec<f32>,
}

/// The spp of each iteration for a total of `total` (see the module documentation).
pub fn spp_schedule(total: u32) -> Vec<u32> {
    let mut v = Vec::new();
    let mut done = 0u32;
    let mut i = 0u32;
    while done < total {
        let size = 1u32 << (i / 8).min(30);
        let left = total - done;
        let take = if left < size.saturating_mul(2) { left } else { size };
        v.push(take);
        done += take;
        i += 1;
    }
    v
}

/// The planned duration of iteration `i` under budget `b` seconds.
pub fn iteration_seconds(i: u32, b: f64) -> f64 {
    (b / 60.0).min(1.0) * (1u64 << (i / 8).min(40)) as f64
}

/// V of an iteration's film against `estimate` (see the module documentation).
pub fn relative_variance(film: &Film, estimate: &[Color], eps: f32, trim: f64) -> f64 {
    mean_error(&pixel_errors(film, estimate, eps), trim, |_| true)
}

/// The checkerboard square of pixel `i`: (x + y) mod 2.
#[inline]
fn parity(i: usize, width: u32) -> usize {
    (i % width as usize + i / width as usize) % 2
}

/// Per pixel with samples: its mean squared relative error per sample against `estimate`,
/// its sample count and its index (what [`relative_variance`] averages; found once per
/// iteration for its four averages).
fn pixel_errors(film: &Film, estimate: &[Color], eps: f32) -> Vec<(f64, u32, usize)> {
    let n = (film.width * film.height) as usize;
    let mut per_pixel: Vec<(f64, u32, usize)> = Vec::with_capacity(n);
    for (i, est) in estimate.iter().enumerate().take(n) {
        let (s1, s2, count) = film.sums(i);
        if count == 0 {
            continue;
        }
        let k = count as f64;
        let mut e2 = 0.0;
        for c in 0..3 {
            let m = est[c].max(0.0) as f64;
            let norm = m + eps as f64;
            // Σ (x − m)² = Σx² − 2mΣx + k m², clamped at 0 against rounding.
            e2 += ((s2[c] - 2.0 * m * s1[c] + k * m * m) / (norm * norm)).max(0.0);
        }
        per_pixel.push((e2 / 3.0 / k, count, i));
    }
    per_pixel
}

/// The sample-weighted mean of the [`pixel_errors`] of the pixels `keep` takes, leaving out
/// the `trim` fraction with the largest errors.
fn mean_error(errors: &[(f64, u32, usize)], trim: f64, keep: impl Fn(usize) -> bool) -> f64 {
    let mut per_pixel: Vec<(f64, u32, usize)> = errors.iter().copied().filter(|e| keep(e.2)).collect();
    if per_pixel.is_empty() {
        return 0.0;
    }
    // Leave out the largest errors (ties broken by pixel index: deterministic).
    let drop = ((per_pixel.len() as f64 * trim).ceil() as usize).min(per_pixel.len() - 1);
    if drop > 0 {
        let mut order: Vec<usize> = (0..per_pixel.len()).collect();
        order.sort_by(|&a, &b| per_pixel[b].0.total_cmp(&per_pixel[a].0).then(per_pixel[a].2.cmp(&per_pixel[b].2)));
        for &k in &order[..drop] {
            per_pixel[k].1 = 0;
        }
    }
    let (mut sum, mut samples) = (0.0f64, 0.0f64);
    for &(e, k, _) in &per_pixel {
        sum += e * k as f64;
        samples += k as f64;
    }
    if samples > 0.0 {
        sum / samples
    } else {
        0.0
    }
}

/// Samples a box-filtered estimate averages at the least ([`blur_radius`]).
pub const BLUR_SAMPLES: u32 = 256;

/// Samples per pixel from which `estimate=nlm` filters with non-local means (the box filter
/// before: with fewer, most pixels of a scene lit indirectly are still exactly 0, and their
/// variance, from the spread of a few iterations, is 0 too, so the filter keeps them at 0).
pub const NLM_MIN_SPP: u32 = 16;

/// The box filter's radius for an image of `spp` samples per pixel: 2 (5×5) from 11 spp on,
/// wider below, so that a pixel's estimate averages at least [`BLUR_SAMPLES`] samples. (On
/// Veach's door 91% of 1-spp pixels are exactly 0, so a 5×5 box of a 1-spp image is 0 at 9%
/// of the pixels, whose true values are 0.02 or more: every later sample there has a
/// relative error of L/ε, V explodes and F = √(C/V) collapses.)
pub fn blur_radius(spp: u32) -> usize {
    let side = (BLUR_SAMPLES as f64 / spp.max(1) as f64).sqrt();
    (((side - 1.0) / 2.0).ceil() as usize).max(2)
}

/// The pixel estimate Ĩ from the image so far (`spp` samples per pixel), `variance` being
/// that of its pixels' means where it is known (`estimate=nlm` needs it and `NLM_MIN_SPP`
/// samples, and is the box filter before).
pub fn pixel_estimate(
    mean: &[Color],
    variance: Option<&[Color]>,
    spp: u32,
    width: u32,
    height: u32,
    mode: &Estimate,
) -> Vec<Color> {
    match mode {
        Estimate::Raw => mean.iter().map(|c| c.max(Color::ZERO)).collect(),
        // Of the film's size (checked by the front doors: `LearnedSpec::check_size`); the
        // blur of the image so far otherwise.
        Estimate::Image(img) if img.pixels.len() == mean.len() => {
            img.pixels.iter().map(|c| c.max(Color::ZERO)).collect()
        }
        Estimate::Image(_) => pixel_estimate(mean, variance, spp, width, height, &Estimate::Blur),
        Estimate::Nlm => match variance {
            Some(v) if spp >= NLM_MIN_SPP => super::denoise::nl_means(mean, v, width, height),
            _ => pixel_estimate(mean, None, spp, width, height, &Estimate::Blur),
        },
        // A 5×5 box (wider below 11 spp: `blur_radius`), shrunk at the image edges.
        Estimate::Blur => super::denoise::box_filter(mean, width as usize, height as usize, blur_radius(spp))
            .into_iter()
            .map(|c| c.max(Color::ZERO))
            .collect(),
    }
}

/// Per-pixel weighted combination of the iterations' images x_i with weights w_i:
/// x̄ = Σ w_i x_i / W. Its variance is estimated from the spread of the iterations' means
/// (1-spp iterations have no variance of their own): with a_i = w_i / W,
/// Var x̄ ≈ Σ a_i² (x_i − x̄)² / (1 − Σ a_i²), which for equal weights is the usual s²/n.
struct Combiner {
    /// Σ w x, Σ w² x, Σ w² x² per channel; Σ w, Σ w² and the sample count per pixel.
    sum: Vec<[f64; 3]>,
    sum_w2x: Vec<[f64; 3]>,
    sum_w2x2: Vec<[f64; 3]>,
    weight: Vec<f64>,
    weight2: Vec<f64>,
    count: Vec<u32>,
}

impl Combiner {
    fn encode(&self, b: &mut Vec<u8>) {
        for i in 0..self.sum.len() {
            for v in self.sum[i].iter().chain(&self.sum_w2x[i]).chain(&self.sum_w2x2[i]) {
                b.put_f64(*v);
            }
            b.put_f64(self.weight[i]);
            b.put_f64(self.weight2[i]);
            b.put_u32(self.count[i]);
        }
    }

    fn decode(n: usize, r: &mut Reader) -> Result<Combiner> {
        let mut c = Combiner::new(n);
        r.expect(n, 11 * 8 + 4)?;
        for i in 0..n {
            for v in c.sum[i].iter_mut().chain(&mut c.sum_w2x[i]).chain(&mut c.sum_w2x2[i]) {
                *v = r.f64()?;
            }
            c.weight[i] = r.f64()?;
            c.weight2[i] = r.f64()?;
            c.count[i] = r.u32()?;
        }
        Ok(c)
    }

    fn new(n: usize) -> Combiner {
        Combiner {
            sum: vec![[0.0; 3]; n],
            sum_w2x: vec![[0.0; 3]; n],
            sum_w2x2: vec![[0.0; 3]; n],
            weight: vec![0.0; n],
            weight2: vec![0.0; n],
            count: vec![0; n],
        }
    }

    /// Adds an image with weight `w[(x + y) mod 2]` at pixel (x, y).
    fn add(&mut self, film: &Film, weights: [f64; 2]) {
        for i in 0..self.sum.len() {
            if film.count(i) == 0 {
                continue;
            }
            let w = weights[parity(i, film.width)];
            let m = film.mean(i);
            for c in 0..3 {
                let x = m[c] as f64;
                self.sum[i][c] += w * x;
                self.sum_w2x[i][c] += w * w * x;
                self.sum_w2x2[i][c] += w * w * x * x;
            }
            self.weight[i] += w;
            self.weight2[i] += w * w;
            self.count[i] += film.count(i);
        }
    }

    /// Gives the one image added so far the weight `count / v[(x + y) mod 2]` per pixel (for
    /// the first iteration, whose own V is not an independent measurement): the state is then
    /// that of adding it with that weight, to rounding.
    fn reweight(&mut self, v: [f64; 2], width: u32) {
        for i in 0..self.sum.len() {
            if self.weight[i] <= 0.0 {
                continue;
            }
            let r = self.count[i] as f64 / v[parity(i, width)] / self.weight[i];
            for c in 0..3 {
                self.sum[i][c] *= r;
                self.sum_w2x[i][c] *= r * r;
                self.sum_w2x2[i][c] *= r * r;
            }
            self.weight[i] *= r;
            // One image: Σw² is (Σw)² exactly, so that `variance` still sees a single image
            // (scaled separately the two could differ in the last bit, and a pixel that no later
            // pass reaches, as in an interrupted render, would get a variance of rounding noise
            // over 1e-16).
            self.weight2[i] = self.weight[i] * self.weight[i];
        }
    }

    fn mean(&self) -> Vec<Color> {
        (0..self.sum.len())
            .map(|i| {
                let w = self.weight[i];
                if w > 0.0 {
                    let s = self.sum[i];
                    Color::new((s[0] / w) as f32, (s[1] / w) as f32, (s[2] / w) as f32)
                } else {
                    Color::ZERO
                }
            })
            .collect()
    }

    fn film(&self, width: u32, height: u32) -> Film {
        Film::from_estimates(width, height, &self.mean(), &self.variance(), &self.count)
    }

    /// Per pixel, the variance of the combined mean (0 where a single image was added).
    fn variance(&self) -> Vec<Color> {
        (0..self.sum.len())
            .map(|i| {
                let ww = self.weight[i] * self.weight[i];
                let a2 = if ww > 0.0 { self.weight2[i] / ww } else { 1.0 };
                if a2 >= 1.0 {
                    return Color::ZERO;
                }
                let mut v = [0f32; 3];
                for (c, out) in v.iter_mut().enumerate() {
                    let m = self.sum[i][c] / self.weight[i];
                    let spread = self.sum_w2x2[i][c] - 2.0 * m * self.sum_w2x[i][c] + m * m * self.weight2[i];
                    *out = (spread.max(0.0) / ww / (1.0 - a2)) as f32;
                }
                Color::from(v)
            })
            .collect()
    }
}

/// What one tile's records add to the training, reduced on the worker: the moments per
/// cache key and per pixel block (each key's records added in record order, so the sums are
/// those of a sequential pass), and per pixel the factors at the ray leaving the first hit
/// (learned iterations only) and the path trees' sizes. (The mean factor over all decisions
/// comes from the integrator's counters, `PathStats::decisions`.)
#[derive(Default)]
struct TileDigest {
    cells: KeyMap<Moments>,
    blocks: KeyMap<Moments>,
    split: Vec<(u32, f64, u32)>,
    /// Per pixel: continuations traced (camera rays and every ray after a decision).
    tree: Vec<(u32, u32)>,
}

impl TileDigest {
    /// Adds `records` (the tile's next ones, in order) and empties the vector.
    fn fold(
        &mut self,
        records: &mut Vec<VertexRecord>,
        trainer: &Trainer,
        blocks: &Blocks,
        inv_norm: Option<&[Color]>,
        learned: bool,
        at_hit: bool,
    ) {
        let d = self;
        // The map of factors is of the first decision after the first hit: the ray leaving
        // it, or with decisions at hits, the first hit's.
        let first = if at_hit { 0 } else { 1 };
        for (i, r) in records.iter().enumerate() {
            if r.depth == first && r.branch == 0 && learned {
                match d.split.last_mut() {
                    Some(last) if last.0 == r.pixel as u32 => {
                        last.1 += r.q as f64;
                        last.2 += 1;
                    }
                    _ => d.split.push((r.pixel as u32, r.q as f64, 1)),
                }
            }
            if r.n == 0 {
                continue;
            }
            match d.tree.last_mut() {
                Some(last) if last.0 == r.pixel as u32 => last.1 += 1,
                _ => d.tree.push((r.pixel as u32, 1)),
            }
            if r.depth == 0 && !at_hit {
                if let Some(inv) = inv_norm {
                    let b = blocks.index(r.pixel) as u32;
                    // (The camera decision reads the block's whole variance: the copies' spread
                    // is gathered for the cells only.)
                    d.blocks.entry(b).or_default().add(r.radiance * inv[r.pixel as usize], r.rays as f64);
                }
            } else {
                // The key the policy named at the decision (its views' tree is the
                // trainer's), else the trainer's own.
                let key = if r.key != NO_KEY { r.key } else { trainer.key(r.position, r.direction) };
                debug_assert_eq!(key, trainer.key(r.position, r.direction));
                let m = d.cells.entry(key).or_default();
                m.add(r.radiance, r.rays as f64);
                // A decision's copies follow its first continuation's record.
                if r.branch == 0 && r.n >= 2 {
                    let copies = records.get(i..i + r.n as usize).unwrap_or(&[]);
                    debug_assert!(copies.iter().enumerate().all(|(j, c)| c.branch == j as u32 && c.pixel == r.pixel));
                    m.add_copies(copies.iter().map(|c| c.radiance));
                }
            }
        }
        records.clear();
    }
}

/// Below this V_img the image is taken as exact (F and the weights stay finite).
const V_FLOOR: f64 = 1e-8;

/// Called after each iteration with what it did and the image so far (its time is not
/// counted against a time budget).
pub type Observer<'a> = &'a mut (dyn FnMut(&Iteration, &[Color]) + Send);

/// Called with the render's state after every pass, and once more at the end (`true`: the
/// render finished, or was interrupted, and this is its last state): a checkpoint's hook.
pub type StateObserver<'a> = &'a mut (dyn FnMut(&LearnedState, bool) + Send);

/// A learned render between two passes: everything the rest of it depends on, so that a render
/// continued from it ([`LearnedState::decode`], [`render_learned_from`]) ends with the image an
/// uninterrupted one makes, bit for bit (with an spp budget: a time budget is not resumed).
pub struct LearnedState {
    /// Where it is and what its clock says.
    pub at: Progress,
    /// The iteration's film. After an interrupted pass it holds what that pass gave to the
    /// pixels it finished (each pixel has `spp` samples, or those and the pass's), while all
    /// else is as it was before the pass: a resume traces the pass again, adding to the film
    /// only the samples it lacks ([`RenderJob::retrace`]).
    pub film: Film,
    trainer: Trainer,
    blocks: Blocks,
    combiner: Combiner,
    estimate: Option<Vec<Color>>,
    learned: Option<Arc<Learned>>,
    /// Counters of the finished iterations, and of the one in flight.
    pub stats: PathStats,
    pub it_stats: PathStats,
    pub iterations: Vec<Iteration>,
    split_sum: Vec<f64>,
    split_count: Vec<u32>,
    tree_sum: Vec<u64>,
}

/// The scalars of a [`LearnedState`]: where the render is and what its clock says.
#[derive(Clone, Copy, Debug, Default, serde::Serialize, serde::Deserialize)]
pub struct Progress {
    /// The iteration in flight (the schedule's length once all are done).
    pub iteration: u32,
    /// Its samples per pixel so far.
    pub spp: u32,
    /// The render's samples per pixel so far: the sample index the next pass starts at.
    pub done: u32,
    /// Samples per pixel rendered by frozen iterations (which record no path trees).
    #[serde(default)]
    pub frozen_spp: u32,
    /// Seconds of bookkeeping and of rendering (the finished iterations'), the in-flight
    /// iteration's render seconds, the bookkeeping seconds at its start, and where it ends on
    /// a time budget.
    pub book: f64,
    pub render_secs: f64,
    pub it_render: f64,
    pub book_start: f64,
    pub until: f64,
    /// Seconds the render has taken so far, over all its runs.
    pub seconds: f64,
}

/// What a [`LearnedState`] writes as JSON before its arrays.
#[derive(serde::Serialize, serde::Deserialize)]
struct StateHead {
    width: u32,
    height: u32,
    at: Progress,
    stats: PartStats,
    it_stats: PartStats,
    iterations: Vec<Iteration>,
    /// F of the policy in force (and with it the estimate and the views); None before the
    /// first iteration's end.
    image_factor: Option<f32>,
}

/// Most bytes the JSON head of a state may take.
const MAX_HEAD: usize = 64 << 20;

impl LearnedState {
    /// The state before the first pass.
    pub fn new(scene: &Scene, spec: &LearnedSpec) -> LearnedState {
        let (w, h) = (scene.camera.width, scene.camera.height);
        let n = (w * h) as usize;
        LearnedState {
            at: Progress::default(),
            film: Film::new(w, h),
            trainer: Trainer::new(scene.bounds, spec.cache),
            blocks: Blocks::new(w, h),
            combiner: Combiner::new(n),
            estimate: None,
            learned: None,
            stats: PathStats::default(),
            it_stats: PathStats::default(),
            iterations: Vec::new(),
            split_sum: vec![0.0; n],
            split_count: vec![0; n],
            tree_sum: vec![0; n],
        }
    }

    /// Counters of the whole render so far.
    pub fn total_stats(&self) -> PathStats {
        let mut s = self.stats.clone();
        s.merge(&self.it_stats);
        s
    }

    /// Everything but the film (which a checkpoint keeps as its pixels), as bytes: the
    /// scalars as JSON, then the arrays (little-endian; see [`crate::bytes`]).
    pub fn encode(&self) -> Vec<u8> {
        let head = StateHead {
            width: self.film.width,
            height: self.film.height,
            at: self.at,
            stats: PartStats::from(&self.stats),
            it_stats: PartStats::from(&self.it_stats),
            iterations: self.iterations.clone(),
            image_factor: self.learned.as_ref().map(|l| l.image_factor),
        };
        let json = serde_json::to_vec(&head).expect("a state head serialises");
        let n = self.split_sum.len();
        let mut b = Vec::with_capacity(8 + json.len() + n * 160 + self.trainer.memory_bytes());
        b.put_u64(json.len() as u64);
        b.extend_from_slice(&json);
        self.trainer.encode(&mut b);
        self.blocks.encode(&mut b);
        self.combiner.encode(&mut b);
        if let Some(e) = &self.estimate {
            for c in e {
                for k in 0..3 {
                    b.put_f32(c[k]);
                }
            }
        }
        for i in 0..n {
            b.put_f64(self.split_sum[i]);
            b.put_u32(self.split_count[i]);
            b.put_u64(self.tree_sum[i]);
        }
        if let Some(l) = &self.learned {
            l.views.encode(&mut b);
            l.blocks.encode(&mut b);
        }
        b
    }

    /// The state [`LearnedState::encode`] wrote for `scene` and `spec`, with the iteration's
    /// `film`, checked against the schedule of `spp` samples per pixel.
    pub fn decode(bytes: &[u8], film: Film, scene: &Scene, spec: &LearnedSpec, spp: u32) -> Result<LearnedState> {
        let mut r = Reader::new(bytes);
        let len = r.u64()? as usize;
        if len > MAX_HEAD {
            bail!("the learned state's head claims {len} bytes");
        }
        let head: StateHead = serde_json::from_slice(r.take(len)?).context("the learned state's head")?;
        let (w, h) = (scene.camera.width, scene.camera.height);
        if (head.width, head.height, film.width, film.height) != (w, h, w, h) {
            bail!("the learned state is of a {}×{} image, the scene's is {w}×{h}", head.width, head.height);
        }
        let n = (w * h) as usize;
        // Where the schedule says the render is.
        let schedule = spp_schedule(spp);
        let planned = schedule.get(head.at.iteration as usize).copied();
        let before: u32 = schedule.iter().take(head.at.iteration as usize).sum();
        let in_range = match planned {
            Some(k) => head.at.spp <= k,
            None => head.at.iteration as usize == schedule.len() && head.at.spp == 0,
        };
        if !in_range || head.at.done != before + head.at.spp || head.iterations.len() != head.at.iteration as usize {
            bail!(
                "the learned state (iteration {}, {} spp of it, {} in all) is not on the schedule of {spp} spp",
                head.at.iteration,
                head.at.spp,
                head.at.done
            );
        }
        let next = planned.map_or(0, |k| (k - head.at.spp).min(PASS_SPP));
        if let Some(i) = (0..n).find(|&i| !(head.at.spp..=head.at.spp + next).contains(&film.count(i))) {
            bail!("pixel {i} of the learned state's film has {} samples, not {}", film.count(i), head.at.spp);
        }
        let trainer = Trainer::decode(scene.bounds, spec.cache, &mut r)?;
        let blocks = Blocks::decode(w, h, &mut r)?;
        let combiner = Combiner::decode(n, &mut r)?;
        let estimate = match head.image_factor {
            Some(_) => Some(r.vec(n, 12, |r| Ok(Color::new(r.f32()?, r.f32()?, r.f32()?)))?),
            None => None,
        };
        r.expect(n, 20)?;
        let (mut split_sum, mut split_count, mut tree_sum) = (vec![0.0; n], vec![0; n], vec![0; n]);
        for i in 0..n {
            split_sum[i] = r.f64()?;
            split_count[i] = r.u32()?;
            tree_sum[i] = r.u64()?;
        }
        let learned = match (head.image_factor, &estimate) {
            (Some(image_factor), Some(est)) => {
                let views = Views::decode(scene.bounds, &mut r)?;
                let blocks = BlockViews::decode(w, h, &mut r)?;
                Some(Arc::new(Learned { views, blocks, inv_norm: inv_norm(est, spec.eps), image_factor }))
            }
            _ => None,
        };
        r.finish()?;
        Ok(LearnedState {
            at: head.at,
            film,
            trainer,
            blocks,
            combiner,
            estimate,
            learned,
            stats: head.stats.to_stats(),
            it_stats: head.it_stats.to_stats(),
            iterations: head.iterations,
            split_sum,
            split_count,
            tree_sum,
        })
    }
}

/// 1/(Ĩ + ε) per pixel: what the decisions divide by.
fn inv_norm(estimate: &[Color], eps: f32) -> Vec<Color> {
    estimate.iter().map(|&m| Color::ONE / (m + Color::splat(eps))).collect()
}

/// Whether training has ended by `settle=` ([`LearnedSpec::settle`]): two consecutive learned
/// iterations that trained changed F and the mean factor by at most `settle`, relatively.
/// (The iterations after them are frozen, so once true it stays true; a function of the
/// iterations alone, which a resumed render has, so that it resumes as it would have gone on.)
pub fn settled(iterations: &[Iteration], settle: f64) -> bool {
    let close = |a: f64, b: f64| (a - b).abs() <= settle * b.abs();
    settle > 0.0
        && iterations.windows(2).any(|w| {
            w.iter().all(|it| it.learned && it.trained)
                && close(w[1].image_factor, w[0].image_factor)
                && close(w[1].mean_factor, w[0].mean_factor)
        })
}

/// Most samples per pixel of one pass.
const PASS_SPP: u32 = 16;

/// Renders with a learned policy on the schedule of `budget` (see the module documentation).
#[allow(clippy::too_many_arguments)]
pub fn render_learned(
    scene: &Scene,
    settings: &PathSettings,
    spec: &LearnedSpec,
    budget: LearnedBudget,
    seed: u64,
    threads: Option<usize>,
    cancel: &AtomicBool,
    progress: &(dyn Fn(u64) + Sync),
) -> LearnedRender {
    in_pool(threads, || run(scene, settings, spec, budget, seed, cancel, progress, None, None, None))
}

/// [`render_learned`] on the caller's pool, with an observer of each iteration, continuing
/// `resume` if given (made with the same scene, settings, spec, budget and seed) and giving
/// `checkpoint` the state after every pass. The observer sees each iteration as it ends;
/// the first one's `weight` is set again when the second ends (the result has it final).
#[allow(clippy::too_many_arguments)]
pub fn render_learned_from(
    scene: &Scene,
    settings: &PathSettings,
    spec: &LearnedSpec,
    budget: LearnedBudget,
    seed: u64,
    cancel: &AtomicBool,
    progress: &(dyn Fn(u64) + Sync),
    observe: Observer,
    resume: Option<LearnedState>,
    checkpoint: Option<StateObserver>,
) -> LearnedRender {
    run(scene, settings, spec, budget, seed, cancel, progress, Some(observe), resume, checkpoint)
}

#[allow(clippy::too_many_arguments)]
fn run(
    scene: &Scene,
    settings: &PathSettings,
    spec: &LearnedSpec,
    budget: LearnedBudget,
    seed: u64,
    cancel: &AtomicBool,
    progress: &(dyn Fn(u64) + Sync),
    mut observe: Option<Observer>,
    resume: Option<LearnedState>,
    mut checkpoint: Option<StateObserver>,
) -> LearnedRender {
    let start = Instant::now();
    let (w, h) = (scene.camera.width, scene.camera.height);
    let npix = (w * h) as usize;
    let classic = Classic::new(settings.termination.clone(), settings.rr_depth, settings.dielectric);
    // A resumed render's first pass traces again the samples its film has of that pass.
    let mut retrace: Option<Vec<u32>> =
        resume.as_ref().map(|st| (0..npix).map(|i| st.at.done + st.film.count(i) - st.at.spp).collect());
    let mut st = resume.unwrap_or_else(|| LearnedState::new(scene, spec));
    let before = st.at.seconds;
    let schedule = match budget {
        LearnedBudget::Spp(n) => spp_schedule(n),
        LearnedBudget::Seconds(_) => Vec::new(),
    };
    let mut interrupted = false;
    loop {
        let i = st.at.iteration;
        let planned = match budget {
            LearnedBudget::Spp(_) => match schedule.get(i as usize) {
                Some(&k) => k,
                None => break,
            },
            LearnedBudget::Seconds(b) => {
                if st.at.render_secs + st.at.book >= b {
                    break;
                }
                let d = iteration_seconds(i, b);
                st.at.until += d;
                if st.at.until > b - d {
                    st.at.until = b;
                }
                u32::MAX
            }
        };
        let use_learned = i >= spec.pretrain;
        // The budget spent before this iteration by the plan (not the clock: which iterations
        // train is a function of the budget alone).
        let (spent, total) = match budget {
            LearnedBudget::Spp(n) => (schedule[..i as usize].iter().map(|&k| k as f64).sum(), n as f64),
            LearnedBudget::Seconds(b) => ((0..i).map(|j| iteration_seconds(j, b)).sum(), b),
        };
        let training = spec.train.trains(i, spent, total) && !settled(&st.iterations, spec.settle);
        let policy = Arc::new(LearnedPolicy {
            spec: spec.clone(),
            classic: classic.clone(),
            learned: if use_learned { st.learned.clone() } else { None },
            record: training,
            keys: if training { st.learned.clone() } else { None },
        });
        let integrator = PathIntegrator::with_policy(settings.clone(), policy);
        loop {
            let more = match budget {
                LearnedBudget::Spp(_) => st.at.spp < planned,
                LearnedBudget::Seconds(_) => {
                    st.at.spp == 0
                        || (st.at.render_secs + st.at.it_render + st.at.book < st.at.until && st.at.done < u32::MAX)
                }
            };
            if !more {
                break;
            }
            let t0 = Instant::now();
            // Passes of up to 16 spp (records stay in their tile, so memory does not grow with
            // it); on a time budget, about half of what the iteration's time left allows at
            // the last pass's rate, at least 1.
            let k = match budget {
                LearnedBudget::Spp(_) => (planned - st.at.spp).min(PASS_SPP),
                LearnedBudget::Seconds(_) => {
                    let left = st.at.until - (st.at.render_secs + st.at.it_render + st.at.book);
                    let rate = st.at.spp as f64 / st.at.it_render.max(1e-9);
                    if st.at.spp == 0 {
                        1
                    } else {
                        ((0.5 * left * rate) as u32).clamp(1, PASS_SPP)
                    }
                }
            };
            let job = RenderJob {
                samples: st.at.done..st.at.done + k,
                seed,
                cancel,
                progress,
                resume: retrace.as_deref(),
                retrace: retrace.is_some(),
            };
            // 1/(Ĩ + ε) in force: that of the last build (none before the first iteration).
            let inv_norm: Option<&[Color]> = st.learned.as_ref().map(|l| l.inv_norm.as_slice());
            let (trainer, blocks) = (&st.trainer, &st.blocks);
            let fold = |d: &mut TileDigest, r: &mut Vec<VertexRecord>| {
                d.fold(r, trainer, blocks, inv_norm, use_learned, spec.at_hit)
            };
            let (out, tiles) = render_digested(scene, &integrator, &job, &mut st.film, &TileDigest::default, &fold);
            retrace = None;
            st.at.it_render += t0.elapsed().as_secs_f64();
            if !out.completed {
                // The state before this pass but for the film: what a resume continues.
                interrupted = true;
                if let Some(c) = checkpoint.as_mut() {
                    st.at.seconds = before + start.elapsed().as_secs_f64();
                    c(&st, true);
                }
            }
            st.it_stats.merge(&out.stats);
            let t1 = Instant::now();
            // Merged in tile order: deterministic.
            for t in &tiles {
                for (key, m) in &t.cells {
                    st.trainer.add_moments(*key, m);
                }
                for (&b, m) in &t.blocks {
                    st.blocks.add_moments(b as usize, m);
                }
                for &(px, q, n) in &t.split {
                    st.split_sum[px as usize] += q;
                    st.split_count[px as usize] += n;
                }
                for &(px, n) in &t.tree {
                    st.tree_sum[px as usize] += n as u64;
                }
            }
            st.at.book += t1.elapsed().as_secs_f64();
            st.at.spp += k;
            st.at.done += k;
            if !training {
                st.at.frozen_spp += k;
            }
            if interrupted {
                break;
            }
            if let Some(c) = checkpoint.as_mut() {
                st.at.seconds = before + start.elapsed().as_secs_f64();
                c(&st, false);
            }
        }
        st.at.render_secs += st.at.it_render;
        st.stats.merge(&st.it_stats);
        let t2 = Instant::now();
        let film = &st.film;
        let own;
        let against: &[Color] = match &st.estimate {
            Some(e) => e,
            None => {
                own = pixel_estimate(&film.mean_image(), None, st.at.spp, w, h, &spec.estimate);
                &own
            }
        };
        // F from V with the outliers left out (the paper's reason: a few fireflies would make
        // F small and roulette too eager); the weights from V with every pixel, so that an
        // iteration is not weighted up for having missed its rare bright samples.
        let errors = pixel_errors(film, against, spec.eps);
        let v = mean_error(&errors, spec.trim, |_| true);
        let v_all = mean_error(&errors, 0.0, |_| true);
        let c = st.it_stats.rays as f64 / st.it_stats.samples.max(1) as f64;
        let spp = st.at.spp;
        // Each checkerboard square is weighted by the other's V: a pixel's weight is then
        // independent of its own samples (a firefly cannot lower its own weight).
        let weights = match spec.combine {
            Combine::Variance => {
                let v_sq = |q| mean_error(&errors, 0.0, |i| parity(i, w) == q).max(V_FLOOR);
                let other = [v_sq(1), v_sq(0)];
                // The first iteration's V was measured against an estimate made of its own
                // samples, which is low where they are noisy (a firefly raises its own pixel's
                // estimate): on a caustic under water it was 39 against 1 100 for the next
                // two iterations of the same rule, and the first iteration's 22 spp (of about
                // 1 000) got 26-33% of the image's weight. As the paper does, it takes the second
                // iteration's V instead, when that arrives (with `pretrain=1` that is the first
                // learned iteration's V: another rule's, which may weight it up or down, but
                // measured on samples other than its own).
                if st.iterations.len() == 1 {
                    st.combiner.reweight(other, w);
                    let first = &mut st.iterations[0];
                    first.weight = 0.5 * first.spp as f64 * (1.0 / other[0] + 1.0 / other[1]);
                }
                [spp as f64 / other[0], spp as f64 / other[1]]
            }
            Combine::Spp => [spp as f64; 2],
        };
        let weight = 0.5 * (weights[0] + weights[1]);
        st.combiner.add(film, weights);
        let so_far = st.combiner.mean();
        // A frozen state stays as the last training iteration left it (cache, Ĩ and F).
        let image_factor = match (&st.learned, training) {
            (Some(l), false) => l.image_factor as f64,
            _ => {
                let views = st.trainer.build();
                let image_factor = (c / v.max(V_FLOOR)).sqrt() * spec.f_scale;
                // The spread of the iterations' means gives each pixel's variance from the
                // second iteration on.
                let var = (!st.iterations.is_empty()).then(|| st.combiner.variance());
                let est = pixel_estimate(&so_far, var.as_deref(), st.at.done, w, h, &spec.estimate);
                st.learned = Some(Arc::new(Learned {
                    views,
                    blocks: st.blocks.build(),
                    inv_norm: inv_norm(&est, spec.eps),
                    image_factor: image_factor as f32,
                }));
                st.estimate = Some(est);
                image_factor
            }
        };
        st.at.book += t2.elapsed().as_secs_f64();
        st.iterations.push(Iteration {
            spp,
            seconds: st.at.it_render,
            bookkeeping_seconds: st.at.book - st.at.book_start,
            learned: use_learned,
            rel_variance: v,
            rel_variance_all: v_all,
            rays_per_sample: c,
            weight,
            image_factor,
            mean_factor: if st.it_stats.decisions > 0 {
                st.it_stats.decision_q_sum / st.it_stats.decisions as f64
            } else {
                1.0
            },
            trained: training,
            paths_per_sample: (st.it_stats.samples + st.it_stats.splits) as f64 / st.it_stats.samples.max(1) as f64,
            cells: st.trainer.cells(),
        });
        if let (Some(f), Some(it)) = (observe.as_deref_mut(), st.iterations.last()) {
            f(it, &so_far);
        }
        if interrupted {
            break;
        }
        // The next iteration starts afresh.
        st.at.iteration += 1;
        st.at.spp = 0;
        st.film = Film::new(w, h);
        st.it_stats = PathStats::default();
        st.at.it_render = 0.0;
        st.at.book_start = st.at.book;
    }
    let seconds = before + start.elapsed().as_secs_f64();
    if !interrupted {
        if let Some(c) = checkpoint.as_mut() {
            st.at.seconds = seconds;
            c(&st, true);
        }
    }
    let splitting = st
        .split_sum
        .iter()
        .zip(&st.split_count)
        .map(|(&s, &k)| if k > 0 { (s / k as f64) as f32 } else { 0.0 })
        .collect();
    let film = st.combiner.film(w, h);
    // Over the samples of the iterations that recorded their trees.
    let tree = (0..npix)
        .map(|i| st.tree_sum[i] as f32 / film.count(i).saturating_sub(st.at.frozen_spp).max(1) as f32)
        .collect();
    LearnedRender {
        output: RenderOutput { film, stats: st.stats, seconds, interrupted, spp: st.at.done },
        iterations: st.iterations,
        cache_cells: st.trainer.cells(),
        cache_bytes: st.trainer.memory_bytes(),
        bookkeeping_seconds: st.at.book,
        splitting,
        tree,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn spp_schedule_doubles_every_eight_and_sums_to_the_total() {
        assert_eq!(spp_schedule(4), vec![1, 1, 1, 1]);
        assert_eq!(spp_schedule(8), vec![1; 8]);
        assert_eq!(spp_schedule(9), vec![1; 9]);
        assert_eq!(spp_schedule(10), [vec![1; 8], vec![2]].concat());
        assert_eq!(spp_schedule(16), [vec![1; 8], vec![2; 4]].concat());
        assert_eq!(spp_schedule(27), [vec![1; 8], vec![2; 8], vec![3]].concat());
        for n in [1u32, 2, 3, 17, 64, 100, 1000, 4096] {
            let s = spp_schedule(n);
            assert_eq!(s.iter().sum::<u32>(), n);
            assert!(s.iter().all(|&k| k >= 1));
            // Sizes never shrink, except that the last may be smaller than twice its planned size.
            for (i, &k) in s.iter().enumerate().take(s.len() - 1) {
                assert_eq!(k, 1 << (i / 8));
            }
        }
        assert_eq!(iteration_seconds(0, 120.0), 1.0);
        assert_eq!(iteration_seconds(8, 120.0), 2.0);
        assert_eq!(iteration_seconds(0, 6.0), 0.1);
    }

    #[test]
    fn training_settles_after_two_close_learned_iterations() {
        let it = |learned: bool, trained: bool, f: f64, q: f64| Iteration {
            spp: 1,
            seconds: 0.0,
            bookkeeping_seconds: 0.0,
            learned,
            rel_variance: 0.0,
            rel_variance_all: 0.0,
            rays_per_sample: 0.0,
            weight: 0.0,
            image_factor: f,
            mean_factor: q,
            trained,
            paths_per_sample: 0.0,
            cells: 0,
        };
        // A pretraining iteration next to a learned one with the same F does not count.
        let mut its = vec![it(false, true, 8.0, 0.8), it(true, true, 8.0, 0.8)];
        assert!(!settled(&its, 0.02));
        // F within 2% but q not: still training.
        its.push(it(true, true, 8.1, 0.7));
        assert!(!settled(&its, 0.02));
        // Both within 2% of the previous iteration's: settled, and it stays so once the later
        // iterations are frozen (they do not train).
        its.push(it(true, true, 8.2, 0.71));
        assert!(settled(&its, 0.02));
        its.push(it(true, false, 8.2, 0.9));
        assert!(settled(&its, 0.02));
        // 0 never settles; a looser threshold settles sooner.
        assert!(!settled(&its, 0.0));
        assert!(settled(&its[..3], 0.2));
    }

    #[test]
    fn relative_variance_is_the_per_sample_relative_error_with_outliers_left_out() {
        // 4×1 pixels, estimate 1 everywhere, ε = 0: pixel values 1 ± a (two samples each) give
        // a per-sample squared error a². One pixel with a huge error is trimmed (trim 0.25).
        let mut film = Film::new(4, 1);
        let mut tile = crate::film::FilmTile::new(0, 0, 4, 1);
        for (x, a) in [(0u32, 0.1f32), (1, 0.2), (2, 0.3), (3, 10.0)] {
            tile.add(x, 0, Color::splat(1.0 + a));
            tile.add(x, 0, Color::splat(1.0 - a));
        }
        film.merge_tile(&tile);
        let est = vec![Color::ONE; 4];
        let all = relative_variance(&film, &est, 1e-12, 0.0);
        let want = (0.01 + 0.04 + 0.09 + 100.0) / 4.0;
        assert!((all - want).abs() < 1e-6 * want, "{all} vs {want}");
        let trimmed = relative_variance(&film, &est, 1e-12, 0.25);
        assert!((trimmed - 0.14 / 3.0).abs() < 1e-6, "{trimmed}");
        // Against a wrong estimate, the error includes the bias: (1 − 0.5)² / 0.5² = 1 more.
        let half = relative_variance(&film, &[Color::splat(0.5); 4], 1e-12, 0.25);
        assert!((half - (4.0 * 0.14 / 3.0 + 1.0)).abs() < 1e-5, "{half}");
    }

    #[test]
    fn relative_variance_predicts_the_study_relmse_of_the_mean() {
        // 64×64 pixels with truths 10…40 (where the study's 1/(r² + 0.01) and 1/(r + ε)² agree
        // to 1e-4) and per-pixel σ ∝ truth·(0.5…1.5), k = 4 normal samples each. Against the
        // truth, V is the per-sample relative variance, so E[relMSE of the mean] = V/k. The
        // relMSE estimate's standard error comes from its per-pixel terms; 5 SE.
        let (w, h, k) = (64u32, 64u32, 4u32);
        let mut s = crate::sampler::Sampler::new(9, 0, 0);
        let mut normal = || {
            let (u1, u2) = (s.next_1d().max(1e-7) as f64, s.next_1d() as f64);
            ((-2.0 * u1.ln()).sqrt() * (std::f64::consts::TAU * u2).cos()) as f32
        };
        let mut film = Film::new(w, h);
        let mut tile = crate::film::FilmTile::new(0, 0, w, h);
        let mut truth = Vec::new();
        for y in 0..h {
            for x in 0..w {
                let t = 10.0 + 30.0 * ((x * 7 + y * 13) % 64) as f32 / 63.0;
                let sigma = 0.3 * t * (0.5 + ((x + 3 * y) % 11) as f32 / 10.0);
                truth.push(Color::splat(t));
                for _ in 0..k {
                    tile.add(x, y, Color::new(t + sigma * normal(), t + sigma * normal(), t + sigma * normal()));
                }
            }
        }
        film.merge_tile(&tile);
        let v = relative_variance(&film, &truth, 1e-6, 0.0);
        let terms = crate::study::metrics::rel_error_map(&film.mean_image(), &truth);
        let n = terms.len() as f64;
        let rel = terms.iter().sum::<f64>() / n;
        let se = (terms.iter().map(|e| (e - rel).powi(2)).sum::<f64>() / (n - 1.0) / n).sqrt();
        assert!((v / k as f64 - rel).abs() < 5.0 * se, "V/k {} vs relMSE {rel} ± {se}", v / k as f64);
        assert!(se < 0.05 * rel);
    }

    #[test]
    fn pixel_estimates_blur_a_5x5_box() {
        let (w, h) = (7u32, 5u32);
        let mut img = vec![Color::ZERO; 35];
        img[2 * 7 + 3] = Color::splat(25.0);
        let b = pixel_estimate(&img, None, 16, w, h, &Estimate::Blur);
        // The centre pixel's box holds all 25 pixels: 25/25 = 1. At x = 1 the box is shrunk
        // to columns 0..=3 (4 wide, 5 high): 25/20; at x = 0 it misses the bright pixel.
        assert_eq!(b[2 * 7 + 3], Color::ONE);
        assert_eq!(b[2 * 7 + 1], Color::splat(1.25));
        assert_eq!(b[2 * 7 + 5], Color::splat(1.25));
        assert_eq!(b[2 * 7], Color::ZERO);
        // A corner pixel (0, 0) of the 7×5 image averages its 3×3 shrunk box.
        let ones = pixel_estimate(&vec![Color::ONE; 35], None, 16, w, h, &Estimate::Blur);
        assert!(ones.iter().all(|c| (*c - Color::ONE).abs().max_element() < 1e-6));
        assert_eq!(pixel_estimate(&[Color::splat(-1.0)], None, 1, 1, 1, &Estimate::Raw), vec![Color::ZERO]);
    }

    #[test]
    fn few_samples_widen_the_box_and_hold_back_non_local_means() {
        // At least 256 samples per estimate: 17×17 at 1 spp, 9×9 at 4, 5×5 from 11 on.
        assert_eq!(blur_radius(1), 8);
        assert_eq!(blur_radius(2), 6);
        assert_eq!(blur_radius(4), 4);
        assert_eq!(blur_radius(10), 3);
        assert_eq!(blur_radius(11), 2);
        assert_eq!(blur_radius(1 << 20), 2);
        assert!((1..64).all(|n| (2 * blur_radius(n) + 1).pow(2) as u32 * n >= BLUR_SAMPLES.min(25 * n)));
        // A 1-spp image with one lit pixel in every 8×8 block: a 5×5 box leaves pixels at 0,
        // the 1-spp box none.
        let (w, h) = (32u32, 24u32);
        let img: Vec<Color> = (0..w * h)
            .map(|i| if (i % w) % 8 == 0 && (i / w) % 8 == 0 { Color::splat(64.0) } else { Color::ZERO })
            .collect();
        assert!(pixel_estimate(&img, None, 16, w, h, &Estimate::Blur).iter().any(|c| c.max_element() == 0.0));
        let one = pixel_estimate(&img, None, 1, w, h, &Estimate::Blur);
        assert!(one.iter().all(|c| c.min_element() > 0.0));
        // Non-local means waits for NLM_MIN_SPP samples: the box before, variance or not.
        let var = vec![Color::splat(1.0); (w * h) as usize];
        assert_eq!(
            pixel_estimate(&img, Some(&var), NLM_MIN_SPP - 1, w, h, &Estimate::Nlm),
            one_box(&img, NLM_MIN_SPP - 1, w, h)
        );
        assert_ne!(
            pixel_estimate(&img, Some(&var), NLM_MIN_SPP, w, h, &Estimate::Nlm),
            one_box(&img, NLM_MIN_SPP, w, h)
        );
    }

    fn one_box(img: &[Color], spp: u32, w: u32, h: u32) -> Vec<Color> {
        pixel_estimate(img, None, spp, w, h, &Estimate::Blur)
    }

    #[test]
    fn combined_films_weight_means_and_variances() {
        let mut a = Film::new(1, 1);
        let mut b = Film::new(1, 1);
        let mut ta = crate::film::FilmTile::new(0, 0, 1, 1);
        let mut tb = crate::film::FilmTile::new(0, 0, 1, 1);
        for v in [1.0f32, 3.0] {
            ta.add(0, 0, Color::splat(v));
        }
        for v in [4.0f32, 6.0, 5.0, 5.0] {
            tb.add(0, 0, Color::splat(v));
        }
        a.merge_tile(&ta);
        b.merge_tile(&tb);
        let mut c = Combiner::new(1);
        c.add(&a, [1.0; 2]);
        c.add(&b, [3.0; 2]);
        let f = c.film(1, 1);
        // (1·2 + 3·5)/4 = 4.25; a = (1/4, 3/4), Σa² = 5/8:
        // Var = (1/16·2.25² + 9/16·0.75²) / (3/8) = (5.0625 + 5.0625)/16 · 8/3 = 1.6875.
        assert!((f.mean(0).x - 4.25).abs() < 1e-6);
        assert!((f.variance_of_mean(0).x - 1.6875).abs() < 1e-5, "{}", f.variance_of_mean(0));
        assert_eq!(f.count(0), 6);
        // Equal weights give the usual s²/n of the iterations' means.
        let mut e = Combiner::new(1);
        for v in [1.0f32, 2.0, 6.0] {
            let mut t = crate::film::FilmTile::new(0, 0, 1, 1);
            t.add(0, 0, Color::splat(v));
            let mut film = Film::new(1, 1);
            film.merge_tile(&t);
            e.add(&film, [2.0; 2]);
        }
        // mean 3, s² = (4 + 1 + 9)/2 = 7, s²/3 = 7/3.
        assert!((e.film(1, 1).variance_of_mean(0).x - 7.0 / 3.0).abs() < 1e-5);
    }

    #[test]
    fn a_reweighted_first_image_is_as_if_added_with_the_new_weight() {
        // Two pixels of a 2×1 film (one of each checkerboard square), two images: the first
        // added with weights [1.3, 1.3] then reweighted to count / v, against the first added with
        // count / v directly; then the same second image on both.
        let film = |values: [&[f32]; 2]| {
            let mut t = crate::film::FilmTile::new(0, 0, 2, 1);
            for (x, vs) in values.iter().enumerate() {
                for &v in vs.iter() {
                    t.add(x as u32, 0, Color::new(v, 2.0 * v, 0.5 * v));
                }
            }
            let mut f = Film::new(2, 1);
            f.merge_tile(&t);
            f
        };
        let first = film([&[1.0, 3.0], &[2.0, 2.5, 7.0]]);
        let second = film([&[4.0, 6.0, 5.0, 5.0], &[0.5]]);
        let v = [0.3, 7.0];
        let mut a = Combiner::new(2);
        a.add(&first, [1.3, 1.3]);
        a.reweight(v, 2);
        // A single image: Σw² = (Σw)² exactly (with 1.3, Σw² and Σw scaled separately leave
        // pixel 1 at Σw²/(Σw)² = 1 − 1.1e-16), and no variance between images yet.
        assert!((0..2).all(|i| a.weight2[i] == a.weight[i] * a.weight[i]), "{:?} {:?}", a.weight2, a.weight);
        assert!(a.variance().iter().all(|c| *c == Color::ZERO), "{:?}", a.variance());
        let mut b = Combiner::new(2);
        // Pixel i's weight: count / v[parity(i)] (the driver passes the other square's V).
        let direct = [first.count(0) as f64 / v[parity(0, 2)], first.count(1) as f64 / v[parity(1, 2)]];
        b.add(&first, direct);
        for c in [&mut a, &mut b] {
            c.add(&second, [2.0, 0.25]);
        }
        let close = |x: f32, y: f32| (x - y).abs() <= 1e-6 * y.abs().max(1e-30);
        for (ma, mb) in a.mean().iter().zip(b.mean()) {
            assert!((0..3).all(|c| close(ma[c], mb[c])), "means {ma} and {mb}");
        }
        for (va, vb) in a.variance().iter().zip(b.variance()) {
            assert!((0..3).all(|c| close(va[c], vb[c]) && vb[c] > 0.0), "variances {va} and {vb}");
        }
        // And the weights are not those of the first add: the test would see a missing reweight.
        let mut plain = Combiner::new(2);
        plain.add(&first, [1.3, 1.3]);
        plain.add(&second, [2.0, 0.25]);
        assert!(!close(plain.mean()[0].x, b.mean()[0].x) && !close(plain.mean()[1].x, b.mean()[1].x));
    }
}
