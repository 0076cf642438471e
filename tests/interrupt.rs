//! Ctrl-C (SIGINT) keeps what is done: a render writes the samples it has, a study writes the
//! strategies it finished. Both exit with status 1 and say they were interrupted.

use std::path::PathBuf;
use std::process::{Command, Stdio};
use std::time::Duration;

fn tmpdir(name: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("roulette-interrupt-{name}-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    std::fs::create_dir_all(&d).unwrap();
    d
}

fn sigint(pid: u32) {
    let st = Command::new("kill").args(["-INT", &pid.to_string()]).status().expect("kill runs");
    assert!(st.success());
}

#[test]
fn interrupted_render_writes_the_samples_it_has() {
    let d = tmpdir("render");
    // Far more samples than can finish before the signal.
    let child = Command::new(env!("CARGO_BIN_EXE_roulette"))
        .current_dir(&d)
        .args(["render", "builtin:white-room", "-D", "res=32", "--spp", "1000000", "-o", "x.exr", "--quiet"])
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    std::thread::sleep(Duration::from_millis(1500));
    sigint(child.id());
    let out = child.wait_with_output().unwrap();
    let err = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(1), "{err}");
    assert!(err.contains("interrupted"), "{err}");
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
    let child = Command::new(env!("CARGO_BIN_EXE_roulette"))
        .current_dir(&d)
        .args([
            "study",
            "builtin:furnace",
            "-D",
            "res=16",
            "--strategies",
            "rr:albedo;rr:mitsuba;rr:cycles;rr:throughput",
        ])
        .args(["--time", "0.6", "--runs", "1", "--reference-spp", "16", "--no-cache", "--out", "out", "--quiet"])
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    std::thread::sleep(Duration::from_millis(1600));
    sigint(child.id());
    let out = child.wait_with_output().unwrap();
    let err = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(1), "{err}");
    assert!(err.contains("interrupted"), "{err}");
    let json: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(d.join("out/metrics.json")).expect("metrics written")).unwrap();
    assert_eq!(json["interrupted"], true);
    let n = json["strategies"].as_array().unwrap().len();
    assert!((1..4).contains(&n), "{n} strategies");
    assert!(d.join("out/index.html").is_file() && d.join("out/rr-albedo-run1.exr").is_file());
}
