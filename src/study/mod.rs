//! `roulette study`: renders one scene with several termination strategies, at equal samples
//! or equal time, in K independent runs each, and measures bias, variance, error, time and
//! efficiency against a reference, with convergence curves on a power-of-two schedule.
//!
//! Each run fills one film in passes whose cumulative sample counts are 1, 2, 4, 8, … (the
//! sample indices continue across passes, so the passes together are one ordinary render);
//! after each pass the run's relMSE is measured, which gives the curve. Only the passes are
//! timed as render time; the measuring is timed apart as bookkeeping and reported.

pub mod metrics;
pub mod plan;
pub mod report;

use crate::film::Film;
use crate::hash::Fnv64;
use crate::image::{read_exr_with_variance, to_srgb8, write_exr, write_png_rgb8, ExrMeta};
use crate::integrator::termination::learned::LearnedSpec;
use crate::integrator::termination::spec::Spec;
use crate::integrator::{DielectricMode, PathIntegrator, PathSettings, PathStats};
use crate::math::Color;
use crate::render::{learned, render, RenderJob};
use crate::sampler::SamplerKind;
use crate::scene::Scene;
use anyhow::{bail, Context, Result};
use metrics::{efficiency, rel_error_map, rel_mse, runs_metrics, RunImage, RunsMetrics};
use std::fmt;
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicBool, Ordering};
use std::time::Instant;

/// A study that cannot run because of what it was given (a reference of the wrong size or
/// unreadable, a biased reference strategy, no runs): the caller's error, not the study's.
#[derive(Debug, thiserror::Error)]
#[error("{0}")]
pub struct InputError(pub String);

/// How much each run renders.
#[derive(Clone, Copy, Debug)]
pub enum Budget {
    Spp(u32),
    Seconds(f64),
}

/// Where the reference image comes from.
#[derive(Clone, Debug)]
pub enum ReferenceSource {
    File(PathBuf),
    /// Rendered by roulette with an unbiased strategy, cached in `cache` (None: not cached).
    Render {
        spp: u32,
        termination: Spec,
        cache: Option<PathBuf>,
    },
}

pub struct StudyConfig {
    /// The scene as the user named it (for the page).
    pub scene_name: String,
    pub budget: Budget,
    pub runs: u32,
    pub seed: u64,
    pub reference: ReferenceSource,
    /// The command line, for the page.
    pub command: String,
    /// Progress lines on stderr.
    pub verbose: bool,
}

/// One strategy: a termination rule, what to do at smooth dielectrics and the sampler.
/// Written `TERMINATION[/DIELECTRIC][/SAMPLER]`, e.g. `rr:albedo,start=3`, `rr:mitsuba/split:2`
/// or `rr:albedo/sobol`.
#[derive(Clone, Debug, PartialEq)]
pub struct Strategy {
    /// As the user wrote it (names the files and the rows of the report).
    pub name: String,
    /// The classic rule (for a learned strategy: the scene's, which it pretrains with).
    pub termination: Spec,
    pub dielectric: Option<DielectricMode>,
    /// A learned strategy (EARS, ADRRS), rendered in training iterations.
    pub learned: Option<LearnedSpec>,
    /// The sampler (None: the study's).
    pub sampler: Option<SamplerKind>,
}

impl Strategy {
    /// The integrator settings of this strategy over the scene's.
    pub fn settings(&self, base: &PathSettings) -> PathSettings {
        PathSettings {
            termination: if self.learned.is_some() { base.termination.clone() } else { self.termination.clone() },
            dielectric: self.dielectric.unwrap_or(base.dielectric),
            sampler: self.sampler.unwrap_or(base.sampler),
            ..base.clone()
        }
    }

    /// The termination as text (the learned spec or the classic rule, normal form).
    pub fn termination_text(&self) -> String {
        match &self.learned {
            Some(l) => l.to_string(),
            None => self.termination.to_string(),
        }
    }
}

impl fmt::Display for Strategy {
    /// The normal form, which parses back to the same strategy.
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "{}", self.termination_text())?;
        if let Some(d) = self.dielectric {
            write!(f, "/{d}")?;
        }
        if let Some(s) = self.sampler {
            write!(f, "/{s}")?;
        }
        Ok(())
    }
}

impl std::str::FromStr for Strategy {
    type Err = String;
    fn from_str(s: &str) -> std::result::Result<Strategy, String> {
        let s = s.trim();
        // After the termination: a dielectric mode and a sampler, each at most once, in any
        // order. A learned strategy's `estimate=FILE.exr` may hold '/'s: the segments up to
        // the one that ends the file name belong to the termination.
        let segs: Vec<&str> = s.split('/').collect();
        let in_path = |head: &str| {
            head.rfind("estimate=").is_some_and(|i| {
                let v = head[i + "estimate=".len()..].split(',').next().unwrap_or("");
                v != "blur" && v != "raw" && !v.to_ascii_lowercase().ends_with(".exr")
            })
        };
        let mut k = 1;
        if LearnedSpec::is_learned(segs[0]) {
            while k < segs.len() && in_path(&segs[..k].join("/")) {
                k += 1;
            }
        }
        let head = segs[..k].join("/");
        let t = head.as_str();
        let parts = &segs[k..];
        let (mut d, mut sampler) = (None, None);
        for &p in parts {
            if let Ok(k) = p.parse::<SamplerKind>() {
                if sampler.replace(k).is_some() {
                    return Err(format!("strategy '{s}': names a sampler twice"));
                }
            } else {
                let m = p.parse::<DielectricMode>().map_err(|e| {
                    format!(
                        "strategy '{s}': '{p}' is neither a sampler (independent, sobol) nor a dielectric mode ({e})"
                    )
                })?;
                if d.replace(m).is_some() {
                    return Err(format!("strategy '{s}': names a dielectric mode twice"));
                }
            }
        }
        let name = s.to_string();
        if LearnedSpec::is_learned(t) {
            let l = t.parse::<LearnedSpec>().map_err(|e| format!("strategy {e}"))?;
            return Ok(Strategy { name, termination: Spec::default(), dielectric: d, learned: Some(l), sampler });
        }
        let termination = t.parse::<Spec>().map_err(|e| format!("strategy '{s}': {e}"))?;
        Ok(Strategy { name, termination, dielectric: d, learned: None, sampler })
    }
}

/// Parses strategies separated by ';' (errors name no flag).
pub fn parse_strategies(list: &str) -> std::result::Result<Vec<Strategy>, String> {
    let mut v = Vec::new();
    for s in list.split(';').map(str::trim).filter(|s| !s.is_empty()) {
        v.push(s.parse::<Strategy>()?);
    }
    if v.is_empty() {
        return Err("give at least one strategy, separated by ';' (e.g. 'cutoff:5;rr:albedo')".into());
    }
    let mut names: Vec<&str> = v.iter().map(|s| s.name.as_str()).collect();
    names.sort();
    if let Some(w) = names.windows(2).find(|w| w[0] == w[1]) {
        return Err(format!("'{}' is given twice", w[0]));
    }
    Ok(v)
}

/// A point of a convergence curve: after `spp` samples per pixel and `seconds` of rendering.
#[derive(Clone, Copy, Debug, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct CurvePoint {
    pub spp: f64,
    pub seconds: f64,
    pub rel_mse: f64,
}

#[derive(Clone, Debug, serde::Serialize)]
pub struct StrategyResult {
    pub name: String,
    pub termination: String,
    pub dielectric: String,
    /// `independent` or `sobol`.
    pub sampler: String,
    /// The rule cuts paths off (a cutoff or a depth= limit, or the scene's max_depth).
    pub biased_by_construction: bool,
    /// Samples per pixel per run (mean over runs; equal-time runs may differ).
    pub spp: f64,
    pub spp_per_run: Vec<u32>,
    /// Render seconds per run (mean), the passes only.
    pub seconds: f64,
    pub samples_per_second: f64,
    pub rays_per_second: f64,
    pub rays_per_sample: f64,
    pub mean_path_length: f64,
    /// Share of paths ended by escape, absorption, roulette, cutoff.
    pub ended_by: [f64; 4],
    pub mean_roulette_weight: f64,
    pub max_roulette_weight: f64,
    pub splits: u64,
    pub metrics: RunsMetrics,
    /// Each run's final relMSE, and the standard error of their mean (`metrics.rel_mse`).
    pub rel_mse_per_run: Vec<f64>,
    pub rel_mse_se: f64,
    pub efficiency: f64,
    /// Standard error of the efficiency, from that of relMSE (time per run is nearly fixed).
    pub efficiency_se: f64,
    /// Efficiency over the best strategy's (1 for the best).
    pub relative_efficiency: f64,
    /// 1 / (own error × seconds), the own error being relMSE with the reference's noise taken
    /// out ([`metrics::own_rel_error`]), and that over the best strategy's by this measure.
    pub own_efficiency: f64,
    pub relative_own_efficiency: f64,
    pub best: bool,
    /// relMSE against samples and seconds, averaged over runs.
    pub curve: Vec<CurvePoint>,
    /// Seconds spent measuring (relMSE after each pass, metrics, maps), over all runs.
    pub bookkeeping_seconds: f64,
    /// Render seconds over all runs.
    pub render_seconds: f64,
    /// For a learned strategy: what it learned.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub learned: Option<LearnedSummary>,
}

#[derive(Clone, Debug, serde::Serialize)]
pub struct StudyResult {
    pub scene: String,
    pub width: u32,
    pub height: u32,
    pub mode: String,
    pub runs: u32,
    pub seed: u64,
    pub reference: String,
    pub reference_rel_variance: f64,
    pub command: String,
    pub renderer_version: String,
    pub strategies: Vec<StrategyResult>,
    pub bookkeeping_share: f64,
    pub notes: Vec<String>,
    /// Ctrl-C stopped the study; only the strategies done by then are in it.
    pub interrupted: bool,
}

/// The images of a study, for the page and the EXR files.
pub struct StudyImages {
    pub reference: Vec<Color>,
    pub reference_var: Option<Vec<Color>>,
    /// Per strategy, per run: (mean, variance of the mean, spp, seconds).
    pub runs: Vec<Vec<RunOutput>>,
}

pub struct RunOutput {
    pub mean: Vec<Color>,
    pub var: Vec<Color>,
    pub spp: u32,
    pub seconds: f64,
    pub seed: u64,
    /// What a learned strategy's run learned (None for classic rules).
    pub learned: Option<LearnedRun>,
}

/// A learned strategy's run: per-pixel maps and its iterations (each with the relMSE of the
/// image after it).
pub struct LearnedRun {
    pub splitting: Vec<f32>,
    pub tree: Vec<f32>,
    pub iterations: Vec<(learned::Iteration, f64)>,
    pub cache_cells: usize,
    pub cache_bytes: usize,
    pub training_seconds: f64,
}

/// What the report says about a learned strategy: its first run's iterations.
#[derive(Clone, Debug, serde::Serialize)]
pub struct LearnedSummary {
    pub iterations: Vec<learned::Iteration>,
    /// relMSE of the image after each iteration.
    pub rel_mse: Vec<f64>,
    pub cache_cells: usize,
    pub cache_bytes: usize,
    /// Training, statistics and cache builds (part of the render time).
    pub training_seconds: f64,
    /// Means over pixels and runs of the maps.
    pub mean_splitting: f64,
    pub mean_tree: f64,
}

/// Seed of the reference render: far from the runs' seeds (seed, seed + 1, …).
fn reference_seed(seed: u64) -> u64 {
    seed ^ 0x9e37_79b9_7f4a_7c15
}

/// The cache key of a reference render: scene content, the settings that change the image,
/// the reference's spp, seed and strategy, and the renderer version.
pub fn reference_key(scene: &Scene, settings: &PathSettings, spp: u32, seed: u64) -> u64 {
    let mut h = Fnv64::new();
    h.write_str(env!("CARGO_PKG_VERSION"));
    h.write_u64(scene.content_hash);
    h.write_str(&format!(
        "{}x{} spp={spp} seed={seed} {}",
        scene.camera.width,
        scene.camera.height,
        settings_text(scene, settings)
    ));
    h.finish()
}

/// The settings that change a render's image (besides size, samples and seed), as text: the
/// termination, where roulette starts, max_depth, direct-light sampling, rectangle-light
/// sampling, hidden emitters, the dielectric mode and the ray-tracing backend (whose float
/// rounding differs).
pub fn settings_text(scene: &Scene, i: &PathSettings) -> String {
    format!(
        "t={} start={} max_depth={} sampling={} rect={} hide={} dielectric={} accel={} sampler={}",
        i.termination,
        i.roulette_start(),
        i.max_depth.map_or(-1, |d| d as i64),
        i.sampling,
        scene.rect_solid_angle,
        i.hide_emitters,
        i.dielectric,
        scene.accel_kind.name(),
        i.sampler
    )
}

fn log(cfg: &StudyConfig, msg: String) {
    if cfg.verbose {
        eprintln!("{msg}");
    }
}

fn reference(
    scene: &Scene,
    settings: &PathSettings,
    cfg: &StudyConfig,
    cancel: &AtomicBool,
) -> Result<(Vec<Color>, Option<Vec<Color>>, String)> {
    let (w, h) = (scene.camera.width, scene.camera.height);
    match &cfg.reference {
        ReferenceSource::File(p) => {
            let (rw, rh, img, var) = read_exr_with_variance(p).map_err(|e| InputError(crate::error_text(&e)))?;
            if (rw, rh) != (w, h) {
                let m = format!("reference {}: {rw}×{rh} pixels, but the scene renders {w}×{h}", p.display());
                return Err(InputError(m).into());
            }
            if img.iter().any(|c| !c.is_finite()) {
                return Err(InputError(format!("reference {}: holds NaN or infinite pixels", p.display())).into());
            }
            Ok((img, var, format!("{} (given)", p.display())))
        }
        ReferenceSource::Render { spp, termination: t, cache } => {
            if t.is_biased() {
                return Err(
                    InputError(format!("reference strategy {t}: the reference needs an unbiased strategy")).into()
                );
            }
            let seed = reference_seed(cfg.seed);
            // Independent samples whatever the study's sampler: the reference's per-pixel
            // variance (its noise, subtracted from bias²) is only an estimate of its error then.
            let ref_settings =
                PathSettings { termination: t.clone(), sampler: SamplerKind::Independent, ..settings.clone() };
            let key = reference_key(scene, &ref_settings, *spp, seed);
            let file = cache.as_ref().map(|d| d.join(format!("reference-{key:016x}.exr")));
            if let Some(f) = file.as_ref().filter(|f| f.is_file()) {
                if let Ok((rw, rh, img, var)) = read_exr_with_variance(f) {
                    if (rw, rh) == (w, h) {
                        log(cfg, format!("reference: cached {}", f.display()));
                        return Ok((img, var, format!("roulette, {spp} spp, {t} (cached {})", f.display())));
                    }
                }
            }
            log(cfg, format!("reference: rendering {spp} spp with {t}"));
            let integrator = PathIntegrator::new(ref_settings);
            let start = Instant::now();
            let mut film = Film::new(w, h);
            let job = RenderJob { samples: 0..*spp, seed, cancel, progress: &|_| {}, resume: None, retrace: false };
            let ok = render(scene, &integrator, &job, &mut film).completed;
            let (img, var) = (film.mean_image(), film.variance_image());
            let secs = start.elapsed().as_secs_f64();
            if !ok {
                bail!("study interrupted while rendering the reference");
            }
            if let Some(f) = &file {
                let dir = f.parent().unwrap_or(Path::new("."));
                std::fs::create_dir_all(dir).with_context(|| format!("creating cache folder {}", dir.display()))?;
                // Written under a temporary name and renamed, so that a study running beside
                // this one never reads a half-written reference.
                let tmp = f.with_extension(format!("tmp{}", std::process::id()));
                write_exr(&tmp, w, h, &img, Some(&var), &ExrMeta { spp: *spp, seconds: secs, seed })?;
                std::fs::rename(&tmp, f).with_context(|| format!("moving {} to {}", tmp.display(), f.display()))?;
                log(cfg, format!("reference: {secs:.1} s, cached as {}", f.display()));
            }
            Ok((img, Some(var), format!("roulette, {spp} spp, {t}")))
        }
    }
}

/// One run: passes with cumulative spp 1, 2, 4, … until the budget is spent. None if
/// interrupted.
fn run_once(
    scene: &Scene,
    integrator: &PathIntegrator,
    seed: u64,
    budget: Budget,
    reference: &[Color],
    cancel: &AtomicBool,
) -> Option<(Film, PathStats, Vec<CurvePoint>, f64, f64)> {
    let mut acc = Run { film: Film::new(scene.camera.width, scene.camera.height), stats: PathStats::default(), spp: 0 };
    let mut curve = Vec::new();
    let (mut render_s, mut book_s) = (0.0f64, 0.0f64);
    let mut next = 1u32;
    loop {
        let n = match budget {
            Budget::Spp(total) => next.min(total) - acc.spp,
            Budget::Seconds(t) => {
                let left = t - render_s;
                if left <= 0.0 {
                    break;
                }
                let want = next - acc.spp;
                if acc.spp == 0 {
                    want
                } else {
                    // Shorten the last pass so that it ends near the budget.
                    let rate = acc.spp as f64 / render_s.max(1e-9);
                    want.min(((left * rate).ceil() as u32).max(1))
                }
            }
        };
        if n == 0 {
            break;
        }
        let t0 = Instant::now();
        let job =
            RenderJob { samples: acc.spp..acc.spp + n, seed, cancel, progress: &|_| {}, resume: None, retrace: false };
        let out = render(scene, integrator, &job, &mut acc.film);
        acc.stats.merge(&out.stats);
        acc.spp += n;
        let ok = out.completed;
        render_s += t0.elapsed().as_secs_f64();
        if !ok {
            return None;
        }
        let t1 = Instant::now();
        curve.push(CurvePoint {
            spp: acc.spp as f64,
            seconds: render_s,
            rel_mse: rel_mse(&acc.film.mean_image(), reference),
        });
        book_s += t1.elapsed().as_secs_f64();
        if acc.spp >= next {
            next = next.saturating_mul(2);
        }
        if let Budget::Spp(total) = budget {
            if acc.spp >= total {
                break;
            }
        }
        if acc.spp == u32::MAX {
            break;
        }
    }
    Some((acc.film, acc.stats, curve, render_s, book_s))
}

fn learned_summary(runs: &[RunOutput]) -> Option<LearnedSummary> {
    let first = runs.first()?.learned.as_ref()?;
    let mean_of = |f: &dyn Fn(&LearnedRun) -> &Vec<f32>| {
        let (mut s, mut n) = (0.0f64, 0usize);
        for r in runs.iter().filter_map(|r| r.learned.as_ref()) {
            s += f(r).iter().map(|&v| v as f64).sum::<f64>();
            n += f(r).len();
        }
        s / n.max(1) as f64
    };
    Some(LearnedSummary {
        iterations: first.iterations.iter().map(|(i, _)| i.clone()).collect(),
        rel_mse: first.iterations.iter().map(|(_, e)| *e).collect(),
        cache_cells: first.cache_cells,
        cache_bytes: first.cache_bytes,
        training_seconds: first.training_seconds,
        mean_splitting: mean_of(&|r| &r.splitting),
        mean_tree: mean_of(&|r| &r.tree),
    })
}

/// A run's film, counters, curve, render and bookkeeping seconds, and what a learned run
/// learned.
type RunResult = (Film, PathStats, Vec<CurvePoint>, f64, f64, Option<LearnedRun>);

/// One run of a learned strategy: its iterations (training included in the render time),
/// with a curve point after each. None if interrupted.
fn run_learned_once(
    scene: &Scene,
    settings: &PathSettings,
    spec: &LearnedSpec,
    seed: u64,
    budget: Budget,
    reference: &[Color],
    cancel: &AtomicBool,
) -> Option<RunResult> {
    let mut curve = Vec::new();
    let mut per_iteration = Vec::new();
    let (mut spp, mut secs, mut book) = (0u32, 0.0f64, 0.0f64);
    let mut observe = |it: &learned::Iteration, img: &[Color]| {
        let t = Instant::now();
        spp += it.spp;
        secs += it.seconds + it.bookkeeping_seconds;
        let e = rel_mse(img, reference);
        curve.push(CurvePoint { spp: spp as f64, seconds: secs, rel_mse: e });
        per_iteration.push((it.clone(), e));
        book += t.elapsed().as_secs_f64();
    };
    let b = match budget {
        Budget::Spp(n) => learned::LearnedBudget::Spp(n),
        Budget::Seconds(t) => learned::LearnedBudget::Seconds(t),
    };
    let r = learned::render_learned_from(scene, settings, spec, b, seed, cancel, &|_| {}, &mut observe, None, None);
    if r.output.interrupted {
        return None;
    }
    // The iterations as the render ended them (the first one's weight is set when the second
    // arrives), each with the relMSE the curve had after it.
    for (p, it) in per_iteration.iter_mut().zip(&r.iterations) {
        p.0 = it.clone();
    }
    let render_s = r.iterations.iter().map(|i| i.seconds).sum::<f64>() + r.bookkeeping_seconds;
    let run = LearnedRun {
        splitting: r.splitting,
        tree: r.tree,
        iterations: per_iteration,
        cache_cells: r.cache_cells,
        cache_bytes: r.cache_bytes,
        training_seconds: r.bookkeeping_seconds,
    };
    Some((r.output.film, r.output.stats, curve, render_s, book, Some(run)))
}

/// A run's film being filled pass by pass (sample indices continue across passes, so the
/// passes together equal one render of the total).
struct Run {
    film: Film,
    stats: PathStats,
    spp: u32,
}

/// Averages the runs' curves at the sample counts every run reached on the power-of-two
/// schedule, then appends the mean final point.
fn mean_curve(curves: &[Vec<CurvePoint>]) -> Vec<CurvePoint> {
    let pow2 = |c: &Vec<CurvePoint>| -> Vec<CurvePoint> {
        c.iter().copied().filter(|p| (p.spp as u64).is_power_of_two()).collect()
    };
    let p2: Vec<Vec<CurvePoint>> = curves.iter().map(pow2).collect();
    let len = p2.iter().map(Vec::len).min().unwrap_or(0);
    let k = curves.len() as f64;
    let mut out: Vec<CurvePoint> = (0..len)
        .map(|j| CurvePoint {
            spp: p2[0][j].spp,
            seconds: p2.iter().map(|c| c[j].seconds).sum::<f64>() / k,
            rel_mse: p2.iter().map(|c| c[j].rel_mse).sum::<f64>() / k,
        })
        .collect();
    let last: Vec<CurvePoint> = curves.iter().filter_map(|c| c.last().copied()).collect();
    if last.len() == curves.len() && !last.is_empty() {
        let fin = CurvePoint {
            spp: last.iter().map(|p| p.spp).sum::<f64>() / k,
            seconds: last.iter().map(|p| p.seconds).sum::<f64>() / k,
            rel_mse: last.iter().map(|p| p.rel_mse).sum::<f64>() / k,
        };
        if out.last().is_none_or(|p| p.spp != fin.spp) {
            out.push(fin);
        }
    }
    out
}

/// One run's result: its images (and a learned run's maps), counters, curve and times.
pub struct JobOutput {
    pub run: RunOutput,
    pub stats: PathStats,
    pub curve: Vec<CurvePoint>,
    pub render_seconds: f64,
    pub bookkeeping_seconds: f64,
}

/// The study's reference: the image, the variance of its pixels (when known) and where it
/// came from.
pub struct Reference {
    pub image: Vec<Color>,
    pub var: Option<Vec<Color>>,
    pub description: String,
}

/// The reference of a study (given, cached, or rendered now).
pub fn make_reference(
    scene: &Scene,
    settings: &PathSettings,
    cfg: &StudyConfig,
    cancel: &AtomicBool,
) -> Result<Reference> {
    let (image, var, description) = reference(scene, settings, cfg, cancel)?;
    Ok(Reference { image, var, description })
}

/// One run of strategy `st` with `seed`, over the scene whose other settings are
/// `settings`; None if interrupted.
pub fn run_job(
    scene: &Scene,
    settings: &PathSettings,
    st: &Strategy,
    seed: u64,
    budget: Budget,
    reference: &[Color],
    cancel: &AtomicBool,
) -> Option<JobOutput> {
    let st_settings = st.settings(settings);
    let once = match &st.learned {
        Some(l) => run_learned_once(scene, &st_settings, l, seed, budget, reference, cancel),
        None => run_once(scene, &PathIntegrator::new(st_settings), seed, budget, reference, cancel)
            .map(|(f, s, c, rs, bs)| (f, s, c, rs, bs, None)),
    };
    let (film, stats, curve, rs, bs, learned_run) = once?;
    let run = RunOutput {
        mean: film.mean_image(),
        var: film.variance_image(),
        spp: film_spp(&curve),
        seconds: rs,
        seed,
        learned: learned_run,
    };
    Some(JobOutput { run, stats, curve, render_seconds: rs, bookkeeping_seconds: bs })
}

/// Whether every strategy can render the scene's film (a learned one's oracle estimate must
/// have its size).
pub fn check_sizes(strategies: &[Strategy], (w, h): (u32, u32)) -> Result<()> {
    for st in strategies {
        if let Some(l) = &st.learned {
            l.check_size(w, h).map_err(|e| InputError(format!("strategy '{}': {e}", st.name)))?;
        }
    }
    Ok(())
}

/// Runs the study: one integrator per strategy over the one scene, whose other settings are
/// `settings`. Stops (keeping the strategies done) when `cancel` is set.
pub fn run(
    scene: &Scene,
    settings: &PathSettings,
    cfg: &StudyConfig,
    strategies: &[Strategy],
    cancel: &AtomicBool,
) -> Result<(StudyResult, StudyImages)> {
    if cfg.runs == 0 {
        return Err(InputError("a study needs at least one run".into()).into());
    }
    check_sizes(strategies, (scene.camera.width, scene.camera.height))?;
    let reference = make_reference(scene, settings, cfg, cancel)?;
    // Rounds: run k of every strategy, then run k + 1, so that a machine whose speed drifts
    // over minutes (another process, the clock, the cache) weighs on every strategy alike
    // instead of on the ones that happened to run last.
    let mut done: Vec<Vec<JobOutput>> = strategies.iter().map(|_| Vec::new()).collect();
    let mut interrupted = false;
    'rounds: for k in 0..cfg.runs {
        for (st, runs) in strategies.iter().zip(done.iter_mut()) {
            if cancel.load(Ordering::Relaxed) {
                interrupted = true;
                break 'rounds;
            }
            let seed = cfg.seed.wrapping_add(k as u64);
            let Some(out) = run_job(scene, settings, st, seed, cfg.budget, &reference.image, cancel) else {
                interrupted = true;
                break 'rounds;
            };
            log(
                cfg,
                format!("  {} run {}/{}: {} spp in {:.2} s", st.name, k + 1, cfg.runs, out.run.spp, out.render_seconds),
            );
            runs.push(out);
        }
    }
    if interrupted {
        keep_complete_rounds(&mut done);
    }
    if interrupted && done.is_empty() {
        bail!("study interrupted before its first strategy was done; nothing written");
    }
    let size = (scene.camera.width, scene.camera.height);
    Ok(assemble(cfg, settings, size, strategies, done, reference, interrupted))
}

/// The study's result from its runs: `done[i]` holds the runs of `strategies[i]` (fewer
/// strategies than given when it was interrupted), measured against `reference`.
pub fn assemble(
    cfg: &StudyConfig,
    settings: &PathSettings,
    (w, h): (u32, u32),
    strategies: &[Strategy],
    done: Vec<Vec<JobOutput>>,
    reference: Reference,
    interrupted: bool,
) -> (StudyResult, StudyImages) {
    let Reference { image: reference, var: reference_var, description: ref_desc } = reference;
    let mut results = Vec::new();
    let mut images = Vec::new();
    let mut notes = Vec::new();
    if let Some(d) = settings.max_depth {
        notes.push(format!(
            "the scene's max_depth cuts every path (and the reference) after {d} vertices: \
             the study measures error against that cut-off image"
        ));
    }
    for (st, jobs) in strategies.iter().zip(done) {
        let st_settings = st.settings(settings);
        if st_settings.sampler == SamplerKind::Sobol && jobs.len() < 2 {
            notes.push(format!(
                "{}: one run of a sobol strategy: its variance and bias² come from the spread of each \
                 pixel's samples, which under sobol is not their error; give --runs 2 or more",
                st.name
            ));
        }
        let mut runs = Vec::new();
        let mut curves = Vec::new();
        let mut stats = PathStats::default();
        let (mut render_s, mut book_s) = (0.0, 0.0);
        for j in jobs {
            stats.merge(&j.stats);
            render_s += j.render_seconds;
            book_s += j.bookkeeping_seconds;
            runs.push(j.run);
            curves.push(j.curve);
        }
        let t0 = Instant::now();
        let ri: Vec<RunImage> = runs.iter().map(|r| RunImage { mean: &r.mean, var_of_mean: &r.var }).collect();
        let m = runs_metrics(&ri, &reference, reference_var.as_deref());
        book_s += t0.elapsed().as_secs_f64();
        let kf = runs.len() as f64;
        let secs = render_s / kf;
        let per_run: Vec<f64> = curves.iter().map(|c| c.last().map_or(0.0, |p| p.rel_mse)).collect();
        let rel_mse_se = if per_run.len() >= 2 {
            let mean = per_run.iter().sum::<f64>() / kf;
            (per_run.iter().map(|x| (x - mean).powi(2)).sum::<f64>() / (kf - 1.0) / kf).sqrt()
        } else {
            0.0
        };
        let eff = efficiency(m.rel_mse, secs);
        let own_eff = efficiency(metrics::own_rel_error(&m), secs);
        let paths = stats.paths().max(1) as f64;
        results.push(StrategyResult {
            name: st.name.clone(),
            termination: st.termination_text(),
            dielectric: st_settings.dielectric.to_string(),
            sampler: st_settings.sampler.to_string(),
            biased_by_construction: st_settings.is_biased(),
            spp: runs.iter().map(|r| r.spp as f64).sum::<f64>() / kf,
            spp_per_run: runs.iter().map(|r| r.spp).collect(),
            seconds: secs,
            samples_per_second: stats.samples as f64 / render_s.max(1e-9),
            rays_per_second: stats.rays as f64 / render_s.max(1e-9),
            rays_per_sample: stats.rays as f64 / stats.samples.max(1) as f64,
            mean_path_length: stats.mean_path_length(),
            ended_by: [0, 1, 2, 3].map(|i| stats.ended[i] as f64 / paths),
            mean_roulette_weight: stats.roulette_weight_sum / stats.roulette_survivals.max(1) as f64,
            max_roulette_weight: stats.roulette_weight_max,
            splits: stats.splits,
            efficiency: eff,
            efficiency_se: if m.rel_mse > 0.0 { eff * rel_mse_se / m.rel_mse } else { 0.0 },
            rel_mse_per_run: per_run,
            rel_mse_se,
            metrics: m,
            relative_efficiency: 0.0,
            own_efficiency: own_eff,
            relative_own_efficiency: 0.0,
            best: false,
            curve: mean_curve(&curves),
            bookkeeping_seconds: book_s,
            render_seconds: render_s,
            learned: learned_summary(&runs),
        });
        images.push(runs);
    }
    if interrupted {
        let rounds = results.first().map_or(0, |r| r.spp_per_run.len());
        notes.push(if results.len() == strategies.len() {
            format!(
                "interrupted: {rounds} of {} runs of every strategy measured (the round in progress was left out)",
                cfg.runs
            )
        } else {
            format!(
                "interrupted: {} of {} strategies measured, 1 run each (the one in progress was left out)",
                results.len(),
                strategies.len()
            )
        });
    }
    let best = results.iter().map(|r| r.efficiency).fold(0.0, f64::max);
    let best_own = results.iter().map(|r| r.own_efficiency).fold(0.0, f64::max);
    for r in &mut results {
        r.relative_efficiency = if best > 0.0 { r.efficiency / best } else { 0.0 };
        r.relative_own_efficiency = if best_own > 0.0 { r.own_efficiency / best_own } else { 0.0 };
    }
    if let Some(b) =
        results.iter_mut().filter(|r| r.efficiency > 0.0).max_by(|a, b| a.efficiency.total_cmp(&b.efficiency))
    {
        b.best = true;
    }
    let ref_noise = reference_var.as_ref().map_or(0.0, |v| {
        let z = vec![Color::ZERO; v.len()];
        runs_metrics(&[RunImage { mean: &reference, var_of_mean: &z }], &reference, Some(v)).reference_rel_variance
    });
    for r in &results {
        if !r.biased_by_construction && r.metrics.rel_mse < 4.0 * ref_noise {
            notes.push(format!(
                "{}: its relMSE {:.2e} is within 4× the reference's own noise {ref_noise:.2e}; \
                 render the reference with more samples for a sharper measurement",
                r.name, r.metrics.rel_mse
            ));
        }
    }
    let render_total: f64 = results.iter().map(|r| r.render_seconds).sum();
    let book_total: f64 = results.iter().map(|r| r.bookkeeping_seconds).sum();
    let mode = match cfg.budget {
        Budget::Spp(n) => format!("equal samples: {n} spp per run"),
        Budget::Seconds(t) => format!("equal time: {t} s per run"),
    };
    let study = StudyResult {
        scene: cfg.scene_name.clone(),
        width: w,
        height: h,
        mode,
        runs: cfg.runs,
        seed: cfg.seed,
        reference: ref_desc,
        reference_rel_variance: ref_noise,
        command: cfg.command.clone(),
        renderer_version: env!("CARGO_PKG_VERSION").to_string(),
        strategies: results,
        bookkeeping_share: book_total / render_total.max(1e-12),
        notes,
        interrupted,
    };
    (study, StudyImages { reference, reference_var, runs: images })
}

/// After an interruption, what a study can report fairly: every strategy with the rounds all
/// of them finished; if the first round was not finished, the strategies that finished it
/// (the one in progress and those after it are left out).
fn keep_complete_rounds<T>(done: &mut Vec<Vec<T>>) {
    let rounds = done.iter().map(Vec::len).min().unwrap_or(0);
    if rounds > 0 {
        for runs in done.iter_mut() {
            runs.truncate(rounds);
        }
    } else {
        let finished = done.iter().take_while(|runs| !runs.is_empty()).count();
        done.truncate(finished);
    }
}

fn film_spp(curve: &[CurvePoint]) -> u32 {
    curve.last().map_or(0, |p| p.spp as u32)
}

/// Per-pixel error and variance maps of each strategy, for the page.
pub fn maps(images: &StudyImages) -> Vec<report::Maps> {
    let r = &images.reference;
    images
        .runs
        .iter()
        .map(|runs| {
            let k = runs.len() as f64;
            let mut error = vec![0.0; r.len()];
            for run in runs {
                for (e, v) in error.iter_mut().zip(rel_error_map(&run.mean, r)) {
                    *e += v / k;
                }
            }
            // The variance of one run's pixel mean: K times that of the mean over K ≥ 2 runs.
            let (_, var_of_mean) = mean_over_runs(runs);
            let per_run = if runs.len() >= 2 { k } else { 1.0 };
            let variance = var_of_mean
                .iter()
                .zip(r)
                .map(|(v, rc)| {
                    (0..3).map(|c| per_run * v[c] as f64 / ((rc[c] as f64).powi(2) + metrics::REL_EPS)).sum::<f64>()
                        / 3.0
                })
                .collect();
            // A learned strategy's maps, averaged over its runs.
            let mean_map = |f: &dyn Fn(&LearnedRun) -> &Vec<f32>| -> Option<Vec<f64>> {
                let maps: Vec<&Vec<f32>> = runs.iter().filter_map(|r| r.learned.as_ref().map(f)).collect();
                let first = maps.first()?;
                let mut m = vec![0.0; first.len()];
                for map in &maps {
                    for (a, &v) in m.iter_mut().zip(map.iter()) {
                        *a += v as f64 / maps.len() as f64;
                    }
                }
                Some(m)
            };
            report::Maps { error, variance, splitting: mean_map(&|r| &r.splitting), tree: mean_map(&|r| &r.tree) }
        })
        .collect()
}

/// Per-pixel mean of the runs' images and the variance of that mean: across runs (s²/K)
/// when there are several, else the run's own.
pub fn mean_over_runs(runs: &[RunOutput]) -> (Vec<Color>, Vec<Color>) {
    let k = runs.len();
    let n = runs[0].mean.len();
    let kf = k as f32;
    let mut mean = vec![Color::ZERO; n];
    for r in runs {
        for (m, x) in mean.iter_mut().zip(&r.mean) {
            *m += *x / kf;
        }
    }
    let var = if k >= 2 {
        (0..n)
            .map(|p| {
                let ss = runs.iter().fold(Color::ZERO, |acc, r| {
                    let d = r.mean[p] - mean[p];
                    acc + d * d
                });
                ss / ((kf - 1.0) * kf)
            })
            .collect()
    } else {
        runs[0].var.clone()
    };
    (mean, var)
}

/// A file-name-safe form of a strategy name.
pub fn slug(name: &str) -> String {
    let s: String = name.chars().map(|c| if c.is_ascii_alphanumeric() || c == '.' { c } else { '-' }).collect();
    s.trim_matches('-').to_string()
}

/// Writes index.html, metrics.json, metrics.csv, reference.exr, every run's EXR and each
/// strategy's mean over runs (`<strategy>-mean.exr`, variance across runs) into `dir`,
/// with the two plots as SVG and each strategy's first run (and the reference) as PNG.
pub fn write_outputs(dir: &Path, study: &mut StudyResult, images: &StudyImages) -> Result<()> {
    std::fs::create_dir_all(dir).with_context(|| format!("creating {}", dir.display()))?;
    let (w, h) = (study.width, study.height);
    let t0 = Instant::now();
    let maps = maps(images);
    let first: Vec<Vec<Color>> = images.runs.iter().map(|r| r[0].mean.clone()).collect();
    let page = report::html(study, &images.reference, &first, &maps)?;
    let book = t0.elapsed().as_secs_f64();
    let render_total: f64 = study.strategies.iter().map(|r| r.render_seconds).sum();
    let book_total: f64 = study.strategies.iter().map(|r| r.bookkeeping_seconds).sum::<f64>() + book;
    study.bookkeeping_share = book_total / render_total.max(1e-12);
    let write = |name: &str, bytes: &[u8]| -> Result<()> { crate::image::write_bytes_atomic(&dir.join(name), bytes) };
    write("index.html", page.as_bytes())?;
    // The plots and images also as files, for documents that cite a study.
    let (pt, ps) = report::plots(study)?;
    write("convergence-time.svg", pt.as_bytes())?;
    write("convergence-spp.svg", ps.as_bytes())?;
    let exposure = report::auto_exposure(&images.reference);
    write_png_rgb8(&dir.join("reference.png"), w, h, &to_srgb8(&images.reference, exposure))?;
    for (s, runs) in study.strategies.iter().zip(&images.runs) {
        write_png_rgb8(&dir.join(format!("{}.png", slug(&s.name))), w, h, &to_srgb8(&runs[0].mean, exposure))?;
    }
    // Learned strategies' maps, on the page's colour scales.
    let split: Vec<&[f64]> = maps.iter().filter_map(|m| m.splitting.as_deref()).collect();
    let tree: Vec<&[f64]> = maps.iter().filter_map(|m| m.tree.as_deref()).collect();
    let (slo, shi) = report::log_range(split.iter().copied());
    let (tlo, thi) = report::log_range(tree.iter().copied());
    for (s, m) in study.strategies.iter().zip(&maps) {
        if let (Some(sp), Some(tr)) = (&m.splitting, &m.tree) {
            let name = slug(&s.name);
            write_png_rgb8(&dir.join(format!("{name}-splitting.png")), w, h, &report::falsecolor(sp, slo, shi))?;
            write_png_rgb8(&dir.join(format!("{name}-tree.png")), w, h, &report::falsecolor(tr, tlo, thi))?;
        }
    }
    write("metrics.json", serde_json::to_string_pretty(study)?.as_bytes())?;
    write("metrics.csv", csv(study).as_bytes())?;
    let meta = |spp, seconds, seed| ExrMeta { spp, seconds, seed };
    write_exr(&dir.join("reference.exr"), w, h, &images.reference, images.reference_var.as_deref(), &meta(0, 0.0, 0))?;
    for (s, runs) in study.strategies.iter().zip(&images.runs) {
        let (mean, var) = mean_over_runs(runs);
        let p = dir.join(format!("{}-mean.exr", slug(&s.name)));
        write_exr(&p, w, h, &mean, Some(&var), &meta(runs.iter().map(|r| r.spp).sum(), s.render_seconds, study.seed))?;
        for (k, r) in runs.iter().enumerate() {
            let p = dir.join(format!("{}-run{}.exr", slug(&s.name), k + 1));
            write_exr(&p, w, h, &r.mean, Some(&r.var), &meta(r.spp, r.seconds, r.seed))?;
        }
    }
    Ok(())
}

pub fn csv(study: &StudyResult) -> String {
    let mut o = String::from(
        "strategy,termination,dielectric,spp,seconds,samples_per_second,rays_per_second,rays_per_sample,\
         mean_path_length,mse,rel_mse,rel_mse_se,rel_bias2,rel_bias2_se,rel_variance,bias,bias_se,\
         efficiency,efficiency_se,relative_efficiency,best,own_efficiency,relative_own_efficiency\n",
    );
    for s in &study.strategies {
        let m = &s.metrics;
        let q = |x: &str| format!("\"{}\"", x.replace('"', "\"\""));
        o.push_str(&format!(
            "{},{},{},{},{},{},{},{},{},{},{},{},{},{},{},{},{},{},{},{},{},{},{}\n",
            q(&s.name),
            q(&s.termination),
            q(&s.dielectric),
            s.spp,
            s.seconds,
            s.samples_per_second,
            s.rays_per_second,
            s.rays_per_sample,
            s.mean_path_length,
            m.mse,
            m.rel_mse,
            s.rel_mse_se,
            m.rel_bias2,
            m.rel_bias2_se,
            m.rel_variance,
            metrics::Diff::avg(&m.bias),
            metrics::Diff::avg(&m.bias_se),
            s.efficiency,
            s.efficiency_se,
            s.relative_efficiency,
            s.best,
            s.own_efficiency,
            s.relative_own_efficiency
        ));
    }
    o
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn an_interrupted_study_keeps_the_rounds_every_strategy_finished() {
        // Interrupted in round 3 (index 2) at the second strategy: two rounds for all.
        let mut d = vec![vec![1, 2, 3], vec![1, 2], vec![1, 2]];
        keep_complete_rounds(&mut d);
        assert_eq!(d, vec![vec![1, 2], vec![1, 2], vec![1, 2]]);
        // Interrupted in the first round at the third strategy: the two that finished it.
        let mut d = vec![vec![1], vec![1], vec![], vec![]];
        keep_complete_rounds(&mut d);
        assert_eq!(d, vec![vec![1], vec![1]]);
        // Interrupted before any run: nothing.
        let mut d: Vec<Vec<u32>> = vec![vec![], vec![]];
        keep_complete_rounds(&mut d);
        assert!(d.is_empty());
    }

    #[test]
    fn strategies_parse_with_dielectric_modes() {
        let v = parse_strategies("cutoff:5; rr:albedo ;rr:mitsuba/split:3").unwrap();
        assert_eq!(v.len(), 3);
        assert!(v[0].termination.is_biased());
        assert_eq!(v[2].dielectric, Some(DielectricMode::Split(3)));
        assert!(parse_strategies("").is_err());
        assert!(parse_strategies("rr:nope").unwrap_err().contains("rr:nope"));
        assert!(parse_strategies("rr:albedo;rr:albedo").unwrap_err().contains("twice"));
        assert!(parse_strategies("rr:albedo/mirror").is_err());
        // Display is a normal form that parses back to the same strategy.
        for s in ["rr:mitsuba/split:2", "split:4+rr:albedo,start=3,min=0.05/select", "cutoff:3"] {
            let a: Strategy = s.parse().unwrap();
            let b: Strategy = a.to_string().parse().unwrap();
            assert_eq!((a.termination, a.dielectric), (b.termination, b.dielectric), "{s}");
        }
        assert_eq!(v[2].to_string(), "rr:mitsuba/split:3");
        // A sampler may follow too, before or after the dielectric mode.
        let base = PathSettings::default();
        for s in ["rr:albedo/sobol", "rr:albedo/split:2/sobol", "rr:albedo/sobol/split:2", "ears/sobol"] {
            let a: Strategy = s.parse().unwrap();
            assert_eq!(a.sampler, Some(SamplerKind::Sobol), "{s}");
            assert_eq!(a.settings(&base).sampler, SamplerKind::Sobol, "{s}");
            let b: Strategy = a.to_string().parse().unwrap();
            assert_eq!((a.termination, a.dielectric, a.sampler), (b.termination, b.dielectric, b.sampler), "{s}");
        }
        assert_eq!("rr:albedo/sobol/split:2".parse::<Strategy>().unwrap().to_string(), "rr:albedo/split:2/sobol");
        let plain: Strategy = "rr:albedo".parse().unwrap();
        let sobol_base = PathSettings { sampler: SamplerKind::Sobol, ..PathSettings::default() };
        assert_eq!(plain.settings(&sobol_base).sampler, SamplerKind::Sobol, "the study's sampler by default");
        let e = parse_strategies("rr:albedo/sobol/independent").unwrap_err();
        assert!(e.contains("sampler twice"), "{e}");
        let e = parse_strategies("rr:albedo/halton").unwrap_err();
        assert!(e.contains("neither a sampler") && e.contains("halton"), "{e}");
        // A learned strategy may name a file: its '/'s are not suffixes (only a trailing
        // sampler or dielectric mode is).
        let e = parse_strategies("ears,estimate=/no/such/ref.exr/sobol").unwrap_err();
        assert!(e.contains("estimate=/no/such/ref.exr:"), "{e}");
        let e = parse_strategies("rr:albedo/no/sobol").unwrap_err();
        assert!(e.contains("'no' is neither"), "{e}");
        // A learned strategy's bad suffix is named as such, as a classic one's.
        for (s, bad) in
            [("ears/halton", "halton"), ("ears,min=0.1/split:99", "split:99"), ("ears,estimate=blur/zap", "zap")]
        {
            let e = parse_strategies(s).unwrap_err();
            assert!(e.contains(&format!("'{bad}' is neither")), "{s}: {e}");
        }
    }

    #[test]
    fn mean_curve_keeps_common_powers_of_two_and_the_final_point() {
        let p = |spp: f64, s: f64, e: f64| CurvePoint { spp, seconds: s, rel_mse: e };
        let a = vec![p(1.0, 1.0, 1.0), p(2.0, 2.0, 0.5), p(4.0, 4.0, 0.25), p(7.0, 7.0, 0.1)];
        let b = vec![p(1.0, 3.0, 3.0), p(2.0, 4.0, 1.5), p(5.0, 9.0, 0.3)];
        let m = mean_curve(&[a, b]);
        assert_eq!(m.len(), 3);
        assert_eq!((m[0].spp, m[0].seconds, m[0].rel_mse), (1.0, 2.0, 2.0));
        assert_eq!((m[1].spp, m[1].seconds, m[1].rel_mse), (2.0, 3.0, 1.0));
        assert_eq!((m[2].spp, m[2].seconds), (6.0, 8.0));
        assert!((m[2].rel_mse - 0.2).abs() < 1e-12);
    }

    #[test]
    fn mean_over_runs_and_its_variance() {
        let run = |v: f32, var: f32| RunOutput {
            mean: vec![Color::splat(v); 2],
            var: vec![Color::splat(var); 2],
            spp: 1,
            learned: None,
            seconds: 0.0,
            seed: 0,
        };
        // Runs 1, 2, 3, 6: mean 3, sample variance (4 + 1 + 0 + 9)/3 = 14/3, of the mean /4.
        let (m, v) = mean_over_runs(&[run(1.0, 9.0), run(2.0, 9.0), run(3.0, 9.0), run(6.0, 9.0)]);
        assert!((m[1].x - 3.0).abs() < 1e-6);
        assert!((v[0].y - 14.0 / 12.0).abs() < 1e-6, "{}", v[0].y);
        // One run: its own variance of the mean.
        let (m, v) = mean_over_runs(&[run(2.0, 0.5)]);
        assert_eq!((m[0].z, v[0].z), (2.0, 0.5));
    }

    #[test]
    fn slugs_are_file_names() {
        assert_eq!(slug("rr:albedo,start=3/split:2"), "rr-albedo-start-3-split-2");
        assert_eq!(slug("cutoff:5"), "cutoff-5");
    }
}
