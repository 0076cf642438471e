//! A study as independent jobs, for a cluster. `write_plan` checks the study as `roulette
//! study` would and writes, into a folder, its description (`plan.json`) and job scripts;
//! `run_job` does one job there: the reference (`reference.exr`), or one run of one strategy
//! (`jobs/J.exr`, its images, and `jobs/J.json`, its counters, curve and times); `collect`
//! reads them back and writes the same `index.html`, `metrics.json` and `metrics.csv` as a
//! local study (the same numbers: a run is the same pure function of scene, strategy, seed and
//! budget wherever it runs; equal-time budgets are each job's own render seconds on its node).
//!
//! Jobs: `reference` first (every run measures its curve against it), then runs
//! `0 .. strategies × runs`, run J being run J mod runs (seed + J mod runs) of strategy
//! J div runs, in any order and on any machine, then `collect`.

use super::{
    assemble, make_reference, parse_strategies, run_job, Budget, CurvePoint, InputError, JobOutput, LearnedRun,
    Reference, ReferenceSource, RunOutput, StudyConfig, StudyResult,
};
use crate::api::{self, Overrides, StudyOptions};
use crate::image::{read_exr_channels, write_bytes_atomic, write_exr_with, ExrMeta};
use crate::integrator::termination::learned::Estimate;
use crate::math::Color;
use crate::partial::PartStats;
use crate::render::learned::Iteration;
use anyhow::{anyhow, bail, Context, Result};
use std::collections::{BTreeMap, HashMap};
use std::path::{Path, PathBuf};
use std::sync::atomic::AtomicBool;

pub const FORMAT: u32 = 1;

/// `plan.json`.
#[derive(Clone, Debug, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct StudyPlan {
    pub format: u32,
    pub renderer: String,
    /// The scene as given (a path made absolute, or `builtin:NAME`), its parameters and the
    /// hash of its content.
    pub scene: String,
    pub defines: BTreeMap<String, String>,
    pub scene_hash: String,
    pub max_depth: Option<i64>,
    pub rr_depth: Option<u32>,
    pub dielectric: Option<String>,
    #[serde(default)]
    pub sampler: Option<String>,
    pub strategies: Vec<String>,
    /// Equal samples (spp per run) or equal time (seconds per run).
    pub spp: Option<u32>,
    pub seconds: Option<f64>,
    pub runs: u32,
    pub seed: u64,
    /// A given reference (absolute path), else rendered with these.
    pub reference_file: Option<String>,
    pub reference_spp: u32,
    pub reference_termination: String,
    pub command: String,
    /// strategies × runs.
    pub jobs: usize,
    /// The files the plan reads by path besides the scene (a given reference, the images of
    /// `estimate=FILE` strategies): absolute path → FNV-1a hash of the file's bytes. The
    /// reference job checks the reference's, the runs and the collection the images' (an
    /// oracle changed between jobs would mix two studies).
    #[serde(default)]
    pub input_hashes: BTreeMap<String, String>,
}

/// The FNV-1a hash of a file's bytes, as `plan.json` keeps it.
fn file_hash(path: &str) -> Result<String> {
    let bytes = std::fs::read(path).map_err(|e| input(format!("{path}: cannot read ({e})")))?;
    let mut h = crate::hash::Fnv64::new();
    h.write(&bytes);
    Ok(format!("{:016x}", h.finish()))
}

/// Checks that the plan's input files are those it was written with: for the reference job
/// the given reference (which it copies into the plan's folder), for the others the rest.
fn check_inputs(plan: &StudyPlan, reference_job: bool) -> Result<()> {
    for (path, hash) in &plan.input_hashes {
        if (plan.reference_file.as_ref() == Some(path)) != reference_job {
            continue;
        }
        if file_hash(path)? != *hash {
            return Err(input(format!("{path}: the file changed since the plan was written")));
        }
    }
    Ok(())
}

/// `jobs/J.json`: what one run did besides its images.
#[derive(Clone, Debug, serde::Serialize, serde::Deserialize)]
pub struct JobRecord {
    pub job: usize,
    pub strategy: String,
    pub run: u32,
    pub seed: u64,
    pub spp: u32,
    pub render_seconds: f64,
    pub bookkeeping_seconds: f64,
    pub stats: PartStats,
    pub curve: Vec<CurvePoint>,
    /// Where it ran (equal time means equal work only on equal machines).
    pub host: String,
    pub learned: Option<LearnedRecord>,
}

/// A learned run's iterations and cache (its per-pixel maps are channels of `jobs/J.exr`).
#[derive(Clone, Debug, serde::Serialize, serde::Deserialize)]
pub struct LearnedRecord {
    pub iterations: Vec<(Iteration, f64)>,
    pub cache_cells: usize,
    pub cache_bytes: usize,
    pub training_seconds: f64,
}

fn input(msg: String) -> anyhow::Error {
    InputError(msg).into()
}

fn host() -> String {
    std::fs::read_to_string("/proc/sys/kernel/hostname")
        .map(|s| s.trim().to_string())
        .or_else(|_| std::env::var("HOSTNAME"))
        .unwrap_or_else(|_| "unknown".into())
}

fn budget_of(plan: &StudyPlan) -> Budget {
    match (plan.spp, plan.seconds) {
        (Some(n), _) => Budget::Spp(n),
        (None, Some(t)) => Budget::Seconds(t),
        (None, None) => Budget::Spp(1),
    }
}

/// Checks a study as `roulette study` would and writes its plan and job scripts into `dir`.
/// `roulette` is the binary the scripts run (`$ROULETTE` overrides it).
pub fn write_plan(
    source: &str,
    defines: &HashMap<String, String>,
    opts: &StudyOptions,
    dir: &Path,
    roulette: &Path,
) -> Result<StudyPlan> {
    let (budget, _) = api::study_budget(opts)?;
    let strategies = parse_strategies(&opts.strategies).map_err(|e| input(format!("--strategies: {e}")))?;
    let (desc, file_settings) = api::parse(source, defines)?;
    opts.overrides.apply(&file_settings)?;
    api::check_reference(opts)?;
    // A file path is made absolute: jobs may start in other folders.
    let scene = if source.starts_with("builtin:") {
        source.to_string()
    } else {
        std::fs::canonicalize(source).map(|p| p.display().to_string()).unwrap_or_else(|_| source.to_string())
    };
    let abs = |p: &Path| std::fs::canonicalize(p).unwrap_or_else(|_| p.to_path_buf()).display().to_string();
    super::check_sizes(&strategies, (desc.camera.width, desc.camera.height))?;
    // An oracle estimate's path too (the strategy's name holds it).
    let names: Vec<String> = strategies
        .iter()
        .map(|s| match s.learned.as_ref().map(|l| &l.estimate) {
            Some(Estimate::Image(img)) => s.name.replacen(&img.path, &abs(Path::new(&img.path)), 1),
            _ => s.name.clone(),
        })
        .collect();
    let mut input_hashes = BTreeMap::new();
    let oracles = strategies.iter().filter_map(|s| match s.learned.as_ref().map(|l| &l.estimate) {
        Some(Estimate::Image(img)) => Some(abs(Path::new(&img.path))),
        _ => None,
    });
    for path in opts.reference.as_deref().map(abs).into_iter().chain(oracles) {
        let hash = file_hash(&path)?;
        input_hashes.insert(path, hash);
    }
    let plan = StudyPlan {
        format: FORMAT,
        renderer: env!("CARGO_PKG_VERSION").to_string(),
        scene,
        defines: defines.iter().map(|(k, v)| (k.clone(), v.clone())).collect(),
        scene_hash: format!("{:016x}", desc.content_hash),
        max_depth: opts.overrides.max_depth,
        rr_depth: opts.overrides.rr_depth,
        dielectric: opts.overrides.dielectric.clone(),
        sampler: opts.overrides.sampler.clone(),
        strategies: names,
        spp: match budget {
            Budget::Spp(n) => Some(n),
            Budget::Seconds(_) => None,
        },
        seconds: match budget {
            Budget::Seconds(t) => Some(t),
            Budget::Spp(_) => None,
        },
        runs: opts.runs,
        seed: opts.seed,
        reference_file: opts.reference.as_deref().map(abs),
        reference_spp: opts.reference_spp as u32,
        reference_termination: opts.reference_termination.clone(),
        command: opts.command.clone(),
        jobs: strategies.len() * opts.runs as usize,
        input_hashes,
    };
    std::fs::create_dir_all(dir.join("jobs")).with_context(|| format!("creating {}", dir.display()))?;
    let dir = std::fs::canonicalize(dir)?;
    write_bytes_atomic(&dir.join("plan.json"), serde_json::to_string_pretty(&plan)?.as_bytes())?;
    write_scripts(&dir, &plan, roulette)?;
    Ok(plan)
}

/// The Slurm scripts: the reference, the runs as a job array, and `submit-slurm.sh`, which
/// submits both and the collection with dependencies.
fn write_scripts(dir: &Path, plan: &StudyPlan, roulette: &Path) -> Result<()> {
    let d = dir.display();
    let bin = format!("ROULETTE=${{ROULETTE:-{}}}", roulette.display());
    let script = |name: &str, output: &str, extra: &str, cmd: &str| {
        format!(
            "#!/bin/bash\n# Written by `roulette study --plan` (README, \"Running on a cluster\").\n\
             #SBATCH --job-name={name}\n#SBATCH --cpus-per-task=1\n#SBATCH --output={d}/{output}\n{extra}\
             set -euo pipefail\n{bin}\nexec \"$ROULETTE\" {cmd} --threads \"${{SLURM_CPUS_PER_TASK:-1}}\"\n"
        )
    };
    let reference =
        script("roulette-reference", "slurm-reference-%j.out", "", &format!("study --job \"{d}\" reference"));
    let runs = script(
        "roulette-runs",
        "slurm-run-%A_%a.out",
        &format!("#SBATCH --array=0-{}\n", plan.jobs.saturating_sub(1)),
        &format!("study --job \"{d}\" \"$SLURM_ARRAY_TASK_ID\""),
    );
    let submit = format!(
        "#!/bin/bash\n# Submits the study's jobs to Slurm: the reference, then the runs (a job array), then the\n\
         # collection of their results, each after the one before. Arguments go to every sbatch\n\
         # (e.g. --partition=… --cpus-per-task=8). Prints the collection's job id; when it is done,\n\
         # {d}/index.html is the report.\nset -euo pipefail\n{bin}\n\
         ref=$(sbatch --parsable \"$@\" \"{d}/slurm-reference.sbatch\")\n\
         runs=$(sbatch --parsable \"$@\" --dependency=afterok:${{ref%%;*}} \"{d}/slurm-runs.sbatch\")\n\
         sbatch --parsable \"$@\" --dependency=afterok:${{runs%%;*}} --job-name=roulette-collect \\\n\
         \x20   --output={d}/slurm-collect-%j.out --wrap \"'$ROULETTE' study --collect '{d}'\"\n"
    );
    for (name, text) in
        [("slurm-reference.sbatch", reference), ("slurm-runs.sbatch", runs), ("submit-slurm.sh", submit)]
    {
        let p = dir.join(name);
        write_bytes_atomic(&p, text.as_bytes())?;
        #[cfg(unix)]
        {
            use std::os::unix::fs::PermissionsExt;
            std::fs::set_permissions(&p, std::fs::Permissions::from_mode(0o755))?;
        }
    }
    Ok(())
}

pub fn read_plan(dir: &Path) -> Result<StudyPlan> {
    let p = dir.join("plan.json");
    let text = std::fs::read_to_string(&p).map_err(|e| input(format!("{}: cannot read ({e})", p.display())))?;
    let plan: StudyPlan =
        serde_json::from_str(&text).map_err(|e| input(format!("{}: not a study plan ({e})", p.display())))?;
    let budget_ok = match (plan.spp, plan.seconds) {
        (Some(n), None) => n >= 1,
        (None, Some(t)) => t.is_finite() && t > 0.0,
        _ => false,
    };
    if plan.runs == 0
        || plan.strategies.is_empty()
        || plan.jobs != plan.strategies.len() * plan.runs as usize
        || !budget_ok
    {
        return Err(input(format!(
            "{}: inconsistent plan (runs, strategies, jobs or budget); write it again with `roulette study … --plan`",
            p.display()
        )));
    }
    if plan.format != FORMAT || plan.renderer != env!("CARGO_PKG_VERSION") {
        return Err(input(format!(
            "{}: written by roulette {} (format {}); this is roulette {}",
            p.display(),
            plan.renderer,
            plan.format,
            env!("CARGO_PKG_VERSION")
        )));
    }
    Ok(plan)
}

fn overrides(plan: &StudyPlan) -> Overrides {
    Overrides {
        max_depth: plan.max_depth,
        rr_depth: plan.rr_depth,
        termination: None,
        dielectric: plan.dielectric.clone(),
        sampler: plan.sampler.clone(),
    }
}

fn config(plan: &StudyPlan) -> Result<StudyConfig> {
    let reference = match &plan.reference_file {
        Some(f) => ReferenceSource::File(PathBuf::from(f)),
        None => ReferenceSource::Render {
            spp: plan.reference_spp,
            termination: plan.reference_termination.parse().map_err(|e| input(format!("reference: {e}")))?,
            cache: None,
        },
    };
    Ok(StudyConfig {
        scene_name: plan.scene.clone(),
        budget: budget_of(plan),
        runs: plan.runs,
        seed: plan.seed,
        reference,
        command: plan.command.clone(),
        verbose: false,
    })
}

/// One job of the plan in `dir`: `reference`, or a run's index.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Job {
    Reference,
    Run(usize),
}

impl std::str::FromStr for Job {
    type Err = String;
    fn from_str(s: &str) -> std::result::Result<Job, String> {
        if s == "reference" {
            return Ok(Job::Reference);
        }
        s.parse().map(Job::Run).map_err(|_| format!("'{s}': a job is 'reference' or a run's number"))
    }
}

/// Does one job of the plan in `dir` (on `threads` workers). Returns false if `cancel`
/// stopped it (nothing is written then).
pub fn run_plan_job(dir: &Path, job: Job, threads: Option<usize>, cancel: &AtomicBool) -> Result<bool> {
    let plan = read_plan(dir)?;
    let defines: HashMap<String, String> = plan.defines.clone().into_iter().collect();
    let loaded = api::load(&plan.scene, &defines, false)?;
    if format!("{:016x}", loaded.scene.content_hash) != plan.scene_hash {
        return Err(input(format!("{}: the scene changed since the plan was written", plan.scene)));
    }
    check_inputs(&plan, job == Job::Reference)?;
    let settings = overrides(&plan).apply(&loaded.settings)?;
    let cfg = config(&plan)?;
    let scene = &loaded.scene;
    let (w, h) = (scene.camera.width, scene.camera.height);
    match job {
        Job::Reference => {
            let r = crate::render::in_pool(threads, || make_reference(scene, &settings, &cfg, cancel))?;
            let var = r.var.clone().unwrap_or_else(|| vec![Color::ZERO; r.image.len()]);
            let meta = ExrMeta { spp: plan.reference_spp, seconds: 0.0, seed: 0 };
            write_exr_with(&dir.join("reference.exr"), w, h, &r.image, Some(&var), &[], &meta)?;
            write_bytes_atomic(&dir.join("reference.txt"), r.description.as_bytes())?;
            Ok(true)
        }
        Job::Run(j) => {
            if j >= plan.jobs {
                return Err(input(format!("job {j}: the plan has jobs 0..{} and reference", plan.jobs)));
            }
            let strategies = parse_strategies(&plan.strategies.join(";")).map_err(input)?;
            super::check_sizes(&strategies, (w, h))?;
            let st = &strategies[j / plan.runs as usize];
            let k = (j % plan.runs as usize) as u32;
            let seed = plan.seed.wrapping_add(k as u64);
            let (_, reference) = read_reference(dir, w, h)?;
            let Some(out) = crate::render::in_pool(threads, || {
                run_job(scene, &settings, st, seed, cfg.budget, &reference.image, cancel)
            }) else {
                return Ok(false);
            };
            write_job(dir, j, st.name.as_str(), k, &out, (w, h))?;
            Ok(true)
        }
    }
}

fn read_reference(dir: &Path, w: u32, h: u32) -> Result<((u32, u32), Reference)> {
    let p = dir.join("reference.exr");
    if !p.is_file() {
        return Err(input(format!(
            "{}: no reference yet; run `roulette study --job {} reference` first",
            p.display(),
            dir.display()
        )));
    }
    let (rw, rh, image, var) = crate::image::read_exr_with_variance(&p)?;
    if (rw, rh) != (w, h) && w != 0 {
        bail!("{}: {rw}×{rh}, but the scene renders {w}×{h}", p.display());
    }
    let description = std::fs::read_to_string(dir.join("reference.txt")).unwrap_or_else(|_| p.display().to_string());
    let var = var.filter(|v| v.iter().any(|c| c.max_element() > 0.0));
    Ok(((rw, rh), Reference { image, var, description }))
}

fn write_job(dir: &Path, j: usize, strategy: &str, k: u32, out: &JobOutput, (w, h): (u32, u32)) -> Result<()> {
    let r = &out.run;
    let mut extra: Vec<(&str, &[f32])> = Vec::new();
    if let Some(l) = &r.learned {
        extra.push(("splitting", &l.splitting));
        extra.push(("tree", &l.tree));
    }
    write_exr_with(
        &dir.join(format!("jobs/{j}.exr")),
        w,
        h,
        &r.mean,
        Some(&r.var),
        &extra,
        &ExrMeta { spp: r.spp, seconds: r.seconds, seed: r.seed },
    )?;
    let rec = JobRecord {
        job: j,
        strategy: strategy.to_string(),
        run: k,
        seed: r.seed,
        spp: r.spp,
        render_seconds: out.render_seconds,
        bookkeeping_seconds: out.bookkeeping_seconds,
        stats: PartStats::from(&out.stats),
        curve: out.curve.clone(),
        host: host(),
        learned: r.learned.as_ref().map(|l| LearnedRecord {
            iterations: l.iterations.clone(),
            cache_cells: l.cache_cells,
            cache_bytes: l.cache_bytes,
            training_seconds: l.training_seconds,
        }),
    };
    write_bytes_atomic(&dir.join(format!("jobs/{j}.json")), serde_json::to_string_pretty(&rec)?.as_bytes())
}

fn read_job(dir: &Path, j: usize, n: usize) -> Result<Option<(JobRecord, JobOutput)>> {
    let (pj, pe) = (dir.join(format!("jobs/{j}.json")), dir.join(format!("jobs/{j}.exr")));
    if !pj.is_file() || !pe.is_file() {
        return Ok(None);
    }
    let rec: JobRecord = serde_json::from_str(&std::fs::read_to_string(&pj)?)
        .map_err(|e| input(format!("{}: not a job result ({e})", pj.display())))?;
    let (_, _, chans) = read_exr_channels(&pe)?;
    let get = |name: &str| -> Result<Vec<f32>> {
        let v = chans.iter().find(|(c, _)| c == name).map(|(_, v)| v.clone());
        let v = v.ok_or_else(|| anyhow!("{}: no channel {name}", pe.display()))?;
        if v.len() != n {
            bail!("{}: {} pixels, the study has {n}", pe.display(), v.len());
        }
        Ok(v)
    };
    let rgb = |p: &str| -> Result<Vec<Color>> {
        let (r, g, b) = (get(&format!("{p}R"))?, get(&format!("{p}G"))?, get(&format!("{p}B"))?);
        Ok((0..n).map(|i| Color::new(r[i], g[i], b[i])).collect())
    };
    let learned = match &rec.learned {
        Some(l) => Some(LearnedRun {
            splitting: get("splitting")?,
            tree: get("tree")?,
            iterations: l.iterations.clone(),
            cache_cells: l.cache_cells,
            cache_bytes: l.cache_bytes,
            training_seconds: l.training_seconds,
        }),
        None => None,
    };
    let run = RunOutput {
        mean: rgb("")?,
        var: rgb("variance.")?,
        spp: rec.spp,
        seconds: rec.render_seconds,
        seed: rec.seed,
        learned,
    };
    let out = JobOutput {
        run,
        stats: rec.stats.to_stats(),
        curve: rec.curve.clone(),
        render_seconds: rec.render_seconds,
        bookkeeping_seconds: rec.bookkeeping_seconds,
    };
    Ok(Some((rec, out)))
}

/// Reads every job's result in `dir` and writes the study's outputs to `out`, as a local study
/// does; an error lists the jobs that have no result yet.
pub fn collect(dir: &Path, out: &Path) -> Result<StudyResult> {
    let plan = read_plan(dir)?;
    let defines: HashMap<String, String> = plan.defines.clone().into_iter().collect();
    let (desc, file_settings) = api::parse(&plan.scene, &defines)?;
    if format!("{:016x}", desc.content_hash) != plan.scene_hash {
        return Err(input(format!("{}: the scene changed since the plan was written", plan.scene)));
    }
    check_inputs(&plan, false)?;
    let settings = overrides(&plan).apply(&file_settings)?;
    let (w, h) = (desc.camera.width, desc.camera.height);
    let (_, reference) = read_reference(dir, w, h)?;
    let strategies = parse_strategies(&plan.strategies.join(";")).map_err(input)?;
    let n = (w * h) as usize;
    let mut missing = Vec::new();
    let mut done: Vec<Vec<JobOutput>> = strategies.iter().map(|_| Vec::new()).collect();
    let mut hosts = std::collections::BTreeSet::new();
    for j in 0..plan.jobs {
        match read_job(dir, j, n)? {
            Some((rec, out)) => {
                hosts.insert(rec.host.clone());
                done[j / plan.runs as usize].push(out);
            }
            None => missing.push(j.to_string()),
        }
    }
    if !missing.is_empty() {
        return Err(input(format!(
            "{}: jobs {} have no result yet (run them with `roulette study --job {} J`)",
            dir.display(),
            missing.join(", "),
            dir.display()
        )));
    }
    let cfg = config(&plan)?;
    let (mut result, images) = assemble(&cfg, &settings, (w, h), &strategies, done, reference, false);
    if plan.seconds.is_some() && hosts.len() > 1 {
        result.notes.push(format!(
            "equal time: the runs were rendered on {} machines ({}); their seconds are equal work only if the \
             machines are",
            hosts.len(),
            hosts.iter().cloned().collect::<Vec<_>>().join(", ")
        ));
    }
    super::write_outputs(out, &mut result, &images)?;
    Ok(result)
}
