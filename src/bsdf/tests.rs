//! χ² tests of BSDF sampling against the pdf, and sample/eval/pdf consistency.
//! Significance: each χ² test rejects at p < 1e-3 (Mitsuba uses 0.01 over a Šidák-corrected
//! family); with fixed seeds the outcome is deterministic, and a wrong pdf gives p ≈ 0.

use super::*;
use crate::chi2::chi2_sphere;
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
    let b = Bsdf::Single(diffuse());
    check_chi2(&b, "diffuse");
    check_consistency(&b, "diffuse");
}

#[test]
fn twosided_diffuse_chi2_and_consistency() {
    let b = Bsdf::TwoSided { front: diffuse(), back: diffuse() };
    check_chi2(&b, "twosided");
    check_consistency(&b, "twosided");
    // Black from the back when one-sided, equal to the mirror image when two-sided.
    let wo = Vec3::new(0.1, 0.2, -0.9).normalize();
    let wi = Vec3::new(-0.3, 0.1, -0.8).normalize();
    assert_eq!(Bsdf::Single(diffuse()).eval(wo, wi), Color::ZERO);
    let front = Bsdf::Single(diffuse()).eval(flip(wo), flip(wi));
    assert_eq!(b.eval(wo, wi), front);
}

fn glass() -> Dielectric {
    Dielectric { eta: 1.5046 / 1.000277, specular_reflectance: Color::ONE, specular_transmittance: Color::ONE }
}

#[test]
fn dielectric_lobes_conserve_energy_and_sampling_frequency() {
    let b = Bsdf::Single(Bxdf::Dielectric(glass()));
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
    let thin = Bsdf::Single(Bxdf::ThinDielectric(ThinDielectric {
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
    let mirror = Bsdf::Single(Bxdf::Conductor(Conductor { specular_reflectance: Color::splat(0.9), eta_k: None }));
    let bs = mirror.sample(Vec3::new(0.6, 0.0, 0.8), 0.5, Vec2::splat(0.5)).unwrap();
    assert!((bs.weight - Color::splat(0.9)).length() < 1e-6);
    assert!(mirror.sample(Vec3::new(0.6, 0.0, -0.8), 0.5, Vec2::splat(0.5)).is_none());
}
