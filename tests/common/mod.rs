//! Helpers shared by the integration tests: build a scene from XML text, render it, and
//! reduce the film to an image mean with its standard error.
#![allow(dead_code)]

use roulette::integrator::{PathIntegrator, PathSettings};
use roulette::render::{render_image, RenderOutput};
use roulette::scene::{build, xml, Scene, SceneDesc};
use std::collections::HashMap;
use std::path::Path;
use std::sync::atomic::AtomicBool;

pub fn desc_from_xml(text: &str, params: &[(&str, String)]) -> SceneDesc {
    let params: HashMap<String, String> = params.iter().map(|(k, v)| (k.to_string(), v.clone())).collect();
    let doc = xml::parse_str(text, "test.xml", Path::new(std::env::temp_dir().as_path()), &params)
        .expect("test scene parses");
    build::build(&doc.root).expect("test scene builds")
}

pub fn desc_from_xml_in(text: &str, dir: &Path, params: &[(&str, String)]) -> SceneDesc {
    let params: HashMap<String, String> = params.iter().map(|(k, v)| (k.to_string(), v.clone())).collect();
    let doc = xml::parse_str(text, "test.xml", dir, &params).expect("test scene parses");
    build::build(&doc.root).expect("test scene builds")
}

/// The integrator settings the scene's file gives.
pub fn settings_of(desc: &SceneDesc) -> PathSettings {
    PathSettings::from_desc(&desc.integrator).expect("test integrator settings")
}

/// Renders with the file's own integrator settings.
pub fn run(desc: SceneDesc, threads: Option<usize>) -> (Scene, RenderOutput) {
    let settings = settings_of(&desc);
    run_with(desc, settings, threads)
}

/// Renders the scene's sample count with its seed under the given settings.
pub fn run_with(desc: SceneDesc, settings: PathSettings, threads: Option<usize>) -> (Scene, RenderOutput) {
    let (spp, seed) = (desc.spp, desc.seed);
    let scene = Scene::new(desc);
    let out = render_scene(&scene, &PathIntegrator::new(settings), spp, seed, threads);
    (scene, out)
}

/// Renders a (scene, settings) pair.
pub fn run_case(case: (SceneDesc, PathSettings), threads: Option<usize>) -> (Scene, RenderOutput) {
    run_with(case.0, case.1, threads)
}

/// Renders a built scene with an integrator (scenes are built once, integrators per case).
pub fn render_scene(
    scene: &Scene,
    integrator: &PathIntegrator,
    spp: u32,
    seed: u64,
    threads: Option<usize>,
) -> RenderOutput {
    render_image(scene, integrator, spp, seed, threads, &AtomicBool::new(false), &|_| {})
}

/// Mean over all pixels (channel `c`) and its standard error, from per-pixel variances.
pub fn image_mean(out: &RenderOutput, c: usize) -> (f64, f64) {
    let n = (out.film.width * out.film.height) as usize;
    let mut m = 0.0;
    let mut v = 0.0;
    for i in 0..n {
        m += out.film.mean(i)[c] as f64;
        v += out.film.variance_of_mean(i)[c] as f64;
    }
    (m / n as f64, v.sqrt() / n as f64)
}
