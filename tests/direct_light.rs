//! Direct light from a rectangle onto a diffuse floor against the exact irradiance: a pinhole
//! (fov 0.01°) sees one floor point p, whose pixel is ρ/π·E(p) with
//! E(p) = ∫_light L cos θp cos θl / r² dA, computed here by a 2000² midpoint rule (relative
//! error < 1e-6 for this smooth integrand). Tolerance: 4 standard errors of the pixel.
//! The light shape has no BSDF, so (as in Mitsuba) it reflects nothing: no light comes back.

mod common;
use common::*;

const SCENE: &str = r#"<scene version="3.0.0">
    <integrator type="path"/>
    <sensor type="perspective">
        <float name="fov" value="0.01"/>
        <transform name="to_world"><lookat origin="0.3, 6, 0" target="0.3, 0, 0" up="0, 0, -1"/></transform>
        <sampler type="independent"><integer name="sample_count" value="$spp"/><integer name="seed" value="4"/></sampler>
        <film type="hdrfilm"><integer name="width" value="1"/><integer name="height" value="1"/><rfilter type="box"/></film>
    </sensor>
    <shape type="rectangle">
        <transform name="to_world"><scale value="0.8"/><rotate x="1" angle="90"/><translate y="3.5" z="1"/></transform>
        <emitter type="area"><rgb name="radiance" value="12"/></emitter>
    </shape>
    <shape type="rectangle">
        <transform name="to_world"><scale value="4"/><rotate x="1" angle="-90"/></transform>
        <bsdf type="diffuse"/>
    </shape>
</scene>"#;

#[test]
fn rectangle_light_on_a_floor_is_exact() {
    let (p, h, half, c, le, rho) = ([0.3f64, 0.0], 3.5f64, 0.8f64, [0.0f64, 1.0], 12.0f64, 0.5f64);
    let n = 2000;
    let mut e = 0.0;
    for i in 0..n {
        for j in 0..n {
            let x = c[0] - half + (i as f64 + 0.5) / n as f64 * 2.0 * half - p[0];
            let z = c[1] - half + (j as f64 + 0.5) / n as f64 * 2.0 * half - p[1];
            let r2 = x * x + h * h + z * z;
            e += le * h * h / (r2 * r2);
        }
    }
    e *= (2.0 * half / n as f64).powi(2);
    let exact = rho / std::f64::consts::PI * e;
    for sampling in [roulette::integrator::Sampling::Mis, roulette::integrator::Sampling::Light] {
        let desc = desc_from_xml(SCENE, &[("spp", "400000".into())]);
        let mut s = settings_of(&desc);
        s.sampling = sampling;
        let (_, out) = run_with(desc, s, None);
        let (m, se) = image_mean(&out, 0);
        assert!((m - exact).abs() < 4.0 * se, "{sampling}: pixel {m} ± {se} vs exact {exact}");
    }
    // A floor masked to opacity 0.4 reflects 0.4 of it (what passes through finds nothing
    // below), by every strategy: light sampling (NEE evaluates 0.4·f), BSDF sampling (the
    // surface is chosen with probability 0.4) and their MIS. (Mitsuba 3.9.1 applies the
    // opacity twice under light sampling: 0.4²·f for a point light; see the README.)
    let masked = SCENE.replace(
        r#"<bsdf type="diffuse"/>"#,
        r#"<bsdf type="mask"><float name="opacity" value="0.4"/><bsdf type="diffuse"/></bsdf>"#,
    );
    use roulette::integrator::Sampling;
    for sampling in [Sampling::Mis, Sampling::Light, Sampling::Bsdf] {
        let desc = desc_from_xml(&masked, &[("spp", "400000".into())]);
        let mut s = settings_of(&desc);
        s.sampling = sampling;
        let (_, out) = run_with(desc, s, None);
        let (m, se) = image_mean(&out, 0);
        assert!((m - 0.4 * exact).abs() < 4.0 * se, "masked, {sampling}: pixel {m} ± {se} vs exact {}", 0.4 * exact);
    }
}

#[test]
fn an_emitter_without_a_bsdf_reflects_nothing() {
    let desc = desc_from_xml(SCENE, &[("spp", "1".into())]);
    let albedo = |i: usize| desc.materials[desc.shapes[i].material as usize].bsdf.albedo(roulette::math::Vec3::Z);
    assert_eq!(albedo(0), roulette::math::Color::ZERO, "the light");
    assert_eq!(albedo(1), roulette::math::Color::splat(0.5), "the floor (Mitsuba's default diffuse)");
}
