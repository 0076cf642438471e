//! `<spectrum>` values in an RGB renderer, converted exactly as Mitsuba 3.9.1's RGB variants
//! convert them (`spectrum_list_to_srgb`): the piecewise-linear spectrum (zero outside its
//! wavelengths), scaled by 1/106.7502593994140625 (the CIE Y normalisation), is integrated
//! against the CIE 1931 curves at 1000 points over 360–830 nm (times 470/1000) — weighted by
//! the D65 illuminant except for emission — and taken to linear sRGB; reflectances are clipped
//! to [0, 1], emission and indices of refraction only at 0. A uniform spectrum is its value,
//! except in an emitter, where it is the value times the sRGB of a flat spectrum,
//! (1.204794, 0.948291, 0.908916), as in Mitsuba.

include!("cie_table.rs");

use crate::math::Vec3;

/// What a spectrum describes, which decides its conversion.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum SpectrumKind {
    Reflectance,
    Emission,
    /// `eta`, `k`, `int_ior`, `ext_ior`.
    Ior,
}

const XYZ_TO_SRGB: [[f64; 3]; 3] =
    [[3.240479, -1.537150, -0.498535], [-0.969256, 1.875991, 0.041556], [0.055648, -0.204043, 1.057311]];

fn cie(w: f64) -> [f64; 4] {
    if !(360.0..=830.0).contains(&w) {
        return [0.0; 4];
    }
    let t = (w - 360.0) * 94.0 / 470.0;
    let i = (t as usize).min(93);
    let f = t - i as f64;
    let (a, b) = (CIE_XYZ_D65[i], CIE_XYZ_D65[i + 1]);
    [0, 1, 2, 3].map(|k| a[k] as f64 * (1.0 - f) + b[k] as f64 * f)
}

fn to_srgb(xyz: [f64; 3]) -> [f64; 3] {
    XYZ_TO_SRGB.map(|row| row[0] * xyz[0] + row[1] * xyz[1] + row[2] * xyz[2])
}

/// A wavelength-sampled spectrum (wavelengths in nm, increasing) as linear sRGB.
pub fn spectrum_to_rgb(samples: &[(f64, f64)], kind: SpectrumKind) -> Vec3 {
    if samples.len() == 1 {
        return uniform_to_rgb(samples[0].1, kind);
    }
    let (first, last) = (samples[0].0, samples[samples.len() - 1].0);
    let mut xyz = [0.0f64; 3];
    for i in 0..1000 {
        let w = 360.0 + i as f64 / 999.0 * 470.0;
        if w < first || w > last {
            continue;
        }
        let j = samples.partition_point(|s| s.0 <= w).saturating_sub(1).min(samples.len() - 2);
        let ((w0, v0), (w1, v1)) = (samples[j], samples[j + 1]);
        let v = ((w - w1) * v0 + (w0 - w) * v1) / (w0 - w1) / 106.750_259_399_414_06;
        let c = cie(w);
        let weight = if kind == SpectrumKind::Emission { 1.0 } else { c[3] };
        for k in 0..3 {
            xyz[k] += c[k] * v * weight;
        }
    }
    let rgb = to_srgb(xyz.map(|x| x * 470.0 / 1000.0));
    let rgb = match kind {
        SpectrumKind::Reflectance => rgb.map(|x| x.clamp(0.0, 1.0)),
        SpectrumKind::Emission | SpectrumKind::Ior => rgb.map(|x| x.max(0.0)),
    };
    Vec3::new(rgb[0] as f32, rgb[1] as f32, rgb[2] as f32)
}

/// A flat spectrum of value `c`.
pub fn uniform_to_rgb(c: f64, kind: SpectrumKind) -> Vec3 {
    match kind {
        SpectrumKind::Emission => {
            let w = to_srgb([1.0, 1.0, 1.0]);
            Vec3::new((c * w[0]) as f32, (c * w[1]) as f32, (c * w[2]) as f32)
        }
        SpectrumKind::Reflectance | SpectrumKind::Ior => Vec3::splat(c as f32),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn close(a: Vec3, b: [f32; 3]) -> bool {
        (a - Vec3::from(b)).abs().max_element() < 2e-5 * Vec3::from(b).max_element().max(1.0)
    }

    #[test]
    fn matches_mitsuba_3_9_1() {
        // Values printed by Mitsuba 3.9.1 scalar_rgb (mi.traverse of a diffuse reflectance, an
        // area light's radiance and a conductor's eta/k given these spectra).
        let r = spectrum_to_rgb(&[(400.0, 0.1), (500.0, 0.5), (600.0, 0.9), (700.0, 0.3)], SpectrumKind::Reflectance);
        assert!(close(r, [0.854797, 0.68754, 0.265015]), "{r}");
        let e = spectrum_to_rgb(&[(400.0, 1.0), (500.0, 2.0), (600.0, 3.0), (700.0, 1.0)], SpectrumKind::Emission);
        assert!(close(e, [3.2733, 2.37093, 1.25253]), "{e}");
        let eta = spectrum_to_rgb(&[(400.0, 1.0), (700.0, 2.0)], SpectrumKind::Ior);
        assert!(close(eta, [1.79949, 1.47621, 1.13095]), "{eta}");
        let k = spectrum_to_rgb(&[(400.0, 3.0), (700.0, 4.0)], SpectrumKind::Ior);
        assert!(close(k, [3.79017, 3.47572, 3.12077]), "{k}");
        assert!(close(uniform_to_rgb(2.0, SpectrumKind::Emission), [2.40959, 1.89658, 1.81783]));
        assert_eq!(uniform_to_rgb(0.3, SpectrumKind::Reflectance), Vec3::splat(0.3));
    }
}
