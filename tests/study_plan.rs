//! A study as independent jobs (`roulette study --plan`, `--job`, `--collect`): run in any
//! order, with any thread counts, the jobs give the local study's numbers exactly (equal
//! samples: every run is a pure function of scene, strategy, seed and budget).

use std::path::{Path, PathBuf};
use std::process::{Command, Output};

fn tmpdir(name: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("roulette-plan-{name}-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    std::fs::create_dir_all(&d).unwrap();
    d
}

fn run(dir: &Path, args: &[&str]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_roulette")).current_dir(dir).args(args).output().unwrap()
}

fn ok(dir: &Path, args: &[&str]) {
    let out = run(dir, args);
    assert!(out.status.success(), "{args:?}: {}", String::from_utf8_lossy(&out.stderr));
}

fn fails(dir: &Path, args: &[&str], needle: &str) {
    let out = run(dir, args);
    let err = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(2), "{args:?}: {err}");
    assert!(err.contains(needle), "{args:?}: stderr lacks '{needle}':\n{err}");
}

pub const STUDY: [&str; 13] = [
    "study",
    "builtin:furnace",
    "-D",
    "res=16",
    "--strategies",
    "rr:albedo;cutoff:2;ears",
    "--spp",
    "8",
    "--runs",
    "2",
    "--reference-spp",
    "64",
    "--no-cache",
];

fn json(p: &Path) -> serde_json::Value {
    serde_json::from_str(&std::fs::read_to_string(p).unwrap()).unwrap()
}

/// What does not depend on the clock, per strategy.
pub fn measured(m: &serde_json::Value) -> Vec<serde_json::Value> {
    m["strategies"]
        .as_array()
        .unwrap()
        .iter()
        .map(|s| {
            let curve: Vec<_> =
                s["curve"].as_array().unwrap().iter().map(|p| (p["spp"].clone(), p["rel_mse"].clone())).collect();
            serde_json::json!({
                "name": s["name"], "spp_per_run": s["spp_per_run"], "metrics": s["metrics"],
                "rel_mse_per_run": s["rel_mse_per_run"], "mean_path_length": s["mean_path_length"],
                "ended_by": s["ended_by"], "curve": curve,
                "learned_rel_mse": s["learned"]["rel_mse"], "mean_splitting": s["learned"]["mean_splitting"],
            })
        })
        .collect()
}

#[test]
fn jobs_in_any_order_collect_into_the_local_study() {
    let d = tmpdir("jobs");
    ok(&d, &[&STUDY[..], &["--out", "local", "--quiet"]].concat());
    ok(&d, &[&STUDY[..], &["--plan", "plan"]].concat());
    let plan = json(&d.join("plan/plan.json"));
    assert_eq!(plan["jobs"], 6);
    fails(&d, &["study", "--collect", "plan"], "no reference yet");
    ok(&d, &["study", "--job", "plan", "reference", "--quiet"]);
    fails(&d, &["study", "--collect", "plan"], "jobs 0, 1, 2, 3, 4, 5 have no result yet");
    for (j, t) in [("5", "1"), ("0", "2"), ("3", "1"), ("1", "2"), ("4", "1"), ("2", "2")] {
        ok(&d, &["study", "--job", "plan", j, "--threads", t, "--quiet"]);
    }
    ok(&d, &["study", "--collect", "plan"]);
    let (a, b) = (json(&d.join("local/metrics.json")), json(&d.join("plan/metrics.json")));
    assert_eq!(measured(&a), measured(&b));
    for f in ["index.html", "metrics.csv", "reference.exr", "ears-splitting.png"] {
        assert!(d.join("plan").join(f).is_file(), "{f}");
    }
    // The scripts Slurm would run.
    let runs = std::fs::read_to_string(d.join("plan/slurm-runs.sbatch")).unwrap();
    assert!(runs.contains("#SBATCH --array=0-5") && runs.contains("study --job"), "{runs}");
    fails(&d, &["study", "--job", "plan", "6"], "jobs 0..6");
    fails(&d, &["study", "--job", "plan", "first"], "'first': a job is 'reference' or a run's number");
    fails(&d, &["study", "--collect", "nowhere"], "plan.json: cannot read");
}

#[test]
fn a_changed_oracle_or_reference_image_stops_the_jobs() {
    let d = tmpdir("inputs");
    let render = |seed: &str, out: &str| {
        ok(&d, &["render", "builtin:furnace", "-D", "res=16", "--spp", "4", "--seed", seed, "-o", out, "--quiet"])
    };
    render("1", "oracle.exr");
    render("2", "given.exr");
    // Copies to put back (a render writes its time into the file: the bytes would differ).
    let keep = |f: &str| std::fs::copy(d.join(f), d.join(format!("{f}.kept"))).unwrap();
    let restore = |f: &str| std::fs::copy(d.join(format!("{f}.kept")), d.join(f)).unwrap();
    keep("oracle.exr");
    keep("given.exr");
    let study = [
        "study",
        "builtin:furnace",
        "-D",
        "res=16",
        "--strategies",
        "rr:albedo;ears,estimate=oracle.exr",
        "--spp",
        "4",
        "--runs",
        "1",
        "--reference",
        "given.exr",
        "--no-cache",
    ];
    ok(&d, &[&study[..], &["--plan", "plan"]].concat());
    let plan = json(&d.join("plan/plan.json"));
    let hashes = plan["input_hashes"].as_object().unwrap();
    assert_eq!(hashes.len(), 2, "{hashes:?}");
    assert!(hashes.keys().all(|k| Path::new(k).is_absolute()), "{hashes:?}");
    // The given reference changed before the reference job copies it: refused.
    render("4", "given.exr");
    fails(&d, &["study", "--job", "plan", "reference"], "given.exr: the file changed since the plan was written");
    restore("given.exr");
    ok(&d, &["study", "--job", "plan", "reference", "--quiet"]);
    ok(&d, &["study", "--job", "plan", "0", "--quiet"]);
    // The oracle rewritten (another seed): the next job and the collection refuse.
    render("3", "oracle.exr");
    fails(&d, &["study", "--job", "plan", "1"], "oracle.exr: the file changed since the plan was written");
    fails(&d, &["study", "--collect", "plan"], "oracle.exr: the file changed since the plan was written");
    // Put back, the plan goes on.
    restore("oracle.exr");
    ok(&d, &["study", "--job", "plan", "1", "--quiet"]);
    ok(&d, &["study", "--collect", "plan"]);
}
