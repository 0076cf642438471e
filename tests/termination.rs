//! Every termination strategy on scenes with exact answers (path-termination.md §6).
//! Tolerance: 4 standard errors of the image mean (two-sided p ≈ 6e-5 per check for a
//! normal mean; each check averages ≥ 16k samples); seeds are fixed.

mod common;
use common::*;
use roulette::integrator::{DielectricMode, PathSettings, Sampling};
use roulette::scene::SceneDesc;

const STRATEGIES: &[&str] = &[
    "rr:constant:0.9",
    "rr:albedo",
    "rr:albedo:lum",
    "rr:throughput",
    "rr:mitsuba",
    "rr:cycles",
    "rr:albedo,start=0,min=0.05,max=0.9",
    "split:2.5+rr:albedo,start=2",
    "split:4+rr:throughput",
];

fn furnace(
    rho: f64,
    emitter: &str,
    extra: &str,
    spec: &str,
    sampling: Sampling,
    spp: u32,
) -> (SceneDesc, PathSettings) {
    let text = FURNACE.replace("EMITTER", emitter).replace("EXTRA", extra);
    let d = desc_from_xml(&text, &[("rho", rho.to_string()), ("spp", spp.to_string()), ("res", "8".to_string())]);
    let mut s = settings_of(&d);
    s.termination = spec.parse().unwrap();
    s.sampling = sampling;
    (d, s)
}

/// A rule that survives with a fixed q while each bounce keeps ρ of the energy has weights
/// growing as (ρ/q)^k, and its second moment Σ q^k (ρ/q)^(2k) diverges when ρ²/q ≥ 1: the
/// estimator is still unbiased but its variance is infinite, so a mean ± SE test can't apply
/// (docs/path-termination.md shows it). Those (rule, ρ) pairs are skipped here.
///
/// Mitsuba's rule is one of them where ρ ≥ 0.95: its q is the roulette-weighted throughput
/// capped at 0.95, and a throughput that keeps ρ ≥ 0.95 of itself per bounce and gains 1/0.95
/// per decision never falls below the cap again once it reaches it (at ρ = 0.99 its first
/// decision, after the fifth bounce, sees 0.99⁵ = 0.951), so q = 0.95 for good.
fn finite_variance(spec: &str, rho: f64) -> bool {
    let fixed_q = match spec {
        "rr:constant:0.9" => Some(0.9),
        "rr:albedo,start=0,min=0.05,max=0.9" => Some(rho.min(0.9)),
        "rr:mitsuba" if rho >= 0.95 => Some(0.95),
        _ => None,
    };
    fixed_q.is_none_or(|q| rho * rho / q < 1.0)
}

#[test]
fn furnace_a_every_strategy_unbiased() {
    for &spec in STRATEGIES {
        for &rho in &[0.3, 0.8, 0.95, 0.99] {
            if !finite_variance(spec, rho) {
                continue;
            }
            for sampling in [Sampling::Mis, Sampling::Bsdf] {
                let (_, out) = run_case(furnace(rho, AREA, "", spec, sampling, 256), None);
                assert_eq!(out.stats.nonfinite, 0, "{spec}");
                let (m, se) = image_mean(&out, 0);
                let exact = 0.5 / (1.0 - rho);
                assert!((m - exact).abs() < 4.0 * se, "{spec} rho {rho} {sampling:?}: {m} vs {exact} (se {se})");
            }
        }
    }
}

#[test]
fn cutoff_matches_its_biased_formula() {
    for &rho in &[0.3, 0.8, 0.95] {
        for n in [1u32, 2, 5, 10] {
            for sampling in [Sampling::Mis, Sampling::Bsdf] {
                let (_, out) = run_case(furnace(rho, AREA, "", &format!("cutoff:{n}"), sampling, 64), None);
                let (m, se) = image_mean(&out, 0);
                let cut = 0.5 * (1.0 - rho.powi(n as i32 + 1)) / (1.0 - rho);
                let truth = 0.5 / (1.0 - rho);
                assert!((m - cut).abs() < 4.0 * se + 1e-6 * cut, "cutoff:{n} rho {rho} {sampling:?}: {m} vs {cut}");
                // Many standard errors below the true value, wherever the bias ρ^(N+1)/(1 − ρ)·Le is
                // not itself negligible (at ρ = 0.3, N = 10 it is 2e-6 of the answer).
                if rho.powi(n as i32 + 1) > 1e-3 {
                    assert!(truth - m > 10.0 * se + 1e-4 * truth, "cutoff:{n} rho {rho} not visibly biased");
                }
                assert_eq!(out.stats.ended[3], out.stats.paths(), "every path ends by the cutoff");
            }
        }
    }
    // The depth= modifier is a cutoff too.
    let (_, out) = run_case(furnace(0.8, AREA, "", "rr:albedo,depth=3", Sampling::Bsdf, 64), None);
    let (m, _) = image_mean(&out, 0);
    assert!(m < 0.5 * (1.0 - 0.8f64.powi(4)) / 0.2 + 0.05 && m > 1.0);
}

#[test]
fn furnace_c_every_strategy() {
    // Furnace B (partial emission, a tessellated PLY sphere) runs every rule in
    // tests/furnace.rs; here the point light (C) exercises light sampling with every rule:
    // L = ρ I / (π R² (1 − ρ)).
    for &spec in STRATEGIES {
        for &rho in &[0.3, 0.8, 0.95] {
            let (_, out) = run_case(furnace(rho, "", POINT, spec, Sampling::Mis, 256), None);
            let (m, se) = image_mean(&out, 0);
            let exact = rho * 2.0 / (std::f64::consts::PI * 1.3 * 1.3 * (1.0 - rho));
            assert!((m - exact).abs() < 4.0 * se, "C {spec} rho {rho}: {m} vs {exact} (se {se})");
        }
    }
}

#[test]
fn path_length_law_for_throughput_roulette() {
    // rr:throughput from depth 0 in furnace A: each roulette survives with probability ρ,
    // so scattering events − 1 is geometric with mean ρ/(1 − ρ) and variance ρ/(1 − ρ)².
    for &rho in &[0.5, 0.8, 0.95] {
        for sampling in [Sampling::Mis, Sampling::Bsdf] {
            let (_, out) = run_case(furnace(rho, AREA, "", "rr:throughput,start=0", sampling, 256), None);
            let n = out.stats.paths() as f64;
            let mean_extra = out.stats.mean_path_length() - 1.0;
            let exact = rho / (1.0 - rho);
            let se = (rho / (1.0 - rho).powi(2) / n).sqrt();
            assert!(
                (mean_extra - exact).abs() < 4.0 * se,
                "rho {rho} {sampling:?}: mean extra bounces {mean_extra} vs {exact} (se {se})"
            );
            assert_eq!(out.stats.ended[2], out.stats.paths(), "closed furnace: every path ends by roulette");
        }
    }
}

#[test]
fn no_nan_or_inf_with_extreme_rules() {
    for spec in [
        "rr:mitsuba",
        "rr:throughput,min=0.001",
        "rr:albedo,start=0,min=0.001",
        "rr:constant:0.01,start=0",
        "rr:cycles,min=0.0001",
    ] {
        let (_, out) = run_case(furnace(0.99, AREA, "", spec, Sampling::Mis, 64), None);
        assert_eq!(out.stats.nonfinite, 0, "{spec}");
        assert!(out.film.mean_image().iter().all(|c| c.is_finite()), "{spec}");
        assert!(out.stats.roulette_weight_max.is_finite(), "{spec}");
    }
}

const GLASS: &str = r#"<scene version="3.0.0">
  <integrator type="path"/>
  <sensor type="perspective">
    <float name="fov" value="30"/>
    <transform name="to_world"><lookat origin="0, 0, 4" target="0, 0, 0" up="0, 1, 0"/></transform>
    <sampler type="independent"><integer name="sample_count" value="$spp"/><integer name="seed" value="5"/></sampler>
    <film type="hdrfilm"><integer name="width" value="12"/><integer name="height" value="12"/><rfilter type="box"/></film>
  </sensor>
  <emitter type="constant"><rgb name="radiance" value="1"/></emitter>
  <shape type="sphere"><float name="radius" value="1"/>BSDF</shape>
</scene>"#;

fn glass(bsdf: &str, spec: &str, mode: DielectricMode, spp: u32) -> roulette::render::RenderOutput {
    let d = desc_from_xml(&GLASS.replace("BSDF", bsdf), &[("spp", spp.to_string())]);
    let mut s = settings_of(&d);
    s.termination = spec.parse().unwrap();
    s.dielectric = mode;
    run_with(d, s, None).1
}

const DIELECTRIC: &str = r#"<bsdf type="dielectric"/>"#;
const MIRROR: &str = r#"<bsdf type="conductor"><string name="material" value="none"/></bsdf>"#;

#[test]
fn lossless_sphere_under_uniform_sky_is_invisible() {
    // Glass (bk7 in air) and a perfect mirror lose no energy: with unbounded depth every
    // pixel sees exactly the environment's radiance 1.
    for bsdf in [DIELECTRIC, MIRROR] {
        for mode in [DielectricMode::Select, DielectricMode::Split(2), DielectricMode::Split(8)] {
            for spec in ["rr:mitsuba", "rr:albedo", "rr:throughput"] {
                let out = glass(bsdf, spec, mode, 64);
                let (m, se) = image_mean(&out, 0);
                assert!((m - 1.0).abs() < 4.0 * se + 1e-5, "{bsdf} {mode:?} {spec}: {m} (se {se})");
            }
        }
    }
}

#[test]
fn glass_select_and_split_agree_and_a_cutoff_loses_energy() {
    let mut prev = 0.0;
    for n in [0u32, 1, 2, 4, 8] {
        let spec = format!("cutoff:{n}");
        let a = glass(DIELECTRIC, &spec, DielectricMode::Select, 256);
        let b = glass(DIELECTRIC, &spec, DielectricMode::Split(64), 64);
        let (ma, sa) = image_mean(&a, 0);
        let (mb, sb) = image_mean(&b, 0);
        assert!((ma - mb).abs() < 4.0 * (sa * sa + sb * sb).sqrt() + 1e-5, "cutoff:{n}: select {ma} vs split {mb}");
        // Energy lost: 1 − mean, decreasing with N, positive for small N.
        assert!(mb >= prev - 4.0 * sb, "cutoff:{n} should not lose more than cutoff:{}", n.saturating_sub(1));
        assert!(mb < 1.0, "cutoff:{n} keeps all the energy?");
        prev = mb;
    }
    // With no scattering allowed, pixels that see the sphere are black: the image mean is the
    // fraction of pixel area whose camera rays miss it, which the split render measures
    // without noise.
    let z = glass(DIELECTRIC, "cutoff:0", DielectricMode::Select, 64);
    let (m0, _) = image_mean(&z, 0);
    assert!(m0 > 0.05 && m0 < 0.6, "cutoff:0 mean {m0}");
}

#[test]
fn splitting_is_bit_identical_across_threads() {
    let mk = || {
        let mut d = furnace(0.8, AREA, "", "split:3.5+rr:albedo,start=1", Sampling::Mis, 16);
        d.1.dielectric = DielectricMode::Split(3);
        d
    };
    let (_, a) = run_case(mk(), Some(1));
    let (_, b) = run_case(mk(), Some(2));
    let bits = |o: &roulette::render::RenderOutput| -> Vec<u32> {
        o.film.mean_image().iter().flat_map(|c| [c.x.to_bits(), c.y.to_bits(), c.z.to_bits()]).collect()
    };
    assert_eq!(bits(&a), bits(&b));
    assert_eq!(a.stats.splits, b.stats.splits);
    assert!(a.stats.splits > 0);
    let g1 = desc_from_xml(&GLASS.replace("BSDF", DIELECTRIC), &[("spp", "8".into())]);
    let mut s = settings_of(&g1);
    s.dielectric = DielectricMode::Split(4);
    let g2 = g1.clone();
    let (_, x) = run_with(g1, s.clone(), Some(1));
    let (_, y) = run_with(g2, s, Some(2));
    assert_eq!(bits(&x), bits(&y));
    assert!(x.stats.splits > 0);
}
