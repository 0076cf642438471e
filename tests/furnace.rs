//! Furnaces with exact answers (path-termination.md §6): a camera inside a closed diffuse
//! sphere. Every check allows 4 standard errors of the image mean (two-sided p ≈ 6e-5 per
//! check for a normal mean; the SE comes from the per-pixel sample variances of ≥ 16k
//! samples, so the normal approximation holds). Seeds are fixed, so runs are repeatable.

mod common;
use common::*;
use roulette::integrator::termination::learned::LearnedSpec;
use roulette::render::learned::{render_learned, LearnedBudget};
use std::sync::atomic::AtomicBool;

const SPHERE_FURNACE: &str = r#"<scene version="3.0.0">
  <integrator type="path">
    <integer name="max_depth" value="$max_depth"/>
    <integer name="rr_depth" value="$rr_depth"/>
  </integrator>
  <sensor type="perspective">
    <float name="fov" value="70"/>
    <transform name="to_world"><lookat origin="0.1, 0.2, 0.05" target="1, 0.3, 0.2" up="0, 0, 1"/></transform>
    <sampler type="independent"><integer name="sample_count" value="$spp"/><integer name="seed" value="$seed"/></sampler>
    <film type="hdrfilm"><integer name="width" value="$res"/><integer name="height" value="$res"/><rfilter type="box"/></film>
  </sensor>
  <shape type="sphere">
    <float name="radius" value="1.3"/>
    <point name="center" x="0" y="0" z="0"/>
    <boolean name="flip_normals" value="true"/>
    <bsdf type="diffuse"><rgb name="reflectance" value="$rho"/></bsdf>
    <emitter type="area"><rgb name="radiance" value="$le"/></emitter>
  </shape>
</scene>"#;

use roulette::integrator::{PathIntegrator, Sampling};
use roulette::sampler::SamplerKind;
use roulette::scene::Scene;

fn furnace_a(rho: f64, le: f64, sampling: Sampling, max_depth: i64, rr_depth: i64, spp: u32) -> (f64, f64) {
    let out = furnace_a_render(rho, le, sampling, max_depth, rr_depth, spp, 8, SamplerKind::Independent);
    image_mean(&out, 0)
}

#[allow(clippy::too_many_arguments)]
fn furnace_a_render(
    rho: f64,
    le: f64,
    sampling: Sampling,
    max_depth: i64,
    rr_depth: i64,
    spp: u32,
    res: u32,
    sampler: SamplerKind,
) -> roulette::render::RenderOutput {
    let desc = desc_from_xml(
        SPHERE_FURNACE,
        &[
            ("rho", rho.to_string()),
            ("le", le.to_string()),
            ("max_depth", max_depth.to_string()),
            ("rr_depth", rr_depth.to_string()),
            ("spp", spp.to_string()),
            ("seed", "7".into()),
            ("res", res.to_string()),
        ],
    );
    let mut settings = settings_of(&desc);
    settings.sampling = sampling;
    settings.sampler = sampler;
    let (_, out) = run_with(desc, settings, None);
    assert_eq!(out.stats.nonfinite, 0);
    out
}

#[test]
fn furnace_a_with_sobol_matches_le_over_one_minus_rho() {
    // The scrambled Sobol sampler keeps every estimator's expectation: the furnace's exact
    // answer within 4 standard errors, the SE taken from the spread of 256 independent
    // pixel estimates (the per-pixel sample variance does not bound an RQMC error). With
    // 256 replicates the mean is close to normal: P(|z| > 4) ≈ 6e-5 per check.
    for &rho in &[0.3, 0.8, 0.95] {
        for sampling in [Sampling::Mis, Sampling::Light, Sampling::Bsdf] {
            let le = 0.5;
            let exact = le / (1.0 - rho);
            let out = furnace_a_render(rho, le, sampling, -1, 5, 64, 16, SamplerKind::Sobol);
            let (m, se) = replicate_mean(&out, 0);
            assert!(
                (m - exact).abs() < 4.0 * se.max(1e-6 * exact),
                "rho {rho} {sampling:?}: mean {m} vs exact {exact} (se {se})"
            );
        }
    }
}

#[test]
fn furnace_a_unbounded_matches_le_over_one_minus_rho() {
    for &rho in &[0.3, 0.8, 0.95] {
        for sampling in [Sampling::Mis, Sampling::Light, Sampling::Bsdf] {
            let le = 0.5;
            let exact = le / (1.0 - rho);
            let (m, se) = furnace_a(rho, le, sampling, -1, 5, 256);
            // Cosine sampling with BSDF-only sampling gives each bounce weight exactly ρ; the
            // only noise is roulette's, so the SE can be tiny but is never zero here.
            assert!(
                (m - exact).abs() < 4.0 * se.max(1e-6 * exact),
                "rho {rho} {sampling:?}: mean {m} vs exact {exact} (se {se})"
            );
        }
    }
}

#[test]
fn furnace_a_cutoff_is_biased_by_the_formula() {
    // max_depth = N + 1 allows N scattering events: Le (1 − ρ^(N+1)) / (1 − ρ).
    let (rho, le) = (0.8f64, 1.0);
    for n in [0u32, 1, 3, 6] {
        let exact_cut = le * (1.0 - rho.powi(n as i32 + 1)) / (1.0 - rho);
        for sampling in [Sampling::Mis, Sampling::Bsdf] {
            // rr_depth beyond the cutoff: no roulette at all.
            let (m, se) = furnace_a(rho, le, sampling, n as i64 + 1, 1000, 64);
            assert!(
                (m - exact_cut).abs() < 4.0 * se + 1e-5 * exact_cut,
                "N {n} {sampling:?}: {m} vs {exact_cut} (se {se})"
            );
            let truth = le / (1.0 - rho);
            // And the cutoff is far from the true value (many standard errors away).
            assert!((truth - m) > 20.0 * se, "cutoff N={n} should be visibly biased");
        }
    }
}

#[test]
fn hide_emitters_removes_only_directly_seen_emission() {
    // Furnace A without the first vertex's own emission: Le/(1 − ρ) − Le = ρ Le/(1 − ρ).
    let (rho, le) = (0.8f64, 1.0f64);
    let desc = desc_from_xml(
        SPHERE_FURNACE,
        &[
            ("rho", rho.to_string()),
            ("le", le.to_string()),
            ("max_depth", "-1".into()),
            ("rr_depth", "5".into()),
            ("spp", "256".into()),
            ("seed", "2".into()),
            ("res", "8".into()),
        ],
    );
    let mut settings = settings_of(&desc);
    settings.hide_emitters = true;
    let (_, out) = run_with(desc, settings, None);
    let (m, se) = image_mean(&out, 0);
    let exact = rho * le / (1.0 - rho);
    assert!((m - exact).abs() < 4.0 * se, "{m} vs {exact} (se {se})");
}

#[test]
fn furnace_c_point_light_at_the_centre() {
    // No emission on the wall; a point light of intensity I at the centre:
    // L = ρ I / (π R² (1 − ρ)).
    let text = SPHERE_FURNACE.replace(r#"<emitter type="area"><rgb name="radiance" value="$le"/></emitter>"#, "").replace(
        "</scene>",
        r#"<emitter type="point"><rgb name="intensity" value="$le"/><point name="position" x="0" y="0" z="0"/></emitter></scene>"#,
    );
    let (r, i) = (1.3f64, 2.0f64);
    for &rho in &[0.3, 0.8, 0.95] {
        let exact = rho * i / (std::f64::consts::PI * r * r * (1.0 - rho));
        for sampling in [Sampling::Mis, Sampling::Light] {
            let desc = desc_from_xml(
                &text,
                &[
                    ("rho", rho.to_string()),
                    ("le", i.to_string()),
                    ("max_depth", "-1".into()),
                    ("rr_depth", "5".into()),
                    ("spp", "256".into()),
                    ("seed", "3".into()),
                    ("res", "8".into()),
                ],
            );
            let mut settings = settings_of(&desc);
            settings.sampling = sampling;
            let (_, out) = run_with(desc, settings, None);
            let (m, se) = image_mean(&out, 0);
            assert!((m - exact).abs() < 4.0 * se, "rho {rho} {sampling:?}: {m} vs {exact} (se {se})");
        }
    }
}

/// Writes a binary little-endian PLY of the latitude bands [i0, i1) of a UV sphere
/// (outward winding), and returns its area.
fn write_band_ply(path: &std::path::Path, r: f64, n_theta: usize, n_phi: usize, i0: usize, i1: usize) -> f64 {
    use std::io::Write;
    let vert = |i: usize, j: usize| {
        let th = std::f64::consts::PI * i as f64 / n_theta as f64;
        let ph = 2.0 * std::f64::consts::PI * j as f64 / n_phi as f64;
        [r * th.sin() * ph.cos(), r * th.sin() * ph.sin(), r * th.cos()]
    };
    let mut verts = Vec::new();
    for i in i0..=i1 {
        for j in 0..n_phi {
            verts.push(vert(i, j));
        }
    }
    let id = |i: usize, j: usize| ((i - i0) * n_phi + (j % n_phi)) as u32;
    let mut faces = Vec::new();
    for i in i0..i1 {
        for j in 0..n_phi {
            let (a, b, c, d) = (id(i, j), id(i + 1, j), id(i + 1, j + 1), id(i, j + 1));
            // Skip the zero-area triangles at the poles.
            if i != 0 {
                faces.push([a, b, d]);
            }
            if i + 1 != n_theta {
                faces.push([b, c, d]);
            }
        }
    }
    let mut area = 0.0;
    for f in &faces {
        let p: Vec<[f64; 3]> = f.iter().map(|&k| verts[k as usize]).collect();
        let u = [p[1][0] - p[0][0], p[1][1] - p[0][1], p[1][2] - p[0][2]];
        let v = [p[2][0] - p[0][0], p[2][1] - p[0][1], p[2][2] - p[0][2]];
        let c = [u[1] * v[2] - u[2] * v[1], u[2] * v[0] - u[0] * v[2], u[0] * v[1] - u[1] * v[0]];
        area += 0.5 * (c[0] * c[0] + c[1] * c[1] + c[2] * c[2]).sqrt();
    }
    let mut f = std::io::BufWriter::new(std::fs::File::create(path).unwrap());
    write!(
        f,
        "ply\nformat binary_little_endian 1.0\nelement vertex {}\nproperty float x\nproperty float y\nproperty float z\nelement face {}\nproperty list uchar int vertex_indices\nend_header\n",
        verts.len(),
        faces.len()
    )
    .unwrap();
    for v in &verts {
        for c in v {
            f.write_all(&(*c as f32).to_le_bytes()).unwrap();
        }
    }
    for t in &faces {
        f.write_all(&[3u8]).unwrap();
        for &k in t {
            f.write_all(&(k as i32).to_le_bytes()).unwrap();
        }
    }
    area
}

#[test]
fn furnace_b_partial_emission() {
    // A sphere tessellated finely (256 × 512: the surface departs from the sphere by
    // < 1e-4 R, far below the 4-SE tolerance of ~1e-2) whose top cap emits.
    // L = Le(x) + ρ L̄e / (1 − ρ) with L̄e = Le · A_cap / A.
    let dir = std::env::temp_dir().join(format!("roulette-furnace-b-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let (nt, np) = (256, 512);
    let a_cap = write_band_ply(&dir.join("cap.ply"), 1.0, nt, np, 0, 64);
    let a_rest = write_band_ply(&dir.join("rest.ply"), 1.0, nt, np, 64, nt);
    let le = 3.0;
    let le_bar = le * a_cap / (a_cap + a_rest);
    let scene = |target: &str, up: &str| {
        format!(
            r#"<scene version="3.0.0">
  <integrator type="path"/>
  <sensor type="perspective">
    <float name="fov" value="20"/>
    <transform name="to_world"><lookat origin="0, 0, 0" target="{target}" up="{up}"/></transform>
    <sampler type="independent"><integer name="sample_count" value="512"/></sampler>
    <film type="hdrfilm"><integer name="width" value="8"/><integer name="height" value="8"/><rfilter type="box"/></film>
  </sensor>
  <bsdf type="diffuse" id="wall"><rgb name="reflectance" value="$rho"/></bsdf>
  <shape type="ply"><string name="filename" value="cap.ply"/><boolean name="flip_normals" value="true"/>
    <boolean name="face_normals" value="true"/><ref id="wall"/>
    <emitter type="area"><rgb name="radiance" value="{le}"/></emitter></shape>
  <shape type="ply"><string name="filename" value="rest.ply"/><boolean name="flip_normals" value="true"/>
    <boolean name="face_normals" value="true"/><ref id="wall"/></shape>
</scene>"#
        )
    };
    // Every termination strategy, with each sampling mode under the default rule.
    let cases: Vec<(Sampling, &str)> = [Sampling::Mis, Sampling::Light, Sampling::Bsdf]
        .into_iter()
        .map(|s| (s, "rr:mitsuba"))
        .chain(
            ["rr:constant:0.95", "rr:albedo", "rr:throughput", "rr:cycles", "split:2+rr:albedo,start=1"]
                .into_iter()
                .map(|t| (Sampling::Mis, t)),
        )
        .collect();
    for &rho in &[0.5, 0.9] {
        // Looking down (away from the cap) and up (into it): each scene (and its 262k-triangle
        // BVH) is built once and rendered by one integrator per case.
        for (target, up, direct) in [("0, 0, -1", "1, 0, 0", 0.0), ("0, 0, 1", "1, 0, 0", le)] {
            let desc = desc_from_xml_in(&scene(target, up), &dir, &[("rho", rho.to_string())]);
            let (spp, seed, base) = (desc.spp, desc.seed, settings_of(&desc));
            let built = Scene::new(desc);
            for &(sampling, spec) in &cases {
                let mut settings = base.clone();
                settings.sampling = sampling;
                settings.termination = spec.parse().unwrap();
                let out = render_scene(&built, &PathIntegrator::new(settings), spp, seed, None);
                let (m, se) = image_mean(&out, 0);
                let exact = direct + rho * le_bar / (1.0 - rho);
                assert!(
                    (m - exact).abs() < 4.0 * se,
                    "rho {rho} {sampling:?} toward {target}: {m} vs {exact} (se {se})"
                );
            }
            // The learned modes (iterations combined by spp, so that the factors are what is
            // tested; small cache thresholds so that cells split), 64 spp.
            let exact = direct + rho * le_bar / (1.0 - rho);
            for mode in ["ears,breadth=8", "ears:rr", "adrrs,breadth=8", "adrrs:rr", "ears,at=hit,var=copies,breadth=8"]
            {
                let spec: LearnedSpec = format!("{mode},split-at=100,valid-at=200,combine=spp").parse().unwrap();
                let r = render_learned(
                    &built,
                    &base,
                    &spec,
                    LearnedBudget::Spp(64),
                    seed,
                    None,
                    &AtomicBool::new(false),
                    &|_| {},
                );
                let (m, se) = image_mean(&r.output, 0);
                assert!((m - exact).abs() < 4.0 * se, "rho {rho} {mode} toward {target}: {m} vs {exact} (se {se})");
            }
        }
    }
    let _ = std::fs::remove_dir_all(&dir);
}
