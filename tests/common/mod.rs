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

/// Mean over all pixels (channel `c`) and its standard error from the spread of the pixel
/// estimates, for images whose pixels all have the same expectation (furnaces). Pixels are
/// independent replicates under either sampler, so this SE also holds for scrambled Sobol,
/// where per-pixel sample variances say nothing of a pixel estimate's error.
pub fn replicate_mean(out: &RenderOutput, c: usize) -> (f64, f64) {
    let n = (out.film.width * out.film.height) as usize;
    let v: Vec<f64> = (0..n).map(|i| out.film.mean(i)[c] as f64).collect();
    let m = v.iter().sum::<f64>() / n as f64;
    let var = v.iter().map(|x| (x - m).powi(2)).sum::<f64>() / (n - 1) as f64;
    (m, (var / n as f64).sqrt())
}

/// Furnace A/C of path-termination.md §6: a closed diffuse sphere (radius 1.3, reflectance
/// `$rho`) seen from inside by a `$res`² camera at `$spp` samples; EMITTER and EXTRA are
/// replaced by [`AREA`] (uniform emission 0.5) or, in EXTRA, [`POINT`] (a point light at the centre).
pub const FURNACE: &str = r#"<scene version="3.0.0">
  <integrator type="path"/>
  <sensor type="perspective">
    <float name="fov" value="70"/>
    <transform name="to_world"><lookat origin="0.1, 0.2, 0.05" target="1, 0.3, 0.2" up="0, 0, 1"/></transform>
    <sampler type="independent"><integer name="sample_count" value="$spp"/><integer name="seed" value="11"/></sampler>
    <film type="hdrfilm"><integer name="width" value="$res"/><integer name="height" value="$res"/><rfilter type="box"/></film>
  </sensor>
  <shape type="sphere">
    <float name="radius" value="1.3"/>
    <boolean name="flip_normals" value="true"/>
    <bsdf type="diffuse"><rgb name="reflectance" value="$rho"/></bsdf>
    EMITTER
  </shape>
  EXTRA
</scene>"#;

pub const AREA: &str = r#"<emitter type="area"><rgb name="radiance" value="0.5"/></emitter>"#;
pub const POINT: &str =
    r#"<emitter type="point"><rgb name="intensity" value="2"/><point name="position" x="0" y="0" z="0"/></emitter>"#;
