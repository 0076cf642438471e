//! Helpers shared by the integration tests: build a scene from XML text, render it, and
//! reduce the film to an image mean with its standard error.
#![allow(dead_code)]

use roulette::render::{render, RenderOptions, RenderOutput};
use roulette::scene::{build, xml, Scene, SceneDesc};
use std::collections::HashMap;
use std::path::Path;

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

pub fn run(desc: SceneDesc, threads: Option<usize>) -> (Scene, RenderOutput) {
    let scene = Scene::new(desc);
    let opts = RenderOptions { spp: scene.spp, seed: scene.seed, threads, progress: false };
    let out = render(&scene, &opts);
    (scene, out)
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
