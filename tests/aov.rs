//! Output variables (`--aov`): checked against Mitsuba 3's `aov` integrator on the Cornell box
//! (reference/make_aov_reference.py), and on the command line.

use roulette::api::{self, RenderOptions};
use roulette::image::read_exr_channels;
use roulette::render::aov::Aov;
use std::collections::HashMap;
use std::path::Path;
use std::sync::atomic::AtomicBool;

fn render(spp: u64, seed: u64, aovs: &[Aov], threads: Option<usize>) -> api::Rendered {
    let defines: HashMap<String, String> = [("res".to_string(), "64".to_string())].into();
    let loaded = api::load("builtin:cornell-box", &defines, false).unwrap();
    let opts = RenderOptions { spp: Some(spp), seed: Some(seed), threads, aovs: aovs.to_vec(), ..Default::default() };
    let plan = opts.plan(&loaded.settings, loaded.spp, loaded.seed).unwrap();
    api::render(&loaded.scene, &plan, &AtomicBool::new(false), &|_| {}, None).unwrap()
}

#[test]
fn first_hit_channels_match_mitsuba_on_the_cornell_box() {
    let dir = Path::new(env!("CARGO_MANIFEST_DIR")).join("reference");
    let (w, h, reference) = read_exr_channels(&dir.join("cornell-box-mitsuba-aov.exr")).unwrap();
    assert_eq!((w, h), (64, 64));
    let info: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(dir.join("cornell-box-mitsuba-aov.json")).unwrap()).unwrap();
    let runs = info["runs"].as_f64().unwrap();
    let r = render(64, 7, &[Aov::Albedo, Aov::Normal, Aov::Depth, Aov::Position], None);
    assert_eq!(r.aovs.len(), 10);
    for ch in &r.aovs {
        let (_, want) = reference.iter().find(|(n, _)| *n == ch.name).unwrap_or_else(|| panic!("{} missing", ch.name));
        let n = want.len() as f64;
        let ours = ch.values.iter().map(|&v| v as f64).sum::<f64>() / n;
        let theirs = want.iter().map(|&v| v as f64).sum::<f64>() / n;
        // The image mean of one 64-spp run has standard deviation `sd` (measured over
        // Mitsuba's runs, the same estimator as ours: the filter-weighted first hit); ours is
        // one such run, the reference the mean of `runs`: the difference has SD
        // sd·√(1 + 1/runs). 5 SD, with sd itself estimated from 8 runs (±25%).
        let sd = info["channels"][&ch.name]["run_mean_se"].as_f64().unwrap();
        let tol = 5.0 * sd * (1.0 + 1.0 / runs).sqrt();
        assert!((ours - theirs).abs() < tol, "{}: mean {ours} vs Mitsuba {theirs} (tolerance {tol:.2e})", ch.name);
        // Albedo and normal are constant over each face of the box: a pixel whose filter lies
        // inside one face is exact in both renderers, noise is only at edges, where it
        // straddles two faces. (Depth and position vary across the filter: their pixels are
        // noisy everywhere, so only their means are compared.)
        if !(ch.name.starts_with("albedo") || ch.name.starts_with("N.")) {
            continue;
        }
        let close = ch.values.iter().zip(want).filter(|(a, b)| (**a - **b).abs() <= 2e-2 * b.abs().max(0.05)).count();
        assert!(close as f64 > 0.9 * n, "{}: only {close} of {n} pixels agree with Mitsuba", ch.name);
    }
}

#[test]
fn channels_are_the_image_samples_and_thread_independent() {
    let all = [Aov::Albedo, Aov::Normal, Aov::Depth, Aov::Position, Aov::SampleCount];
    let a = render(4, 1, &all, Some(1));
    let b = render(4, 1, &all, Some(2));
    assert_eq!(a.aovs, b.aovs);
    let names: Vec<&str> = a.aovs.iter().map(|c| c.name.as_str()).collect();
    assert_eq!(
        names,
        ["albedo.R", "albedo.G", "albedo.B", "N.X", "N.Y", "N.Z", "depth.T", "P.X", "P.Y", "P.Z", "sample_count.T"]
    );
    assert!(a.aovs.last().unwrap().values.iter().all(|&c| c == 4.0));
    // Shading normals average to unit length or less (edges mix faces), never more.
    let n = |i: usize| (3..6).map(|c| a.aovs[c].values[i].powi(2)).sum::<f32>().sqrt();
    assert!((0..64 * 64).all(|i| n(i) <= 1.0 + 1e-4));
    // No output variable changes the image.
    let plain = render(4, 1, &[], Some(2));
    assert_eq!(plain.output.film.mean_image(), a.output.film.mean_image());
}

#[test]
fn an_unknown_output_variable_is_refused() {
    let e = Aov::parse_list("albedo,shadows").unwrap_err();
    assert!(e.contains("'shadows'") && e.contains("sample_count"), "{e}");
    assert_eq!(Aov::parse_list("depth, depth,normal").unwrap(), vec![Aov::Depth, Aov::Normal]);
}
