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
        if self.surely_missed(ray, tmax) {
            return None;
        }
        self.solve(ray, tmax)
    }

    /// The double-precision solve of [`Sphere::intersect`].
    #[inline]
    fn solve(&self, ray: &Ray, tmax: f32) -> Option<f32> {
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

    /// A single-precision test that rejects most rays that miss before the double-precision
    /// solve: true only where that solve surely finds no root in (0, tmax). Each test keeps a
    /// margin of 1e-5 of the magnitudes involved, ~30× the f32 rounding error of its terms
    /// (a few ulps, 1.2e-7 each), so it never rejects a ray the solve would hit; the rays it
    /// lets through are solved as before (the image is unchanged).
    #[inline]
    fn surely_missed(&self, ray: &Ray, tmax: f32) -> bool {
        let oc = ray.o - self.center;
        let r2 = self.radius * self.radius;
        let l2 = oc.length_squared();
        let margin = 1e-5 * (l2 + r2);
        if l2 - r2 <= margin {
            // The origin is inside or about on the sphere.
            return false;
        }
        // Outside, moving away: both roots are negative.
        let b = oc.dot(ray.d);
        if b > 1e-5 * oc.abs().dot(ray.d.abs()) {
            return true;
        }
        let a = ray.d.length_squared();
        if a == 0.0 || !a.is_finite() {
            return false;
        }
        // The line passes farther than the radius from the centre.
        let f = oc - ray.d * (b / a);
        let l = l2.sqrt();
        let reach = self.radius + 1e-5 * (l + self.radius);
        if f.length_squared() > reach * reach {
            return true;
        }
        // The nearest point of the sphere is beyond tmax.
        (l - self.radius) * (1.0 - 1e-5) > tmax * a.sqrt() * (1.0 + 1e-5)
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

    /// The single-precision rejection never drops a hit of the double-precision solve: random
    /// rays from inside, outside, on and just off the surface, near-tangent and far away, with
    /// short and infinite tmax, normalised and not.
    #[test]
    fn rejection_never_drops_a_hit() {
        let mut rng = crate::sampler::Sampler::new(7, 1, 0);
        let mut u = || rng.next_1d();
        let (mut rejected, mut hits) = (0, 0);
        for k in 0..400_000 {
            let s = Sphere { center: Vec3::new(u() * 4.0 - 2.0, u() - 0.5, 3.0 * u()), radius: 0.01 + 2.0 * u() };
            let dir = crate::math::square_to_uniform_sphere(Vec2::new(u(), u()));
            let o = match k % 4 {
                // On the surface (a re-projected point), then pushed along its normal a little.
                0 => {
                    let (p, _, n) = s.surface(s.center + dir * s.radius);
                    p + n * (u() - 0.5) * 1e-4 * s.radius
                }
                1 => s.center + dir * s.radius * 3.0 * u(),
                2 => s.center + dir * s.radius * (1.0 + 1e3 * u()),
                _ => s.center + Vec3::new(u() - 0.5, u() - 0.5, u() - 0.5) * 20.0,
            };
            let mut d = crate::math::square_to_uniform_sphere(Vec2::new(u(), u()));
            if k % 3 == 0 {
                // Aim near the silhouette: tangent rays.
                let to = s.center - o;
                let side = to.cross(Vec3::new(0.3, 1.0, 0.1)).normalize_or_zero();
                d = (to + side * s.radius * (0.98 + 0.04 * u())).normalize_or_zero();
            }
            if k % 5 == 0 {
                d *= 0.01 + 10.0 * u();
            }
            let tmax = if k % 2 == 0 { f32::INFINITY } else { 10.0 * u() };
            let ray = Ray::new(o, d);
            let exact = s.solve(&ray, tmax);
            hits += exact.is_some() as u32;
            if s.surely_missed(&ray, tmax) {
                rejected += 1;
                assert!(exact.is_none(), "ray {ray:?} tmax {tmax} hits {s:?} at {exact:?}");
            }
        }
        // The test exercises both outcomes.
        assert!(rejected > 100_000 && hits > 50_000, "{rejected} rejected, {hits} hits");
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
