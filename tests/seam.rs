//! The termination seam: one policy decides every split and roulette, path-end accounting
//! holds under splitting, and a learning policy gets deterministic per-decision records.

mod common;
use common::*;
use roulette::integrator::termination::{Classic, Learner, Policy, Scatter, Vertex, VertexRecord};
use roulette::integrator::{DielectricMode, PathIntegrator, PathSettings, Sampling, PATH_STATS};
use roulette::render::{passes, render_image};
use roulette::scene::{build, Scene};
use std::collections::HashMap;
use std::sync::atomic::{AtomicBool, AtomicU32, Ordering};
use std::sync::{Arc, Mutex};

fn builtin(name: &str, res: u32) -> (Scene, PathSettings) {
    let params: HashMap<String, String> = [("res".to_string(), res.to_string())].into();
    let desc = build::load(&format!("builtin:{name}"), &params).unwrap();
    let s = settings_of(&desc);
    (Scene::new(desc), s)
}

fn render(
    scene: &Scene,
    integrator: &PathIntegrator,
    spp: u32,
    threads: Option<usize>,
) -> roulette::render::RenderOutput {
    render_image(scene, integrator, spp, 3, threads, &AtomicBool::new(false), &|_| {})
}

#[test]
fn every_path_ends_once_under_splitting() {
    if !PATH_STATS {
        return;
    }
    for (name, spec, dielectric) in [
        ("glass", "split:3.5+rr:albedo,start=1", DielectricMode::Split(3)),
        ("glass", "rr:mitsuba", DielectricMode::Split(64)),
        ("cornell-box", "split:2+rr:mitsuba", DielectricMode::Select),
        ("white-room", "rr:throughput", DielectricMode::Select),
    ] {
        let (scene, mut s) = builtin(name, 16);
        s.termination = spec.parse().unwrap();
        s.dielectric = dielectric;
        let st = render(&scene, &PathIntegrator::new(s), 8, None).stats;
        // Every camera sample starts one path and every split adds one; each ends exactly once.
        assert_eq!(st.paths(), st.samples + st.splits, "{name} {spec} {dielectric}");
        assert_eq!(st.length_hist.iter().sum::<u64>(), st.paths(), "{name} {spec}");
        let shares: f64 = st.ended.iter().map(|&e| e as f64 / st.paths() as f64).sum();
        assert!((shares - 1.0).abs() < 1e-12);
        if spec.starts_with("split") || matches!(dielectric, DielectricMode::Split(_)) && name == "glass" {
            assert!(st.splits > 0, "{name} {spec}: no splits");
        }
    }
}

/// The classic rule, run as a custom policy that records what it is given.
struct Recording {
    rule: Classic,
    records: Mutex<Vec<Vec<VertexRecord>>>,
    passes: AtomicU32,
}

impl Policy for Recording {
    fn factor(&self, v: &Vertex) -> f32 {
        self.rule.factor(v)
    }
    fn lobe_counts(&self, at: &Scatter, _depth: u32, lobe_splits: u32) -> Option<[f32; 2]> {
        self.rule.lobe_counts(at, lobe_splits)
    }
    fn learner(&self) -> Option<&dyn Learner> {
        Some(self)
    }
    fn name(&self) -> String {
        format!("recording {}", self.rule.spec)
    }
}

impl Learner for Recording {
    fn end_pass(&self, records: &[VertexRecord]) {
        self.passes.fetch_add(1, Ordering::Relaxed);
        self.records.lock().unwrap().push(records.to_vec());
    }
}

fn recording(s: &PathSettings) -> Arc<Recording> {
    Arc::new(Recording {
        rule: Classic::new(s.termination.clone(), s.rr_depth, s.dielectric),
        records: Mutex::new(Vec::new()),
        passes: AtomicU32::new(0),
    })
}

fn bits(o: &roulette::render::RenderOutput) -> Vec<u32> {
    o.film.mean_image().iter().flat_map(|c| [c.x.to_bits(), c.y.to_bits(), c.z.to_bits()]).collect()
}

#[test]
fn a_custom_policy_renders_the_same_image_and_learns_deterministically() {
    let (scene, mut s) = builtin("glass", 24);
    s.termination = "split:2+rr:albedo,start=1".parse().unwrap();
    s.dielectric = DielectricMode::Split(2);
    let spp = 6;
    let classic = render(&scene, &PathIntegrator::new(s.clone()), spp, Some(2));
    let mut runs = Vec::new();
    for threads in [1, 3] {
        let policy = recording(&s);
        let integ = PathIntegrator::with_policy(s.clone(), policy.clone());
        let out = render(&scene, &integ, spp, Some(threads));
        assert_eq!(bits(&out), bits(&classic), "the policy seam changed the image ({threads} threads)");
        assert_eq!(policy.passes.load(Ordering::Relaxed) as usize, passes(0..spp).len());
        let recs = policy.records.lock().unwrap().clone();
        // A continuation traces its ray (copies share the first's) and returns what it found;
        // a decision that ended the path is one empty record.
        for r in recs.iter().flatten() {
            match r.n {
                0 => assert!(r.branch == 0 && r.rays == 0 && r.radiance == roulette::math::Color::ZERO),
                n => assert!(r.branch < n && r.q > 0.0 && (r.rays >= 1 || r.branch > 0), "{r:?}"),
            }
        }
        assert!(recs.iter().flatten().any(|r| r.n == 0), "no roulette ends recorded");
        assert!(recs.iter().flatten().any(|r| r.branch > 0), "no split copies recorded");
        assert!(recs.iter().flatten().any(|r| r.depth > 2));
        runs.push(recs);
    }
    assert_eq!(runs[0], runs[1], "records differ between 1 and 3 threads");
}

#[test]
fn camera_records_hold_what_each_sample_brought_back() {
    // A box filter (weight 1) and no primary split: the record of each camera ray holds the
    // sample's value, so their sum is the film's sum (up to f32 rounding of the records).
    let text = r#"<scene version="3.0.0">
      <integrator type="path"/>
      <sensor type="perspective"><float name="fov" value="70"/>
        <transform name="to_world"><lookat origin="0.1, 0.2, 0.05" target="1, 0.3, 0.2" up="0, 0, 1"/></transform>
        <sampler type="independent"><integer name="sample_count" value="4"/></sampler>
        <film type="hdrfilm"><integer name="width" value="8"/><integer name="height" value="8"/><rfilter type="box"/></film>
      </sensor>
      <shape type="sphere"><float name="radius" value="1.3"/><boolean name="flip_normals" value="true"/>
        <bsdf type="diffuse"><rgb name="reflectance" value="0.7"/></bsdf>
        <emitter type="area"><rgb name="radiance" value="0.5"/></emitter></shape>
    </scene>"#;
    let desc = desc_from_xml(text, &[]);
    let mut s = settings_of(&desc);
    // BSDF sampling only: emission found by a ray is not shared with light sampling at the
    // vertex it left, so a record's radiance estimates the whole radiance along its ray.
    s.sampling = Sampling::Bsdf;
    let scene = Scene::new(desc);
    let policy = recording(&s);
    let integ = PathIntegrator::with_policy(s, policy.clone());
    let out = render(&scene, &integ, 4, None);
    let recs: Vec<VertexRecord> = policy.records.lock().unwrap().iter().flatten().copied().collect();
    let camera: f64 = recs.iter().filter(|r| r.depth == 0).map(|r| r.radiance.x as f64).sum();
    let n = (out.film.width * out.film.height) as usize;
    let film: f64 = (0..n).map(|i| out.film.mean(i).x as f64 * out.film.count(i) as f64).sum();
    assert_eq!(recs.iter().filter(|r| r.depth == 0).count() as u64, out.stats.samples);
    assert!((camera - film).abs() <= 1e-5 * film, "camera records {camera} vs film {film}");
    // In this furnace the radiance along every ray is Le/(1 − ρ): the records of the rays
    // that reach vertex 3 (one per path, independent) estimate it. Tolerance 4 standard errors.
    let deep: Vec<f64> = recs.iter().filter(|r| r.depth == 3 && r.n > 0).map(|r| r.radiance.x as f64).collect();
    let k = deep.len() as f64;
    let mean = deep.iter().sum::<f64>() / k;
    let se = (deep.iter().map(|x| (x - mean).powi(2)).sum::<f64>() / (k - 1.0) / k).sqrt();
    let exact = 0.5 / (1.0 - 0.7);
    assert!(k > 100.0 && (mean - exact).abs() < 4.0 * se, "depth-3 records: {mean} ± {se} vs {exact} ({k})");
}

#[test]
fn hits_carry_mitsubas_uv() {
    // A unit rectangle scaled by 2 in x (uv = ((x/2 + 1)/2, (y + 1)/2)), and a sphere.
    let text = r#"<scene version="3.0.0">
      <sensor type="perspective"><film type="hdrfilm"><integer name="width" value="4"/><integer name="height" value="4"/></film></sensor>
      <shape type="rectangle"><transform name="to_world"><scale x="2"/></transform></shape>
      <shape type="sphere"><point name="center" x="0" y="0" z="5"/></shape>
      <shape type="sphere"><transform name="to_world"><rotate z="1" angle="90"/><translate y="10"/></transform></shape>
      <shape type="disk"><transform name="to_world"><translate z="-10"/></transform></shape>
    </scene>"#;
    let scene = Scene::new(desc_from_xml(text, &[]));
    let ray = |o: [f32; 3], d: [f32; 3]| roulette::geometry::Ray::new(o.into(), d.into());
    let si = scene.intersect_with_uv(&ray([1.0, -0.5, 2.0], [0.0, 0.0, -1.0]), f32::INFINITY).unwrap();
    assert!((si.uv - roulette::math::Vec2::new(0.75, 0.25)).length() < 1e-5, "{}", si.uv);
    // The sphere seen along −x from outside: the hit is at +x of its centre, φ = 0, θ = π/2.
    let si = scene.intersect_with_uv(&ray([3.0, 0.0, 5.0], [-1.0, 0.0, 0.0]), f32::INFINITY).unwrap();
    assert!((si.uv - roulette::math::Vec2::new(0.0, 0.5)).length() < 1e-5, "{}", si.uv);
    // A sphere rotated 90° about z: its local +x is the world's +y (Mitsuba's parametrisation
    // follows the sphere's own axes): local φ = 0.3 is the world's (−sin 0.3, cos 0.3, 0),
    // and its local +y, φ = π/2, is the world's −x.
    let (s3, c3) = 0.3f32.sin_cos();
    let si = scene.intersect_with_uv(&ray([-3.0 * s3, 10.0 + 3.0 * c3, 0.0], [s3, -c3, 0.0]), f32::INFINITY).unwrap();
    assert!((si.uv - roulette::math::Vec2::new(0.3 / (2.0 * std::f32::consts::PI), 0.5)).length() < 1e-5, "{}", si.uv);
    let si = scene.intersect_with_uv(&ray([-3.0, 10.0, 0.0], [1.0, 0.0, 0.0]), f32::INFINITY).unwrap();
    assert!((si.uv - roulette::math::Vec2::new(0.25, 0.5)).length() < 1e-5, "{}", si.uv);
    // The disk's uv is (r, φ/2π): at r = 0.5 and φ = 3π/4 along every ray (v within half a
    // fan triangle's angle, 1/512, near the centre; closer at the rim).
    for (r, phi) in [(0.5f32, 0.75 * std::f32::consts::PI), (0.9, 1.9 * std::f32::consts::PI), (0.1, 0.3)] {
        let si = scene
            .intersect_with_uv(&ray([r * phi.cos(), r * phi.sin(), -5.0], [0.0, 0.0, -1.0]), f32::INFINITY)
            .unwrap();
        let want = roulette::math::Vec2::new(r, phi / (2.0 * std::f32::consts::PI));
        assert!((si.uv.x - want.x).abs() < 1e-3 && (si.uv.y - want.y).abs() < 1.0 / 512.0, "{} vs {want}", si.uv);
    }
}

#[test]
fn rays_leaving_a_stretched_instance_do_not_hit_it_again() {
    // A sphere and a mesh in a group, instanced far from the origin under strong, unequal
    // scales and a rotation: a ray spawned from a hit (its origin offset by the error bound,
    // which carries what moving it into the instance's space rounds off) leaving to the
    // outside must not meet the same surface again right there. (Without an error bound
    // thousands do; with the member's own bound carried through to_world none did here,
    // and the round-trip term is added on top, as pbrt-v4's inverse ray transform would.)
    let text = r#"<scene version="3.0.0">
      <sensor type="perspective"><film type="hdrfilm"><integer name="width" value="4"/><integer name="height" value="4"/></film></sensor>
      <shape type="shapegroup" id="g">
        <shape type="sphere"/>
        <shape type="rectangle"><transform name="to_world"><translate z="-2"/></transform></shape>
      </shape>
      <shape type="instance"><ref id="g"/><transform name="to_world">
        <scale x="300" y="0.02" z="7"/><rotate x="1" y="1" z="0" angle="37"/><translate x="5000" y="-3000" z="800"/>
      </transform></shape>
    </scene>"#;
    let scene = Scene::new(desc_from_xml(text, &[]));
    let mut s = roulette::sampler::Sampler::new(3, 0, 0);
    let target = roulette::math::Vec3::new(5000.0, -3000.0, 800.0);
    let (mut hits, mut again) = (0, 0);
    for _ in 0..4000 {
        let d = roulette::math::square_to_uniform_sphere(s.next_2d());
        let o = target + d * 2000.0 + roulette::math::square_to_uniform_sphere(s.next_2d()) * 100.0;
        let ray = roulette::geometry::Ray::new(o, (target - o).normalize());
        let Some(si) = scene.intersect(&ray, f32::INFINITY) else { continue };
        hits += 1;
        // Leave to the side the ray came from, in a random direction of that hemisphere.
        let mut w = roulette::math::square_to_uniform_sphere(s.next_2d());
        if w.dot(si.ng) * ray.d.dot(si.ng) > 0.0 {
            w = -w;
        }
        let out = si.spawn_ray(w);
        if let Some(h) = scene.intersect(&out, f32::INFINITY) {
            if h.shape == si.shape && h.t < 1e-3 * (si.p - o).length() {
                again += 1;
            }
        }
    }
    assert!(hits > 1000, "{hits} hits");
    assert_eq!(again, 0, "{again} of {hits} spawned rays hit their own surface again at once");
}
