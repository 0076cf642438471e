//! Uniform sampling of the solid angle subtended by a rectangle (Ureña, Fajardo and King,
//! "An Area-Preserving Parametrization for Spherical Rectangles", EGSR 2013). The pdf is
//! 1/S, S the rectangle's solid angle. Computed in double precision; `new` returns None when
//! the solid angle is degenerate (reference point in the rectangle's plane, or S tiny),
//! and then the caller samples by area. `sample` and `pdf` share `new`, so they agree.

use glam::DVec3;
use std::f64::consts::PI;

pub struct SphQuad {
    o: DVec3,
    x: DVec3,
    y: DVec3,
    z: DVec3,
    z0: f64,
    x0: f64,
    y0: f64,
    x1: f64,
    y1: f64,
    b0: f64,
    b1: f64,
    k: f64,
    /// Solid angle.
    pub s: f64,
}

impl SphQuad {
    /// Rectangle with corner `c` and orthogonal edges `ex`, `ey`, seen from `o`.
    pub fn new(c: DVec3, ex: DVec3, ey: DVec3, o: DVec3) -> Option<SphQuad> {
        let (exl, eyl) = (ex.length(), ey.length());
        let x = ex / exl;
        let y = ey / eyl;
        let mut z = x.cross(y);
        let d = c - o;
        let mut z0 = d.dot(z);
        if z0 > 0.0 {
            z = -z;
            z0 = -z0;
        }
        if z0.abs() < 1e-6 * exl.max(eyl) {
            return None;
        }
        let x0 = d.dot(x);
        let y0 = d.dot(y);
        let (x1, y1) = (x0 + exl, y0 + eyl);
        let v00 = DVec3::new(x0, y0, z0);
        let v01 = DVec3::new(x0, y1, z0);
        let v10 = DVec3::new(x1, y0, z0);
        let v11 = DVec3::new(x1, y1, z0);
        let n0 = v00.cross(v10).normalize();
        let n1 = v10.cross(v11).normalize();
        let n2 = v11.cross(v01).normalize();
        let n3 = v01.cross(v00).normalize();
        let ang = |a: DVec3, b: DVec3| (-a.dot(b)).clamp(-1.0, 1.0).acos();
        let (g0, g1, g2, g3) = (ang(n0, n1), ang(n1, n2), ang(n2, n3), ang(n3, n0));
        let k = 2.0 * PI - g2 - g3;
        let s = g0 + g1 - k;
        if s.is_nan() || s <= 1e-7 || !s.is_finite() {
            return None;
        }
        Some(SphQuad { o, x, y, z, z0, x0, y0, x1, y1, b0: n0.z, b1: n2.z, k, s })
    }

    /// The point on the rectangle for (u, v) ∈ [0,1)², uniform in solid angle.
    pub fn sample(&self, u: f64, v: f64) -> DVec3 {
        let au = u * self.s + self.k;
        let fu = (au.cos() * self.b0 - self.b1) / au.sin();
        let cu = ((fu * fu + self.b0 * self.b0).sqrt().recip()).copysign(fu).clamp(-1.0, 1.0);
        let xu = (-(cu * self.z0) / (1.0 - cu * cu).max(1e-300).sqrt()).clamp(self.x0, self.x1);
        let d = (xu * xu + self.z0 * self.z0).sqrt();
        let h0 = self.y0 / (d * d + self.y0 * self.y0).sqrt();
        let h1 = self.y1 / (d * d + self.y1 * self.y1).sqrt();
        let hv = h0 + v * (h1 - h0);
        let hv2 = hv * hv;
        let yv = if hv2 < 1.0 - 1e-12 { (hv * d / (1.0 - hv2).sqrt()).clamp(self.y0, self.y1) } else { self.y1 };
        self.o + self.x * xu + self.y * yv + self.z * self.z0
    }
}
