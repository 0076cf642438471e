//! The cluster recipe on a real scheduler: docs/cluster/slurm-render.sh submitted to a
//! one-node Slurm cluster (`.ci/slurm.sh start`) as a job array of shards, merged by a
//! dependent job as the recipe says, must give the single-process render bit for bit. Skips
//! with a message where Slurm is absent, except under CI (`ROULETTE_REQUIRE_SLURM=1`), where
//! it must run.

use roulette::image::read_exr_channels;
use std::path::Path;
use std::process::Command;
use std::time::{Duration, Instant};

/// Whether a cluster answers `sinfo` with a node that takes jobs, within 10 s (sinfo retries
/// for a minute where Slurm is installed but no controller runs).
fn cluster_up() -> bool {
    let Ok(mut child) = Command::new("sinfo")
        .args(["-h", "-o", "%T"])
        .stdout(std::process::Stdio::piped())
        .stderr(std::process::Stdio::null())
        .spawn()
    else {
        return false;
    };
    let start = Instant::now();
    while start.elapsed() < Duration::from_secs(10) {
        if let Ok(Some(st)) = child.try_wait() {
            let mut out = String::new();
            let _ = std::io::Read::read_to_string(child.stdout.as_mut().unwrap(), &mut out);
            return st.success() && out.lines().any(|l| l.contains("idle") || l.contains("mix"));
        }
        std::thread::sleep(Duration::from_millis(50));
    }
    let _ = child.kill();
    false
}

/// Runs `sbatch --wait ARGS` in `dir` with PATH holding the roulette binary; at most `limit`.
fn sbatch_wait(dir: &Path, args: &[&str], limit: Duration) -> String {
    let bin_dir = Path::new(env!("CARGO_BIN_EXE_roulette")).parent().unwrap().to_owned();
    let path = format!("{}:{}", bin_dir.display(), std::env::var("PATH").unwrap_or_default());
    let mut child = Command::new("sbatch")
        .current_dir(dir)
        .env("PATH", path)
        .args(["--wait", "--parsable"])
        .args(args)
        .stdout(std::process::Stdio::piped())
        .spawn()
        .expect("sbatch runs");
    let start = Instant::now();
    loop {
        if let Some(st) = child.try_wait().unwrap() {
            let mut out = String::new();
            std::io::Read::read_to_string(child.stdout.as_mut().unwrap(), &mut out).unwrap();
            assert!(st.success(), "sbatch {args:?} failed ({st}); job output in {}", dir.display());
            return out.trim().to_string();
        }
        if start.elapsed() > limit {
            let _ = child.kill();
            let _ = Command::new("scancel").args(["--user", "root"]).status();
            panic!("sbatch {args:?} did not finish within {limit:?}");
        }
        std::thread::sleep(Duration::from_millis(200));
    }
}

#[test]
fn the_slurm_recipe_renders_shards_and_merges_them_bit_for_bit() {
    let required = std::env::var_os("ROULETTE_REQUIRE_SLURM").is_some_and(|v| v == "1");
    if !cluster_up() {
        assert!(!required, "ROULETTE_REQUIRE_SLURM=1 but no Slurm cluster answers (start one with .ci/slurm.sh start)");
        eprintln!("skipped: no Slurm cluster answers `sinfo` (start one with .ci/slurm.sh start, as root)");
        return;
    }
    let d = std::env::temp_dir().join(format!("roulette-slurm-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    std::fs::create_dir_all(&d).unwrap();
    let recipe = Path::new(env!("CARGO_MANIFEST_DIR")).join("docs/cluster/slurm-render.sh");
    let recipe = recipe.to_str().unwrap();
    // The recipe as written, with what a 2-core test node can give instead of its 8 tasks of
    // 8 cores (command-line options override its #SBATCH lines).
    let limit = Duration::from_secs(300);
    let job = sbatch_wait(&d, &["--array=0-3", "--cpus-per-task=1", recipe, "builtin:cornell-box", "16"], limit);
    let job = job.split(';').next().unwrap().to_string();
    sbatch_wait(
        &d,
        &[&format!("--dependency=afterok:{job}"), "--wrap", "roulette merge parts/part-*.rpart -o image.exr"],
        limit,
    );
    let single = Command::new(env!("CARGO_BIN_EXE_roulette"))
        .current_dir(&d)
        .args(["render", "builtin:cornell-box", "--spp", "16", "-o", "single.exr", "--quiet"])
        .output()
        .unwrap();
    assert!(single.status.success());
    let (_, _, a) = read_exr_channels(&d.join("single.exr")).unwrap();
    let (_, _, b) = read_exr_channels(&d.join("image.exr")).expect("the merge job wrote image.exr");
    assert_eq!(a.len(), b.len());
    for ((n, x), (_, y)) in a.iter().zip(&b) {
        assert!(x.iter().zip(y).all(|(p, q)| p.to_bits() == q.to_bits()), "channel {n} differs");
    }
    let parts = std::fs::read_dir(d.join("parts")).unwrap().count();
    assert_eq!(parts, 4);
}

#[test]
fn a_study_plan_runs_on_slurm_and_collects_the_local_numbers() {
    let required = std::env::var_os("ROULETTE_REQUIRE_SLURM").is_some_and(|v| v == "1");
    if !cluster_up() {
        assert!(!required, "ROULETTE_REQUIRE_SLURM=1 but no Slurm cluster answers (start one with .ci/slurm.sh start)");
        eprintln!("skipped: no Slurm cluster answers `sinfo`");
        return;
    }
    let d = std::env::temp_dir().join(format!("roulette-slurm-study-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    std::fs::create_dir_all(&d).unwrap();
    let study =
        ["study", "builtin:furnace", "-D", "res=16", "--strategies", "rr:albedo;cutoff:2", "--spp", "8", "--runs", "2"];
    let study = [&study[..], &["--reference-spp", "64", "--no-cache", "--quiet"]].concat();
    let roulette = |args: &[&str]| {
        let out = Command::new(env!("CARGO_BIN_EXE_roulette")).current_dir(&d).args(args).output().unwrap();
        assert!(out.status.success(), "{args:?}: {}", String::from_utf8_lossy(&out.stderr));
    };
    roulette(&[&study[..], &["--out", "local"]].concat());
    roulette(&[&study[..], &["--plan", "plan"]].concat());
    // The generated script submits the reference, the runs and the collection.
    let out = Command::new("bash").current_dir(&d).arg("plan/submit-slurm.sh").output().unwrap();
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    let collect = String::from_utf8_lossy(&out.stdout).trim().to_string();
    let start = Instant::now();
    loop {
        let q = Command::new("squeue").args(["-h", "-j", &collect]).output().unwrap();
        if String::from_utf8_lossy(&q.stdout).trim().is_empty() {
            break;
        }
        assert!(start.elapsed() < Duration::from_secs(300), "the study's jobs did not finish within 300 s");
        std::thread::sleep(Duration::from_millis(300));
    }
    let read = |p: &str| -> serde_json::Value {
        let text =
            std::fs::read_to_string(d.join(p)).unwrap_or_else(|e| panic!("{p}: {e} (Slurm output in {})", d.display()));
        serde_json::from_str(&text).unwrap()
    };
    let (a, b) = (read("local/metrics.json"), read("plan/metrics.json"));
    let strategies = |m: &serde_json::Value| -> Vec<(serde_json::Value, serde_json::Value, serde_json::Value)> {
        let list = m["strategies"].as_array().unwrap();
        list.iter().map(|s| (s["name"].clone(), s["metrics"].clone(), s["rel_mse_per_run"].clone())).collect()
    };
    assert_eq!(strategies(&a), strategies(&b));
}
