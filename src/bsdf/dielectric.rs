//! Smooth dielectric interface (Mitsuba's `dielectric`) and the thin slab (`thindielectric`).
//!
//! Dielectric: reflection with the exact Fresnel term F, refraction with 1 − F. Sampling picks
//! reflection with probability F. In radiance transport the refracted weight is scaled by
//! 1/η² (radiance is compressed entering a denser medium); the sample reports η so that the
//! integrator can keep the η² product that throughput-based roulette corrects for.
//!
//! Thin dielectric: the infinite series of internal reflections of a parallel slab gives
//! R = F + (1−F)²F/(1−F²) = 2F/(1+F), T = 1 − R, with the transmitted ray undeflected.

use super::{BsdfFlags, DeltaLobe};
use crate::math::{fresnel_dielectric, Color, Vec3};

#[derive(Clone, Copy, Debug)]
pub struct Dielectric {
    /// int_ior / ext_ior.
    pub eta: f32,
    pub specular_reflectance: Color,
    pub specular_transmittance: Color,
}

impl Dielectric {
    /// [reflection, refraction], each with its selection probability (F, 1 − F).
    pub fn lobes(&self, wo: Vec3) -> [DeltaLobe; 2] {
        let (f, cos_t, eta_it, eta_ti) = fresnel_dielectric(wo.z, self.eta);
        let refl = DeltaLobe {
            wi: Vec3::new(-wo.x, -wo.y, wo.z),
            weight: self.specular_reflectance * f,
            prob: f,
            eta: 1.0,
            flags: BsdfFlags::DELTA_REFLECTION,
        };
        let t = 1.0 - f;
        let refr = if t > 0.0 {
            DeltaLobe {
                wi: Vec3::new(-eta_ti * wo.x, -eta_ti * wo.y, cos_t),
                weight: self.specular_transmittance * (t * eta_ti * eta_ti),
                prob: t,
                eta: eta_it,
                flags: BsdfFlags::DELTA_TRANSMISSION,
            }
        } else {
            DeltaLobe::NONE
        };
        [refl, refr]
    }
}

#[derive(Clone, Copy, Debug)]
pub struct ThinDielectric {
    pub eta: f32,
    pub specular_reflectance: Color,
    pub specular_transmittance: Color,
}

impl ThinDielectric {
    pub fn lobes(&self, wo: Vec3) -> [DeltaLobe; 2] {
        let (mut r, _, _, _) = fresnel_dielectric(wo.z.abs(), self.eta);
        if r < 1.0 {
            r = 2.0 * r / (1.0 + r);
        }
        let t = 1.0 - r;
        [
            DeltaLobe {
                wi: Vec3::new(-wo.x, -wo.y, wo.z),
                weight: self.specular_reflectance * r,
                prob: r,
                eta: 1.0,
                flags: BsdfFlags::DELTA_REFLECTION,
            },
            DeltaLobe {
                wi: -wo,
                weight: self.specular_transmittance * t,
                prob: t,
                eta: 1.0,
                flags: BsdfFlags::DELTA_TRANSMISSION,
            },
        ]
    }
}
