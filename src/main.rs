//! The `roulette` command line: `render`, `study`, `diff` and `bench`. It owns what the
//! library leaves to its caller: Ctrl-C ([`INTERRUPT`]), the progress bar, flag names in
//! error messages and exit codes.

use anyhow::{bail, Context, Result};
use clap::{Parser, Subcommand};
use roulette::api::{self, RenderOptions};
use roulette::image::{write_exr_with, write_png, ExrMeta};
use roulette::integrator::{PathIntegrator, PathSettings};
use roulette::math::Color;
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

/// Set by the Ctrl-C handler; renders and studies stop within a pixel when it is set.
pub static INTERRUPT: AtomicBool = AtomicBool::new(false);

/// Installs the Ctrl-C handler: the first press asks the work in flight to stop and keep
/// what it has, a second one exits at once.
pub fn install_interrupt(message: &'static str) {
    let _ = ctrlc::set_handler(move || {
        if INTERRUPT.swap(true, Ordering::SeqCst) {
            std::process::exit(130);
        }
        eprintln!("{message}");
    });
}

#[derive(Parser)]
#[command(name = "roulette", version, about = "A path tracer about how light paths end")]
struct Cli {
    #[command(subcommand)]
    command: Command,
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
}

#[derive(clap::Args)]
struct RenderArgs {
    /// Scene file (Mitsuba 3 XML) or builtin:NAME.
    #[arg(default_value = "builtin:cornell-box")]
    scene: String,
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
    /// Path termination: cutoff:N, rr:constant:P, rr:albedo[:max|:lum], rr:throughput, rr:mitsuba (default),
    /// rr:cycles, with ,start=D ,min=P ,max=P ,depth=N; prefix split:K+ for primary-hit splitting.
    /// Learned: ears, ears:rr, ears:nosplit-primary, adrrs, adrrs:rr (see the README).
    #[arg(long)]
    termination: Option<String>,
    /// Render for this many seconds instead of a sample count (learned terminations).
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
    /// Override the integrator's rr_depth (the default start of roulette rules).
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

fn main() -> ExitCode {
    let cli = Cli::parse();
    let r = match cli.command {
        Command::Render(a) => cmd_render(a),
        Command::Bench(a) => bench::run(a),
        Command::Study(a) => study_cmd::study(a),
        Command::Diff(a) => study_cmd::diff(a),
    };
    match r {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("error: {e:#}");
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

fn cmd_render(a: RenderArgs) -> Result<()> {
    // Loading counts from here: parsing, meshes, images, and (below) the BVH.
    let load_start = std::time::Instant::now();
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
        max_depth: a.common.max_depth,
        rr_depth: a.common.rr_depth,
        time: a.time,
        threads: a.common.threads,
        aovs,
    };
    let params = parse_defines(&a.common.defines)?;
    let (mut desc, file_settings) = api::parse(&a.scene, &params)?;
    for w in &desc.warnings {
        eprintln!("{w}");
    }
    // Every option is checked before the BVH is built.
    let plan = opts.plan(&file_settings, desc.spp, desc.seed)?;
    if !a.exposure.is_finite() {
        return Err(user("--exposure must be a finite number"));
    }
    let outputs: Vec<PathBuf> = match &a.output {
        Some(p) => {
            match p.extension().and_then(|e| e.to_str()).map(str::to_ascii_lowercase).as_deref() {
                Some("exr") | Some("png") => {}
                _ => return Err(user(format!("-o {}: the extension must be .exr or .png", p.display()))),
            }
            vec![p.clone()]
        }
        None => {
            let s = stem_of(&a.scene);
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
    desc.rect_solid_angle = a.rect_solid_angle;
    let parse_secs = load_start.elapsed().as_secs_f64();
    let bvh_start = std::time::Instant::now();
    let scene = Scene::new(desc);
    let load_secs = parse_secs + bvh_start.elapsed().as_secs_f64();
    install_interrupt(
        "\ninterrupted: finishing the pixels in flight and writing the samples so far (Ctrl-C again to abort)",
    );
    let total = scene.camera.width as u64 * scene.camera.height as u64 * plan.spp as u64;
    let bar = progress::Progress::new(total, !a.quiet && a.time.is_none());
    let done = AtomicU64::new(0);
    let report = |n: u64| bar.update(done.fetch_add(n, Ordering::Relaxed) + n);
    let mut tev = a.tev.as_deref().map(|addr| preview::TevPreview::new(addr, &stem_of(&a.scene), &scene));
    let mut send = |img: &[Color]| {
        if let Some(t) = tev.as_mut() {
            t.update(img);
        }
    };
    let preview: Option<api::Preview> = if a.tev.is_some() { Some(&mut send) } else { None };
    let r = api::render(&scene, &plan, &INTERRUPT, &report, preview);
    bar.finish();
    for p in &outputs {
        write_output(p, &scene, &r, a.variance, a.exposure)?;
    }
    print_summary(&a.scene, &scene, &r.integrator, &r.output, load_secs, &outputs);
    if let Some(l) = &r.learned {
        print_learned(&plan.settings, l);
    }
    if let Some(p) = &a.stats {
        std::fs::write(p, serde_json::to_string_pretty(&r.stats())?)
            .with_context(|| format!("writing {}", p.display()))?;
    }
    if r.output.interrupted {
        bail!("render interrupted; the images hold the samples finished so far");
    }
    Ok(())
}

fn write_output(p: &Path, scene: &Scene, r: &api::Rendered, variance: bool, exposure: f32) -> Result<()> {
    let (w, h) = (scene.camera.width, scene.camera.height);
    let out = &r.output;
    let mean = out.film.mean_image();
    let is_exr = p.extension().and_then(|e| e.to_str()).is_some_and(|e| e.eq_ignore_ascii_case("exr"));
    if is_exr {
        let var = variance.then(|| out.film.variance_image());
        let meta = ExrMeta { spp: out.spp, seconds: out.seconds, seed: r.seed };
        let extra: Vec<(&str, &[f32])> = r.aovs.iter().map(|c| (c.name.as_str(), c.values.as_slice())).collect();
        write_exr_with(p, w, h, &mean, var.as_deref(), &extra, &meta)
    } else {
        write_png(p, w, h, &mean, exposure)
    }
    .with_context(|| format!("writing {}", p.display()))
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
        "  scene: {} shapes, {} triangles, {} lights; load + BVH {:.3} s (BVH {:.3} s)",
        scene.shapes.len(),
        scene.triangle_count,
        scene.lights.len(),
        load_secs,
        scene.bvh_build_seconds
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
        "  termination {}{}{}, dielectric {}{}",
        integrator.termination().name(),
        if settings.is_biased() { " (biased: paths are cut off)" } else { " (unbiased)" },
        if t.rule == roulette::integrator::termination::spec::Rule::None {
            String::new()
        } else {
            format!(", roulette from depth {}", settings.roulette_start())
        },
        settings.dielectric,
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
    eprintln!(
        "  image mean (linear RGB): {:.6} {:.6} {:.6}  (standard error {:.2e} {:.2e} {:.2e})",
        m[0], m[1], m[2], se[0], se[1], se[2]
    );
    let names: Vec<String> = outputs.iter().map(|p| p.display().to_string()).collect();
    eprintln!("  wrote {}", names.join(", "));
}
