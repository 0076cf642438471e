//! Smooth conductor: a perfect mirror scaled by the conductor Fresnel term of the complex
//! index eta + ik and by `specular_reflectance`. `material="none"` is a Fresnel factor of 1.

use super::{BsdfFlags, DeltaLobe};
use crate::math::{fresnel_conductor, Color, Vec3};

#[derive(Clone, Copy, Debug)]
pub struct Conductor {
    pub specular_reflectance: Color,
    /// None: a perfect mirror (Mitsuba's material="none").
    pub eta_k: Option<(Color, Color)>,
}

impl Conductor {
    pub fn lobe(&self, wo: Vec3) -> DeltaLobe {
        if wo.z <= 0.0 {
            return DeltaLobe::NONE;
        }
        let f = match self.eta_k {
            None => Color::ONE,
            Some((eta, k)) => fresnel_conductor(wo.z, eta, k),
        };
        DeltaLobe {
            wi: Vec3::new(-wo.x, -wo.y, wo.z),
            weight: self.specular_reflectance * f,
            prob: 1.0,
            eta: 1.0,
            flags: BsdfFlags::DELTA_REFLECTION,
        }
    }
}
