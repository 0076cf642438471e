//! Plugins against Mitsuba 3: each scene of `reference/scenes/` rendered by roulette and by
//! Mitsuba 3.9.1 scalar_rgb (`reference/make_mitsuba_reference.py`: 16 runs × 256 spp, reduced
//! to 4×4-pixel blocks with the variance of each block mean from the spread of the runs).
//!
//! Block z-test as in tests/mitsuba_reference.rs: z = (ours − ref)/√(var_ours + var_ref) per
//! block and channel is ≈ N(0, 1) (with Student-t tails from the 15-dof reference variance)
//! when both compute the same expectation. Limits: under 2% of blocks beyond |z| > 3, mean z²
//! in [0.8, 1.3], max |z| < 7; and the image means agree within 4 standard errors (a test the
//! block z-test cannot replace: it found that a bare emitter shape reflected light in roulette
//! and not in Mitsuba, a 0.5–1% difference no single block resolves).

mod common;
use common::*;
use roulette::image::read_exr;
use roulette::scene::build;
use std::collections::HashMap;
use std::path::Path;

fn compare(name: &str, res: usize, spp: u32) {
    let root = Path::new(env!("CARGO_MANIFEST_DIR")).join("reference");
    let (bw, bh, ref_mean) = read_exr(&root.join(format!("{name}-mitsuba-mean.exr"))).unwrap();
    let (_, _, ref_var) = read_exr(&root.join(format!("{name}-mitsuba-var.exr"))).unwrap();
    let b = res / bw as usize;
    assert_eq!((bw as usize * b, bh as usize * b), (res, res));
    let params: HashMap<String, String> =
        [("spp", spp.to_string()), ("res", res.to_string())].into_iter().map(|(k, v)| (k.to_string(), v)).collect();
    let scene = root.join("scenes").join(format!("{name}.xml"));
    let mut desc = build::load(scene.to_str().unwrap(), &params).unwrap();
    assert!(desc.warnings.is_empty(), "{:?}", desc.warnings);
    desc.seed = 777;
    let (_, out) = run(desc, None);
    assert_eq!(out.stats.nonfinite, 0);
    let (nb, bb) = (bw as usize, (b * b) as f64);
    let (mut beyond3, mut z2sum, mut n, mut zmax) = (0usize, 0.0f64, 0usize, 0.0f64);
    let (mut ours, mut theirs, mut ours_v, mut theirs_v) = ([0f64; 3], [0f64; 3], [0f64; 3], [0f64; 3]);
    let mut worst = (0usize, 0usize, 0usize);
    for by in 0..nb {
        for bx in 0..nb {
            let (mut m, mut v) = ([0f64; 3], [0f64; 3]);
            for y in by * b..(by + 1) * b {
                for x in bx * b..(bx + 1) * b {
                    let i = y * res + x;
                    for c in 0..3 {
                        m[c] += out.film.mean(i)[c] as f64 / bb;
                        v[c] += out.film.variance_of_mean(i)[c] as f64 / (bb * bb);
                    }
                }
            }
            let k = by * nb + bx;
            for c in 0..3 {
                let (r, rv) = (ref_mean[k][c] as f64, ref_var[k][c] as f64);
                let nbf = (nb * nb) as f64;
                ours[c] += m[c] / nbf;
                theirs[c] += r / nbf;
                ours_v[c] += v[c] / (nbf * nbf);
                theirs_v[c] += rv / (nbf * nbf);
                if v[c] + rv == 0.0 {
                    // Noise-free in both (background, or a constant sky): equal up to the f32
                    // rounding of the block means.
                    assert!((m[c] - r).abs() < 1e-5 * r.abs().max(1.0), "{name}: block {bx},{by}: {} vs {r}", m[c]);
                    continue;
                }
                let z = (m[c] - r) / (v[c] + rv).sqrt();
                n += 1;
                z2sum += z * z;
                if z.abs() > zmax {
                    zmax = z.abs();
                    worst = (bx, by, c);
                }
                if z.abs() > 3.0 {
                    beyond3 += 1;
                }
            }
        }
    }
    let frac = beyond3 as f64 / n as f64;
    let mz2 = z2sum / n as f64;
    println!("{name}: blocks {n}: |z|>3 {:.3}%, mean z² {mz2:.3}, max |z| {zmax:.2} at {worst:?}", 100.0 * frac);
    for c in 0..3 {
        let se = (ours_v[c] + theirs_v[c]).sqrt();
        println!("  channel {c}: mean {:.5} vs Mitsuba {:.5} (± {se:.1e})", ours[c], theirs[c]);
        assert!((ours[c] - theirs[c]).abs() < 4.0 * se, "{name}: image mean {} vs {}", ours[c], theirs[c]);
    }
    assert!(frac < 0.02, "{name}: {:.2}% of blocks beyond 3σ", 100.0 * frac);
    assert!((0.8..1.3).contains(&mz2), "{name}: mean z² = {mz2}");
    assert!(zmax < 7.0, "{name}: max |z| = {zmax}");
}

#[test]
fn roughconductor_matches_mitsuba() {
    compare("roughconductor", 128, 256);
}

#[test]
fn anisotropic_lobes_on_spheres_cubes_and_turned_rectangles_match_mitsuba() {
    // Anisotropic lobes are oriented by Mitsuba's ∂p/∂u frame: a sphere's parallels (one
    // sphere turned about an oblique axis), a turned cube's uv, a turned rectangle's x.
    compare("anisotropic", 128, 256);
}

#[test]
fn plastic_and_directional_light_match_mitsuba() {
    compare("plastic", 128, 256);
}

#[test]
fn roughplastic_matches_mitsuba() {
    compare("roughplastic", 128, 256);
}

#[test]
fn envmap_matches_mitsuba() {
    compare("envmap", 128, 256);
}

#[test]
fn textures_match_mitsuba() {
    compare("textures", 128, 256);
}

#[test]
fn roughdielectric_and_mask_match_mitsuba() {
    // 1024 spp, not 256: the sun's caustics through rough glass (next-event estimation from
    // inside the glass) make per-block means heavy-tailed, and at 256 spp their sample
    // variances underestimate the spread (z skews negative, 2% of blocks beyond 3σ); four
    // times the samples bring the block means close enough to normal for the z-test.
    compare("roughdielectric", 128, 1024);
}

#[test]
fn cylinder_instances_serialized_and_spot_match_mitsuba() {
    compare("shapes", 128, 256);
}

#[test]
fn normalmap_matches_mitsuba() {
    compare("normalmap", 128, 256);
}

#[test]
fn blendbsdf_matches_mitsuba() {
    compare("blend", 128, 256);
}

#[test]
fn bumpmap_matches_mitsuba() {
    compare("bumpmap", 128, 256);
}

#[test]
fn principled_matches_mitsuba() {
    // 1024 spp, not 256: the clearcoat's and the specular lobe's fireflies make block means
    // heavy-tailed. At 256 spp a block's sample variance usually misses them, so the worst
    // blocks fall below Mitsuba's by 4.5–7 of their apparent σ (always below: the sign of a
    // heavy right tail), e.g. block (25, 18): 0.31–0.33 against 0.369 over four seeds; at
    // 4096 spp no block passes |z| 4, and at 1024 the worst of five seeds is 3.5–4.4.
    compare("principled", 128, 1024);
}

#[test]
fn textured_roughdielectric_matches_mitsuba() {
    compare("roughdielectric-textured", 128, 256);
}

/// `sdfgrid` with smooth and analytic normals, directly and instanced with a rotation.
#[test]
fn sdfgrid_matches_mitsuba() {
    compare("sdfgrid", 128, 256);
}

/// Smooth glass whose interpolated normals bend 55° from its faces (an 8-vertex cube).
#[test]
fn glass_with_bent_shading_normals_matches_mitsuba() {
    compare("glass-normals", 128, 256);
}

/// Spot lights projecting a bitmap and a checkerboard.
#[test]
fn spot_textures_match_mitsuba() {
    compare("spot-texture", 128, 256);
}
