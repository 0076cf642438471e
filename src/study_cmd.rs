//! The `study` and `diff` subcommands: argument handling over `roulette::study`.

use crate::{install_interrupt, parse_defines, stem_of, user, SceneArgs, INTERRUPT};
use anyhow::Result;
use roulette::api::{self, default_cache, Overrides, StudyOptions};
use roulette::image::{read_exr, write_png_rgb8};

use roulette::study::metrics::{diff as diff_images, rel_error_map, Diff};
use roulette::study::report::{falsecolor, log_range};
use roulette::study::{self, plan};
use std::path::PathBuf;

#[derive(clap::Args)]
pub struct StudyArgs {
    /// Scene file (Mitsuba 3 XML) or builtin:NAME (cornell-box, white-room, dark-room, glass, furnace).
    #[arg(required_unless_present_any = ["job", "collect"])]
    scene: Option<String>,
    /// Strategies separated by ';', each a --termination SPEC, optionally /DIELECTRIC
    /// (e.g. 'cutoff:5;rr:albedo;rr:mitsuba;rr:mitsuba/split:2').
    #[arg(long, required_unless_present_any = ["job", "collect"])]
    strategies: Option<String>,
    /// Equal samples: every run renders N samples per pixel.
    #[arg(long, conflicts_with = "time")]
    spp: Option<u64>,
    /// Equal time: every run renders in passes until SECONDS of rendering are spent.
    #[arg(long, value_name = "SECONDS", allow_hyphen_values = true)]
    time: Option<f64>,
    /// Independent runs per strategy (seeds seed, seed + 1, …), to separate bias from variance.
    #[arg(long, default_value_t = 4)]
    runs: u32,
    /// Reference image (EXR of the same size); default: rendered by roulette and cached.
    #[arg(long, conflicts_with = "reference_spp")]
    reference: Option<PathBuf>,
    /// Samples per pixel of the reference roulette renders when no --reference is given.
    #[arg(long, default_value_t = 1024)]
    reference_spp: u64,
    /// Unbiased strategy of the reference render.
    #[arg(long, default_value = "rr:mitsuba")]
    reference_termination: String,
    /// Where rendered references are cached (default: $XDG_CACHE_HOME/roulette or ~/.cache/roulette).
    #[arg(long)]
    cache_dir: Option<PathBuf>,
    /// Do not read or write the reference cache.
    #[arg(long)]
    no_cache: bool,
    /// Output folder (default: study-<scene>).
    #[arg(long)]
    out: Option<PathBuf>,
    /// Base seed.
    #[arg(long, default_value_t = 1)]
    seed: u64,
    #[command(flatten)]
    common: SceneArgs,
    /// Dielectric mode of strategies that do not name one: select or split[:K].
    #[arg(long)]
    dielectric: Option<String>,
    /// Sampler of strategies that do not name one (and of the reference): independent or sobol.
    #[arg(long, value_parser = ["independent", "sobol"])]
    sampler: Option<String>,
    /// No progress lines.
    #[arg(long)]
    quiet: bool,
    /// Do not run the study: write it as independent jobs into DIR (plan.json, Slurm scripts;
    /// `bash DIR/submit-slurm.sh` submits them), for --job and --collect.
    #[arg(long, value_name = "DIR", conflicts_with_all = ["job", "collect"])]
    plan: Option<PathBuf>,
    /// Do one job of the plan in DIR: `reference`, or a run's number (0 .. strategies × runs).
    #[arg(long, num_args = 2, value_names = ["DIR", "JOB"], conflicts_with = "collect")]
    job: Option<Vec<String>>,
    /// Read the results of the plan in DIR and write the study's outputs (into DIR, or --out).
    #[arg(long, value_name = "DIR")]
    collect: Option<PathBuf>,
}

pub fn study(a: StudyArgs) -> Result<()> {
    if let Some(job) = &a.job {
        let dir = PathBuf::from(&job[0]);
        let which: plan::Job = job[1].parse().map_err(|e: String| user(format!("--job {} {e}", job[0])))?;
        if a.common.threads == Some(0) {
            return Err(user("--threads must be at least 1"));
        }
        install_interrupt("\ninterrupted: stopping the job (nothing is written)");
        if !plan::run_plan_job(&dir, which, a.common.threads, &INTERRUPT)? {
            anyhow::bail!("job interrupted; nothing written");
        }
        if !a.quiet {
            eprintln!("study job {} of {} done", job[1], dir.display());
        }
        return Ok(());
    }
    if let Some(dir) = &a.collect {
        let out = a.out.clone().unwrap_or_else(|| dir.clone());
        let result = plan::collect(dir, &out)?;
        print_table(&result);
        eprintln!("  wrote {}/index.html, metrics.json, metrics.csv and the EXRs", out.display());
        return Ok(());
    }
    let scene = a.scene.clone().unwrap_or_default();
    let strategies = a.strategies.clone().unwrap_or_default();
    if a.spp.is_none() && a.time.is_none() {
        return Err(user("give --spp N or --time SECONDS"));
    }
    let out = a.out.clone().unwrap_or_else(|| PathBuf::from(format!("study-{}", stem_of(&scene))));
    let opts = StudyOptions {
        strategies,
        spp: a.spp,
        time: a.time,
        runs: a.runs,
        reference: a.reference.clone(),
        reference_spp: a.reference_spp,
        reference_termination: a.reference_termination.clone(),
        cache: if a.no_cache { None } else { a.cache_dir.clone().or_else(default_cache) },
        out: out.clone(),
        seed: a.seed,
        overrides: Overrides {
            max_depth: a.common.max_depth,
            rr_depth: a.common.rr_depth,
            termination: None,
            dielectric: a.dielectric.clone(),
            sampler: a.sampler.clone(),
        },
        threads: a.common.threads,
        verbose: !a.quiet,
        command: std::env::args().collect::<Vec<_>>().join(" "),
    };
    let defines = parse_defines(&a.common.defines)?;
    if let Some(dir) = &a.plan {
        let exe = std::env::current_exe().unwrap_or_else(|_| PathBuf::from("roulette"));
        let p = plan::write_plan(&scene, &defines, &opts, dir, &exe)?;
        eprintln!(
            "wrote {d}/plan.json: {} jobs and the reference. Submit them to Slurm with `bash {d}/submit-slurm.sh`, \
             or run `roulette study --job {d} reference`, then `roulette study --job {d} J` for J in 0..{}, then \
             `roulette study --collect {d}`",
            p.jobs,
            p.jobs,
            d = dir.display()
        );
        return Ok(());
    }
    install_interrupt("\ninterrupted: stopping the study");
    let result = api::study(&scene, &defines, &opts, &INTERRUPT)?;
    print_table(&result);
    eprintln!(
        "  bookkeeping {:.2}% of render time; wrote {}/index.html, metrics.json, metrics.csv and the EXRs",
        100.0 * result.bookkeeping_share,
        out.display()
    );
    if result.interrupted {
        anyhow::bail!("study interrupted; the strategies finished so far are written");
    }
    Ok(())
}

fn print_table(r: &study::StudyResult) {
    eprintln!("{} ({}×{}), {}, {} run(s), reference {}", r.scene, r.width, r.height, r.mode, r.runs, r.reference);
    eprintln!(
        "  {:<28} {:>7} {:>8} {:>9} {:>10} {:>10} {:>20} {:>10} {:>20} {:>7} {:>8}",
        "strategy",
        "spp",
        "seconds",
        "path len",
        "MSE",
        "relMSE",
        "bias² ± SE",
        "variance",
        "efficiency ± SE",
        "vs best",
        "own err."
    );
    for s in &r.strategies {
        let m = &s.metrics;
        eprintln!(
            "  {:<28} {:>7.0} {:>8.3} {:>9.2} {:>10.3e} {:>10.3e} {:>10.2e} ± {:<8.1e} {:>10.3e} {:>10.4} ± {:<7.2} {:>6.2}× {:>7.2}×{}",
            s.name,
            s.spp,
            s.seconds,
            s.mean_path_length,
            m.mse,
            m.rel_mse,
            m.rel_bias2,
            m.rel_bias2_se,
            m.rel_variance,
            s.efficiency,
            s.efficiency_se,
            s.relative_efficiency,
            s.relative_own_efficiency,
            if s.best { " ★" } else { "" }
        );
    }
    for n in &r.notes {
        eprintln!("  note: {n}");
    }
}

#[derive(clap::Args)]
pub struct DiffArgs {
    /// The image to judge (EXR).
    a: PathBuf,
    /// The reference (EXR of the same size).
    b: PathBuf,
    /// Write a false-colour map of the per-pixel relative squared error (PNG, log scale).
    #[arg(long, value_name = "OUT.png")]
    falsecolor: Option<PathBuf>,
    /// Exit with status 1 when the metric (--metric) exceeds X.
    #[arg(long, value_name = "X", allow_hyphen_values = true)]
    fail_above: Option<f64>,
    /// The metric --fail-above tests: relmse (default), mse, mae or max (all channels averaged, max: largest).
    #[arg(long, default_value = "relmse", value_parser = ["relmse", "mse", "mae", "max"])]
    metric: String,
    /// Print the metrics as JSON.
    #[arg(long)]
    json: bool,
}

pub fn diff(a: DiffArgs) -> Result<()> {
    let read = |p: &PathBuf| -> Result<(u32, u32, Vec<roulette::math::Color>)> {
        if !p.is_file() {
            return Err(user(format!("{}: no such file", p.display())));
        }
        read_exr(p).map_err(|e| user(api::error_text(&e)))
    };
    let (wa, ha, ia) = read(&a.a)?;
    let (wb, hb, ib) = read(&a.b)?;
    if (wa, ha) != (wb, hb) {
        return Err(user(format!(
            "{} is {wa}×{ha} but {} is {wb}×{hb}: images must have the same size",
            a.a.display(),
            a.b.display()
        )));
    }
    if let Some(x) = a.fail_above {
        if !x.is_finite() || x < 0.0 {
            return Err(user(format!("--fail-above {x}: must be a finite number ≥ 0")));
        }
    }
    let d = diff_images(&ia, &ib);
    if a.json {
        println!("{}", serde_json::to_string_pretty(&d)?);
    } else {
        println!("{} vs {} ({wa}×{ha})", a.a.display(), a.b.display());
        println!("{:<14} {:>12} {:>12} {:>12} {:>12}", "", "R", "G", "B", "average");
        let line = |name: &str, v: &[f64; 3]| {
            println!("{name:<14} {:>12.5e} {:>12.5e} {:>12.5e} {:>12.5e}", v[0], v[1], v[2], Diff::avg(v));
        };
        line("MSE", &d.mse);
        line("relMSE", &d.rel_mse);
        line("MAE", &d.mae);
        line("max |error|", &d.max_abs_error);
        line("mean A", &d.mean_a);
        line("mean B", &d.mean_b);
    }
    if let Some(p) = &a.falsecolor {
        let map = rel_error_map(&ia, &ib);
        let (lo, hi) = log_range([map.as_slice()]);
        write_png_rgb8(p, wa, ha, &falsecolor(&map, lo, hi)).map_err(|e| user(api::error_text(&e)))?;
        eprintln!("wrote {} (relative squared error, log scale {lo:.1e} … {hi:.1e})", p.display());
    }
    if let Some(x) = a.fail_above {
        let v = match a.metric.as_str() {
            "mse" => Diff::avg(&d.mse),
            "mae" => Diff::avg(&d.mae),
            "max" => d.max_abs_error.iter().cloned().fold(0.0, f64::max),
            _ => Diff::avg(&d.rel_mse),
        };
        if v > x || !v.is_finite() {
            anyhow::bail!("{} {v:.5e} is above --fail-above {x}", a.metric);
        }
    }
    Ok(())
}
