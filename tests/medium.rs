//! Absorbing media (Mitsuba's `homogeneous` with albedo 0, inside or outside a shape),
//! rendered by volumetric integrators as Beer–Lambert attenuation along each segment.

mod common;
use common::*;
use roulette::math::Vec3;
use roulette::scene::{build, xml};
use std::collections::HashMap;
use std::path::Path;

/// An index-matched cube (a dielectric with η = 1 bends nothing and reflects nothing) holding
/// an absorbing medium, seen face-on by a narrow camera against a sky of radiance 1.
fn slab(integrator: &str, medium: &str) -> String {
    format!(
        r#"<scene version="3.0.0">
      <integrator type="{integrator}"/>
      <sensor type="perspective"><float name="fov" value="4"/>
        <transform name="to_world"><lookat origin="0, 0, 6" target="0, 0, 0" up="0, 1, 0"/></transform>
        <sampler type="independent"><integer name="sample_count" value="16"/></sampler>
        <film type="hdrfilm"><integer name="width" value="8"/><integer name="height" value="8"/>
          <rfilter type="box"/></film></sensor>
      <emitter type="constant"><rgb name="radiance" value="1"/></emitter>
      <shape type="cube">
        <bsdf type="dielectric"><float name="int_ior" value="1"/><float name="ext_ior" value="1"/></bsdf>
        {medium}
      </shape>
    </scene>"#
    )
}

const ABSORBING: &str = r#"<medium type="homogeneous" name="interior">
          <rgb name="albedo" value="0, 0, 0"/><rgb name="sigma_t" value="0.5, 0.2, 0.4"/>
          <float name="scale" value="2"/></medium>"#;

/// The mean over a square film of half-angle tangent `tan_half` of `f(u, v)`, (u, v) the
/// image-plane point at unit distance (a 400² midpoint rule), per channel.
fn film_mean(tan_half: f64, f: impl Fn(f64, f64) -> [f64; 3]) -> [f64; 3] {
    let n = 400;
    let mut mean = [0f64; 3];
    for j in 0..n {
        for i in 0..n {
            let u = ((i as f64 + 0.5) / n as f64 * 2.0 - 1.0) * tan_half;
            let v = ((j as f64 + 0.5) / n as f64 * 2.0 - 1.0) * tan_half;
            for (m, x) in mean.iter_mut().zip(f(u, v)) {
                *m += x / (n * n) as f64;
            }
        }
    }
    mean
}

fn load(text: &str) -> Result<roulette::scene::SceneDesc, String> {
    xml::parse_str(text, "m.xml", Path::new("."), &HashMap::new())
        .and_then(|d| build::build(&d.root))
        .map_err(|e| e.to_string())
}

#[test]
fn an_absorbing_slab_attenuates_by_beer_lambert() {
    // Every camera ray crosses the cube's 2-unit depth at an angle θ ≤ 2.9° (the film's
    // corner): radiance exp(−σ·scale·2/cos θ). The pixel mean of that over the film (a fine
    // quadrature of the same camera model) is the exact image mean; roulette's only noise is
    // where in its pixel each ray starts, a few 1e-6 here, so 1e-4 relative is ample and a
    // wrong path length (say, the medium applied once more on the way out, or not at all)
    // misses it by orders of magnitude.
    let desc = load(&slab("volpath", ABSORBING)).unwrap();
    assert!(desc.shapes[0].medium.is_some());
    assert!(desc.warnings.iter().all(|w| w.contains("rendered as 'path'")), "{:?}", desc.warnings);
    let (_, out) = run(desc, None);
    let sigma = Vec3::new(0.5, 0.2, 0.4) * 2.0;
    let exact = film_mean((2.0f64).to_radians().tan(), |x, y| {
        let len = 2.0 * (1.0 + x * x + y * y).sqrt();
        [0, 1, 2].map(|c| (-(sigma[c] as f64) * len).exp())
    });
    for (c, e) in exact.iter().enumerate() {
        let (m, _) = image_mean(&out, c);
        assert!((m - e).abs() < 1e-4 * e, "channel {c}: {m} vs {e}");
    }
}

#[test]
fn the_path_integrator_ignores_media_and_scattering_media_are_refused() {
    // As Mitsuba's `path`, which renders no media: the slab is clear, and the file is told.
    let desc = load(&slab("path", ABSORBING)).unwrap();
    assert!(desc.shapes[0].medium.is_none());
    assert!(
        desc.warnings.iter().any(|w| w.contains("media are ignored") && w.contains("m.xml")),
        "{:?}",
        desc.warnings
    );
    let (_, out) = run(desc, None);
    for c in 0..3 {
        assert!((image_mean(&out, c).0 - 1.0).abs() < 1e-5);
    }
    // A medium that scatters, or of another type, or not named for a side, is an error at its line.
    for (medium, needle) in [
        (ABSORBING.replace("0, 0, 0", "0.5, 0.5, 0.5"), "absorbing media only"),
        (ABSORBING.replace("homogeneous", "heterogeneous"), "heterogeneous"),
        (ABSORBING.replace(r#"name="interior""#, ""), "interior"),
        (ABSORBING.replace("0.5, 0.2, 0.4", "-1, 0, 0"), "non-negative"),
    ] {
        let e = load(&slab("volpath", &medium)).unwrap_err();
        assert!(e.contains("m.xml:") && e.contains(needle), "{needle}: {e}");
    }
}

#[test]
fn an_exterior_medium_fills_the_space_around_a_shape() {
    // The camera starts in vacuum inside an index-matched sphere whose exterior holds an
    // absorbing medium: rays enter the medium where they leave the sphere, and the sky,
    // infinitely far beyond, is attenuated to 0; without the medium the sphere passes it whole.
    let text = |medium: &str| {
        format!(
            r#"<scene version="3.0.0"><integrator type="volpath"/>
          <sensor type="perspective"><float name="fov" value="30"/>
            <sampler type="independent"><integer name="sample_count" value="4"/></sampler>
            <film type="hdrfilm"><integer name="width" value="4"/><integer name="height" value="4"/>
              <rfilter type="box"/></film></sensor>
          <emitter type="constant"><rgb name="radiance" value="1"/></emitter>
          <shape type="sphere"><float name="radius" value="3"/>
            <bsdf type="dielectric"><float name="int_ior" value="1"/><float name="ext_ior" value="1"/></bsdf>
            {medium}</shape></scene>"#
        )
    };
    let outside = ABSORBING.replace("interior", "exterior");
    let (_, out) = run(load(&text(&outside)).unwrap(), None);
    assert_eq!(image_mean(&out, 0).0, 0.0, "the sky is infinitely far in an absorbing medium");
    let (_, out) = run(load(&text("")).unwrap(), None);
    assert!((image_mean(&out, 0).0 - 1.0).abs() < 1e-5);
}

#[test]
fn light_inside_a_medium_reaches_a_surface_attenuated_along_the_shadow_ray() {
    // A diffuse plate (ρ = 0.5, the rectangle [-1, 1]² at z = 0, facing +z) and a point light
    // (intensity 1) at (0, 0, 1), both inside an index-matched cube z ∈ [-1, 2] of absorbing
    // medium, seen from (0, 0, 4) by a 2° camera. The only light is next-event estimation at
    // the plate: L(x) = ρ/π · cos θ / d² · exp(−σ d) along the shadow ray (d = |light − x|,
    // cos θ = 1/d), times exp(−σ · 2 / cos θc) along the camera ray's two units inside the
    // cube. Its mean over the film is computed by quadrature; the render's noise (pixel
    // positions only: every estimate is the same deterministic NEE term) is far below 1e-4.
    let text = r#"<scene version="3.0.0"><integrator type="volpath"/>
      <sensor type="perspective"><float name="fov" value="2"/>
        <transform name="to_world"><lookat origin="0, 0, 4" target="0, 0, 0" up="0, 1, 0"/></transform>
        <sampler type="independent"><integer name="sample_count" value="16"/></sampler>
        <film type="hdrfilm"><integer name="width" value="8"/><integer name="height" value="8"/>
          <rfilter type="box"/></film></sensor>
      <emitter type="point"><rgb name="intensity" value="1"/><point name="position" x="0" y="0" z="1"/></emitter>
      <shape type="rectangle"><bsdf type="diffuse"><rgb name="reflectance" value="0.5"/></bsdf></shape>
      <shape type="cube">
        <transform name="to_world"><scale value="1.5"/><translate z="0.5"/></transform>
        <bsdf type="dielectric"><float name="int_ior" value="1"/><float name="ext_ior" value="1"/></bsdf>
        MEDIUM
      </shape>
    </scene>"#;
    let sigma = [1.0f64, 0.4, 0.8];
    // ABSORBING: σt = (0.5, 0.2, 0.4) × scale 2.
    let (_, out) = run(load(&text.replace("MEDIUM", ABSORBING)).unwrap(), None);
    let exact = film_mean((1.0f64).to_radians().tan(), |u, v| {
        let (x, y) = (4.0 * u, 4.0 * v);
        let d = (x * x + y * y + 1.0).sqrt();
        let cam = 2.0 * (1.0 + u * u + v * v).sqrt();
        [0, 1, 2].map(|c| 0.5 / std::f64::consts::PI / (d * d * d) * (-sigma[c] * (d + cam)).exp())
    });
    for (c, e) in exact.iter().enumerate() {
        let (m, _) = image_mean(&out, c);
        assert!((m - e).abs() < 1e-4 * e, "channel {c}: {m} vs {e}");
    }
}

#[test]
fn a_medium_declared_at_the_top_is_referenced_by_id() {
    // Mitsuba's other way of writing it: the medium at the top level, a <ref> in the shape.
    let top = ABSORBING.replace(r#"name="interior""#, r#"id="ink""#);
    let text = slab("volpath", r#"<ref id="ink" name="interior"/>"#).replace("<shape", &format!("{top}<shape"));
    let by_ref = load(&text).unwrap();
    let nested = load(&slab("volpath", ABSORBING)).unwrap();
    assert_eq!(by_ref.shapes[0].medium, nested.shapes[0].medium);
    assert!(by_ref.shapes[0].medium.is_some());
    // Declared and never used: a warning, as for other unreferenced objects.
    let unused = slab("volpath", "").replace("<shape", &format!("{top}<shape"));
    let d = load(&unused).unwrap();
    assert!(d.warnings.iter().any(|w| w.contains("not referenced") && w.contains("ink")), "{:?}", d.warnings);
}

#[test]
fn bitterlis_staircase_loads_with_its_principled_floor_and_absorbing_glass() {
    let path = Path::new(env!("CARGO_MANIFEST_DIR")).join("../shared/scenes/real/bitterli-staircase2/scene.xml");
    if !path.exists() {
        return; // The shared scenes are not part of the crate.
    }
    let desc = build::load(path.to_str().unwrap(), &HashMap::new()).unwrap();
    assert!(desc.shapes.iter().any(|s| s.medium.is_some()), "the glass holds its medium");
    let principled = desc.materials.iter().any(|m| {
        matches!(&m.bsdf.sides, roulette::bsdf::Sides::TwoSided { front: roulette::bsdf::Bxdf::Principled(_), .. })
    });
    assert!(principled, "the floor is principled");
}
