//! Affine transforms of points, vectors and normals, with the error bound of a transformed
//! point (pbrt-v4 Transform::operator() with error).

use crate::math::{gamma, Mat4, Vec3};

#[derive(Clone, Copy, Debug)]
pub struct Transform {
    pub m: Mat4,
    pub inv: Mat4,
}

impl Default for Transform {
    fn default() -> Self {
        Transform { m: Mat4::IDENTITY, inv: Mat4::IDENTITY }
    }
}

impl Transform {
    pub fn new(m: Mat4) -> Transform {
        Transform { m, inv: m.inverse() }
    }
    pub fn point(&self, p: Vec3) -> Vec3 {
        self.m.transform_point3(p)
    }
    pub fn vector(&self, v: Vec3) -> Vec3 {
        self.m.transform_vector3(v)
    }
    /// Normals transform by the inverse transpose.
    pub fn normal(&self, n: Vec3) -> Vec3 {
        self.inv.transpose().transform_vector3(n)
    }
    /// Whether the transform flips handedness (negative determinant of the linear part).
    pub fn swaps_handedness(&self) -> bool {
        glam::Mat3::from_mat4(self.m).determinant() < 0.0
    }
    /// The transformed point and the error bound of a point `p` that already errs by `e`
    /// (pbrt-v4's Transform of a Point3fi: (γ(3) + 1)·|M|·e + γ(3)·(|M||p| + |t|)).
    pub fn point_with_error(&self, p: Vec3, e: Vec3) -> (Vec3, Vec3) {
        (self.point(p), self.carry_error(e) + self.point_error(p))
    }

    /// An error bound `e` in the source space carried to the target: (γ(3) + 1)·|M|·e.
    pub fn carry_error(&self, e: Vec3) -> Vec3 {
        let m = self.m;
        let prop = |row: usize| {
            let r = m.row(row);
            r.x.abs() * e.x + r.y.abs() * e.y + r.z.abs() * e.z
        };
        Vec3::new(prop(0), prop(1), prop(2)) * (gamma(3) + 1.0)
    }

    /// The error bound of a point transformed by the inverse (γ(3)·(|M⁻¹||p| + |t⁻¹|)).
    pub fn inverse_point_error(&self, p: Vec3) -> Vec3 {
        Transform { m: self.inv, inv: self.m }.point_error(p)
    }

    /// Bounds of the transformed box (its eight corners), padded by their rounding.
    pub fn bounds(&self, b: &crate::accel::Aabb) -> crate::accel::Aabb {
        if b.is_empty() {
            return *b;
        }
        let t = (0..8).fold(crate::accel::Aabb::EMPTY, |acc, i| {
            let c = Vec3::new(
                if i & 1 == 0 { b.min.x } else { b.max.x },
                if i & 2 == 0 { b.min.y } else { b.max.y },
                if i & 4 == 0 { b.min.z } else { b.max.z },
            );
            acc.grow(self.point(c))
        });
        // Padded by the corners' rounding (a box must never cut off what it bounds).
        let pad = t.min.abs().max(t.max.abs()) * gamma(4);
        crate::accel::Aabb { min: t.min - pad, max: t.max + pad }
    }

    /// Error bound of a point transformed by this matrix (pbrt's γ(3) bound).
    pub fn point_error(&self, p: Vec3) -> Vec3 {
        let m = self.m;
        let abs_sum = |row: usize| {
            let r = m.row(row);
            (r.x * p.x).abs() + (r.y * p.y).abs() + (r.z * p.z).abs() + r.w.abs()
        };
        Vec3::new(abs_sum(0), abs_sum(1), abs_sum(2)) * gamma(3)
    }
}
