//! Images are a pure function of the scene and seed: bit-identical for 1 and 2 threads, and
//! the built-in Cornell box renders exactly as the shared scene file.

mod common;
use common::*;
use roulette::scene::build;
use std::collections::HashMap;

fn params() -> HashMap<String, String> {
    [("spp", "8"), ("res", "48")].iter().map(|(k, v)| (k.to_string(), v.to_string())).collect()
}

fn bits(out: &roulette::render::RenderOutput) -> Vec<u32> {
    out.film.mean_image().iter().flat_map(|c| [c.x.to_bits(), c.y.to_bits(), c.z.to_bits()]).collect()
}

#[test]
fn bit_identical_across_thread_counts() {
    let (_, a) = run(build::load("builtin:cornell-box", &params()).unwrap(), Some(1));
    let (_, b) = run(build::load("builtin:cornell-box", &params()).unwrap(), Some(2));
    let (_, c) = run(build::load("builtin:cornell-box", &params()).unwrap(), Some(3));
    assert_eq!(bits(&a), bits(&b));
    assert_eq!(bits(&a), bits(&c));
    assert_eq!(a.stats.rays, b.stats.rays);
    // A different seed changes the image (the test above is not vacuous).
    let mut d = build::load("builtin:cornell-box", &params()).unwrap();
    d.seed = 1;
    let (_, e) = run(d, Some(2));
    assert_ne!(bits(&a), bits(&e));
}

#[test]
fn sobol_bit_identical_across_thread_counts_and_unlike_independent() {
    let go = |kind, threads, seed| {
        let mut d = build::load("builtin:cornell-box", &params()).unwrap();
        d.seed = seed;
        let mut settings = settings_of(&d);
        settings.sampler = kind;
        run_with(d, settings, Some(threads)).1
    };
    use roulette::sampler::SamplerKind::{Independent, Sobol};
    let a = go(Sobol, 1, 0);
    assert_eq!(bits(&a), bits(&go(Sobol, 2, 0)));
    assert_eq!(bits(&a), bits(&go(Sobol, 3, 0)));
    assert_ne!(bits(&a), bits(&go(Sobol, 2, 1)), "the seed scrambles the sequence");
    assert_ne!(bits(&a), bits(&go(Independent, 2, 0)));
}

#[test]
fn builtin_equals_shared_scene_file() {
    let shared = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../shared/scenes/cornell-box.xml");
    let local = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("scenes/cornell-box.xml");
    // The embedded copy is the shared file (when the shared folder is present, as in CI).
    if shared.exists() {
        assert_eq!(std::fs::read_to_string(&shared).unwrap(), std::fs::read_to_string(&local).unwrap());
    }
    let (_, a) = run(build::load("builtin:cornell-box", &params()).unwrap(), None);
    let (_, b) = run(build::load(local.to_str().unwrap(), &params()).unwrap(), None);
    assert_eq!(bits(&a), bits(&b));
}
