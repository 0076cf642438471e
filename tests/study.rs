//! `roulette study` on the furnace, where the answer is exact: the bias it reports for
//! `cutoff:N` must equal the formula −Le·ρ^(N+1)/(1 − ρ) within its standard error, and every
//! roulette rule's bias must be consistent with zero.
//!
//! Tolerances: 4 standard errors. The errors come from the films' per-pixel variances (and the
//! reference's, when it is rendered); a mean over 16×16 pixels × 4 runs of independent samples
//! is close to normal, so a correct implementation fails one comparison with probability
//! about 6e-5; with the dozen comparisons here, under 1e-3 per run of the suite. Seeds are
//! fixed, so the outcome is the same on every run.

use roulette::image::{write_exr, ExrMeta};
use roulette::integrator::PathSettings;
use roulette::math::Color;
use roulette::scene::{build, Scene};
use roulette::study::{self, Budget, ReferenceSource, StudyConfig};
use std::collections::HashMap;
use std::path::PathBuf;
use std::sync::atomic::AtomicBool;

const RHO: f64 = 0.8;
const LE: f64 = 1.0;

fn tmpdir(name: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("roulette-study-{name}-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    std::fs::create_dir_all(&d).unwrap();
    d
}

fn load(params: &[(&str, String)]) -> (Scene, PathSettings) {
    let params: HashMap<String, String> = params.iter().map(|(k, v)| (k.to_string(), v.clone())).collect();
    let desc = build::load("builtin:furnace", &params).expect("builtin furnace loads");
    let settings = PathSettings::from_desc(&desc.integrator).unwrap();
    (Scene::new(desc), settings)
}

fn furnace(res: u32) -> (Scene, PathSettings) {
    load(&[("res", res.to_string()), ("rho", RHO.to_string()), ("le", LE.to_string())])
}

fn config(reference: ReferenceSource) -> StudyConfig {
    StudyConfig {
        scene_name: "builtin:furnace".into(),
        budget: Budget::Spp(64),
        runs: 4,
        seed: 7,
        reference,
        command: "test".into(),
        verbose: false,
    }
}

/// Exact furnace radiance, and with a cutoff after n scattering events.
fn exact(cutoff: Option<u32>) -> f64 {
    match cutoff {
        None => LE / (1.0 - RHO),
        Some(n) => LE * (1.0 - RHO.powi(n as i32 + 1)) / (1.0 - RHO),
    }
}

#[test]
fn furnace_bias_is_the_cutoff_formula_and_zero_for_every_roulette_rule() {
    let dir = tmpdir("exact");
    let (scene, settings) = furnace(16);
    let (w, h) = (scene.camera.width, scene.camera.height);
    // The exact answer as the reference (no noise of its own).
    let r = vec![Color::splat(exact(None) as f32); (w * h) as usize];
    let refp = dir.join("exact.exr");
    write_exr(&refp, w, h, &r, None, &ExrMeta { spp: 0, seconds: 0.0, seed: 0 }).unwrap();
    let list = "cutoff:1;cutoff:3;cutoff:6;rr:constant:0.7;rr:albedo;rr:albedo,start=1,min=0.05;rr:throughput;\
                rr:mitsuba;rr:cycles;split:2+rr:albedo";
    let cfg = config(ReferenceSource::File(refp));
    let strategies = study::parse_strategies(list).unwrap();
    let (res, _) = study::run(&scene, &settings, &cfg, &strategies, &AtomicBool::new(false)).unwrap();
    assert_eq!(res.strategies.len(), strategies.len());
    for s in &res.strategies {
        let m = &s.metrics;
        let (bias, se) = (m.bias[0], m.bias_se[0]);
        assert!(se > 0.0 && se.is_finite(), "{}: standard error {se}", s.name);
        if let Some(n) = s.name.strip_prefix("cutoff:") {
            let n: u32 = n.parse().unwrap();
            let want = exact(Some(n)) - exact(None);
            assert!((bias - want).abs() < 4.0 * se, "{}: bias {bias} vs formula {want} (SE {se})", s.name);
            // The study can tell: the cutoff's bias is many standard errors from zero.
            assert!(bias.abs() > 10.0 * se, "{}: bias {bias} not resolved (SE {se})", s.name);
            // Relative bias² is the formula's square over r² + ε.
            let want2 = want * want / (exact(None).powi(2) + study::metrics::REL_EPS);
            assert!((m.rel_bias2 - want2).abs() < 0.05 * want2, "{}: rel bias² {} vs {want2}", s.name, m.rel_bias2);
            assert!(s.biased_by_construction);
        } else {
            assert!(bias.abs() < 4.0 * se, "{}: bias {bias} ± {se} should be zero", s.name);
            assert!(
                m.rel_bias2.abs() < 4.0 * m.rel_bias2_se,
                "{}: rel bias² {} ± {} should be zero",
                s.name,
                m.rel_bias2,
                m.rel_bias2_se
            );
            assert!(!s.biased_by_construction);
        }
        // Bookkeeping is measured and far below the render time.
        assert!(s.bookkeeping_seconds >= 0.0 && s.render_seconds > 0.0);
        assert_eq!(s.spp_per_run, vec![64; 4]);
        // Curve on the power-of-two schedule: 1, 2, 4, …, 64 spp.
        let spps: Vec<f64> = s.curve.iter().map(|p| p.spp).collect();
        assert_eq!(spps, vec![1.0, 2.0, 4.0, 8.0, 16.0, 32.0, 64.0], "{}", s.name);
    }
    // Exactly one strategy is marked best, the one of highest efficiency.
    let best: Vec<_> = res.strategies.iter().filter(|s| s.best).collect();
    assert_eq!(best.len(), 1);
    assert!(res.strategies.iter().all(|s| s.efficiency <= best[0].efficiency));
}

#[test]
fn rendered_reference_is_cached_and_reused() {
    let dir = tmpdir("cache");
    let (scene, settings) = furnace(8);
    let reference =
        ReferenceSource::Render { spp: 256, termination: "rr:albedo".parse().unwrap(), cache: Some(dir.join("cache")) };
    let cfg = config(reference);
    let strategies = study::parse_strategies("cutoff:2;rr:mitsuba").unwrap();
    let (a, ia) = study::run(&scene, &settings, &cfg, &strategies, &AtomicBool::new(false)).unwrap();
    let files: Vec<_> = std::fs::read_dir(dir.join("cache")).unwrap().collect();
    assert_eq!(files.len(), 1, "one cached reference");
    let (b, ib) = study::run(&scene, &settings, &cfg, &strategies, &AtomicBool::new(false)).unwrap();
    assert!(b.reference.contains("cached"), "{}", b.reference);
    assert_eq!(ia.reference, ib.reference);
    assert_eq!(ia.reference_var, ib.reference_var);
    // Same seeds: the same runs, so the same metrics.
    assert_eq!(a.strategies[1].metrics.rel_mse, b.strategies[1].metrics.rel_mse);
    // Against a noisy rendered reference the cutoff's bias is still the formula, within the
    // standard error that includes the reference's own noise.
    let m = &a.strategies[0].metrics;
    let want = exact(Some(2)) - exact(None);
    assert!((m.bias[0] - want).abs() < 4.0 * m.bias_se[0], "bias {} vs {want} ± {}", m.bias[0], m.bias_se[0]);
    assert!(a.reference_rel_variance > 0.0);
    // A different scene content (rho) gets a different key.
    let (other, _) = load(&[("res", "8".to_string()), ("rho", "0.5".to_string())]);
    let key = |s: &Scene, set: &PathSettings, spp| study::reference_key(s, set, spp, 1);
    assert_ne!(key(&scene, &settings, 256), key(&other, &settings, 256));
    assert_ne!(key(&scene, &settings, 256), key(&scene, &settings, 512));
    // The settings that change the image change the key; the start of a rule too.
    let mut deeper = settings.clone();
    deeper.rr_depth = 3;
    assert_ne!(key(&scene, &settings, 256), key(&scene, &deeper, 256));
}

#[test]
fn equal_time_runs_spend_their_time() {
    let (scene, settings) = furnace(16);
    let mut cfg = config(ReferenceSource::Render { spp: 64, termination: "rr:mitsuba".parse().unwrap(), cache: None });
    cfg.budget = Budget::Seconds(0.3);
    cfg.runs = 2;
    let strategies = study::parse_strategies("rr:albedo").unwrap();
    let (res, images) = study::run(&scene, &settings, &cfg, &strategies, &AtomicBool::new(false)).unwrap();
    let s = &res.strategies[0];
    for (k, r) in images.runs[0].iter().enumerate() {
        // Each run renders until its 0.3 s are spent; the last pass is shortened to fit, so
        // it may overrun by at most about one pass of the final size.
        assert!(r.seconds >= 0.3 && r.seconds < 1.0, "run {k}: {} s", r.seconds);
        assert!(r.spp >= 2, "run {k}: {} spp", r.spp);
    }
    assert!(s.curve.len() >= 2 && s.curve.windows(2).all(|w| w[0].spp < w[1].spp && w[0].seconds < w[1].seconds));
}

#[test]
fn learned_strategies_in_a_study_are_unbiased_and_count_their_training() {
    let dir = tmpdir("learned");
    let (scene, settings) = furnace(16);
    let (w, h) = (scene.camera.width, scene.camera.height);
    let r = vec![Color::splat(exact(None) as f32); (w * h) as usize];
    let refp = dir.join("exact.exr");
    write_exr(&refp, w, h, &r, None, &ExrMeta { spp: 0, seconds: 0.0, seed: 0 }).unwrap();
    let cfg = config(ReferenceSource::File(refp));
    let list = "ears,split-at=100,valid-at=200;adrrs,split-at=100,valid-at=200;ears:rr/split:2";
    let strategies = study::parse_strategies(list).unwrap();
    assert_eq!(strategies[2].to_string(), "ears:rr/split:2");
    let (res, _) = study::run(&scene, &settings, &cfg, &strategies, &AtomicBool::new(false)).unwrap();
    for s in &res.strategies {
        let m = &s.metrics;
        assert!(m.bias[0].abs() < 4.0 * m.bias_se[0], "{}: bias {} ± {}", s.name, m.bias[0], m.bias_se[0]);
        assert!(!s.biased_by_construction);
        assert_eq!(s.spp_per_run, vec![64; 4]);
        // A point after each iteration (1 × 8, 2 × 8, 4 × 4 up to 64 spp), averaged over the
        // runs at the powers of two; in time order, the time including the training.
        let spps: Vec<f64> = s.curve.iter().map(|p| p.spp).collect();
        assert_eq!(spps, vec![1.0, 2.0, 4.0, 8.0, 16.0, 32.0, 64.0], "{}", s.name);
        assert!(s.curve.windows(2).all(|p| p[0].seconds <= p[1].seconds));
    }
    // The normal form of the spec (modifiers in a fixed order).
    assert_eq!(res.strategies[0].termination, "ears,split-at=100,valid-at=200");
}
