//! Learned termination (EARS, ADRRS): unbiased on the furnaces with exact answers,
//! bit-identical for any thread count, finite where the image has no variance.
//! Tolerance: 4 standard errors of the image mean (as tests/termination.rs), from the
//! combined image's per-pixel variance; each case averages 16k or more samples.

mod common;
use common::*;
use roulette::integrator::termination::learned::LearnedSpec;
use roulette::integrator::{PathSettings, Sampling};
use roulette::render::learned::{render_learned, render_learned_from, LearnedBudget, LearnedRender, LearnedState};
use roulette::scene::{build, Scene, SceneDesc};
use std::collections::HashMap;
use std::path::Path;
use std::sync::atomic::{AtomicBool, AtomicU64, Ordering};

/// Every learned mode, with cache thresholds small enough that an 8×8 furnace at 128 spp
/// (8k samples) splits cells and uses valid bins below the first level, and the path tree
/// capped at 8 branches (a furnace has almost no variance, so EARS would split up to the
/// cap). Iterations are combined by spp here (exactly unbiased: these tests check the
/// factors); the paper's variance weights, the default, are checked on their own below.
/// Every iteration trains (`train=100%`; for EARS also `settle=0`, since a furnace's learned
/// state settles at once) so that the cache splits in every case, but for the two after the
/// first six: the first 12 iterations, and the defaults (40% of the spp, ended sooner by
/// EARS's `settle=0.05`, which a furnace meets within its first few learned iterations: so
/// this mode's cache splits at 8 samples and uses bins from 16, to split within them).
/// Then decisions at hits (`at=hit`): EARS with the copies' spread in its splitting form
/// (`var=copies`), and ADRRS's roulette. (Which formula gives q does not change what keeps
/// the estimator unbiased, the place of the decision and its copies, so these two stand for
/// the other combinations.) Last, EARS with its camera decision floored at 1 (`camera-min=1`).
const MODES: &[&str] = &[
    "ears,split-at=40,valid-at=80,breadth=8,combine=spp,train=100%,settle=0",
    "ears:rr,split-at=40,valid-at=80,combine=spp,train=100%,settle=0",
    "ears:nosplit-primary,split-at=40,valid-at=80,breadth=8,combine=spp,train=100%,settle=0",
    "adrrs,split-at=40,valid-at=80,breadth=8,combine=spp,train=100%",
    "adrrs:rr,split-at=40,valid-at=80,combine=spp,train=100%",
    "ears,split-at=40,valid-at=80,breadth=8,estimate=raw,pretrain=1,combine=spp,train=100%,settle=0",
    "ears,split-at=40,valid-at=80,breadth=8,train=12,settle=0,combine=spp",
    "ears,split-at=8,valid-at=16,breadth=8,combine=spp",
    "ears,at=hit,var=copies,split-at=40,valid-at=80,breadth=8,combine=spp,train=100%,settle=0",
    "adrrs:rr,at=hit,split-at=40,valid-at=80,combine=spp,train=100%",
    "ears,camera-min=1,split-at=40,valid-at=80,breadth=8,combine=spp,train=100%,settle=0",
];

/// The furnace, pretraining with rr:albedo: rr:mitsuba's q = throughput at depth 5 is ρ⁵
/// at ρ = 0.3, whose rare survivors (weight 1/ρ⁵) carry 0.2% of the image in a few hundred
/// pretraining samples; when none happens to survive, the standard error misses them too.
fn furnace(rho: f64, emitter: &str, extra: &str, spp: u32) -> (SceneDesc, PathSettings) {
    furnace_at(16, rho, emitter, extra, spp)
}

fn furnace_at(res: u32, rho: f64, emitter: &str, extra: &str, spp: u32) -> (SceneDesc, PathSettings) {
    let text = FURNACE.replace("EMITTER", emitter).replace("EXTRA", extra);
    let params = [("rho", rho.to_string()), ("spp", spp.to_string()), ("res", res.to_string())];
    let d = desc_from_xml(&text, &params);
    let mut s = settings_of(&d);
    s.termination = "rr:albedo".parse().unwrap();
    (d, s)
}

fn learned(scene: &Scene, s: &PathSettings, spec: &str, spp: u32, threads: Option<usize>) -> LearnedRender {
    let spec: LearnedSpec = spec.parse().unwrap();
    render_learned(scene, s, &spec, LearnedBudget::Spp(spp), 7, threads, &AtomicBool::new(false), &|_| {})
}

#[test]
fn every_learned_mode_is_unbiased_in_furnaces_a_and_c() {
    for &(emitter, extra) in &[(AREA, ""), ("", POINT)] {
        for &rho in &[0.3, 0.8, 0.95] {
            // 8×8 pixels at 128 spp: 8k samples per case (at ρ = 0.95 EARS keeps paths of ~100
            // bounces, since the furnace's image has almost no variance to trade).
            let (desc, mut s) = furnace_at(8, rho, emitter, extra, 128);
            s.sampling = Sampling::Mis;
            let scene = Scene::new(desc);
            let exact = if emitter == AREA {
                0.5 / (1.0 - rho)
            } else {
                rho * 2.0 / (std::f64::consts::PI * 1.3 * 1.3 * (1.0 - rho))
            };
            for &mode in MODES {
                let r = learned(&scene, &s, mode, 128, None);
                let out = &r.output;
                assert_eq!(out.stats.nonfinite, 0, "{mode}");
                let (m, se) = image_mean(out, 0);
                let which = if emitter == AREA { "A" } else { "C" };
                assert!((m - exact).abs() < 4.0 * se, "{which} {mode} rho {rho}: {m} vs {exact} (se {se})");
                assert!(r.iterations.iter().skip(3).any(|i| i.learned), "{mode}: never used the learned factors");
                assert!(r.cache_cells > 585, "{mode}: the cache never split");
            }
        }
    }
}

#[test]
fn the_variance_weighted_combination_is_unbiased_within_its_error() {
    // BSDF sampling only, so that every iteration has a clearly non-zero V_img (the weights
    // spp_i / V_i are then estimated well) and the image has noise to weigh. (Where V_i is
    // poorly estimated the combination is biased: see docs/path-termination.md.)
    for &rho in &[0.5, 0.8] {
        let (desc, mut s) = furnace(rho, AREA, "", 128);
        s.sampling = Sampling::Bsdf;
        let scene = Scene::new(desc);
        for mode in [
            "ears,split-at=40,valid-at=80,breadth=8,combine=variance",
            "adrrs,split-at=40,valid-at=80,combine=variance",
        ] {
            let r = learned(&scene, &s, mode, 128, None);
            let (m, se) = image_mean(&r.output, 0);
            let exact = 0.5 / (1.0 - rho);
            assert!((m - exact).abs() < 4.0 * se, "{mode} rho {rho}: {m} vs {exact} (se {se})");
            assert!(r.iterations.iter().all(|i| i.rel_variance > 0.0), "{mode} rho {rho}");
        }
    }
}

#[test]
fn learned_modes_roulette_and_split() {
    // In furnace A at ρ = 0.8 the learned factors end paths (roulette) and EARS with
    // splitting splits; the :rr variants never split.
    let (desc, s) = furnace(0.8, AREA, "", 64);
    let scene = Scene::new(desc);
    for &mode in MODES {
        let r = learned(&scene, &s, mode, 64, None);
        let st = &r.output.stats;
        if roulette::integrator::PATH_STATS {
            assert!(st.ended[2] > 0, "{mode}: no roulette");
        }
        if mode.contains(":rr") {
            assert_eq!(st.splits, 0, "{mode} split");
        }
        let last = r.iterations.last().unwrap();
        assert!(last.mean_factor > 0.0 && last.mean_factor.is_finite(), "{mode}: {last:?}");
    }
}

#[test]
fn images_are_bit_identical_for_any_thread_count() {
    let params: HashMap<String, String> = [("res".to_string(), "24".to_string())].into();
    for name in ["cornell-box", "glass"] {
        let desc = build::load(&format!("builtin:{name}"), &params).unwrap();
        let s = settings_of(&desc);
        let scene = Scene::new(desc);
        for mode in [
            "ears,split-at=200,valid-at=400",
            "adrrs,split-at=200,valid-at=400",
            "ears,train=10",
            "ears,at=hit,split-at=200,valid-at=400",
        ] {
            let bits = |threads| -> Vec<u32> {
                let r = learned(&scene, &s, mode, 20, Some(threads));
                let mut v: Vec<u32> = r
                    .output
                    .film
                    .mean_image()
                    .iter()
                    .flat_map(|c| [c.x.to_bits(), c.y.to_bits(), c.z.to_bits()])
                    .collect();
                v.extend(r.splitting.iter().map(|x| x.to_bits()));
                v.push(r.cache_cells as u32);
                v
            };
            let one = bits(1);
            assert_eq!(one, bits(2), "{name} {mode}: 1 vs 2 threads");
            assert_eq!(one, bits(3), "{name} {mode}: 1 vs 3 threads");
        }
    }
}

#[test]
fn a_furnace_without_variance_stays_finite_and_exact() {
    // A black emitting sphere: every sample is exactly Le, so V_img = 0. The image factor
    // stays finite, no factor divides by zero, and the image is Le everywhere.
    let (desc, s) = furnace(0.0, AREA, "", 32);
    let scene = Scene::new(desc);
    for &mode in MODES.iter().chain(&["ears", "adrrs"]) {
        let r = learned(&scene, &s, mode, 32, None);
        assert!(r.iterations.iter().all(|i| i.image_factor.is_finite() && i.weight.is_finite()), "{mode}");
        assert!(r.iterations.iter().all(|i| i.rel_variance == 0.0), "{mode}: {:?}", r.iterations[0]);
        for c in r.output.film.mean_image() {
            assert!((c.x - 0.5).abs() < 1e-6, "{mode}: {c}");
        }
    }
}

#[test]
fn a_cancelled_learned_render_keeps_its_samples() {
    let (desc, s) = furnace(0.8, AREA, "", 64);
    let scene = Scene::new(desc);
    let spec: LearnedSpec = "ears".parse().unwrap();
    let cancel = AtomicBool::new(false);
    let done = std::sync::atomic::AtomicU64::new(0);
    // Cancel once 20 spp of the 16×16 image are done.
    let progress = |n: u64| {
        if done.fetch_add(n, std::sync::atomic::Ordering::Relaxed) + n >= 20 * 256 {
            cancel.store(true, std::sync::atomic::Ordering::Relaxed);
        }
    };
    let r = render_learned(&scene, &s, &spec, LearnedBudget::Spp(64), 7, Some(1), &cancel, &progress);
    assert!(r.output.interrupted);
    assert!(r.output.spp >= 20 && r.output.spp < 64, "{}", r.output.spp);
    let img = r.output.film.mean_image();
    assert!(img.iter().all(|c| c.is_finite() && c.x > 0.0));
}

#[test]
fn a_learned_render_resumed_from_mid_pass_is_the_uninterrupted_render() {
    // Cancelled inside a pass: 32×32 pixels in four tiles of 256, after 20 spp (iterations
    // 0–7 of 1 spp, 8–13 of 2) and two tiles of iteration 14's 2-spp pass. The last state
    // holds the film with the pixels that pass finished, and all else from before the pass.
    // Encoded, decoded and resumed (on another thread count), the render must end with the
    // film, counters, weights and maps of the uninterrupted one, bit for bit; a damaged
    // state is refused.
    let (desc, s) = furnace_at(32, 0.8, AREA, "", 64);
    let scene = Scene::new(desc);
    let spec: LearnedSpec = "ears,split-at=40,valid-at=80,breadth=8,pretrain=2".parse().unwrap();
    let budget = LearnedBudget::Spp(64);
    let full = render_learned(&scene, &s, &spec, budget, 7, Some(2), &AtomicBool::new(false), &|_| {});
    let cancel = AtomicBool::new(false);
    let done = AtomicU64::new(0);
    let progress = |n: u64| {
        if done.fetch_add(n, Ordering::SeqCst) + n >= 20 * 1024 + 2 * 2 * 256 {
            cancel.store(true, Ordering::SeqCst);
        }
    };
    let mut last: Option<Vec<u8>> = None;
    let mut film = None;
    let mut hook = |st: &LearnedState, end: bool| {
        if end {
            last = Some(st.encode());
            film = Some(st.film.clone());
        }
    };
    let r = roulette::render::in_pool(Some(1), || {
        render_learned_from(&scene, &s, &spec, budget, 7, &cancel, &progress, &mut |_, _| {}, None, Some(&mut hook))
    });
    assert!(r.output.interrupted);
    let (bytes, film) = (last.unwrap(), film.unwrap());
    let st = LearnedState::decode(&bytes, film.clone(), &scene, &spec, 64).unwrap();
    assert_eq!((st.at.iteration, st.at.spp, st.at.done), (14, 0, 20), "the state is at the pass's start");
    let partial = (0..1024).filter(|&i| film.count(i) == 2).count();
    assert!((256..1024).contains(&partial), "{partial} pixels have the interrupted pass: not mid-pass");
    assert!((0..1024).all(|i| film.count(i) == 0 || film.count(i) == 2));
    let resumed = roulette::render::in_pool(Some(2), || {
        let never = AtomicBool::new(false);
        render_learned_from(&scene, &s, &spec, budget, 7, &never, &|_| {}, &mut |_, _| {}, Some(st), None)
    });
    assert!(!resumed.output.interrupted);
    assert!(resumed.output.film == full.output.film, "the resumed film is not the uninterrupted one");
    assert_eq!(resumed.output.stats.samples, full.output.stats.samples);
    assert_eq!(resumed.output.stats.rays, full.output.stats.rays);
    assert_eq!(resumed.output.stats.splits, full.output.stats.splits);
    assert_eq!(resumed.splitting, full.splitting);
    assert_eq!(resumed.tree, full.tree);
    let weights =
        |r: &LearnedRender| r.iterations.iter().map(|i| (i.spp, i.weight, i.image_factor)).collect::<Vec<_>>();
    assert_eq!(weights(&resumed), weights(&full));
    // Damage: cut short, a byte changed in the head, and another schedule.
    assert!(LearnedState::decode(&bytes[..bytes.len() - 1], film.clone(), &scene, &spec, 64).is_err());
    let mut bad = bytes.clone();
    bad[8] = b'[';
    assert!(LearnedState::decode(&bad, film.clone(), &scene, &spec, 64).is_err());
    let e = LearnedState::decode(&bytes, film.clone(), &scene, &spec, 16).err().unwrap().to_string();
    assert!(e.contains("schedule of 16 spp"), "{e}");
}

#[test]
fn adrrs_reaches_its_analytic_fixed_point_in_the_furnace() {
    // Furnace A with BSDF sampling only: every bounce has weight ρ and the radiance along
    // every ray is L = Le/(1 − ρ), which is also every pixel's value I. Once the cache holds
    // E[L] = L and the estimate Ĩ = I, ADRRS's predicted contribution is r = T·L/(I + ε):
    // q = 1 while r ≥ 1/3, then q = 3r, after which every survivor carries T = (I + ε)/(3L)
    // and each later decision has q = ρ. The mean factor over all decisions after the first
    // hit follows from that sequence and the survival probabilities; the measured one (over
    // the ~30k decisions of the last iteration) must match it within 0.01, which covers a 1%
    // error of E[L] and Ĩ (the crossing below 1/3 stays at the same bounce for those).
    let rho = 0.8;
    let (desc, mut s) = furnace(rho, AREA, "", 64);
    s.sampling = Sampling::Bsdf;
    let scene = Scene::new(desc);
    let r = learned(&scene, &s, "adrrs,split-at=100,valid-at=200", 64, None);
    let measured = r.iterations.last().unwrap().mean_factor;
    let l = 0.5 / (1.0 - rho);
    let c = l / (l + 0.01);
    let (mut t, mut reach, mut sum_q, mut count) = (1.0f64, 1.0f64, 0.0f64, 0.0f64);
    for _ in 0..5000 {
        t *= rho;
        let r = t * c;
        let q = if r < 1.0 / 3.0 { 3.0 * r } else { 1.0 };
        sum_q += reach * q;
        count += reach;
        reach *= q;
        t /= q;
    }
    let expected = sum_q / count;
    assert!((measured - expected).abs() < 0.01, "mean factor {measured} vs the fixed point's {expected}");
}

/// A 32² pinhole camera looking straight down at the plane z = 0 from height 10, its view
/// exactly [−1, 1]²: a plane parallel to the film is mapped linearly, so each pixel sees a
/// square of side s = 1/16. The plane is made of strips of width s/2 along y, alternately
/// emitting `$le` and dark, both diffuse with reflectance `$rho`, their edges on the pixels'
/// edges: every pixel sees half of each. Above, a constant sky of radiance `$sky`.
fn striped_plane(le: f64, rho: f64, sky: f64, spp: u32) -> SceneDesc {
    let s = 2.0 / 32.0;
    let mut strips = String::new();
    // Two strips past the view on each side.
    for k in -2..34 {
        for (half, emit) in [(0, true), (1, false)] {
            let cx = -1.0 + k as f64 * s + (half as f64 + 0.5) * s / 2.0;
            let emitter = if emit {
                format!(r#"<emitter type="area"><rgb name="radiance" value="{le}"/></emitter>"#)
            } else {
                String::new()
            };
            strips.push_str(&format!(
                r#"<shape type="rectangle"><transform name="to_world"><scale x="{}" y="2"/><translate x="{cx}"/></transform>
                   <bsdf type="diffuse"><rgb name="reflectance" value="{rho}"/></bsdf>{emitter}</shape>"#,
                s / 4.0
            ));
        }
    }
    let fov = 2.0 * (0.1f64).atan().to_degrees();
    let text = format!(
        r#"<scene version="3.0.0">
  <integrator type="path"/>
  <sensor type="perspective">
    <float name="fov" value="{fov}"/>
    <transform name="to_world"><lookat origin="0, 0, 10" target="0, 0, 0" up="0, 1, 0"/></transform>
    <sampler type="independent"><integer name="sample_count" value="{spp}"/></sampler>
    <film type="hdrfilm"><integer name="width" value="32"/><integer name="height" value="32"/><rfilter type="box"/></film>
  </sensor>
  <emitter type="constant"><rgb name="radiance" value="{sky}"/></emitter>
  {strips}
</scene>"#
    );
    desc_from_xml(&text, &[])
}

#[test]
fn ears_reaches_the_efficiency_optimum_of_an_analytic_scene() {
    // The striped plane of `striped_plane` with BSDF sampling only: a camera sample is
    // X = Le·s + (ρE/q)·b, s ~ Bernoulli(½) the strip it lands on, b ~ Bernoulli(q) whether
    // the one decision (the ray leaving the first hit, whose sky radiance E comes back with
    // weight ρ and no variance) lets it go on. Every pixel has I = Le/2 + ρE, and
    //   Var X = A + M/q with A = Le²/4 − (ρE)², M = (ρE)², and C = 1 + q rays per sample.
    // V·C is least at q* = √(M/A) (for A > 0). EARS sets q = T_rel·√(E[L²]/c)·√(C/V) with
    // T_rel·√E[L²] = ρE/I, c = 1 and C, V of the last iteration in the same relative units:
    // q² = M(1 + q)/(A + M/q), whose fixed point is q² = M/A, the optimum. From q = 1
    // (pretraining) it contracts by ~0.2 per iteration: the 22 learned iterations of the
    // 64-spp schedule are far more than it needs. Le = 4, ρE = 0.5: q* = √(0.25/3.75) = 0.258.
    //
    // Noise: the last iteration's factor comes from the V and C of the one before it
    // (4 spp × 1024 pixels = 4096 samples). X's kurtosis at q* is 1.55, so V̂ has a relative
    // error √(0.55/4096) = 1.2% and Ĉ one of √(q(1−q)/4096)/(1+q) = 0.5%: q (∝ √(C/V)) is
    // known to ≈ 0.65%; the pixel estimates Ĩ (each the blur of 25 pixels × 56 spp, 2.2%
    // apart from I) cancel between T_rel and V to first order, and the mean factor averages
    // them over 1024 pixels. 3% is 4.6 of those standard errors. `trim=0`: the analytic V
    // keeps every pixel.
    let (le, rho, sky) = (4.0, 0.5, 1.0);
    let desc = striped_plane(le, rho, sky, 64);
    let mut s = settings_of(&desc);
    s.sampling = Sampling::Bsdf;
    let scene = Scene::new(desc);
    let m = (rho * sky) * (rho * sky);
    let a = le * le / 4.0 - m;
    let q_star = (m / a).sqrt();
    let exact = le / 2.0 + rho * sky;
    for mode in ["ears:nosplit-primary,trim=0", "ears:rr,trim=0"] {
        let r = learned(&scene, &s, mode, 64, None);
        let last = r.iterations.last().unwrap();
        assert!(last.learned, "{mode}");
        let q = last.mean_factor;
        assert!((q - q_star).abs() < 0.03 * q_star, "{mode}: mean factor {q} vs the optimum {q_star}");
        // The image stays unbiased (4 SE, as every test here).
        let (mean, se) = image_mean(&r.output, 0);
        assert!((mean - exact).abs() < 4.0 * se, "{mode}: {mean} vs {exact} (se {se})");
    }
    // ADRRS on the same scene: r = T·E[L]/(Ĩ + ε) = ρE/(I + ε) = 0.199, below the window
    // [1/3, 5/3]: q = 3r = 0.598 (Ĩ to ≈ 1.2% per pixel: 4 SE ≈ 5%).
    let r = learned(&scene, &s, "adrrs", 64, None);
    let q = r.iterations.last().unwrap().mean_factor;
    let q_adrrs = 3.0 * rho * sky / (exact + 0.01);
    assert!((q - q_adrrs).abs() < 0.05 * q_adrrs, "adrrs: mean factor {q} vs {q_adrrs}");
}

#[test]
fn f_scale_multiplies_the_image_factor_and_stays_unbiased() {
    // The three pretraining iterations render the same paths with or without f-scale, so
    // their F differ by exactly the scale (a product by 2 in f64); from the fourth on the
    // scaled F is in force (other factors), and the image stays unbiased (furnace A, 4 SE).
    let rho = 0.8;
    let (desc, s) = furnace(rho, AREA, "", 64);
    let scene = Scene::new(desc);
    let spec = "ears,split-at=40,valid-at=80,breadth=8,combine=spp";
    let a = learned(&scene, &s, spec, 64, None);
    let b = learned(&scene, &s, &format!("{spec},f-scale=2"), 64, None);
    for i in 0..3 {
        assert_eq!(b.iterations[i].image_factor, 2.0 * a.iterations[i].image_factor, "iteration {i}");
    }
    assert_ne!(a.iterations[3].mean_factor, b.iterations[3].mean_factor);
    let (m, se) = image_mean(&b.output, 0);
    let exact = 0.5 / (1.0 - rho);
    assert!((m - exact).abs() < 4.0 * se, "{m} vs {exact} (se {se})");
}

#[test]
fn a_frozen_state_records_nothing_and_keeps_its_cache() {
    // train=10 on the 128-spp schedule (33 iterations): the first 10 record and build the
    // cache; the 23 after render with the state the 10th left (same cells, same F) and make
    // no path trees, and the mean factor (from the integrator's counters) is still that of
    // the learned factors. The image is unbiased (furnace A, 4 SE).
    let rho = 0.8;
    let (desc, s) = furnace(rho, AREA, "", 128);
    let scene = Scene::new(desc);
    let r = learned(&scene, &s, "ears,train=10,settle=0,split-at=40,valid-at=80,breadth=8", 128, None);
    let its = &r.iterations;
    assert_eq!(its.len(), 33);
    for (i, it) in its.iter().enumerate() {
        assert_eq!(it.trained, i < 10, "iteration {i}");
        if i >= 10 {
            assert_eq!(it.cells, its[9].cells, "iteration {i}: the cache changed");
            assert_eq!(it.image_factor as f32, its[9].image_factor as f32, "iteration {i}: F changed");
        }
    }
    assert!(its[20].mean_factor != 1.0 && its[20].mean_factor > 0.0, "{:?}", its[20]);
    let (m, se) = image_mean(&r.output, 0);
    let exact = 0.5 / (1.0 - rho);
    assert!((m - exact).abs() < 4.0 * se, "{m} vs {exact} (se {se})");
    // The path-tree map counts the recorded samples only: about as large as a fully
    // trained render's (every pixel's tree ≥ 1 ray, the camera's).
    assert!(r.tree.iter().all(|&t| t >= 1.0 && t.is_finite()), "{:?}", &r.tree[..4]);
}

#[test]
fn a_share_of_the_budget_trains_the_iterations_that_start_within_it() {
    // train=25% of 128 spp: the iterations that start before 32 spp are done train. The
    // schedule's starts are 0, 1, …, 7 (1 spp each), 8, 10, …, 22 (2 each), 24, 28, 32, …:
    // the first 18 train, whatever the thread count.
    let rho = 0.8;
    let (desc, s) = furnace(rho, AREA, "", 128);
    let scene = Scene::new(desc);
    let r = learned(&scene, &s, "ears,train=25%,settle=0,split-at=40,valid-at=80,breadth=8", 128, None);
    let its = &r.iterations;
    let mut start = 0;
    for (i, it) in its.iter().enumerate() {
        assert_eq!(it.trained, start < 32, "iteration {i} starting at {start} spp");
        assert_eq!(it.trained, i < 18, "iteration {i}");
        if !it.trained {
            assert_eq!(it.cells, its[17].cells, "iteration {i}: the cache changed");
        }
        start += it.spp;
    }
    let (m, se) = image_mean(&r.output, 0);
    let exact = 0.5 / (1.0 - rho);
    assert!((m - exact).abs() < 4.0 * se, "{m} vs {exact} (se {se})");
}

/// A room lit only through a gap in a partition, the light behind it (Veach's door in
/// small): at 1 spp 93% of its pixels are exactly 0, though none of its true values is.
const GAP_ROOM: &str = r#"<scene version="3.0.0">
    <default name="spp" value="16"/>
    <default name="res" value="48"/>
    <integrator type="path"/>
    <sensor type="perspective">
        <float name="fov" value="70"/>
        <transform name="to_world"><lookat origin="0, 1, 0.95" target="0, 0.8, -1" up="0, 1, 0"/></transform>
        <sampler type="independent"><integer name="sample_count" value="$spp"/></sampler>
        <film type="hdrfilm"><integer name="width" value="$res"/><integer name="height" value="$res"/><rfilter type="box"/></film>
    </sensor>
    <bsdf type="diffuse" id="wall"><rgb name="reflectance" value="0.7, 0.7, 0.7"/></bsdf>
    <shape type="rectangle"><transform name="to_world"><rotate x="1" angle="-90"/></transform><ref id="wall"/></shape>
    <shape type="rectangle"><transform name="to_world"><rotate x="1" angle="90"/><translate y="2"/></transform><ref id="wall"/></shape>
    <shape type="rectangle"><transform name="to_world"><rotate y="1" angle="90"/><translate x="-1" y="1"/></transform><ref id="wall"/></shape>
    <shape type="rectangle"><transform name="to_world"><rotate y="1" angle="-90"/><translate x="1" y="1"/></transform><ref id="wall"/></shape>
    <shape type="rectangle"><transform name="to_world"><rotate y="1" angle="180"/><translate y="1" z="1"/></transform><ref id="wall"/></shape>
    <shape type="rectangle"><transform name="to_world"><translate y="1" z="-1"/></transform><ref id="wall"/></shape>
    <shape type="rectangle"><transform name="to_world"><scale x="0.65" y="1"/><translate x="-0.35" y="1" z="-0.5"/></transform>
        <bsdf type="twosided"><ref id="wall"/></bsdf></shape>
    <shape type="rectangle"><transform name="to_world"><scale x="0.33" y="1"/><translate x="0.67" y="1" z="-0.5"/></transform>
        <bsdf type="twosided"><ref id="wall"/></bsdf></shape>
    <shape type="rectangle"><transform name="to_world"><scale x="0.3" y="0.3"/><translate x="-0.4" y="1" z="-0.98"/></transform>
        <emitter type="area"><rgb name="radiance" value="1200, 1200, 1200"/></emitter></shape>
</scene>"#;

#[test]
fn a_scene_of_mostly_black_early_samples_keeps_its_image_factor() {
    // The spp schedule starts with 1-spp iterations. The pretraining ones render one rule,
    // so their true relative variance per sample is one value, and the learned ones start
    // from it; they differ only by the pixel estimate they are measured against. A 5×5 box
    // of a 1-spp image of this room is 0 at many pixels whose true value is not, and every
    // later sample there had a relative error of L/ε: here V grew 12 000× and F = √(C/V)
    // fell to 1.3% of its first value, where EARS's settling froze it (on Veach's door such
    // a render had 800× the relMSE of rr:albedo at 256 spp: 182 against 0.23). With the
    // estimate's box widened to 256 samples below 11 spp and non-local means from 16 spp,
    // every F is at least 0.56× the first and every V at most 3.2× (both modes; the first
    // three iterations, which set the rest, are the same pretraining). The bounds, 0.1× and
    // 30×, are 5.6× and 9× from that, and 8× and 400× from the broken behaviour.
    // Deterministic (fixed seed, spp budget).
    let d = desc_from_xml(GAP_ROOM, &[("spp", "64".to_string())]);
    let s = settings_of(&d);
    let scene = Scene::new(d);
    for mode in ["ears", "adrrs"] {
        let r = learned(&scene, &s, mode, 64, None);
        let first = &r.iterations[0];
        for (i, it) in r.iterations.iter().enumerate() {
            assert!(
                it.image_factor >= first.image_factor / 10.0,
                "{mode}: iteration {i}'s F {} against the first's {}",
                it.image_factor,
                first.image_factor
            );
            assert!(
                it.rel_variance <= 30.0 * first.rel_variance,
                "{mode}: iteration {i}'s V {} against the first's {}",
                it.rel_variance,
                first.rel_variance
            );
        }
        assert_eq!(r.output.stats.nonfinite, 0);
    }
}

#[test]
fn the_learned_rules_agree_with_classic_roulette_on_the_pool() {
    // scenes/pool.xml: shadow rays do not pass the water, so all the light on the tiles comes
    // through its dielectric surface by BSDF sampling (caustics; the learned modes split
    // there). At 24×24 and 256 spp (147k camera samples per render) the image mean of EARS
    // and of ADRRS (cache thresholds low enough that the cache splits and is used at this
    // size; iterations combined by spp, which is exactly unbiased) must agree with
    // rr:albedo's within 4 standard errors of the difference, per channel (independent
    // renders: the SE is the root of the sum of the two squares; each SE is 1.2-1.9% of the
    // mean here, so 4 SE of the difference is 6.8-10.7% of it, and a bias above that fails).
    // Then the same with the default combination by estimated variance (which the first
    // iteration's reweighting changes; its bias is not exactly zero but far below these
    // standard errors: docs/path-termination.md measures it in a furnace). Deterministic (fixed seeds).
    let dir = Path::new(env!("CARGO_MANIFEST_DIR")).join("scenes");
    let text = std::fs::read_to_string(dir.join("pool.xml")).unwrap();
    let d = desc_from_xml_in(&text, &dir, &[("spp", "256".to_string()), ("res", "24".to_string())]);
    let mut s = settings_of(&d);
    s.termination = "rr:albedo".parse().unwrap();
    let (_, classic) = run_with(d.clone(), s.clone(), None);
    let scene = Scene::new(d);
    for mode in [
        "ears,split-at=40,valid-at=80,combine=spp",
        "adrrs,split-at=40,valid-at=80,combine=spp",
        "ears,split-at=40,valid-at=80",
        "adrrs,split-at=40,valid-at=80",
    ] {
        let r = learned(&scene, &s, mode, 256, None);
        assert_eq!(r.output.stats.nonfinite, 0, "{mode}");
        assert!(r.iterations.iter().any(|i| i.learned), "{mode}: never used the learned factors");
        for c in 0..3 {
            let (m0, se0) = image_mean(&classic, c);
            let (m, se) = image_mean(&r.output, c);
            let z = (m - m0) / (se * se + se0 * se0).sqrt();
            assert!(m0 > 0.0 && z.abs() < 4.0, "{mode} channel {c}: {m} (se {se}) vs rr:albedo {m0} (se {se0}): z {z}");
        }
    }
}

#[test]
fn the_first_iteration_is_weighted_by_the_second_iterations_variance() {
    // The first iteration's V is measured against an estimate made of its own samples (low
    // where they are noisy: on a hard caustic it was 39 against 1 100 for the next two
    // iterations of the same rule, and its 22 spp got 26-33% of the image's weight), so
    // its samples take the second iteration's V, as in the paper: weight per spp equal to
    // the second iteration's, to rounding. Deterministic.
    let (desc, s) = furnace(0.8, AREA, "", 64);
    let scene = Scene::new(desc);
    let r = learned(&scene, &s, "ears", 64, None);
    let (a, b) = (&r.iterations[0], &r.iterations[1]);
    let (wa, wb) = (a.weight / a.spp as f64, b.weight / b.spp as f64);
    assert!((wa - wb).abs() <= 1e-12 * wb, "first {wa} per spp, second {wb}");
    assert!(a.rel_variance != b.rel_variance, "the two Vs happen to be equal: the test shows nothing");
    // With combine=spp every sample weighs the same.
    let r = learned(&scene, &s, "ears,combine=spp", 64, None);
    assert!(r.iterations.iter().all(|i| i.weight == i.spp as f64), "{:?}", r.iterations[0]);
}
