//! The `study` and `diff` commands and the built-in study scenes, end to end: outputs, bad
//! input (exit 2 with a message), and `diff --fail-above` (exit 1).

use std::path::{Path, PathBuf};
use std::process::Command;

fn tmpdir(name: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("roulette-studycli-{name}-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    std::fs::create_dir_all(&d).unwrap();
    d
}

/// Runs `roulette <args>` in `dir`: (exit code, stdout, stderr).
fn run(dir: &Path, args: &[&str]) -> (i32, String, String) {
    let out = Command::new(env!("CARGO_BIN_EXE_roulette")).current_dir(dir).args(args).output().unwrap();
    let s = |b: &[u8]| String::from_utf8_lossy(b).into_owned();
    (out.status.code().unwrap_or(-1), s(&out.stdout), s(&out.stderr))
}

/// Renders builtin:furnace at `res`² pixels and `spp` into `dir/name`.
fn furnace_exr(dir: &Path, res: u32, spp: u32, name: &str) {
    let (res, spp) = (format!("res={res}"), spp.to_string());
    let (c, _, err) = run(dir, &["render", "builtin:furnace", "-D", &res, "--spp", &spp, "-o", name, "--quiet"]);
    assert_eq!(c, 0, "{err}");
}

fn expect_exit(dir: &Path, args: &[&str], code: i32, needles: &[&str]) {
    let (c, _, err) = run(dir, args);
    assert_eq!(c, code, "{args:?}: exit {c}, stderr:\n{err}");
    assert!(!err.contains("panicked"), "{args:?} panicked:\n{err}");
    for n in needles {
        assert!(err.contains(n), "{args:?}: stderr lacks '{n}':\n{err}");
    }
}

#[test]
fn study_writes_page_metrics_and_exrs() {
    let d = tmpdir("outputs");
    let args = [
        "study",
        "builtin:furnace",
        "-D",
        "res=8",
        "--strategies",
        "cutoff:2;rr:albedo",
        "--spp",
        "16",
        "--runs",
        "2",
        "--reference-spp",
        "64",
        "--cache-dir",
        "cache",
        "--out",
        "out",
        "--quiet",
    ];
    let (c, _, err) = run(&d, &args);
    assert_eq!(c, 0, "{err}");
    assert!(err.contains("cutoff:2") && err.contains("rr:albedo") && err.contains("bookkeeping"), "{err}");
    let out = d.join("out");
    for f in ["index.html", "metrics.json", "metrics.csv", "reference.exr", "cutoff-2-run1.exr", "rr-albedo-run2.exr"] {
        assert!(out.join(f).is_file(), "missing {f}");
    }
    let json: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(out.join("metrics.json")).unwrap()).unwrap();
    let st = json["strategies"].as_array().unwrap();
    assert_eq!(st.len(), 2);
    for s in st {
        for k in ["rel_mse", "mse", "rel_bias2", "rel_variance", "efficiency", "seconds", "samples_per_second"] {
            let v = s["metrics"].get(k).or_else(|| s.get(k)).unwrap_or_else(|| panic!("no {k}"));
            assert!(v.as_f64().unwrap().is_finite(), "{k} = {v}");
        }
        assert!(!s["curve"].as_array().unwrap().is_empty());
    }
    let csv = std::fs::read_to_string(out.join("metrics.csv")).unwrap();
    assert_eq!(csv.lines().count(), 3, "{csv}");
    assert!(csv.starts_with("strategy,termination"));
    let html = std::fs::read_to_string(out.join("index.html")).unwrap();
    // Reference + 3 images per strategy, all inline; two inline SVG plots; nothing external.
    assert_eq!(html.matches("src=\"data:image/png;base64,").count(), 7);
    assert_eq!(html.matches("<svg").count() - html.matches("<svg width=\"240\"").count(), 2);
    // Self-contained: no external resource (the only URL is the SVG namespace).
    for attr in ["src=\"http", "href=\"http", "src=\"file", "url(http"] {
        assert!(!html.contains(attr), "external resource {attr}");
    }
    assert!(html.contains("★"));
    // Second run: the reference comes from the cache.
    let (c, _, err) = run(&d, &args[..args.len() - 1]);
    assert_eq!(c, 0, "{err}");
    assert!(err.contains("cached"), "{err}");
    // Its EXRs are readable and of the scene's size.
    let (w, h, px) = roulette::image::read_exr(&out.join("rr-albedo-run1.exr")).unwrap();
    assert_eq!((w, h), (8, 8));
    assert!(px.iter().all(|p| p.is_finite()));
}

#[test]
fn a_sobol_study_keeps_an_independent_reference_and_says_what_one_run_cannot_measure() {
    // `--sampler sobol` gives the strategies without a sampler of their own the Sobol
    // sampler, never the reference: the same cached reference as an independent study (its
    // per-pixel variance is its noise only with independent samples). metrics.json records
    // each strategy's sampler; one run of a sobol strategy is flagged.
    let d = tmpdir("sobol");
    let base = ["study", "builtin:furnace", "-D", "res=8", "--spp", "8", "--reference-spp", "32"];
    let common = ["--cache-dir", "cache", "--quiet", "--runs", "1"];
    let (c, _, err) = run(&d, &[&base[..], &common, &["--strategies", "rr:albedo", "--out", "a"]].concat());
    assert_eq!(c, 0, "{err}");
    let args =
        [&base[..], &common, &["--strategies", "rr:albedo;rr:mitsuba/independent", "--sampler", "sobol", "--out", "b"]];
    let (c, _, err) = run(&d, &args.concat());
    assert_eq!(c, 0, "{err}");
    let json: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(d.join("b/metrics.json")).unwrap()).unwrap();
    assert!(json["reference"].as_str().unwrap().contains("cached"), "{}", json["reference"]);
    let st = json["strategies"].as_array().unwrap();
    assert_eq!((st[0]["sampler"].as_str(), st[1]["sampler"].as_str()), (Some("sobol"), Some("independent")));
    let notes: Vec<&str> = json["notes"].as_array().unwrap().iter().map(|n| n.as_str().unwrap()).collect();
    assert!(notes.iter().any(|n| n.starts_with("rr:albedo: one run of a sobol strategy")), "{notes:?}");
    assert!(!notes.iter().any(|n| n.starts_with("rr:mitsuba/independent: one run")), "{notes:?}");
}

#[test]
fn study_bad_input() {
    let d = tmpdir("bad");
    let base = ["study", "builtin:furnace", "-D", "res=4", "--quiet", "--no-cache"];
    let with = |extra: &[&'static str]| -> Vec<&str> { base.iter().copied().chain(extra.iter().copied()).collect() };
    expect_exit(&d, &with(&["--strategies", "rr:bogus", "--spp", "4"]), 2, &["rr:bogus", "rr:albedo"]);
    expect_exit(&d, &with(&["--strategies", ";", "--spp", "4"]), 2, &["at least one strategy"]);
    expect_exit(&d, &with(&["--strategies", "rr:albedo", "--time", "-1"]), 2, &["--time"]);
    expect_exit(&d, &with(&["--strategies", "rr:albedo", "--spp", "0"]), 2, &["spp"]);
    expect_exit(&d, &with(&["--strategies", "rr:albedo", "--spp", "4", "--runs", "0"]), 2, &["--runs"]);
    expect_exit(&d, &with(&["--strategies", "rr:albedo", "--spp", "4", "--reference", "gone.exr"]), 2, &["gone.exr"]);
    expect_exit(
        &d,
        &with(&["--strategies", "rr:albedo", "--spp", "4", "--reference-termination", "cutoff:3"]),
        2,
        &["--reference-termination", "unbiased"],
    );
    // A reference of the wrong size.
    furnace_exr(&d, 6, 1, "six.exr");
    expect_exit(&d, &with(&["--strategies", "rr:albedo", "--spp", "4", "--reference", "six.exr"]), 2, &["6×6", "4×4"]);
    expect_exit(&d, &["study", "builtin:nothing", "--strategies", "rr:albedo", "--spp", "4"], 2, &["unknown built-in"]);
}

#[test]
fn diff_metrics_falsecolor_and_fail_above() {
    let d = tmpdir("diff");
    furnace_exr(&d, 8, 4, "a.exr");
    furnace_exr(&d, 8, 64, "b.exr");
    // An image against itself: every error is zero, and --fail-above 0 passes.
    let (c, out, err) = run(&d, &["diff", "a.exr", "a.exr", "--fail-above", "0"]);
    assert_eq!(c, 0, "{err}");
    assert!(out.contains("MSE") && out.contains("relMSE") && out.contains("MAE") && out.contains("max |error|"));
    let (c, out, _) = run(&d, &["diff", "a.exr", "b.exr", "--json", "--falsecolor", "err.png"]);
    assert_eq!(c, 0);
    let j: serde_json::Value = serde_json::from_str(&out).unwrap();
    let mse = j["mse"][0].as_f64().unwrap();
    assert!(mse > 0.0, "{out}");
    assert!(d.join("err.png").is_file());
    // The JSON agrees with the library on the same files.
    let (_, _, a) = roulette::image::read_exr(&d.join("a.exr")).unwrap();
    let (_, _, b) = roulette::image::read_exr(&d.join("b.exr")).unwrap();
    let lib = roulette::study::metrics::diff(&a, &b);
    assert!((lib.mse[0] - mse).abs() <= 1e-12 * mse.max(1.0));
    expect_exit(&d, &["diff", "a.exr", "b.exr", "--fail-above", "0"], 1, &["above --fail-above"]);
    let (c, _, _) = run(&d, &["diff", "a.exr", "b.exr", "--metric", "mse", "--fail-above", &format!("{}", mse * 10.0)]);
    assert_eq!(c, 0);
    expect_exit(&d, &["diff", "a.exr", "nope.exr"], 2, &["nope.exr"]);
    std::fs::write(d.join("junk.exr"), b"not an exr").unwrap();
    expect_exit(&d, &["diff", "a.exr", "junk.exr"], 2, &["junk.exr"]);
    furnace_exr(&d, 5, 1, "five.exr");
    expect_exit(&d, &["diff", "a.exr", "five.exr"], 2, &["same size"]);
    expect_exit(&d, &["diff", "a.exr", "a.exr", "--fail-above", "-1"], 2, &["--fail-above"]);
}

#[test]
fn every_builtin_scene_renders_and_takes_its_parameters() {
    let d = tmpdir("builtins");
    let mean = |args: &[&str]| -> f64 {
        let mut a = vec!["render"];
        a.extend_from_slice(args);
        a.extend_from_slice(&["-o", "x.exr", "--quiet"]);
        let (c, _, err) = run(&d, &a);
        assert_eq!(c, 0, "{args:?}: {err}");
        let (_, _, px) = roulette::image::read_exr(&d.join("x.exr")).unwrap();
        assert!(px.iter().all(|p| p.is_finite()), "{args:?}: non-finite pixel");
        px.iter().map(|p| p.x as f64).sum::<f64>() / px.len() as f64
    };
    for name in ["cornell-box", "white-room", "dark-room", "glass", "furnace"] {
        let s = format!("builtin:{name}");
        let m = mean(&[&s, "-D", "res=8", "-D", "spp=4", "-D", "max_depth=6", "-D", "rr_depth=3"]);
        assert!(m > 0.0, "{name}: black image");
    }
    // rho and le: the dark room is the white room with rho 0.1 (-D still wins), and le scales
    // the image linearly. 64 spp at 8×8 pixels: the room means differ by a factor ~10, far
    // beyond their noise.
    let white = mean(&["builtin:white-room", "-D", "res=8", "--spp", "64"]);
    let dark = mean(&["builtin:dark-room", "-D", "res=8", "--spp", "64"]);
    let dark_as_white = mean(&["builtin:dark-room", "-D", "res=8", "--spp", "64", "-D", "rho=0.95", "-D", "le=3"]);
    let dark_at_le3 = mean(&["builtin:dark-room", "-D", "res=8", "--spp", "64", "-D", "le=3"]);
    assert!(white > 5.0 * dark_at_le3, "white {white}, dark {dark_at_le3} at the same le");
    assert!((dark / dark_at_le3 - 100.0).abs() < 1e-2, "dark-room's le default is 300: {dark} vs {dark_at_le3}");
    assert_eq!(white, dark_as_white, "same scene, same seed: the same image");
    let bright = mean(&["builtin:white-room", "-D", "res=8", "--spp", "64", "-D", "le=6"]);
    assert!((bright / white - 2.0).abs() < 1e-4, "le=6 vs 3: {bright} / {white}");
    // The furnace's exact answer, Le / (1 − ρ) = 2 / 0.5 = 4, within 4 standard errors (the
    // image mean of 16×16 pixels at 64 spp; its SE from the summary line is ~0.01).
    let (c, _, err) =
        run(&d, &["render", "builtin:furnace", "-D", "rho=0.5", "-D", "le=2", "--spp", "64", "-o", "f.exr"]);
    assert_eq!(c, 0);
    let line = err.lines().find(|l| l.contains("image mean")).unwrap();
    let nums: Vec<f64> =
        line.split(|c: char| c.is_whitespace() || c == '(' || c == ')').filter_map(|t| t.parse().ok()).collect();
    let (m, se) = (nums[0], nums[3]);
    assert!((m - 4.0).abs() < 4.0 * se && se > 0.0, "furnace mean {m} ± {se}");
}
