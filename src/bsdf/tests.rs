//! χ² tests of BSDF sampling against the pdf, and sample/eval/pdf consistency.
//! Significance: each χ² test rejects at p < 1e-3 (Mitsuba uses 0.01 over a Šidák-corrected
//! family); with fixed seeds the outcome is deterministic, and a wrong pdf gives p ≈ 0.

use super::*;
use crate::chi2::{chi2_sphere, chi2_sphere_theta};
use crate::math::{square_to_cosine_hemisphere, INV_PI};
use crate::sampler::Sampler;

fn wo_set() -> Vec<Vec3> {
    vec![
        Vec3::new(0.0, 0.0, 1.0),
        Vec3::new(0.5, 0.1, 0.6).normalize(),
        Vec3::new(-0.9, 0.2, 0.1).normalize(),
        Vec3::new(0.3, -0.4, -0.7).normalize(),
    ]
}

fn diffuse() -> Bxdf {
    Bxdf::Diffuse(Diffuse { reflectance: Color::new(0.2, 0.5, 0.8) })
}

fn check_chi2(bsdf: &Bsdf, name: &str) {
    for (k, wo) in wo_set().into_iter().enumerate() {
        let mut s = Sampler::new(11, k as u64, 0);
        let r = chi2_sphere(
            200_000,
            10,
            20,
            8,
            |_| {
                let u1 = s.next_1d();
                bsdf.sample(wo, u1, s.next_2d()).map(|x| x.wi)
            },
            |wi| bsdf.pdf(wo, wi) as f64,
        );
        assert!(r.p_value > 1e-3, "{name} wo={wo}: chi2 {} dof {} p {}", r.statistic, r.dof, r.p_value);
        // When sampling succeeds, the pdf integrates to one (to the accuracy of the midpoint rule).
        if r.success > 0.0 {
            assert!((r.pdf_integral - 1.0).abs() < 2e-3, "{name}: ∫pdf = {}", r.pdf_integral);
        }
    }
}

fn check_consistency(bsdf: &Bsdf, name: &str) {
    for (k, wo) in wo_set().into_iter().enumerate() {
        let mut s = Sampler::new(12, k as u64, 0);
        for _ in 0..1000 {
            let u1 = s.next_1d();
            if let Some(bs) = bsdf.sample(wo, u1, s.next_2d()) {
                let f = bsdf.eval(wo, bs.wi);
                let pdf = bsdf.pdf(wo, bs.wi);
                assert!((pdf - bs.pdf).abs() <= 1e-4 * pdf.max(1.0), "{name}: pdf mismatch");
                let w = f / pdf;
                assert!((w - bs.weight).abs().max_element() < 1e-4, "{name}: weight {} vs f/pdf {}", bs.weight, w);
            }
        }
    }
}

#[test]
fn diffuse_chi2_and_consistency() {
    let b = Bsdf::single(diffuse());
    check_chi2(&b, "diffuse");
    check_consistency(&b, "diffuse");
}

#[test]
fn twosided_diffuse_chi2_and_consistency() {
    let b = Bsdf::two_sided(diffuse(), diffuse());
    check_chi2(&b, "twosided");
    check_consistency(&b, "twosided");
    // Black from the back when one-sided, equal to the mirror image when two-sided.
    let wo = Vec3::new(0.1, 0.2, -0.9).normalize();
    let wi = Vec3::new(-0.3, 0.1, -0.8).normalize();
    assert_eq!(Bsdf::single(diffuse()).eval(wo, wi), Color::ZERO);
    let front = Bsdf::single(diffuse()).eval(flip(wo), flip(wi));
    assert_eq!(b.eval(wo, wi), front);
}

fn glass() -> Dielectric {
    Dielectric { eta: 1.5046 / 1.000277, specular_reflectance: Color::ONE, specular_transmittance: Color::ONE }
}

#[test]
fn dielectric_lobes_conserve_energy_and_sampling_frequency() {
    let b = Bsdf::single(Bxdf::Dielectric(glass()));
    for wo in wo_set() {
        let [r, t] = b.delta_lobes(wo);
        assert!((r.prob + t.prob - 1.0).abs() < 1e-6);
        // Energy: reflected + refracted·η² = 1 for white glass.
        let eta2 = t.eta * t.eta;
        assert!((r.weight.x + t.weight.x * eta2 - 1.0).abs() < 1e-5, "wo {wo}");
        // Snell's law and the reflection law.
        assert!((r.wi - Vec3::new(-wo.x, -wo.y, wo.z)).length() < 1e-6);
        if t.prob > 0.0 {
            let sin_i = (1.0 - wo.z * wo.z).sqrt();
            let sin_t = (1.0 - t.wi.z * t.wi.z).sqrt();
            assert!((sin_i - t.eta * sin_t).abs() < 1e-4, "Snell");
            assert!(t.wi.z * wo.z < 0.0);
        }
        // Sampling picks reflection with probability F: binomial test, 5 standard errors.
        let n = 100_000;
        let mut s = Sampler::new(5, 0, 0);
        let mut refl = 0;
        for _ in 0..n {
            let u1 = s.next_1d();
            let bs = b.sample(wo, u1, s.next_2d()).unwrap();
            assert!(bs.is_delta());
            if bs.wi.z * wo.z > 0.0 {
                refl += 1;
            }
        }
        let p = r.prob as f64;
        let se = (p * (1.0 - p) / n as f64).sqrt().max(1e-9);
        assert!(((refl as f64 / n as f64) - p).abs() <= 5.0 * se + 1e-9, "F = {p}, freq {}", refl as f64 / n as f64);
    }
    // Clear glass returns all the energy: albedo 1 from either side.
    for wo in wo_set() {
        assert!((b.albedo(wo) - Color::ONE).abs().max_element() < 1e-5, "albedo {}", b.albedo(wo));
    }
    // Total internal reflection from inside beyond the critical angle.
    let wo = Vec3::new(0.95, 0.0, -(1.0f32 - 0.95 * 0.95).sqrt());
    let [r, t] = b.delta_lobes(wo);
    assert_eq!((r.prob, t.prob), (1.0, 0.0));
}

#[test]
fn thin_dielectric_and_conductor() {
    let thin = Bsdf::single(Bxdf::ThinDielectric(ThinDielectric {
        eta: 1.5,
        specular_reflectance: Color::ONE,
        specular_transmittance: Color::ONE,
    }));
    for wo in wo_set() {
        let [r, t] = thin.delta_lobes(wo);
        assert!((r.weight.x + t.weight.x - 1.0).abs() < 1e-6);
        assert!((t.wi + wo).length() < 1e-6);
    }
    // Normal incidence: F = 0.04, R = 2F/(1+F).
    let [r, _] = thin.delta_lobes(Vec3::Z);
    assert!((r.prob - 0.08 / 1.04).abs() < 1e-6);
    let mirror = Bsdf::single(Bxdf::Conductor(Conductor { specular_reflectance: Color::splat(0.9), eta_k: None }));
    let bs = mirror.sample(Vec3::new(0.6, 0.0, 0.8), 0.5, Vec2::splat(0.5)).unwrap();
    assert!((bs.weight - Color::splat(0.9)).length() < 1e-6);
    assert!(mirror.sample(Vec3::new(0.6, 0.0, -0.8), 0.5, Vec2::splat(0.5)).is_none());
}

fn rough_conductors() -> Vec<(String, RoughConductor)> {
    use super::microfacet::{Distribution, Microfacet};
    let gold = Some((Color::new(0.143036, 0.375307, 1.44205), Color::new(3.983, 2.38556, 1.60336)));
    let mut v = Vec::new();
    for d in [Distribution::Beckmann, Distribution::Ggx] {
        for (au, av) in [(0.05, 0.05), (0.3, 0.3), (0.4, 0.1)] {
            for vis in [true, false] {
                for (fname, f) in [("none", None), ("Au", gold)] {
                    v.push((
                        format!("{d:?} α=({au},{av}) visible={vis} {fname}"),
                        RoughConductor {
                            distr: Microfacet::new(d, au, av, vis),
                            eta_k: f,
                            specular_reflectance: Color::new(1.0, 0.9, 0.8),
                        },
                    ));
                }
            }
        }
    }
    v
}

#[test]
fn roughconductor_chi2_and_consistency() {
    for (name, rc) in rough_conductors() {
        let b = Bsdf::single(Bxdf::RoughConductor(rc));
        // The χ² kit's pdf integral check (∫ pdf = 1) does not hold here: reflections about a
        // sampled normal can leave the hemisphere, so sampling fails sometimes; check_chi2
        // compares with the sampler's own success rate instead when it is below 1.
        check_chi2_partial(&b, &name, rc.distr.alpha_v >= 0.1);
        check_consistency(&b, &name);
    }
    // Two-sided: the back shows the mirrored front.
    let (_, rc) = rough_conductors().remove(8); // GGX α = 0.05, visible normals, no Fresnel
    let b = Bsdf::two_sided(Bxdf::RoughConductor(rc), Bxdf::RoughConductor(rc));
    check_chi2_partial(&b, "twosided roughconductor", false);
    check_consistency(&b, "twosided roughconductor");
}

/// χ² for samplers that may fail (return None): the pdf integrates to the success rate.
/// `grazing`: also at wo 84° from the normal (a lobe of α < 0.1 there is narrower than the
/// grid's cells).
fn check_chi2_partial(bsdf: &Bsdf, name: &str, grazing: bool) {
    check_chi2_partial_sub(bsdf, name, grazing, 6)
}

/// As [`check_chi2_partial`], integrating the pdf over each cell with sub² midpoints.
fn check_chi2_partial_sub(bsdf: &Bsdf, name: &str, grazing: bool, sub: usize) {
    for (k, wo) in wo_set().into_iter().enumerate() {
        if !grazing && wo.z.abs() < 0.2 {
            continue;
        }
        let mut s = Sampler::new(11, k as u64, 0);
        // Cells equal in θ, fine enough for the sharpest lobe tested (α = 0.05).
        let r = chi2_sphere_theta(
            400_000,
            80,
            160,
            sub,
            |_| {
                let u1 = s.next_1d();
                bsdf.sample(wo, u1, s.next_2d()).map(|x| x.wi)
            },
            |wi| bsdf.pdf(wo, wi) as f64,
        );
        if r.success == 0.0 {
            continue;
        }
        assert!(r.p_value > 1e-3, "{name} wo={wo}: chi2 {} dof {} p {}", r.statistic, r.dof, r.p_value);
        // ∫ pdf = P(success), within the quadrature error and 5 binomial SE of the success rate.
        let se = (r.success * (1.0 - r.success) / 200_000.0).sqrt();
        assert!(
            (r.pdf_integral - r.success).abs() < 5.0 * se + 3e-3,
            "{name}: ∫pdf {} vs success {}",
            r.pdf_integral,
            r.success
        );
    }
}

#[test]
fn roughconductor_albedo_table_matches_monte_carlo() {
    // The table's albedo against the mean sample weight (an unbiased estimate of ∫ f cos) over
    // 400k samples: within 4 SE plus 1% (the table's bilinear interpolation) for isotropic
    // lobes with F = 1; anisotropic lobes (an average over azimuths of isotropic values) to 5%;
    // the F(cos θo)·E approximation for gold to 3% more (it evaluates F at the macro normal).
    for (name, rc) in rough_conductors() {
        for mu in [0.95f32, 0.6, 0.25] {
            let wo = Vec3::new((1.0 - mu * mu).sqrt(), 0.0, mu);
            let mut s = Sampler::new(31, 0, 0);
            let n = 400_000;
            let (mut sum, mut sum2) = (Color::ZERO, 0.0f64);
            for _ in 0..n {
                if let Some(bs) = rc.sample(wo, s.next_2d()) {
                    sum += bs.weight;
                    sum2 += (bs.weight.x as f64).powi(2);
                }
            }
            let mc = sum / n as f32;
            let se = ((sum2 / n as f64 - (mc.x as f64).powi(2)).max(0.0) / n as f64).sqrt();
            let table = rc.albedo(wo);
            let iso = rc.distr.alpha_u == rc.distr.alpha_v;
            let rel = if iso { 0.01 } else { 0.05 } + if rc.eta_k.is_none() { 0.0 } else { 0.03 };
            let tol = 4.0 * se + rel * mc.x as f64;
            assert!(((table.x - mc.x) as f64).abs() < tol, "{name} μ={mu}: table {} vs MC {} ± {se}", table.x, mc.x);
        }
    }
}

#[test]
fn smooth_roughconductor_is_the_mirror() {
    // A white furnace: with F = 1 and α → 0 no energy is lost (albedo → 1); at α = 0.8 Smith
    // masking removes more than half (Mitsuba 3.9.1's own mean sample weight there, 20k
    // samples at μ = 0.95: 0.434).
    use super::microfacet::{Distribution, Microfacet};
    let mirror = |a: f32| RoughConductor {
        distr: Microfacet::new(Distribution::Ggx, a, a, true),
        eta_k: None,
        specular_reflectance: Color::ONE,
    };
    let wo = Vec3::new(0.3, 0.1, 0.9).normalize();
    assert!((mirror(0.001).albedo(wo).x - 1.0).abs() < 0.01);
    let rough = mirror(0.8).albedo(Vec3::new((1.0f32 - 0.95 * 0.95).sqrt(), 0.0, 0.95)).x;
    assert!((rough - 0.434).abs() < 0.015, "{rough}");
}

fn plastics() -> Vec<(String, Plastic)> {
    vec![
        ("default".into(), Plastic::new(1.49 / 1.000277, Color::splat(0.5), Color::ONE, false)),
        ("coloured nonlinear".into(), Plastic::new(1.6, Color::new(0.8, 0.3, 0.1), Color::new(0.9, 0.9, 1.0), true)),
        ("dark glossy".into(), Plastic::new(1.33, Color::splat(0.05), Color::ONE, false)),
    ]
}

#[test]
fn plastic_diffuse_lobe_chi2_consistency_and_albedo() {
    for (name, p) in plastics() {
        let b = Bsdf::single(Bxdf::Plastic(p));
        // The diffuse lobe alone: delta samples are left out, so the samples' density is the
        // pdf of the diffuse lobe, which integrates to its selection probability.
        for (k, wo) in wo_set().into_iter().enumerate().filter(|(_, w)| w.z > 0.0) {
            let mut s = Sampler::new(13, k as u64, 0);
            let r = chi2_sphere(
                200_000,
                10,
                20,
                8,
                |_| {
                    let u1 = s.next_1d();
                    b.sample(wo, u1, s.next_2d()).filter(|x| !x.is_delta()).map(|x| x.wi)
                },
                |wi| b.pdf(wo, wi) as f64,
            );
            assert!(r.p_value > 1e-3, "{name} wo={wo}: chi2 {} dof {} p {}", r.statistic, r.dof, r.p_value);
            let se = (r.success * (1.0 - r.success) / 200_000.0).sqrt();
            assert!(
                (r.pdf_integral - r.success).abs() < 5.0 * se + 2e-3,
                "{name}: ∫pdf {} vs {}",
                r.pdf_integral,
                r.success
            );
            // eval/pdf equals the weight of diffuse samples; the mean weight of all samples is
            // the albedo (400k samples, 4 SE).
            let mut s = Sampler::new(14, k as u64, 0);
            let n = 400_000;
            let (mut sum, mut sum2) = (0.0f64, 0.0f64);
            for _ in 0..n {
                let u1 = s.next_1d();
                if let Some(bs) = b.sample(wo, u1, s.next_2d()) {
                    if !bs.is_delta() {
                        let w = b.eval(wo, bs.wi) / b.pdf(wo, bs.wi);
                        assert!((w - bs.weight).abs().max_element() < 1e-4, "{name}: weight {} vs {w}", bs.weight);
                        assert!((b.pdf(wo, bs.wi) - bs.pdf).abs() < 1e-4 * bs.pdf.max(1.0));
                    }
                    sum += bs.weight.x as f64;
                    sum2 += (bs.weight.x as f64).powi(2);
                }
            }
            let mc = sum / n as f64;
            let se = ((sum2 / n as f64 - mc * mc).max(0.0) / n as f64).sqrt();
            let a = b.albedo(wo).x as f64;
            assert!((a - mc).abs() < 4.0 * se + 1e-3, "{name} wo={wo}: albedo {a} vs MC {mc} ± {se}");
        }
    }
}

#[test]
fn roughplastic_chi2_consistency_and_albedo() {
    use super::microfacet::{Distribution, Microfacet};
    for (name, d, a, vis, nl) in [
        ("beckmann 0.1", Distribution::Beckmann, 0.1f32, true, false),
        ("ggx 0.3 nonlinear", Distribution::Ggx, 0.3, true, true),
        ("ggx 0.2 all normals", Distribution::Ggx, 0.2, false, false),
    ] {
        let p = RoughPlastic::new(Microfacet::new(d, a, a, vis), 1.5, Color::new(0.7, 0.4, 0.2), Color::ONE, nl);
        let b = Bsdf::single(Bxdf::RoughPlastic(p));
        check_chi2_partial(&b, name, a >= 0.1);
        check_consistency(&b, name);
        // Albedo: the table-based value against the mean sample weight (400k samples), 4 SE
        // plus 1% (the tables' quadrature and interpolation).
        for wo in [Vec3::new(0.3, 0.1, 0.9).normalize(), Vec3::new(0.8, 0.0, 0.35).normalize()] {
            let mut s = Sampler::new(41, 0, 0);
            let n = 400_000;
            let (mut sum, mut sum2) = (0.0f64, 0.0f64);
            for _ in 0..n {
                let u1 = s.next_1d();
                if let Some(bs) = b.sample(wo, u1, s.next_2d()) {
                    sum += bs.weight.x as f64;
                    sum2 += (bs.weight.x as f64).powi(2);
                }
            }
            let mc = sum / n as f64;
            let se = ((sum2 / n as f64 - mc * mc).max(0.0) / n as f64).sqrt();
            let alb = b.albedo(wo).x as f64;
            assert!((alb - mc).abs() < 4.0 * se + 0.01 * mc, "{name} wo={wo}: albedo {alb} vs MC {mc} ± {se}");
        }
    }
}

#[test]
fn mask_mixes_the_model_with_a_null_event() {
    // A mask of opacity 0.3 over a two-sided diffuse: null events (ray passes, weight 1) with
    // probability 0.7; the rest is the diffuse lobe with density 0.3·pdf.
    let mut b = Bsdf::two_sided(diffuse(), diffuse());
    b.opacity = 0.3;
    assert!(b.flags().contains(BsdfFlags::NULL) && !b.flags().is_delta_only());
    for (k, wo) in wo_set().into_iter().enumerate() {
        let n = 200_000;
        let mut s = Sampler::new(15, k as u64, 0);
        let mut nulls = 0usize;
        let r = chi2_sphere(
            n,
            10,
            20,
            8,
            |_| {
                let u1 = s.next_1d();
                let bs = b.sample(wo, u1, s.next_2d())?;
                if bs.flags == BsdfFlags::NULL {
                    assert!(bs.wi == -wo && bs.weight == Color::ONE && (bs.pdf - 0.7).abs() < 1e-6);
                    nulls += 1;
                    return None;
                }
                assert!((b.pdf(wo, bs.wi) - bs.pdf).abs() < 1e-4 * bs.pdf.max(1.0));
                let w = b.eval(wo, bs.wi) / bs.pdf;
                assert!((w - bs.weight).abs().max_element() < 1e-4, "weight {} vs f/pdf {w}", bs.weight);
                Some(bs.wi)
            },
            |wi| b.pdf(wo, wi) as f64,
        );
        assert!(r.p_value > 1e-3, "mask wo={wo}: chi2 {} dof {} p {}", r.statistic, r.dof, r.p_value);
        // The null fraction is binomial(n, 0.7): within 4 SE; the pdf integrates to 0.3.
        let se = (0.7f64 * 0.3 / n as f64).sqrt();
        assert!((nulls as f64 / n as f64 - 0.7).abs() < 4.0 * se, "null fraction {}", nulls as f64 / n as f64);
        assert!((r.pdf_integral - 0.3).abs() < 2e-3, "∫pdf = {}", r.pdf_integral);
        // Albedo: 0.3·ρ + 0.7 (what passes is kept whole).
        let a = b.albedo(wo);
        assert!((a - (Color::new(0.2, 0.5, 0.8) * 0.3 + Color::splat(0.7))).abs().max_element() < 1e-6);
    }
}

fn rough_diffuses() -> Vec<(String, RoughDiffuse)> {
    let mut v = Vec::new();
    for (alpha, fast) in [(0.0, false), (0.3, false), (0.8, false), (1.5, false), (0.5, true), (2.5, false)] {
        v.push((
            format!("roughdiffuse α={alpha} fast={fast}"),
            RoughDiffuse { reflectance: Color::new(0.9, 0.5, 0.1), alpha, fast_approx: fast },
        ));
    }
    v
}

#[test]
fn roughdiffuse_matches_mitsuba_0_6_formulas() {
    // Values of an independent transcription of Mitsuba 0.6's roughdiffuse eval (in Python,
    // with tan((a + b)/2) computed directly rather than by the half-angle formula).
    let wo = Vec3::new(0.5, 0.1, 0.6).normalize();
    for (wi, alpha, fast, expect) in [
        (Vec3::new(-0.3, 0.4, 0.5), 0.5, false, 0.13687859504981245),
        (Vec3::new(0.6, 0.2, 0.3), 0.5, false, 0.10587707908764514),
        (Vec3::new(0.6, 0.2, 0.3), 1.2, true, 0.09185513858446531),
        (Vec3::new(0.2, -0.1, 0.9), 0.3, false, 0.21388375979688706),
    ] {
        let b = RoughDiffuse { reflectance: Color::splat(0.7), alpha, fast_approx: fast };
        let f = b.eval(wo, wi.normalize()).x as f64;
        assert!((f - expect).abs() < 2e-6, "α={alpha} fast={fast}: {f} vs {expect}");
    }
}

#[test]
fn roughdiffuse_chi2_consistency_reciprocity_and_albedo() {
    for (name, rd) in rough_diffuses() {
        let b = Bsdf::single(Bxdf::RoughDiffuse(rd));
        check_chi2(&b, &name);
        check_consistency(&b, &name);
        let mut s = Sampler::new(16, 0, 0);
        for _ in 0..200 {
            let wo = square_to_cosine_hemisphere(s.next_2d());
            let wi = square_to_cosine_hemisphere(s.next_2d());
            // f is symmetric: f(wo, wi)·cos θi / cos θi = f(wi, wo)·cos θo / cos θo.
            let (a, c) = (b.eval(wo, wi) / wi.z, b.eval(wi, wo) / wo.z);
            assert!((a - c).abs().max_element() < 1e-4 * a.max_element().max(1.0), "{name}: not reciprocal");
            if rd.alpha == 0.0 {
                assert!((b.eval(wo, wi) - rd.reflectance * (wi.z * INV_PI)).abs().max_element() < 1e-6);
            }
        }
        // The tabulated albedo against a Monte Carlo estimate of the mean sample weight (per
        // channel, 4 SE, plus 2e-3 for the table's interpolation).
        for (k, wo) in wo_set().into_iter().enumerate().filter(|(_, w)| w.z > 0.0) {
            let mut s = Sampler::new(17, k as u64, 0);
            let n = 200_000;
            let (mut sum, mut sum2) = (Color::ZERO, Color::ZERO);
            for _ in 0..n {
                if let Some(bs) = b.sample(wo, 0.5, s.next_2d()) {
                    sum += bs.weight;
                    sum2 += bs.weight * bs.weight;
                }
            }
            let mc = sum / n as f32;
            let se = ((sum2 / n as f32 - mc * mc).max(Color::ZERO) / n as f32).powf(0.5);
            let a = b.albedo(wo);
            for c in 0..3 {
                assert!((a[c] - mc[c]).abs() < 4.0 * se[c] + 2e-3, "{name} wo={wo}: albedo {a} vs MC {mc} ± {se}");
            }
        }
    }
}

fn rough_dielectrics() -> Vec<(String, RoughDielectric)> {
    use super::microfacet::{Distribution, Microfacet};
    let mut v = Vec::new();
    for d in [Distribution::Beckmann, Distribution::Ggx] {
        for (au, av) in [(0.1, 0.1), (0.4, 0.4), (0.3, 0.1)] {
            for vis in [true, false] {
                for eta in [1.5, 1.0 / 1.33] {
                    v.push((
                        format!("{d:?} α=({au},{av}) visible={vis} η={eta}"),
                        RoughDielectric::new(
                            Microfacet::new(d, au, av, vis),
                            eta,
                            Color::new(1.0, 0.9, 0.8),
                            Color::new(0.7, 0.8, 1.0),
                        ),
                    ));
                }
            }
        }
    }
    v
}

#[test]
fn roughdielectric_chi2_and_consistency() {
    for (name, rd) in rough_dielectrics() {
        let b = Bsdf::single(Bxdf::RoughDielectric(rd));
        // Both hemispheres are sampled; reflections or refractions about a sampled normal that
        // land on the wrong side fail, so the pdf integrates to the success rate. Refraction
        // into the denser side narrows the lobe by η: the pdf is integrated over each cell
        // with 12² midpoints (6² leaves 3e-3 of quadrature error at α = 0.1).
        check_chi2_partial_sub(&b, &name, true, 12);
        check_consistency(&b, &name);
    }
}

#[test]
fn roughdielectric_albedo_table_matches_monte_carlo() {
    // The tabulated energy against the mean sample weight with the transmitted 1/η² undone
    // (an unbiased estimate of the energy leaving), from outside and from inside: within 4 SE
    // plus 1% for isotropic roughness (the tables' interpolation and quadrature), 5% for
    // anisotropic (tabulated at the geometric-mean roughness).
    for (name, rd) in rough_dielectrics() {
        for mu in [0.95f32, 0.6, 0.25, -0.5, -0.9] {
            let wo = Vec3::new((1.0 - mu * mu).sqrt(), 0.0, mu);
            let mut s = Sampler::new(32, 0, 0);
            let n = 200_000;
            let (mut sum, mut sum2) = (0.0f64, 0.0f64);
            for _ in 0..n {
                let u1 = s.next_1d();
                if let Some(bs) = rd.sample(wo, u1, s.next_2d()) {
                    let e = (bs.weight * (bs.eta * bs.eta)).x as f64;
                    sum += e;
                    sum2 += e * e;
                }
            }
            let mc = sum / n as f64;
            let se = ((sum2 / n as f64 - mc * mc).max(0.0) / n as f64).sqrt();
            let table = rd.albedo(wo).x as f64;
            let rel = if rd.distr.alpha_u == rd.distr.alpha_v { 0.01 } else { 0.05 };
            assert!((table - mc).abs() < 4.0 * se + rel * mc, "{name} μ={mu}: table {table} vs MC {mc} ± {se}");
            assert!(table <= 1.0 + 1e-3, "{name}: more energy out than in");
        }
    }
}

#[test]
fn perturbed_bsdf_refuses_leaks_and_stays_consistent() {
    // Under a normal map: the unperturbed normal tilted 30° in the perturbed frame. Samples
    // on the wrong side of it are refused, the shadowing term scales eval and weight alike.
    let n0 = Vec3::new(0.5, 0.0, 0.75f32.sqrt());
    let mut b = Bsdf::single(diffuse());
    b.guard = Some(Perturbed { n0, alpha2: Some(0.04) });
    check_consistency(&b, "perturbed diffuse");
    check_chi2_partial(&b, "perturbed diffuse", false);
    let wo = Vec3::new(0.0, 0.0, 1.0);
    // Below the unperturbed surface (n0·wi < 0) though above the perturbed one: refused.
    let wi = Vec3::new(-0.9, 0.0, 0.3).normalize();
    assert!(n0.dot(wi) < 0.0 && wi.z > 0.0);
    assert_eq!(b.eval(wo, wi), Color::ZERO);
    assert_eq!(b.pdf(wo, wi), 0.0);
    // A flat map (the unperturbed normal, no tilt: α² = 0) changes nothing.
    let mut flat = Bsdf::single(diffuse());
    flat.guard = Some(Perturbed { n0: Vec3::Z, alpha2: Some(0.0) });
    let wi = Vec3::new(0.3, -0.2, 0.9).normalize();
    assert_eq!(flat.eval(wo, wi), Bsdf::single(diffuse()).eval(wo, wi));
}

#[test]
fn phong_matches_mitsuba_0_6_and_samples_its_pdf() {
    let wo = Vec3::new(0.3, -0.2, 0.9).normalize();
    for (d, s, n) in [(0.5, 0.2, 30.0), (0.2, 0.7, 5.0), (0.6, 0.6, 80.0)] {
        let p = Phong::new(Color::splat(d), Color::splat(s), n);
        let b = Bsdf::single(Bxdf::Phong(p));
        let name = format!("phong ρd={d} ρs={s} n={n}");
        check_chi2_partial(&b, &name, n < 50.0);
        check_consistency(&b, &name);
        // 0.6's energy check: ρd + ρs = 1.2 scales both by 1/1.2.
        let k = if d + s > 1.0 { 1.0 / (d + s) } else { 1.0 };
        // The formula of 0.6's eval, written out, at a direction near the mirror one.
        let wi = Vec3::new(-0.25, 0.25, 0.93).normalize();
        let a = Vec3::new(-wo.x, -wo.y, wo.z).dot(wi);
        let expect = ((s * k) * (n + 2.0) / (2.0 * std::f32::consts::PI) * a.powf(n) + d * k * INV_PI) * wi.z;
        assert!((b.eval(wo, wi).x - expect).abs() < 1e-5 * expect.max(1.0), "{name}: {} vs {expect}", b.eval(wo, wi).x);
        // Albedo ρd + ρs·cos θo is exact while the lobe stays above the horizon (n large, wo
        // near the normal): against the mean sample weight, 4 SE.
        if n >= 30.0 {
            let wo = Vec3::new(0.1, 0.0, 0.995).normalize();
            let mut smp = Sampler::new(40, 0, 0);
            let m = 200_000;
            let (mut sum, mut sum2) = (0.0f64, 0.0f64);
            for _ in 0..m {
                let u1 = smp.next_1d();
                if let Some(bs) = b.sample(wo, u1, smp.next_2d()) {
                    sum += bs.weight.x as f64;
                    sum2 += (bs.weight.x as f64).powi(2);
                }
            }
            let mc = sum / m as f64;
            let se = ((sum2 / m as f64 - mc * mc).max(0.0) / m as f64).sqrt();
            let alb = b.albedo(wo).x as f64;
            assert!((alb - mc).abs() < 4.0 * se + 1e-3, "{name}: albedo {alb} vs MC {mc} ± {se}");
        }
    }
}

/// A principled BSDF as the scene loader builds it from `<bsdf type="principled">` with
/// these properties (floats; `base_color` RGB).
fn principled_from(params: &[(&str, serde_json::Value)]) -> Principled {
    let mut props = String::new();
    for (k, v) in params {
        if let Some(c) = v.as_array() {
            let c: Vec<String> = c.iter().map(|x| x.as_f64().unwrap().to_string()).collect();
            props += &format!(r#"<rgb name="{k}" value="{}"/>"#, c.join(", "));
        } else {
            props += &format!(r#"<float name="{k}" value="{}"/>"#, v.as_f64().unwrap());
        }
    }
    let text = format!(
        r#"<scene version="3.0.0"><sensor type="perspective"><film type="hdrfilm"><integer name="width" value="2"/>
        <integer name="height" value="2"/></film></sensor><shape type="sphere"><bsdf type="principled">{props}</bsdf></shape></scene>"#
    );
    let doc = crate::scene::xml::parse_str(&text, "p.xml", std::path::Path::new("."), &Default::default()).unwrap();
    let desc = crate::scene::build::build(&doc.root).unwrap();
    let Sides::Single(Bxdf::Principled(p)) = desc.materials[0].bsdf.sides else {
        panic!("not a principled bsdf: {:?}", desc.materials[0].bsdf.sides)
    };
    p
}

#[test]
fn principled_matches_mitsuba_point_by_point() {
    // Mitsuba 3.9.1 scalar_rgb's eval and pdf at 256 points (16 parameter sets × 16 direction
    // pairs, reference/make_principled_points.py). Both compute in f32; the tolerance is f32
    // rounding through a few dozen operations (relative 2e-4, absolute 1e-6).
    let data: serde_json::Value = serde_json::from_str(include_str!("../../reference/principled-points.json")).unwrap();
    let rows = data["rows"].as_array().unwrap();
    assert_eq!(rows.len(), 256);
    let v3 = |v: &serde_json::Value| {
        let a: Vec<f32> = v.as_array().unwrap().iter().map(|x| x.as_f64().unwrap() as f32).collect();
        Vec3::new(a[0], a[1], a[2])
    };
    let close = |a: f32, b: f32| (a - b).abs() <= 2e-4 * b.abs() + 1e-6;
    let mut nonzero = 0;
    for r in rows {
        let params: Vec<(&str, serde_json::Value)> =
            r["params"].as_object().unwrap().iter().map(|(k, v)| (k.as_str(), v.clone())).collect();
        let p = principled_from(&params);
        // Mitsuba's wi is toward the viewer: roulette's wo.
        let (view, light) = (v3(&r["wi"]), v3(&r["wo"]));
        let (f, pdf) = (p.eval(view, light), p.pdf(view, light));
        let (mf, mpdf) = (v3(&r["eval"]), r["pdf"].as_f64().unwrap() as f32);
        let ok = (0..3).all(|c| close(f[c], mf[c])) && close(pdf, mpdf);
        assert!(ok, "{params:?} wi={view} wo={light}: eval {f} pdf {pdf}, Mitsuba {mf} {mpdf}");
        nonzero += (mf.max_element() > 0.0) as u32;
    }
    assert!(nonzero > 150, "the points test the lobes, not zeros ({nonzero})");
}

fn principled_set() -> Vec<(String, Principled)> {
    use serde_json::json;
    let sets: Vec<Vec<(&str, serde_json::Value)>> = vec![
        vec![],
        vec![("base_color", json!([0.8, 0.3, 0.1])), ("roughness", json!(0.3)), ("metallic", json!(0.7))],
        vec![("roughness", json!(0.6)), ("sheen", json!(0.7)), ("flatness", json!(0.5)), ("spec_tint", json!(0.5))],
        vec![("roughness", json!(0.4)), ("clearcoat", json!(0.8)), ("clearcoat_gloss", json!(0.6))],
        vec![("roughness", json!(0.4)), ("anisotropic", json!(0.7)), ("metallic", json!(0.3))],
        vec![("roughness", json!(0.3)), ("spec_trans", json!(0.8)), ("eta", json!(1.5))],
        vec![("roughness", json!(0.3)), ("spec_trans", json!(1.0)), ("eta", json!(1.33))],
        vec![("roughness", json!(0.5)), ("spec_trans", json!(0.5)), ("clearcoat", json!(0.5)), ("eta", json!(0.8))],
        vec![("roughness", json!(0.2)), ("diffuse_reflectance_sampling_rate", json!(3.0)), ("clearcoat", json!(0.4))],
    ];
    sets.into_iter().map(|s| (format!("principled {s:?}"), principled_from(&s))).collect()
}

#[test]
fn principled_chi2_and_consistency() {
    // Sampling draws the density pdf() reports, in both hemispheres (transmission, and from
    // below where spec_trans makes the back side live); sampled weights are f/pdf.
    for (name, p) in principled_set() {
        let b = Bsdf::single(Bxdf::Principled(p));
        check_chi2_partial_sub(&b, &name, true, 12);
        check_consistency(&b, &name);
    }
}

#[test]
fn principled_albedo_estimate_is_close_to_monte_carlo() {
    // The 16-point estimate against 200k random samples of the weight (SE below 0.3%): the
    // fixed points integrate smooth lobes to within a few percent. 0.06 + 3 SE bounds the error
    // at every direction of wo_set for these rough lobes (the sharpest here has α = 0.09).
    for (name, p) in principled_set() {
        for wo in wo_set() {
            let mut s = Sampler::new(21, 0, 0);
            let n = 200_000;
            let (mut sum, mut sq) = (Color::ZERO, Color::ZERO);
            for _ in 0..n {
                let u1 = s.next_1d();
                if let Some(bs) = p.sample(wo, u1, s.next_2d()) {
                    let w = bs.weight * (bs.eta * bs.eta);
                    sum += w;
                    sq += w * w;
                }
            }
            let mc = sum / n as f32;
            let se = ((sq / n as f32 - mc * mc).max(Color::ZERO) / n as f32).powf(0.5);
            let a = p.albedo(wo);
            for c in 0..3 {
                assert!(
                    (a[c] - mc[c]).abs() < 0.06 + 3.0 * se[c],
                    "{name} wo={wo}: albedo {a} vs Monte Carlo {mc} ± {se}"
                );
            }
        }
    }
}
