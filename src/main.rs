//! The `roulette` command line: `render`, `study`, `diff` and `bench`. It owns what the
//! library leaves to its caller: Ctrl-C ([`INTERRUPT`]), the progress bar, flag names in
//! error messages and exit codes.

use anyhow::{bail, Result};
use clap::{Parser, Subcommand};
use roulette::api::{self, RenderOptions};
use roulette::image::{write_exr_with, write_png, ExrMeta};
use roulette::integrator::{PathIntegrator, PathSettings};
use roulette::math::Color;
use roulette::partial::{read_part, read_part_state, write_part};
use roulette::render::aov::Aov;
use roulette::render::RenderOutput;
use roulette::scene::Scene;
use roulette::tev;
use std::collections::HashMap;
use std::path::{Path, PathBuf};
use std::process::ExitCode;
use std::sync::atomic::{AtomicBool, AtomicU64, Ordering};

mod bench;
mod preview;
mod progress;
mod study_cmd;

/// Set by the Ctrl-C (and SIGTERM) handler, and by --time-limit; renders and studies stop
/// within a pixel when it is set.
pub static INTERRUPT: AtomicBool = AtomicBool::new(false);

/// Signals received (apart from --time-limit, which sets only INTERRUPT).
static SIGNALS: std::sync::atomic::AtomicU32 = std::sync::atomic::AtomicU32::new(0);

/// Installs the Ctrl-C/SIGTERM handler: the first signal asks the work in flight to stop and
/// keep what it has, a second one exits at once.
pub fn install_interrupt(message: &'static str) {
    let _ = ctrlc::set_handler(move || {
        if SIGNALS.fetch_add(1, Ordering::SeqCst) > 0 {
            std::process::exit(130);
        }
        INTERRUPT.store(true, Ordering::SeqCst);
        eprintln!("{message}");
    });
}

#[derive(Parser)]
#[command(name = "roulette", version, about = "A path tracer about how light paths end")]
struct Cli {
    #[command(subcommand)]
    command: Command,
    /// Ray-tracing backend: auto (the default: bvh for scenes of fewer than 1024 triangles,
    /// where it is the faster, embree for larger ones), bvh (roulette's own, pure Rust),
    /// embree (Embree's robust mode, where this build found Embree) or embree-fast (Embree
    /// without it, as Mitsuba 3 uses it: faster, not watertight). The same as ROULETTE_ACCEL
    /// in the environment.
    #[arg(long, global = true, value_name = "BACKEND")]
    accel: Option<String>,
}

#[derive(Subcommand)]
enum Command {
    /// Render a Mitsuba 3 XML scene (or builtin:cornell-box, the default).
    Render(RenderArgs),
    /// Measure samples/s, rays/s and BVH build time on the Cornell box and a 1M-triangle scene.
    Bench(bench::BenchArgs),
    /// Compare termination strategies: bias, variance, error, time and efficiency, with a report.
    Study(study_cmd::StudyArgs),
    /// Compare two EXR images (the second is the reference): MSE, relMSE, MAE, max error, means.
    Diff(study_cmd::DiffArgs),
    /// Merge partial films (shards of one render) into its image, bit-identical to one render.
    Merge(MergeArgs),
}

#[derive(clap::Args)]
struct RenderArgs {
    /// Scene file (Mitsuba 3 XML) or builtin:NAME (default builtin:cornell-box).
    scene: Option<String>,
    /// Output file (.exr or .png); default: <stem>.exr and <stem>.png in the current folder.
    #[arg(short = 'o', long = "output")]
    output: Option<PathBuf>,
    /// Samples per pixel (overrides the scene's sample_count).
    #[arg(long)]
    spp: Option<u64>,
    /// Seed of the random numbers (overrides the sampler's seed).
    #[arg(long)]
    seed: Option<u64>,
    #[command(flatten)]
    common: SceneArgs,
    /// Direct-light estimators: mis (default), light (light sampling only) or bsdf (BSDF sampling only).
    #[arg(long, value_parser = ["mis", "light", "bsdf"])]
    sampling: Option<String>,
    /// Random numbers: independent (default, as Mitsuba's) or sobol (Owen-scrambled Sobol:
    /// less noise at equal samples, same expectation); overrides the scene's <sampler type>.
    #[arg(long, value_parser = ["independent", "sobol"])]
    sampler: Option<String>,
    /// Path termination: cutoff:N, rr:constant:P, rr:albedo[:max|:lum], rr:throughput, rr:mitsuba (default),
    /// rr:cycles, with ,start=D ,min=P ,max=P ,depth=N; prefix split:K+ for primary-hit splitting.
    /// Learned: ears, ears:rr, ears:nosplit-primary, adrrs, adrrs:rr (see the README).
    #[arg(long)]
    termination: Option<String>,
    /// Render for this many seconds of rendering instead of a sample count (the samples that
    /// fit depend on the machine: not bit-reproducible).
    #[arg(long, value_name = "SECONDS")]
    time: Option<f64>,
    /// Extra EXR channels, comma-separated: albedo, normal, depth, position (first-hit values
    /// averaged with the pixel filter: albedo.R/G/B, N.X/Y/Z, depth.T, P.X/Y/Z), sample_count
    /// (sample_count.T) and splitting (learned terminations: the mean factor at the first bounce).
    #[arg(long, value_name = "LIST")]
    aov: Option<String>,
    /// Send the image to a running tev viewer after every pass (default 127.0.0.1:14158).
    #[arg(long, value_name = "HOST:PORT", num_args = 0..=1, default_missing_value = tev::DEFAULT_ADDRESS)]
    tev: Option<String>,
    /// At smooth dielectrics: select (one lobe by its Fresnel probability) or split[:K] (both lobes for the
    /// first K dielectric events, default K = 2, then select).
    #[arg(long)]
    dielectric: Option<String>,
    /// Sample rectangle lights uniformly in solid angle (spherical rectangles) instead of by area.
    #[arg(long)]
    rect_solid_angle: bool,
    /// Write path statistics (length histogram, how paths ended, roulette weights) as JSON.
    #[arg(long, value_name = "FILE.json")]
    stats: Option<PathBuf>,
    /// Exposure in stops for PNG output.
    #[arg(long, default_value_t = 0.0, allow_hyphen_values = true)]
    exposure: f32,
    /// Also write the variance of each pixel's mean as EXR channels variance.R/G/B.
    #[arg(long)]
    variance: bool,
    /// No progress bar.
    #[arg(long)]
    quiet: bool,
    /// Render only shard I (from 0) of N disjoint ranges of the sample indices, to a partial
    /// film (.rpart) for `roulette merge`.
    #[arg(long, value_name = "I/N")]
    shard: Option<String>,
    /// Keep the render's state in FILE.rpart: every --checkpoint-every seconds, and when stopped
    /// (Ctrl-C, SIGTERM, --time-limit); --resume continues it.
    #[arg(long, value_name = "FILE.rpart")]
    checkpoint: Option<PathBuf>,
    /// Seconds between checkpoints.
    #[arg(long, value_name = "SECONDS", default_value_t = 60.0)]
    checkpoint_every: f64,
    /// Continue the render a checkpoint or an interrupted shard holds (its scene and options).
    #[arg(long, value_name = "FILE.rpart")]
    resume: Option<PathBuf>,
    /// Stop after this many seconds of rendering and write what there is (exit status 3).
    #[arg(long, value_name = "SECONDS")]
    time_limit: Option<f64>,
}

#[derive(clap::Args)]
struct MergeArgs {
    /// Partial films (.rpart) of one render: shards covering its samples, in any order.
    #[arg(required = true)]
    parts: Vec<PathBuf>,
    /// Output image (.exr or .png), or a partial film (.rpart) holding them all.
    #[arg(short = 'o', long = "output")]
    output: PathBuf,
    /// Also write the variance of each pixel's mean (EXR channels variance.R/G/B).
    #[arg(long)]
    variance: bool,
    /// Output variables (as `render --aov`, except splitting): the scene is loaded again.
    #[arg(long, value_name = "LIST")]
    aov: Option<String>,
    /// Write the merged path statistics as JSON (the scene is loaded again).
    #[arg(long, value_name = "FILE.json")]
    stats: Option<PathBuf>,
    /// Exposure in stops for PNG output.
    #[arg(long, default_value_t = 0.0, allow_hyphen_values = true)]
    exposure: f32,
}

/// Scene parameters and overrides shared by `render` and `study`.
#[derive(clap::Args)]
pub struct SceneArgs {
    /// Worker threads (default: all cores).
    #[arg(long)]
    pub threads: Option<usize>,
    /// Set a scene parameter, as Mitsuba's -D (repeatable): -D spp=1024 -D res=512.
    #[arg(short = 'D', value_name = "NAME=VALUE")]
    pub defines: Vec<String>,
    /// Override the integrator's max_depth (Mitsuba's counting; -1 = unbounded).
    #[arg(long, allow_hyphen_values = true)]
    pub max_depth: Option<i64>,
    /// Override the integrator's rr_depth (Mitsuba's count: the default rules play from the
    /// rr_depth-th bounce, at depth rr_depth − 1).
    #[arg(long)]
    pub rr_depth: Option<u32>,
}

/// An error the user caused (bad input): exit code 2.
#[derive(Debug)]
pub struct UserError(String);
impl std::fmt::Display for UserError {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(&self.0)
    }
}
impl std::error::Error for UserError {}

pub fn user(msg: impl Into<String>) -> anyhow::Error {
    UserError(msg.into()).into()
}

/// A render stopped by --time-limit: what it has is written, and it can be resumed (exit 3).
#[derive(Debug)]
struct Incomplete(String);
impl std::fmt::Display for Incomplete {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(&self.0)
    }
}
impl std::error::Error for Incomplete {}

fn main() -> ExitCode {
    let cli = Cli::parse();
    if let Some(a) = &cli.accel {
        if let Err(e) = a.parse::<roulette::accel::AccelKind>() {
            eprintln!("error: --accel {e}");
            return ExitCode::from(2);
        }
        // Read by every scene build of this process (and of the jobs it starts); set before
        // any thread exists.
        std::env::set_var("ROULETTE_ACCEL", a);
    }
    let r = match cli.command {
        Command::Render(a) => cmd_render(a),
        Command::Bench(a) => bench::run(a),
        Command::Study(a) => study_cmd::study(a),
        Command::Diff(a) => study_cmd::diff(a),
        Command::Merge(a) => cmd_merge(a),
    };
    match r {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) if e.downcast_ref::<Incomplete>().is_some() => {
            eprintln!("{e}");
            ExitCode::from(3)
        }
        Err(e) => {
            eprintln!("error: {}", api::error_text(&e));
            if e.downcast_ref::<UserError>().is_some()
                || e.downcast_ref::<api::OptionError>().is_some()
                || e.downcast_ref::<roulette::scene::error::SceneError>().is_some()
                || e.downcast_ref::<roulette::study::InputError>().is_some()
            {
                ExitCode::from(2)
            } else {
                ExitCode::from(1)
            }
        }
    }
}

pub fn parse_defines(defs: &[String]) -> Result<HashMap<String, String>> {
    let mut m = HashMap::new();
    for d in defs {
        let (k, v) = roulette::api::parse_define(d)?;
        m.insert(k, v);
    }
    Ok(m)
}

pub fn stem_of(source: &str) -> String {
    if let Some(n) = source.strip_prefix("builtin:") {
        return n.to_string();
    }
    Path::new(source).file_stem().map(|s| s.to_string_lossy().into_owned()).unwrap_or_else(|| "render".into())
}

/// Parses `I/N`.
fn parse_shard(s: &str) -> Result<(u32, u32)> {
    let bad = || user(format!("--shard {s}: expected I/N (shard I, from 0, of N), e.g. 0/8"));
    let (i, n) = s.split_once('/').ok_or_else(bad)?;
    Ok((i.trim().parse().map_err(|_| bad())?, n.trim().parse().map_err(|_| bad())?))
}

fn cmd_render(a: RenderArgs) -> Result<()> {
    // Loading counts from here: parsing, meshes, images, and (below) the BVH.
    let load_start = std::time::Instant::now();
    let resumed = match &a.resume {
        Some(p) => Some(read_part_state(p).map_err(|e| user(format!("--resume {}", api::error_text(&e))))?),
        None => None,
    };
    let (source, params, opts, rect_solid_angle) = match &resumed {
        Some((h, _, _)) => {
            // The file says what to render; only how (threads, outputs, progress) may be given.
            let given = [
                ("SCENE", a.scene.is_some()),
                ("--spp", a.spp.is_some()),
                ("--seed", a.seed.is_some()),
                ("--termination", a.termination.is_some()),
                ("--dielectric", a.dielectric.is_some()),
                ("--sampling", a.sampling.is_some()),
                ("--sampler", a.sampler.is_some()),
                ("--max-depth", a.common.max_depth.is_some()),
                ("--rr-depth", a.common.rr_depth.is_some()),
                ("-D", !a.common.defines.is_empty()),
                ("--time", a.time.is_some()),
                ("--aov", a.aov.is_some()),
                ("--shard", a.shard.is_some()),
                ("--rect-solid-angle", a.rect_solid_angle),
            ];
            if let Some((name, _)) = given.iter().find(|(_, g)| *g) {
                return Err(user(format!(
                    "--resume takes the scene and its options from {}: {name} cannot be given with it",
                    a.resume.as_ref().unwrap().display()
                )));
            }
            let opts = api::options_of_part(h, a.common.threads).map_err(|e| user(format!("--resume: {e}")))?;
            api::use_accel_of_part(h);
            (h.scene.clone(), h.defines.clone().into_iter().collect(), opts, h.options.rect_solid_angle)
        }
        None => {
            let aovs = match &a.aov {
                Some(list) => Aov::parse_list(list).map_err(|e| user(format!("--aov {list}: {e}")))?,
                None => Vec::new(),
            };
            let opts = RenderOptions {
                spp: a.spp,
                seed: a.seed,
                termination: a.termination.clone(),
                dielectric: a.dielectric.clone(),
                sampling: a.sampling.clone(),
                sampler: a.sampler.clone(),
                max_depth: a.common.max_depth,
                rr_depth: a.common.rr_depth,
                time: a.time,
                threads: a.common.threads,
                aovs,
                shard: a.shard.as_deref().map(parse_shard).transpose()?,
            };
            let source = a.scene.clone().unwrap_or_else(|| "builtin:cornell-box".into());
            (source, parse_defines(&a.common.defines)?, opts, a.rect_solid_angle)
        }
    };
    let (mut desc, file_settings) = api::parse(&source, &params)?;
    for w in &desc.warnings {
        eprintln!("{w}");
    }
    // Every option is checked before the BVH is built.
    let plan = opts.plan(&file_settings, desc.spp, desc.seed)?;
    if let Some((h, _, _)) = &resumed {
        let hash = format!("{:016x}", desc.content_hash);
        if hash != h.scene_hash {
            return Err(user(format!(
                "--resume {}: {} changed since the checkpoint was written (its content, or a file it names)",
                a.resume.as_ref().unwrap().display(),
                source
            )));
        }
    }
    if !a.exposure.is_finite() {
        return Err(user("--exposure must be a finite number"));
    }
    if let Some(t) = a.time_limit {
        if !(t.is_finite() && t > 0.0) {
            return Err(user(format!("--time-limit {t}: must be a positive number of seconds")));
        }
    }
    if !(a.checkpoint_every.is_finite() && a.checkpoint_every > 0.0) {
        return Err(user(format!("--checkpoint-every {}: must be a positive number of seconds", a.checkpoint_every)));
    }
    if plan.time.is_some() && (a.checkpoint.is_some() || a.resume.is_some()) {
        return Err(user(
            "--time with --checkpoint: a time budget is not resumed; give --spp, and --time-limit to stop a render",
        ));
    }
    let ext = |p: &Path| p.extension().and_then(|e| e.to_str()).map(str::to_ascii_lowercase);
    for p in a.checkpoint.iter().chain(&a.resume) {
        if ext(p).as_deref() != Some("rpart") {
            return Err(user(format!("{}: a partial film's extension is .rpart", p.display())));
        }
    }
    let outputs: Vec<PathBuf> = match (&a.output, plan.shard) {
        (Some(p), Some(_)) => {
            if ext(p).as_deref() != Some("rpart") {
                return Err(user(format!(
                    "-o {}: a shard writes a partial film: the extension must be .rpart",
                    p.display()
                )));
            }
            vec![p.clone()]
        }
        (None, Some((i, n))) => match &a.resume {
            Some(p) => vec![p.clone()],
            None => vec![PathBuf::from(format!("{}.shard-{i}-of-{n}.rpart", stem_of(&source)))],
        },
        (Some(p), None) => {
            match ext(p).as_deref() {
                Some("exr") | Some("png") => {}
                _ => return Err(user(format!("-o {}: the extension must be .exr or .png", p.display()))),
            }
            vec![p.clone()]
        }
        (None, None) => {
            let s = stem_of(&source);
            vec![PathBuf::from(format!("{s}.exr")), PathBuf::from(format!("{s}.png"))]
        }
    };
    if let Some(addr) = &a.tev {
        let port_ok = addr.rsplit_once(':').is_some_and(|(h, p)| !h.is_empty() && p.parse::<u16>().is_ok());
        if !port_ok {
            return Err(user(format!(
                "--tev {addr}: expected HOST:PORT (e.g. 127.0.0.1:14158), or --tev alone for {}; \
                 a scene goes before --tev",
                tev::DEFAULT_ADDRESS
            )));
        }
    }
    desc.rect_solid_angle = rect_solid_angle;
    let parse_secs = load_start.elapsed().as_secs_f64();
    let bvh_start = std::time::Instant::now();
    let scene = Scene::new(desc);
    let load_secs = parse_secs + bvh_start.elapsed().as_secs_f64();
    let resume = match resumed {
        Some((h, film, state)) => {
            if let Some(why) = api::accel_mismatch(&h, &scene) {
                return Err(user(format!("--resume {}: {why}", a.resume.as_ref().unwrap().display())));
            }
            if h.image_key != api::image_key(&scene, &plan) {
                return Err(user(format!(
                    "--resume {}: made by another renderer version or with other options ({})",
                    a.resume.as_ref().unwrap().display(),
                    h.image_key
                )));
            }
            if (film.width, film.height) != (scene.camera.width, scene.camera.height) {
                return Err(user(format!(
                    "--resume {}: the film's size is not the scene's",
                    a.resume.as_ref().unwrap().display()
                )));
            }
            let name = a.resume.as_ref().unwrap().display();
            let learned = match (&plan.learned, state.is_empty()) {
                (None, true) => None,
                (Some(spec), false) => Some(
                    roulette::render::learned::LearnedState::decode(&state, film.clone(), &scene, spec, plan.spp)
                        .map_err(|e| user(format!("--resume {name}: {}", api::error_text(&e))))?,
                ),
                (Some(_), true) => {
                    return Err(user(format!("--resume {name}: a learned render's part without its state")))
                }
                (None, false) => {
                    return Err(user(format!("--resume {name}: a classic render's part with a learned state")))
                }
            };
            Some(api::Resume { film, stats: h.stats.to_stats(), seconds: h.seconds, learned })
        }
        None => None,
    };
    // A shard's partial film is its own checkpoint; a resumed render keeps its checkpoint in
    // the file it came from unless told otherwise.
    let checkpoint_path = a.checkpoint.clone().or_else(|| match plan.shard {
        Some(_) => Some(outputs[0].clone()),
        None => a.resume.clone(),
    });
    install_interrupt(
        "\ninterrupted: finishing the pixels in flight and writing the samples so far (Ctrl-C again to abort)",
    );
    let pixels = scene.camera.width as u64 * scene.camera.height as u64;
    // Samples done (a learned render traces its interrupted pass again: it counts from before it).
    let already: u64 = resume.as_ref().map_or(0, |r| match &r.learned {
        Some(st) => st.at.done as u64 * pixels,
        None => (0..pixels as usize).map(|i| r.film.count(i) as u64).sum(),
    });
    let total = pixels * plan.samples.len() as u64;
    let bar = progress::Progress::new(total, !a.quiet && a.time.is_none());
    let done = AtomicU64::new(already);
    let report = |n: u64| bar.update(done.fetch_add(n, Ordering::Relaxed) + n);
    let mut tev = a.tev.as_deref().map(|addr| preview::TevPreview::new(addr, &stem_of(&source), &scene));
    let mut send = |img: &[Color]| {
        if let Some(t) = tev.as_mut() {
            t.update(img);
        }
    };
    let preview: Option<api::Preview> = if a.tev.is_some() { Some(&mut send) } else { None };
    let part_of = api::PartOf { source: &source, scene: &scene, defines: &params, opts: &opts, plan: &plan };
    let mut last_checkpoint = std::time::Instant::now();
    // The last write's error (the render's end): reported after the outputs are written.
    let mut checkpoint_error = None;
    let mut save = |snap: &api::Snapshot| {
        if let Some(p) = &checkpoint_path {
            if snap.last || last_checkpoint.elapsed().as_secs_f64() >= a.checkpoint_every {
                let h = api::part_header(&part_of, &snap.stats, snap.seconds, snap.complete);
                let state = snap.learned.map(|st| st.encode());
                let written = write_part(p, &h, snap.film, state.as_deref());
                if snap.last {
                    checkpoint_error = written.err().map(|e| e.context("writing the checkpoint"));
                } else if let Err(e) = written {
                    // A failed write (a full disk, a file server away) is said and tried again
                    // at the next interval: the render goes on.
                    eprintln!(
                        "warning: checkpoint {}: {}; trying again in {} s",
                        p.display(),
                        api::error_text(&e),
                        a.checkpoint_every
                    );
                }
                last_checkpoint = std::time::Instant::now();
            }
        }
    };
    let checkpoint: Option<api::Checkpoint> = if checkpoint_path.is_some() { Some(&mut save) } else { None };
    // --time-limit: a watchdog stops the render as Ctrl-C would, after that long.
    let finished = AtomicBool::new(false);
    let time_up = AtomicBool::new(false);
    let r = std::thread::scope(|sc| {
        if let Some(limit) = a.time_limit {
            let (finished, time_up) = (&finished, &time_up);
            sc.spawn(move || {
                let start = std::time::Instant::now();
                while !finished.load(Ordering::Relaxed) {
                    if start.elapsed().as_secs_f64() >= limit {
                        time_up.store(true, Ordering::SeqCst);
                        INTERRUPT.store(true, Ordering::SeqCst);
                        return;
                    }
                    std::thread::sleep(std::time::Duration::from_millis(10));
                }
            });
        }
        let r = api::render_with(&scene, &plan, resume, &INTERRUPT, &report, preview, checkpoint);
        finished.store(true, Ordering::SeqCst);
        r
    });
    bar.finish();
    // A plan the render cannot carry out (a resume that does not continue it, an oracle
    // estimate of another size): each message says which.
    let r = r.map_err(user)?;
    let complete = !r.output.interrupted;
    // The checkpoint was written at the end (a failure is reported after the outputs: it must
    // not cost the image).
    for p in &outputs {
        if plan.shard.is_some() {
            if checkpoint_path.as_ref() == Some(p) {
                continue;
            }
            let h = api::part_header(&part_of, &r.output.stats, r.output.seconds, complete);
            write_part(p, &h, &r.output.film, None)?;
        } else {
            write_output(p, &r, a.variance, a.exposure)?;
        }
    }
    print_summary(&source, &scene, &r.integrator, &r.output, load_secs, &outputs);
    if let Some(l) = &r.learned {
        print_learned(&plan.settings, l);
    }
    if let Some(p) = &a.stats {
        roulette::image::write_bytes_atomic(p, serde_json::to_string_pretty(&r.stats())?.as_bytes())?;
    }
    if let Some(e) = checkpoint_error {
        return Err(e);
    }
    if r.output.interrupted {
        let how = match &checkpoint_path {
            Some(p) => format!("; continue with roulette render --resume {}", p.display()),
            None => String::new(),
        };
        if time_up.load(Ordering::SeqCst) {
            return Err(Incomplete(format!(
                "stopped at --time-limit {} s; the outputs hold the samples finished so far{how}",
                a.time_limit.unwrap_or(0.0)
            ))
            .into());
        }
        bail!("render interrupted; the outputs hold the samples finished so far{how}");
    }
    Ok(())
}

fn cmd_merge(a: MergeArgs) -> Result<()> {
    let ext = a.output.extension().and_then(|e| e.to_str()).map(str::to_ascii_lowercase);
    if !matches!(ext.as_deref(), Some("exr") | Some("png") | Some("rpart")) {
        return Err(user(format!("-o {}: the extension must be .exr, .png or .rpart", a.output.display())));
    }
    let mut parts = Vec::new();
    for p in &a.parts {
        let (h, film) = read_part(p).map_err(|e| user(api::error_text(&e)))?;
        parts.push((p.clone(), h, film));
    }
    let (p0, h0, _) = &parts[0];
    for (p, h, _) in &parts[1..] {
        let mismatch = [
            ("the renderer version", h.renderer != h0.renderer),
            ("the scene", h.scene_hash != h0.scene_hash),
            ("the image size", (h.width, h.height) != (h0.width, h0.height)),
            ("the seed", h.seed != h0.seed),
            ("the samples per pixel", h.spp != h0.spp),
            ("the options", h.image_key != h0.image_key),
        ];
        if let Some((what, _)) = mismatch.iter().find(|(_, m)| *m) {
            return Err(user(format!(
                "{} and {} are not parts of one render: {what} differs",
                p0.display(),
                p.display()
            )));
        }
    }
    for (p, h, _) in &parts {
        if h.state_bytes > 0 {
            return Err(user(format!(
                "{} is a learned render's checkpoint (its pixels are one iteration's): it is not merged; \
                 roulette render --resume {} writes its image",
                p.display(),
                p.display()
            )));
        }
        if !h.complete {
            return Err(user(format!(
                "{} is incomplete (stopped before its samples were done): finish it with roulette render --resume {}",
                p.display(),
                p.display()
            )));
        }
    }
    // The parts' sample ranges must tile 0..spp exactly.
    let mut ranges: Vec<(u32, u32, &PathBuf)> = parts.iter().map(|(p, h, _)| (h.samples[0], h.samples[1], p)).collect();
    ranges.sort();
    let mut at = 0u32;
    for (i, &(s, e, p)) in ranges.iter().enumerate() {
        if s < at {
            let prev = ranges[i - 1].2;
            return Err(user(format!(
                "{} and {} overlap (samples {s}..{at} are in both)",
                prev.display(),
                p.display()
            )));
        }
        if s > at {
            return Err(user(format!("samples {at}..{s} of {} are in no part: a shard is missing", h0.spp)));
        }
        at = e;
    }
    if at != h0.spp {
        return Err(user(format!("samples {at}..{} of {} are in no part: a shard is missing", h0.spp, h0.spp)));
    }
    let mut film = roulette::film::Film::new(h0.width, h0.height);
    let mut stats = roulette::integrator::PathStats::default();
    let mut seconds = 0.0;
    for (_, h, f) in &parts {
        film.merge(f);
        stats.merge(&h.stats.to_stats());
        seconds += h.seconds;
    }
    let output = RenderOutput { film, stats, seconds, interrupted: false, spp: h0.spp };
    if ext.as_deref() == Some("rpart") {
        let mut h = h0.clone();
        h.samples = [0, h0.spp];
        h.shard = None;
        h.seconds = seconds;
        h.stats = (&output.stats).into();
        write_part(&a.output, &h, &output.film, None)?;
        eprintln!("merged {} parts ({} spp) into {}", parts.len(), h0.spp, a.output.display());
        return Ok(());
    }
    // Output variables and statistics need the scene (and its settings) again.
    let aovs = match &a.aov {
        Some(list) => Aov::parse_list(list).map_err(|e| user(format!("--aov {list}: {e}")))?,
        None => Vec::new(),
    };
    if aovs.contains(&Aov::Splitting) {
        return Err(user("--aov splitting: a learned render is never sharded"));
    }
    let (integrator, channels) = if a.stats.is_some() || !aovs.is_empty() {
        let defines: HashMap<String, String> = h0.defines.clone().into_iter().collect();
        api::use_accel_of_part(h0);
        let loaded = api::load(&h0.scene, &defines, h0.options.rect_solid_angle)?;
        if let Some(why) = api::accel_mismatch(h0, &loaded.scene) {
            return Err(user(format!("merge --aov/--stats: the output variables would not be the parts': {why}")));
        }
        if format!("{:016x}", loaded.scene.content_hash) != h0.scene_hash {
            return Err(user(format!("{}: the scene changed since the parts were rendered", h0.scene)));
        }
        // The whole render's settings: no shard, and the variables asked of the merge.
        let opts = RenderOptions {
            shard: None,
            aovs: Vec::new(),
            ..api::options_of_part(h0, None).map_err(|e| user(format!("{}: {e}", p0.display())))?
        };
        let plan = opts.plan(&loaded.settings, loaded.spp, loaded.seed)?;
        let channels =
            roulette::render::aov::render_aovs(&loaded.scene, &output.film, h0.seed, plan.settings.sampler, &aovs);
        (PathIntegrator::new(plan.settings), channels)
    } else {
        (PathIntegrator::new(PathSettings::default()), Vec::new())
    };
    let r = api::Rendered { output, integrator, learned: None, aovs: channels, seed: h0.seed };
    write_output(&a.output, &r, a.variance, a.exposure)?;
    if let Some(p) = &a.stats {
        roulette::image::write_bytes_atomic(p, serde_json::to_string_pretty(&r.stats())?.as_bytes())?;
    }
    eprintln!(
        "merged {} parts ({} spp, {:.3} s of rendering) into {}",
        parts.len(),
        h0.spp,
        seconds,
        a.output.display()
    );
    Ok(())
}

fn write_output(p: &Path, r: &api::Rendered, variance: bool, exposure: f32) -> Result<()> {
    let out = &r.output;
    let (w, h) = (out.film.width, out.film.height);
    let mean = out.film.mean_image();
    let is_exr = p.extension().and_then(|e| e.to_str()).is_some_and(|e| e.eq_ignore_ascii_case("exr"));
    if is_exr {
        if variance && r.integrator.settings.sampler == roulette::sampler::SamplerKind::Sobol {
            eprintln!(
                "warning: {}: variance.R/G/B under --sampler sobol is the samples' spread over N, as if \
                 they were independent; a scrambled Sobol pixel's error is usually smaller (compare seeds)",
                p.display()
            );
        }
        let var = variance.then(|| out.film.variance_image());
        let meta = ExrMeta { spp: out.spp, seconds: out.seconds, seed: r.seed };
        let extra: Vec<(&str, &[f32])> = r.aovs.iter().map(|c| (c.name.as_str(), c.values.as_slice())).collect();
        write_exr_with(p, w, h, &mean, var.as_deref(), &extra, &meta)
    } else {
        write_png(p, w, h, &mean, exposure)
    }
}

/// The learned render's own summary lines.
fn print_learned(settings: &PathSettings, r: &api::LearnedInfo) {
    let pre: Vec<_> = r.iterations.iter().filter(|i| !i.learned).collect();
    let post: Vec<_> = r.iterations.iter().filter(|i| i.learned).collect();
    let secs = |v: &[&roulette::render::learned::Iteration]| v.iter().map(|i| i.seconds).sum::<f64>();
    let spp = |v: &[&roulette::render::learned::Iteration]| v.iter().map(|i| i.spp).sum::<u32>();
    eprintln!(
        "  learned: {} iterations: {} pretraining with {} ({} spp, {:.3} s), {} learned ({} spp, {:.3} s); \
         training, statistics and cache builds {:.3} s",
        r.iterations.len(),
        pre.len(),
        settings.termination,
        spp(&pre),
        secs(&pre),
        post.len(),
        spp(&post),
        secs(&post),
        r.bookkeeping_seconds
    );
    let frozen = r.iterations.iter().filter(|i| !i.trained).count();
    if frozen > 0 {
        eprintln!("  of them {frozen} frozen (train= or settle=: no records, the cache as the last training iteration left it)");
    }
    if let Some(last) = r.iterations.last() {
        eprintln!(
            "  cache {} cells ({:.2} MiB); last iteration: mean factor after the first hit {:.3}, {:.2} paths and \
             {:.2} rays per sample, relative variance per sample {:.4}, image factor F {:.3}",
            r.cache_cells,
            r.cache_bytes as f64 / (1 << 20) as f64,
            last.mean_factor,
            last.paths_per_sample,
            last.rays_per_sample,
            last.rel_variance,
            last.image_factor
        );
    }
}

fn print_summary(
    source: &str,
    scene: &Scene,
    integrator: &PathIntegrator,
    out: &RenderOutput,
    load_secs: f64,
    outputs: &[PathBuf],
) {
    let settings = &integrator.settings;
    let s = &out.stats;
    let secs = out.seconds.max(1e-9);
    let paths = s.paths().max(1) as f64;
    let names = ["escape", "absorption", "roulette", "cutoff"];
    let ends: Vec<String> =
        names.iter().zip(s.ended.iter()).map(|(n, &c)| format!("{n} {:.1}%", 100.0 * c as f64 / paths)).collect();
    eprintln!(
        "{source}: {}×{} at {} spp{}",
        scene.camera.width,
        scene.camera.height,
        out.spp,
        if out.interrupted { " (interrupted)" } else { "" }
    );
    eprintln!(
        "  scene: {} shapes, {} triangles, {} lights; load + build {:.3} s ({} build {:.3} s, {:.1} MB)",
        scene.shapes.len(),
        scene.triangle_count,
        scene.lights.len(),
        load_secs,
        scene.accel_kind.name(),
        scene.bvh_build_seconds,
        scene.accel_bytes as f64 / 1e6
    );
    eprintln!(
        "  time {:.3} s, {:.3} M samples/s, {:.2} M rays/s, {:.2} rays/sample, mean path length {:.2}",
        out.seconds,
        s.samples as f64 / secs / 1e6,
        s.rays as f64 / secs / 1e6,
        s.rays as f64 / (s.samples.max(1) as f64),
        s.mean_path_length()
    );
    let t = &settings.termination;
    eprintln!(
        "  termination {}{}{}, dielectric {}, sampler {}{}",
        integrator.termination().name(),
        if settings.is_biased() { " (biased: paths are cut off)" } else { " (unbiased)" },
        if t.rule == roulette::integrator::termination::spec::Rule::None {
            String::new()
        } else {
            // The vertex index, and where it came from when rr_depth (Mitsuba's count) gave it.
            let rr = if t.start.is_none() && t.rule.starts_at_rr_depth() {
                format!(" (rr_depth {})", settings.rr_depth)
            } else {
                String::new()
            };
            format!(", roulette from depth {}{rr}", settings.roulette_start())
        },
        settings.dielectric,
        settings.sampler,
        if s.splits > 0 { format!(", {} splits", s.splits) } else { String::new() }
    );
    eprintln!("  paths ended by: {}", ends.join(", "));
    let hist: Vec<String> =
        s.length_hist.iter().take(12).map(|c| format!("{:.1}", 100.0 * *c as f64 / paths)).collect();
    eprintln!("  path length (scattering events 0, 1, 2, …) %: {} …", hist.join(" "));
    if s.roulette_survivals > 0 {
        eprintln!(
            "  roulette weight 1/q: mean {:.3}, max {:.3}",
            s.roulette_weight_sum / s.roulette_survivals as f64,
            s.roulette_weight_max
        );
    }
    eprintln!("  NaN/Inf samples: {} (not written to the image)", s.nonfinite);
    let n = (out.film.width * out.film.height) as usize;
    let (mut m, mut v) = ([0f64; 3], [0f64; 3]);
    for i in 0..n {
        let (pm, pv) = (out.film.mean(i), out.film.variance_of_mean(i));
        for c in 0..3 {
            m[c] += pm[c] as f64 / n.max(1) as f64;
            v[c] += pv[c] as f64;
        }
    }
    let se: Vec<f64> = v.iter().map(|x| x.sqrt() / n.max(1) as f64).collect();
    if settings.sampler == roulette::sampler::SamplerKind::Sobol {
        // A pixel's samples are not independent: their spread says nothing of its error.
        eprintln!(
            "  image mean (linear RGB): {:.6} {:.6} {:.6}  (no standard error under sobol: compare seeds)",
            m[0], m[1], m[2]
        );
    } else {
        eprintln!(
            "  image mean (linear RGB): {:.6} {:.6} {:.6}  (standard error {:.2e} {:.2e} {:.2e})",
            m[0], m[1], m[2], se[0], se[1], se[2]
        );
    }
    let names: Vec<String> = outputs.iter().map(|p| p.display().to_string()).collect();
    eprintln!("  wrote {}", names.join(", "));
}
