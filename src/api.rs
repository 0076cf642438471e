//! The library's front door, shared by the command line and the Python module, so that both
//! make the same render from the same options: load a scene ([`load`]), check a render's
//! options against it ([`RenderOptions::plan`]), render ([`render`]: a classic or learned
//! termination, output variables, a preview hook), the statistics the command line writes
//! with `--stats` ([`Rendered::stats`]), and studies ([`study()`]).
//!
//! Options are checked before any work: a bad one is an [`OptionError`] naming it in its
//! command-line form (`--spp 0: …`); [`OptionError::python_message`] names it as a keyword
//! argument instead (`spp=0: …`).

use crate::accel::AccelKind;
use crate::film::Film;
use crate::integrator::termination::learned::{LearnedPolicy, LearnedSpec};
use crate::integrator::termination::Classic;
use crate::integrator::PathStats;
use crate::integrator::{PathIntegrator, PathSettings};
use crate::math::Color;
use crate::partial::{PartHeader, PartOptions, PartStats};
use crate::render::aov::{render_aovs, Aov, Channel};
use crate::render::learned::{
    render_learned_from, spp_schedule, Iteration, LearnedBudget, LearnedRender, LearnedState, StateObserver,
};
use crate::render::{in_pool, render_passes_from, RenderOutput};
use crate::scene::{build, Scene, SceneDesc};
use crate::study::{self, Budget, ReferenceSource, StudyConfig, StudyResult};
use anyhow::Result;
use std::collections::HashMap;
use std::ops::Range;
use std::path::PathBuf;
use std::sync::atomic::AtomicBool;
use std::sync::Arc;

/// A bad option value or a combination of options that does not go together (the user's
/// error: exit code 2 on the command line, `ValueError` in Python).
#[derive(Debug, Clone, PartialEq)]
pub struct OptionError(pub String);

impl std::fmt::Display for OptionError {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(&self.0)
    }
}

impl std::error::Error for OptionError {}

impl OptionError {
    /// The message with options named as Python keyword arguments: `--max-depth 7: …`
    /// becomes `max_depth=7: …`, a later `--rr-depth` becomes `rr_depth`.
    pub fn python_message(&self) -> String {
        python_names(&self.0)
    }
}

/// Rewrites command-line option names in `msg` as keyword arguments (see
/// [`OptionError::python_message`]).
pub fn python_names(msg: &str) -> String {
    let mut out = String::new();
    let mut rest = msg;
    while let Some(i) = rest.find("--") {
        out.push_str(&rest[..i]);
        let after = &rest[i + 2..];
        let n = after.find(|c: char| !(c.is_ascii_lowercase() || c == '-')).unwrap_or(after.len());
        if n == 0 {
            out.push_str("--");
            rest = after;
            continue;
        }
        // `--aov` is the keyword `aovs`.
        let name = after[..n].replace('-', "_");
        out.push_str(if name == "aov" { "aovs" } else { &name });
        rest = &after[n..];
        // `--opt VALUE:` → `opt=VALUE:` (a value ends at the colon of the message).
        if let Some(v) = rest.strip_prefix(' ') {
            if let Some(end) = v.find(": ") {
                if !v[..end].contains(' ') {
                    out.push('=');
                    out.push_str(&v[..end]);
                    rest = &v[end..];
                }
            }
        }
    }
    out.push_str(rest);
    out
}

fn err(msg: impl Into<String>) -> anyhow::Error {
    OptionError(msg.into()).into()
}

/// Checks one `NAME=VALUE` scene parameter (Mitsuba's `-D`).
pub fn parse_define(d: &str) -> Result<(String, String), OptionError> {
    let Some((k, v)) = d.split_once('=') else {
        return Err(OptionError(format!("-D {d}: expected NAME=VALUE")));
    };
    check_define_name(k).map_err(|e| OptionError(format!("-D {d}: {e}")))?;
    Ok((k.to_string(), v.to_string()))
}

/// The error text the front doors print ([`crate::error_text`]).
pub use crate::error_text;

/// A scene parameter's name must be what `$name` can refer to.
pub fn check_define_name(k: &str) -> Result<(), String> {
    if k.is_empty() || !k.chars().all(|c| c.is_ascii_alphanumeric() || c == '_') {
        return Err(format!("'{k}' is not a valid parameter name"));
    }
    Ok(())
}

/// A parsed scene file (or built-in scene): the description to build and the integrator
/// settings its file gives. Warnings (properties nobody read, mapped 0.x names) are in
/// `desc.warnings`.
pub fn parse(source: &str, defines: &HashMap<String, String>) -> Result<(SceneDesc, PathSettings)> {
    let desc = build::load(source, defines)?;
    let settings = PathSettings::from_desc(&desc.integrator)?;
    Ok((desc, settings))
}

/// A scene loaded once and rendered many times: the built scene, its file's settings, sample
/// count and seed, the loader's warnings and the load time (parsing, meshes, images, BVH).
pub struct Loaded {
    pub source: String,
    pub scene: Scene,
    pub settings: PathSettings,
    pub spp: u32,
    pub seed: u64,
    pub warnings: Vec<String>,
    pub load_seconds: f64,
}

/// Parses and builds a scene. `rect_solid_angle` samples rectangle lights by solid angle.
pub fn load(source: &str, defines: &HashMap<String, String>, rect_solid_angle: bool) -> Result<Loaded> {
    load_with(source, defines, rect_solid_angle, None)
}

/// [`load`] tracing with `accel` (None: [`AccelKind::default_kind`]).
pub fn load_with(
    source: &str,
    defines: &HashMap<String, String>,
    rect_solid_angle: bool,
    accel: Option<AccelKind>,
) -> Result<Loaded> {
    let start = std::time::Instant::now();
    let (mut desc, settings) = parse(source, defines)?;
    desc.rect_solid_angle = rect_solid_angle;
    let (spp, seed, warnings) = (desc.spp, desc.seed, desc.warnings.clone());
    let scene = Scene::with_accel(desc, accel.unwrap_or_else(AccelKind::default_kind));
    Ok(Loaded {
        source: source.to_string(),
        scene,
        settings,
        spp,
        seed,
        warnings,
        load_seconds: start.elapsed().as_secs_f64(),
    })
}

/// Command-line overrides of the integrator a scene file gives (shared by renders and studies).
#[derive(Clone, Debug, Default)]
pub struct Overrides {
    /// Mitsuba's counting; −1 = unbounded.
    pub max_depth: Option<i64>,
    pub rr_depth: Option<u32>,
    /// A classic rule (a learned one goes through [`RenderOptions::termination`]).
    pub termination: Option<String>,
    pub dielectric: Option<String>,
    /// `independent` or `sobol`.
    pub sampler: Option<String>,
}

impl Overrides {
    /// The file's settings with these overrides.
    pub fn apply(&self, file: &PathSettings) -> Result<PathSettings, OptionError> {
        let mut settings = file.clone();
        if let Some(d) = self.max_depth {
            settings.max_depth = match d {
                -1 => None,
                d if (0..=u32::MAX as i64).contains(&d) => Some(d as u32),
                d => return Err(OptionError(format!("--max-depth {d}: must be -1 (unbounded) or ≥ 0"))),
            };
        }
        if let Some(r) = self.rr_depth {
            // Rules without their own start= follow it, wherever the rule came from.
            settings.rr_depth = r;
        }
        if let Some(spec) = &self.termination {
            settings.termination = spec.parse().map_err(|e| OptionError(format!("--termination {e}")))?;
        }
        if let Some(d) = &self.dielectric {
            settings.dielectric = d.parse().map_err(|e| OptionError(format!("--dielectric {e}")))?;
        }
        if let Some(s) = &self.sampler {
            settings.sampler = s.parse().map_err(|e| OptionError(format!("--sampler {e}")))?;
        }
        Ok(settings)
    }
}

/// What a render may override; `None` keeps the scene file's value.
#[derive(Clone, Debug, Default)]
pub struct RenderOptions {
    pub spp: Option<u64>,
    pub seed: Option<u64>,
    /// Classic (`rr:albedo`, …) or learned (`ears`, …).
    pub termination: Option<String>,
    pub dielectric: Option<String>,
    /// `mis`, `light` or `bsdf`.
    pub sampling: Option<String>,
    /// `independent` or `sobol` (None: the scene file's `<sampler type>`).
    pub sampler: Option<String>,
    pub max_depth: Option<i64>,
    pub rr_depth: Option<u32>,
    /// Seconds (learned terminations only).
    pub time: Option<f64>,
    /// Worker threads (None: one per core). The image does not depend on it.
    pub threads: Option<usize>,
    pub aovs: Vec<Aov>,
    /// `(I, N)`: render only the I-th (from 0) of N disjoint ranges of sample indices.
    pub shard: Option<(u32, u32)>,
}

/// A render's options checked against its scene: what [`render`] does.
#[derive(Clone, Debug)]
pub struct Plan {
    pub settings: PathSettings,
    pub learned: Option<LearnedSpec>,
    pub spp: u32,
    pub seed: u64,
    pub time: Option<f64>,
    pub threads: Option<usize>,
    pub aovs: Vec<Aov>,
    /// The sample indices rendered: `0..spp`, or a shard's part of it.
    pub samples: Range<u32>,
    pub shard: Option<(u32, u32)>,
}

/// The sample indices of shard `i` of `n` of `0..spp`: ⌊i·spp/n⌋ .. ⌊(i+1)·spp/n⌋, so that the
/// shards are disjoint and their union is every sample.
pub fn shard_range(spp: u32, i: u32, n: u32) -> Range<u32> {
    let at = |k: u32| (k as u64 * spp as u64 / n as u64) as u32;
    at(i)..at(i + 1)
}

impl RenderOptions {
    /// Checks the options against the scene file's settings, sample count and seed.
    pub fn plan(&self, file: &PathSettings, file_spp: u32, file_seed: u64) -> Result<Plan, OptionError> {
        let mut learned = match self.termination.as_deref() {
            Some(t) if LearnedSpec::is_learned(t) => {
                Some(t.parse::<LearnedSpec>().map_err(|e| OptionError(format!("--termination {e}")))?)
            }
            _ => None,
        };
        // A learned strategy pretrains with the scene's classic rule.
        let overrides = Overrides {
            max_depth: self.max_depth,
            rr_depth: self.rr_depth,
            termination: if learned.is_some() { None } else { self.termination.clone() },
            dielectric: self.dielectric.clone(),
            sampler: self.sampler.clone(),
        };
        let mut settings = overrides.apply(file)?;
        // The scene file may name a learned termination; the caller's wins.
        if self.termination.is_none() {
            learned = settings.learned.clone();
        } else if learned.is_none() {
            settings.learned = None;
        }
        if let Some(t) = self.time {
            if let Some((i, n)) = self.shard {
                return Err(OptionError(format!(
                    "--time with --shard {i}/{n}: shards split a sample count; give --spp (or --time-limit to stop)"
                )));
            }
            if !(t.is_finite() && t > 0.0) {
                return Err(OptionError(format!("--time {t}: must be a positive number of seconds")));
            }
            if self.spp.is_some() {
                return Err(OptionError("give --time or --spp, not both".into()));
            }
        }
        if self.aovs.contains(&Aov::Splitting) && learned.is_none() {
            return Err(OptionError(
                "--aov splitting needs a learned termination (--termination ears or adrrs)".into(),
            ));
        }
        let spp = match self.spp {
            Some(n) => build::check_spp(n).map_err(|e| OptionError(format!("--spp {n}: {e}")))?,
            None => file_spp,
        };
        if let Some(s) = &self.sampling {
            settings.sampling = s.parse().map_err(|e| OptionError(format!("--sampling {e}")))?;
        }
        if self.threads == Some(0) {
            return Err(OptionError("--threads must be at least 1".into()));
        }
        let samples = match self.shard {
            None => 0..spp,
            Some((i, n)) => {
                if n == 0 || i >= n {
                    return Err(OptionError(format!(
                        "--shard {i}/{n}: I must be in 0..N (shards are numbered from 0), N ≥ 1"
                    )));
                }
                if n > spp {
                    return Err(OptionError(format!("--shard {i}/{n}: more shards than the {spp} samples per pixel")));
                }
                if learned.is_some() {
                    return Err(OptionError(format!(
                        "--shard {i}/{n}: a learned termination trains on all of its samples and cannot be sharded"
                    )));
                }
                if !self.aovs.is_empty() {
                    return Err(OptionError(format!(
                        "--shard {i}/{n}: output variables are made when the shards are merged (roulette merge --aov)"
                    )));
                }
                shard_range(spp, i, n)
            }
        };
        Ok(Plan {
            settings,
            learned,
            spp,
            seed: self.seed.unwrap_or(file_seed),
            time: self.time,
            threads: self.threads,
            aovs: self.aovs.clone(),
            samples,
            shard: self.shard,
        })
    }
}

/// What a learned render did besides its image.
pub struct LearnedInfo {
    pub iterations: Vec<Iteration>,
    pub cache_cells: usize,
    pub cache_bytes: usize,
    pub bookkeeping_seconds: f64,
    /// Per pixel: the mean factor at the first bounce.
    pub splitting: Vec<f32>,
    /// Per pixel: the path tree's size.
    pub tree: Vec<f32>,
}

/// A finished (or interrupted) render.
pub struct Rendered {
    pub output: RenderOutput,
    /// The integrator the render used (its settings and the name of its termination).
    pub integrator: PathIntegrator,
    pub learned: Option<LearnedInfo>,
    /// The output variables asked for, channel by channel, in the order asked.
    pub aovs: Vec<Channel>,
    pub seed: u64,
}

/// Called with the image so far (row-major linear RGB) after every pass of a classic render
/// and every iteration of a learned one.
pub type Preview<'a> = &'a mut (dyn FnMut(&[Color]) + Send);

/// What a checkpoint's hook is given after every completed pass, and once more at the end.
pub struct Snapshot<'a> {
    /// The film so far (for a learned render, that of the iteration in flight).
    pub film: &'a Film,
    /// The counters and the render time so far, over all runs.
    pub stats: PathStats,
    pub seconds: f64,
    /// A learned render's state ([`LearnedState::encode`] gives what a resume needs with the
    /// film).
    pub learned: Option<&'a LearnedState>,
    /// The render's last state: it finished, or was interrupted.
    pub last: bool,
    /// It finished.
    pub complete: bool,
}

/// A checkpoint's hook (see [`Snapshot`]).
pub type Checkpoint<'a> = &'a mut (dyn FnMut(&Snapshot) + Send);

/// A render continued from a checkpoint: its film, counters and render time so far, and a
/// learned render's state (whose film is then that of the iteration in flight).
pub struct Resume {
    pub film: Film,
    pub stats: PathStats,
    pub seconds: f64,
    pub learned: Option<LearnedState>,
}

/// Renders `scene` as `plan` says. `cancel` stops it within a pixel (the image keeps the
/// samples it has); `progress` gets the samples each finished tile added. A plan the scene
/// cannot render (a learned strategy's oracle estimate of another size) is an error, before
/// anything is rendered.
pub fn render(
    scene: &Scene,
    plan: &Plan,
    cancel: &AtomicBool,
    progress: &(dyn Fn(u64) + Sync),
    preview: Option<Preview>,
) -> std::result::Result<Rendered, String> {
    render_with(scene, plan, None, cancel, progress, preview, None)
}

/// [`render`], continuing `resume` if given (each pixel from its first missing sample: the
/// result is the film an uninterrupted render makes, bit for bit, as the film's sums are
/// exact; a learned render continues its state as it was), and calling `checkpoint` after
/// every pass and at the end.
///
/// A `resume` that cannot continue this plan is an error, before anything is rendered: a
/// film of another size than the scene's, or a learned state where the plan is classic (or
/// none where it is learned), which would otherwise be dropped without a word.
pub fn render_with(
    scene: &Scene,
    plan: &Plan,
    resume: Option<Resume>,
    cancel: &AtomicBool,
    progress: &(dyn Fn(u64) + Sync),
    preview: Option<Preview>,
    checkpoint: Option<Checkpoint>,
) -> std::result::Result<Rendered, String> {
    if let Some(spec) = &plan.learned {
        spec.check_size(scene.camera.width, scene.camera.height).map_err(|e| format!("termination {spec}: {e}"))?;
    }
    if let Some(r) = &resume {
        let (w, h) = (scene.camera.width, scene.camera.height);
        if (r.film.width, r.film.height) != (w, h) {
            return Err(format!(
                "--resume: the resumed film is {}×{}, the scene renders {w}×{h}",
                r.film.width, r.film.height
            ));
        }
        match (&plan.learned, &r.learned) {
            (Some(spec), None) => {
                return Err(format!(
                    "--resume: the plan's termination is learned ({spec}) but the resumed render has no learned state"
                ))
            }
            (None, Some(_)) => {
                return Err(
                    "--resume: the resumed render has a learned state but the plan's termination is classic".into()
                )
            }
            _ => {}
        }
    }
    Ok(run(scene, plan, resume, cancel, progress, preview, checkpoint))
}

fn run(
    scene: &Scene,
    plan: &Plan,
    resume: Option<Resume>,
    cancel: &AtomicBool,
    progress: &(dyn Fn(u64) + Sync),
    mut preview: Option<Preview>,
    mut checkpoint: Option<Checkpoint>,
) -> Rendered {
    let settings = &plan.settings;
    let integrator = match &plan.learned {
        Some(spec) => {
            let classic = Classic::new(settings.termination.clone(), settings.rr_depth, settings.dielectric);
            let policy = LearnedPolicy { spec: spec.clone(), classic, learned: None, record: true, keys: None };
            PathIntegrator::with_policy(settings.clone(), Arc::new(policy))
        }
        None => PathIntegrator::new(settings.clone()),
    };
    let (output, learned) = match &plan.learned {
        Some(spec) => {
            let budget = match plan.time {
                Some(t) => LearnedBudget::Seconds(t),
                None => LearnedBudget::Spp(plan.spp),
            };
            let mut observe = |_: &Iteration, img: &[Color]| {
                if let Some(p) = preview.as_mut() {
                    p(img)
                }
            };
            let wants = checkpoint.is_some();
            let mut save = |st: &LearnedState, last: bool| {
                if let Some(c) = checkpoint.as_mut() {
                    let complete = last && st.at.iteration as usize == spp_schedule(plan.spp).len();
                    let film = &st.film;
                    c(&Snapshot {
                        film,
                        stats: st.total_stats(),
                        seconds: st.at.seconds,
                        learned: Some(st),
                        last,
                        complete,
                    })
                }
            };
            let state_hook: Option<StateObserver> = if wants { Some(&mut save) } else { None };
            let resumed = resume.and_then(|r| r.learned);
            let r = in_pool(plan.threads, || {
                render_learned_from(
                    scene,
                    settings,
                    spec,
                    budget,
                    plan.seed,
                    cancel,
                    progress,
                    &mut observe,
                    resumed,
                    state_hook,
                )
            });
            let LearnedRender { output, iterations, cache_cells, cache_bytes, bookkeeping_seconds, splitting, tree } =
                r;
            (output, Some(LearnedInfo { iterations, cache_cells, cache_bytes, bookkeeping_seconds, splitting, tree }))
        }
        None => {
            let start = std::time::Instant::now();
            let (w, h) = (scene.camera.width, scene.camera.height);
            let (mut film, mut stats, before, first) = match resume {
                Some(r) => {
                    let first: Vec<u32> = (0..(w * h) as usize).map(|i| plan.samples.start + r.film.count(i)).collect();
                    (r.film, r.stats, r.seconds, Some(first))
                }
                None => (Film::new(w, h), PathStats::default(), 0.0, None),
            };
            let mut observe = |f: &Film, st: &PathStats| {
                if let Some(p) = preview.as_mut() {
                    p(&f.mean_image())
                }
                if let Some(c) = checkpoint.as_mut() {
                    let seconds = before + start.elapsed().as_secs_f64();
                    c(&Snapshot { film: f, stats: st.clone(), seconds, learned: None, last: false, complete: false })
                }
            };
            let observe: Option<crate::render::PassObserver> = Some(&mut observe);
            let (done, spp) = in_pool(plan.threads, || match plan.time {
                Some(t) => {
                    timed_passes(scene, &integrator, t, plan.seed, cancel, progress, &mut film, &mut stats, observe)
                }
                None => {
                    let done = render_passes_from(
                        scene,
                        &integrator,
                        plan.samples.clone(),
                        plan.seed,
                        cancel,
                        progress,
                        &mut film,
                        &mut stats,
                        first.as_deref(),
                        observe,
                    );
                    (done, plan.spp)
                }
            });
            let seconds = before + start.elapsed().as_secs_f64();
            if let Some(c) = checkpoint.as_mut() {
                let stats = stats.clone();
                c(&Snapshot { film: &film, stats, seconds, learned: None, last: true, complete: done })
            }
            (RenderOutput { film, stats, seconds, interrupted: !done, spp }, None)
        }
    };
    let mut aovs = Vec::new();
    let traced =
        in_pool(plan.threads, || render_aovs(scene, &output.film, plan.seed, plan.settings.sampler, &plan.aovs));
    let mut traced = traced.into_iter();
    for a in &plan.aovs {
        match a {
            Aov::Splitting => {
                let values = learned.as_ref().map(|l| l.splitting.clone()).unwrap_or_default();
                aovs.push(Channel { name: "splitting".into(), values });
            }
            _ => aovs.extend(traced.by_ref().take(a.channels().len())),
        }
    }
    Rendered { output, integrator, learned, aovs, seed: plan.seed }
}

/// A classic render for `seconds` of rendering: passes of 1, 1, 2, 4, … spp (at most 64 more
/// each), the last shortened at the measured rate to end near the budget. Returns whether it
/// finished (not cancelled) and the samples per pixel it rendered. Not a pure function of
/// the options: how many samples fit depends on the machine.
#[allow(clippy::too_many_arguments)]
fn timed_passes(
    scene: &Scene,
    integrator: &PathIntegrator,
    seconds: f64,
    seed: u64,
    cancel: &AtomicBool,
    progress: &(dyn Fn(u64) + Sync),
    film: &mut Film,
    stats: &mut PathStats,
    mut observe: Option<crate::render::PassObserver>,
) -> (bool, u32) {
    use crate::integrator::Integrator;
    let start = std::time::Instant::now();
    let (mut spp, mut next) = (0u32, 1u32);
    loop {
        let elapsed = start.elapsed().as_secs_f64();
        if elapsed >= seconds || spp == u32::MAX {
            return (true, spp);
        }
        let want = next - spp;
        let n = if spp == 0 {
            want
        } else {
            let rate = spp as f64 / elapsed.max(1e-9);
            want.min((((seconds - elapsed) * rate).ceil() as u32).max(1))
        };
        let job =
            crate::render::RenderJob { samples: spp..spp + n, seed, cancel, progress, resume: None, retrace: false };
        let out = crate::render::render(scene, integrator, &job, film);
        stats.merge(&out.stats);
        if !out.completed {
            return (false, spp);
        }
        spp += n;
        integrator.end_pass(&out.records);
        if let Some(f) = observe.as_mut() {
            f(film, stats);
        }
        if spp >= next {
            next = next.saturating_mul(2).min(spp.saturating_add(64));
        }
    }
}

/// Everything that changes a render's image besides its samples, as text: two renders (or
/// parts of one) with the same scene hash and key make the same pixels from the same samples.
pub fn image_key(scene: &Scene, plan: &Plan) -> String {
    format!(
        "roulette {} {}x{} seed={} spp={} {}",
        env!("CARGO_PKG_VERSION"),
        scene.camera.width,
        scene.camera.height,
        plan.seed,
        plan.spp,
        study::settings_text(scene, &plan.settings)
    )
}

/// Makes this process trace with the backend a part was made with, unless one was chosen
/// (`--accel` or `ROULETTE_ACCEL`): call before any thread starts. See [`accel_mismatch`].
pub fn use_accel_of_part(h: &PartHeader) {
    if std::env::var("ROULETTE_ACCEL").map_or(true, |v| v.is_empty()) {
        if let Some(a) = &h.options.accel {
            std::env::set_var("ROULETTE_ACCEL", a);
        }
    }
}

/// Why `scene` cannot continue or complete a part: it traces with another backend than the
/// part was made with (None when they agree, or the part predates the record).
pub fn accel_mismatch(h: &PartHeader, scene: &Scene) -> Option<String> {
    let made = h.options.accel.as_deref()?;
    let now = scene.accel_kind.name();
    (made != now).then(|| format!("it was made with --accel {made}, and this process traces with {now}"))
}

/// The options a partial film was made with, to continue it (or to load its scene's
/// settings again for a merge).
pub fn options_of_part(h: &PartHeader, threads: Option<usize>) -> Result<RenderOptions, OptionError> {
    let o = &h.options;
    Ok(RenderOptions {
        spp: Some(h.spp as u64),
        seed: Some(h.seed),
        termination: o.termination.clone(),
        dielectric: o.dielectric.clone(),
        sampling: o.sampling.clone(),
        sampler: o.sampler.clone(),
        max_depth: o.max_depth,
        rr_depth: o.rr_depth,
        time: None,
        threads,
        aovs: Aov::parse_list(&o.aovs.join(",")).map_err(OptionError)?,
        shard: h.shard.map(|[i, n]| (i, n)),
    })
}

/// What a partial film says of the render it belongs to (see [`crate::partial`]): `source`
/// and `defines` as the user gave them, the options and their plan, and the render's state.
pub struct PartOf<'a> {
    pub source: &'a str,
    pub scene: &'a Scene,
    pub defines: &'a HashMap<String, String>,
    pub opts: &'a RenderOptions,
    pub plan: &'a Plan,
}

/// The header of a partial film with these counters and render time.
pub fn part_header(of: &PartOf, stats: &PathStats, seconds: f64, complete: bool) -> PartHeader {
    let (scene, plan, opts, defines) = (of.scene, of.plan, of.opts, of.defines);
    PartHeader {
        format: crate::partial::FORMAT,
        renderer: env!("CARGO_PKG_VERSION").to_string(),
        // A file is named by its absolute path: a resume or merge may run elsewhere.
        scene: if of.source.starts_with("builtin:") {
            of.source.to_string()
        } else {
            std::fs::canonicalize(of.source).map_or_else(|_| of.source.to_string(), |p| p.display().to_string())
        },
        defines: defines.iter().map(|(k, v)| (k.clone(), v.clone())).collect(),
        scene_hash: format!("{:016x}", scene.content_hash),
        width: scene.camera.width,
        height: scene.camera.height,
        seed: plan.seed,
        spp: plan.spp,
        samples: [plan.samples.start, plan.samples.end],
        shard: plan.shard.map(|(i, n)| [i, n]),
        options: PartOptions {
            termination: opts.termination.clone(),
            dielectric: opts.dielectric.clone(),
            sampling: opts.sampling.clone(),
            sampler: opts.sampler.clone(),
            max_depth: opts.max_depth,
            rr_depth: opts.rr_depth,
            rect_solid_angle: scene.rect_solid_angle,
            accel: Some(scene.accel_kind.name().to_string()),
            aovs: opts.aovs.iter().map(|a| a.name().to_string()).collect(),
        },
        image_key: image_key(scene, plan),
        complete,
        seconds,
        stats: PartStats::from(stats),
        state_bytes: 0,
    }
}

/// The statistics of a render, as `--stats` writes them (JSON).
#[derive(serde::Serialize)]
pub struct StatsJson {
    pub scene_termination: String,
    /// First depth at which the roulette rule plays.
    pub roulette_start: u32,
    pub biased: bool,
    pub dielectric: String,
    pub sampler: String,
    pub spp: u32,
    pub seconds: f64,
    pub samples: u64,
    pub samples_per_second: f64,
    pub rays: u64,
    pub rays_per_second: f64,
    pub rays_per_sample: f64,
    pub shadow_rays: u64,
    pub paths: u64,
    pub ended_by_escape: f64,
    pub ended_by_absorption: f64,
    pub ended_by_roulette: f64,
    pub ended_by_cutoff: f64,
    pub mean_path_length: f64,
    /// path_length_histogram\[i\] = paths with i scattering events (the last bin: that many or more).
    pub path_length_histogram: Vec<u64>,
    pub roulette_survivals: u64,
    pub mean_roulette_weight: f64,
    pub max_roulette_weight: f64,
    pub splits: u64,
    pub nonfinite_samples: u64,
    pub interrupted: bool,
    /// What a learned termination did, per iteration.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub learned: Option<LearnedJson>,
}

#[derive(serde::Serialize)]
pub struct LearnedJson {
    pub iterations: Vec<Iteration>,
    pub cache_cells: usize,
    pub cache_bytes: usize,
    pub bookkeeping_seconds: f64,
}

impl Rendered {
    /// The render's statistics (what `--stats` writes).
    pub fn stats(&self) -> StatsJson {
        let out = &self.output;
        let settings = &self.integrator.settings;
        let s = &out.stats;
        let paths = s.paths().max(1) as f64;
        let secs = out.seconds.max(1e-9);
        StatsJson {
            scene_termination: self.integrator.termination().name(),
            roulette_start: settings.roulette_start(),
            biased: settings.is_biased(),
            dielectric: settings.dielectric.to_string(),
            sampler: settings.sampler.to_string(),
            spp: out.spp,
            seconds: out.seconds,
            samples: s.samples,
            samples_per_second: s.samples as f64 / secs,
            rays: s.rays,
            rays_per_second: s.rays as f64 / secs,
            rays_per_sample: s.rays as f64 / s.samples.max(1) as f64,
            shadow_rays: s.shadow_rays,
            paths: s.paths(),
            ended_by_escape: s.ended[0] as f64 / paths,
            ended_by_absorption: s.ended[1] as f64 / paths,
            ended_by_roulette: s.ended[2] as f64 / paths,
            ended_by_cutoff: s.ended[3] as f64 / paths,
            mean_path_length: s.mean_path_length(),
            path_length_histogram: s.length_hist.to_vec(),
            roulette_survivals: s.roulette_survivals,
            mean_roulette_weight: if s.roulette_survivals > 0 {
                s.roulette_weight_sum / s.roulette_survivals as f64
            } else {
                0.0
            },
            max_roulette_weight: s.roulette_weight_max,
            splits: s.splits,
            nonfinite_samples: s.nonfinite,
            interrupted: out.interrupted,
            learned: self.learned.as_ref().map(|r| LearnedJson {
                iterations: r.iterations.clone(),
                cache_cells: r.cache_cells,
                cache_bytes: r.cache_bytes,
                bookkeeping_seconds: r.bookkeeping_seconds,
            }),
        }
    }
}

/// A study's options (those of `roulette study`).
#[derive(Clone, Debug)]
pub struct StudyOptions {
    /// Strategies separated by ';' (`rr:albedo;rr:mitsuba/split:2;ears`).
    pub strategies: String,
    pub spp: Option<u64>,
    pub time: Option<f64>,
    pub runs: u32,
    /// A reference EXR; None renders one with `reference_spp` and `reference_termination`.
    pub reference: Option<PathBuf>,
    pub reference_spp: u64,
    pub reference_termination: String,
    /// Where rendered references are cached (None: no cache).
    pub cache: Option<PathBuf>,
    pub out: PathBuf,
    pub seed: u64,
    pub overrides: Overrides,
    pub threads: Option<usize>,
    pub verbose: bool,
    /// How the study was asked for (shown on the report page).
    pub command: String,
}

impl Default for StudyOptions {
    fn default() -> Self {
        StudyOptions {
            strategies: String::new(),
            spp: None,
            time: None,
            runs: 4,
            reference: None,
            reference_spp: 1024,
            reference_termination: "rr:mitsuba".into(),
            cache: None,
            out: PathBuf::from("study"),
            seed: 1,
            overrides: Overrides::default(),
            threads: None,
            verbose: false,
            command: String::new(),
        }
    }
}

/// The reference cache's default folder: $XDG_CACHE_HOME/roulette or ~/.cache/roulette.
pub fn default_cache() -> Option<PathBuf> {
    if let Some(x) = std::env::var_os("XDG_CACHE_HOME").filter(|x| !x.is_empty()) {
        return Some(PathBuf::from(x).join("roulette"));
    }
    std::env::var_os("HOME").filter(|x| !x.is_empty()).map(|h| PathBuf::from(h).join(".cache").join("roulette"))
}

/// A study's budget, with its runs and threads checked.
pub fn study_budget(opts: &StudyOptions) -> Result<(Budget, u32)> {
    let budget = match (opts.spp, opts.time) {
        (Some(_), Some(_)) => return Err(err("give --spp or --time, not both")),
        (Some(n), _) => Budget::Spp(build::check_spp(n).map_err(|e| err(format!("--spp {n}: {e}")))?),
        (None, Some(t)) if t.is_finite() && t > 0.0 && t <= 1e6 => Budget::Seconds(t),
        (None, Some(t)) => return Err(err(format!("--time {t}: must be a number of seconds in (0, 1e6]"))),
        (None, None) => return Err(err("give --spp N or --time SECONDS")),
    };
    if opts.runs == 0 || opts.runs > 1000 {
        return Err(err(format!("--runs {}: must be in 1..=1000", opts.runs)));
    }
    if opts.threads == Some(0) {
        return Err(err("--threads must be at least 1"));
    }
    Ok((budget, opts.runs))
}

/// Where a study's reference comes from, checked.
pub fn check_reference(opts: &StudyOptions) -> Result<ReferenceSource> {
    Ok(match &opts.reference {
        Some(p) => {
            if !p.is_file() {
                return Err(err(format!("--reference {}: no such file", p.display())));
            }
            ReferenceSource::File(p.clone())
        }
        None => {
            let termination: crate::integrator::termination::spec::Spec =
                opts.reference_termination.parse().map_err(|e| err(format!("--reference-termination {e}")))?;
            if termination.is_biased() {
                return Err(err(format!(
                    "--reference-termination {}: the reference needs an unbiased strategy",
                    opts.reference_termination
                )));
            }
            ReferenceSource::Render {
                spp: build::check_spp(opts.reference_spp)
                    .map_err(|e| err(format!("--reference-spp {}: {e}", opts.reference_spp)))?,
                termination,
                cache: opts.cache.clone(),
            }
        }
    })
}

/// Runs a study of `source` and writes its outputs (`index.html`, `metrics.json`,
/// `metrics.csv`, the images) to `opts.out`. An interrupted study writes the strategies it
/// finished (`result.interrupted`).
pub fn study(
    source: &str,
    defines: &HashMap<String, String>,
    opts: &StudyOptions,
    cancel: &AtomicBool,
) -> Result<StudyResult> {
    let (budget, runs) = study_budget(opts)?;
    let (desc, file_settings) = parse(source, defines)?;
    for w in &desc.warnings {
        eprintln!("{w}");
    }
    let settings = opts.overrides.apply(&file_settings)?;
    let strategies = study::parse_strategies(&opts.strategies).map_err(|e| err(format!("--strategies: {e}")))?;
    let reference = check_reference(opts)?;
    let cfg = StudyConfig {
        scene_name: source.to_string(),
        budget,
        runs,
        seed: opts.seed,
        reference,
        command: opts.command.clone(),
        verbose: opts.verbose,
    };
    let scene = Scene::new(desc);
    let (mut result, images) = in_pool(opts.threads, || study::run(&scene, &settings, &cfg, &strategies, cancel))?;
    study::write_outputs(&opts.out, &mut result, &images)?;
    Ok(result)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn option_names_become_keyword_arguments() {
        assert_eq!(
            python_names("--spp 0: samples per pixel must be at least 1"),
            "spp=0: samples per pixel must be at least 1"
        );
        assert_eq!(
            python_names("--time needs a learned termination (--termination ears or adrrs); use --spp otherwise"),
            "time needs a learned termination (termination ears or adrrs); use spp otherwise"
        );
        assert_eq!(
            python_names("--max-depth -3: must be -1 (unbounded) or ≥ 0"),
            "max_depth=-3: must be -1 (unbounded) or ≥ 0"
        );
        assert_eq!(python_names("give --time or --spp, not both"), "give time or spp, not both");
        assert_eq!(python_names("a -- b"), "a -- b");
        assert!(python_names("--aov splitting needs a learned termination").starts_with("aovs splitting"));
    }

    #[test]
    fn plans_check_options_before_any_work() {
        let file = PathSettings::default();
        let p = RenderOptions { spp: Some(8), seed: Some(3), ..Default::default() }.plan(&file, 64, 0).unwrap();
        assert_eq!((p.spp, p.seed, p.learned.is_none()), (8, 3, true));
        let p = RenderOptions::default().plan(&file, 64, 5).unwrap();
        assert_eq!((p.spp, p.seed), (64, 5));
        let bad = |o: RenderOptions| o.plan(&file, 64, 0).unwrap_err().0;
        assert!(bad(RenderOptions { spp: Some(0), ..Default::default() }).starts_with("--spp 0:"));
        let p = RenderOptions { time: Some(1.0), ..Default::default() }.plan(&file, 64, 0).unwrap();
        assert!(p.learned.is_none() && p.time == Some(1.0));
        assert!(bad(RenderOptions { time: Some(1.0), shard: Some((0, 2)), ..Default::default() }).contains("--shard"));
        assert!(bad(RenderOptions { threads: Some(0), ..Default::default() }).contains("--threads"));
        assert!(bad(RenderOptions { aovs: vec![Aov::Splitting], ..Default::default() }).contains("--aov splitting"));
        let p = RenderOptions { termination: Some("ears".into()), time: Some(2.0), ..Default::default() }
            .plan(&file, 64, 0)
            .unwrap();
        assert!(p.learned.is_some() && p.time == Some(2.0));
    }

    #[test]
    fn a_resume_that_cannot_continue_the_plan_is_refused() {
        let defines: HashMap<String, String> = [("res".to_string(), "8".to_string())].into();
        let l = load("builtin:cornell-box", &defines, false).unwrap();
        let plan = |t: &str| {
            RenderOptions { spp: Some(2), termination: Some(t.into()), ..Default::default() }
                .plan(&l.settings, l.spp, l.seed)
                .unwrap()
        };
        let go = |plan: &Plan, resume| {
            render_with(&l.scene, plan, Some(resume), &AtomicBool::new(false), &|_| {}, None, None).map(|_| ())
        };
        let resume = |w, h| Resume { film: Film::new(w, h), stats: PathStats::default(), seconds: 0.0, learned: None };
        let e = go(&plan("rr:mitsuba"), resume(4, 8)).unwrap_err();
        assert!(e.contains("4×8") && e.contains("8×8"), "{e}");
        let e = go(&plan("ears"), resume(8, 8)).unwrap_err();
        assert!(e.contains("no learned state"), "{e}");
        // The same film continues a classic plan (from nothing: an empty film).
        assert!(go(&plan("rr:mitsuba"), resume(8, 8)).is_ok());
    }
}
