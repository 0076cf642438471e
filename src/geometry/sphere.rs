//! Analytic spheres. The quadratic is solved in double precision relative to the centre
//! (with the numerically stable discriminant of pbrt-v4 §6.8.5), and hit points are
//! re-projected onto the sphere, so the error bound is a few ulps of the coordinates.

use crate::geometry::Ray;
use crate::math::{gamma, Vec2, Vec3};

#[derive(Clone, Copy, Debug)]
pub struct Sphere {
    pub center: Vec3,
    pub radius: f32,
}

impl Sphere {
    pub fn area(&self) -> f32 {
        4.0 * std::f32::consts::PI * self.radius * self.radius
    }

    /// Nearest t in (0, tmax).
    #[inline]
    pub fn intersect(&self, ray: &Ray, tmax: f32) -> Option<f32> {
        let c = self.center.as_dvec3();
        let o = ray.o.as_dvec3() - c;
        let d = ray.d.as_dvec3();
        let r = self.radius as f64;
        let a = d.length_squared();
        let b = 2.0 * o.dot(d);
        let cc = o.length_squared() - r * r;
        let f = o - d * (o.dot(d) / a);
        let disc = 4.0 * a * (r * r - f.length_squared());
        if disc < 0.0 {
            return None;
        }
        let root = disc.sqrt();
        let q = if b < 0.0 { -0.5 * (b - root) } else { -0.5 * (b + root) };
        let mut t0 = q / a;
        let mut t1 = if q != 0.0 { cc / q } else { t0 };
        if t0 > t1 {
            std::mem::swap(&mut t0, &mut t1);
        }
        let tmax = tmax as f64;
        if t0 > 0.0 && t0 < tmax {
            Some(t0 as f32)
        } else if t1 > 0.0 && t1 < tmax {
            Some(t1 as f32)
        } else {
            None
        }
    }

    /// Mitsuba's parametrisation at outward normal `n`: u = φ/2π, v = θ/π, `n` given in the
    /// sphere's own axes (the shape's `axes`: its to_world's rotation).
    pub fn uv(n: Vec3) -> Vec2 {
        let mut phi = n.y.atan2(n.x);
        if phi < 0.0 {
            phi += 2.0 * std::f32::consts::PI;
        }
        Vec2::new(phi * 0.5 * std::f32::consts::FRAC_1_PI, n.z.clamp(-1.0, 1.0).acos() * std::f32::consts::FRAC_1_PI)
    }

    /// Re-projects a point onto the sphere; returns (p, error bound, outward normal).
    pub fn surface(&self, p: Vec3) -> (Vec3, Vec3, Vec3) {
        let local = (p - self.center).as_dvec3();
        let len = local.length();
        let n = if len > 0.0 { (local / len).as_vec3() } else { Vec3::Z };
        let local = n.as_dvec3() * self.radius as f64;
        let p = (self.center.as_dvec3() + local).as_vec3();
        let err = (local.as_vec3().abs() + p.abs()) * gamma(5);
        (p, err, n)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn mitsuba_parametrisation() {
        let close = |a: Vec2, b: Vec2| (a - b).length() < 1e-6;
        assert!(close(Sphere::uv(Vec3::X), Vec2::new(0.0, 0.5)));
        assert!(close(Sphere::uv(Vec3::Y), Vec2::new(0.25, 0.5)));
        assert!(close(Sphere::uv(-Vec3::Y), Vec2::new(0.75, 0.5)));
        assert!(close(Sphere::uv(Vec3::Z), Vec2::new(0.0, 0.0)));
        assert!((Sphere::uv(-Vec3::Z).y - 1.0).abs() < 1e-6);
    }

    #[test]
    fn inside_and_outside() {
        let s = Sphere { center: Vec3::new(1.0, 2.0, 3.0), radius: 2.0 };
        let r = Ray::new(Vec3::new(1.0, 2.0, -5.0), Vec3::Z);
        assert!((s.intersect(&r, f32::INFINITY).unwrap() - 6.0).abs() < 1e-5);
        let r = Ray::new(Vec3::new(1.0, 2.0, 3.0), Vec3::Z);
        assert!((s.intersect(&r, f32::INFINITY).unwrap() - 2.0).abs() < 1e-5);
        let r = Ray::new(Vec3::new(4.0, 2.0, -5.0), Vec3::Z);
        assert!(s.intersect(&r, f32::INFINITY).is_none());
    }
}
