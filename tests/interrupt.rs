//! Ctrl-C (SIGINT) keeps what is done: a render writes the samples it has, a study writes the
//! strategies it finished. Both exit with status 1 and say they were interrupted.

use std::path::{Path, PathBuf};
use std::process::{Command, Stdio};
use std::time::Duration;

fn tmpdir(name: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("roulette-interrupt-{name}-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    std::fs::create_dir_all(&d).unwrap();
    d
}

/// Runs `roulette <args>` in `dir`, sends it SIGINT after `ms` milliseconds, and checks that
/// it exits with status 1 saying it was interrupted.
fn interrupt_after(dir: &Path, args: &[&str], ms: u64) {
    let child = Command::new(env!("CARGO_BIN_EXE_roulette"))
        .current_dir(dir)
        .args(args)
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    std::thread::sleep(Duration::from_millis(ms));
    let st = Command::new("kill").args(["-INT", &child.id().to_string()]).status().expect("kill runs");
    assert!(st.success());
    let out = child.wait_with_output().unwrap();
    let err = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(1), "{args:?}: {err}");
    assert!(err.contains("interrupted"), "{args:?}: {err}");
}

#[test]
fn interrupted_render_writes_the_samples_it_has() {
    let d = tmpdir("render");
    // Far more samples than can finish before the signal.
    let args = ["render", "builtin:white-room", "-D", "res=32", "--spp", "1000000", "-o", "x.exr", "--quiet"];
    interrupt_after(&d, &args, 1500);
    let (w, h, px) = roulette::image::read_exr(&d.join("x.exr")).expect("the image was written");
    assert_eq!((w, h), (32, 32));
    // Every pixel finished at least its first pass's samples, all finite.
    assert!(px.iter().all(|p| p.is_finite() && p.x > 0.0), "a pixel has no samples or is not finite");
}

#[test]
fn interrupted_study_writes_the_strategies_it_finished() {
    let d = tmpdir("study");
    // Equal time: each strategy renders 0.6 s of wall-clock time, whatever the load, so at
    // 1.6 s the first two are done (after a reference of 16 spp that takes milliseconds) and
    // the third is in progress.
    let args = [
        "study",
        "builtin:furnace",
        "-D",
        "res=16",
        "--strategies",
        "rr:albedo;rr:mitsuba;rr:cycles;rr:throughput",
        "--time",
        "0.6",
        "--runs",
        "1",
        "--reference-spp",
        "16",
        "--no-cache",
        "--out",
        "out",
        "--quiet",
    ];
    interrupt_after(&d, &args, 1600);
    let json: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(d.join("out/metrics.json")).expect("metrics written")).unwrap();
    assert_eq!(json["interrupted"], true);
    let n = json["strategies"].as_array().unwrap().len();
    assert!((1..4).contains(&n), "{n} strategies");
    assert!(d.join("out/index.html").is_file() && d.join("out/rr-albedo-run1.exr").is_file());
}
