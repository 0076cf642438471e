//! χ² tests of light sampling against `pdf`, seen from inside, outside and on a sphere,
//! and from points in front of a rectangle; plus E[1/pdf] = subtended solid angle.

use super::*;
use crate::accel::PrimGeom;
use crate::chi2::chi2_sphere;
use crate::geometry::mesh::{RayShear, TriangleMesh};
use crate::geometry::Ray;
use crate::sampler::Sampler;

fn sphere_shape(c: Vec3, r: f32, flip: bool) -> Shape {
    Shape {
        geom: ShapeGeom::Sphere(Sphere { center: c, radius: r }),
        material: 0,
        light: Some(0),
        flip_normals: flip,
        name: "s".into(),
        rect: None,
        axes: None,
        medium: None,
    }
}

fn rect_shape() -> Shape {
    // [-1,1]² in z = 1, front facing −z, slightly non-square and non-uniform triangles.
    let m = TriangleMesh {
        positions: vec![
            Vec3::new(-1.0, -1.0, 1.0),
            Vec3::new(1.5, -1.0, 1.0),
            Vec3::new(1.5, 1.0, 1.0),
            Vec3::new(-1.0, 1.0, 1.0),
        ],
        indices: vec![[0, 2, 1], [0, 3, 2]],
        ..Default::default()
    };
    Shape {
        geom: ShapeGeom::Mesh(m),
        material: 0,
        light: Some(0),
        flip_normals: false,
        name: "r".into(),
        rect: None,
        axes: None,
        medium: None,
    }
}

/// The same rectangle, known as one: sampled by solid angle.
fn rect_shape_solid_angle() -> Shape {
    let mut s = rect_shape();
    s.rect = Some([Vec3::new(-1.0, -1.0, 1.0), Vec3::new(2.5, 0.0, 0.0), Vec3::new(0.0, 2.0, 0.0)]);
    s
}

fn area_light(shape: &Shape) -> Light {
    Light::area(0, shape, Color::ONE)
}

/// The light without its parallelogram: sampled by triangle.
fn by_triangles(mut l: Light) -> Light {
    if let Light::Area { quad, .. } = &mut l {
        *quad = None;
    }
    l
}

fn mesh_shape(positions: Vec<Vec3>, indices: Vec<[u32; 3]>) -> Shape {
    let mut s = rect_shape();
    s.geom = ShapeGeom::Mesh(TriangleMesh { positions, indices, ..Default::default() });
    s
}

/// The light point a direction from p reaches first (for pdf evaluation in the χ² test).
fn first_hit(shape: &Shape, p: Vec3, d: Vec3) -> Option<(Vec3, Vec3)> {
    let ray = Ray::new(p, d);
    let sh = RayShear::new(d);
    match &shape.geom {
        ShapeGeom::Sphere(s) => s.intersect(&ray, f32::INFINITY).map(|t| {
            let (q, _, n) = s.surface(ray.at(t));
            (q, n)
        }),
        ShapeGeom::Mesh(m) => (0..m.indices.len()).find_map(|i| {
            let [a, b, c] = m.triangle(i);
            PrimGeom::Triangle([a, b, c])
                .intersect(&ray, &sh, f32::INFINITY)
                .map(|(t, _)| (ray.at(t), m.face_normal(i)))
        }),
        ShapeGeom::SdfGrid(_) | ShapeGeom::Instanced(..) => None,
    }
}

fn check(shape: Shape, p: Vec3, label: &str) {
    let light = area_light(&shape);
    check_light(shape, light, p, label)
}

fn check_light(shape: Shape, light: Light, p: Vec3, label: &str) {
    let shapes = vec![shape];
    let mut s = Sampler::new(21, 0, 0);
    // Light pdfs are discontinuous at the light's outline, where a midpoint rule misjudges a
    // cell's integral by ~1/sub of it; many small cells with few samples each keep that bias
    // (E·δ² per boundary cell) far below the statistic's noise.
    let r = chi2_sphere(
        50_000,
        64,
        128,
        32,
        |_| light.sample_li(&shapes, &LightCtx::at(p), s.next_2d()).map(|ls| ls.wi),
        |d| match first_hit(&shapes[0], p, d) {
            // From inside a sphere the first hit is the only one; from outside the cone
            // sampler only reaches the near side.
            Some((q, n)) => light.pdf_li(&shapes, &LightCtx::at(p), (q - p).normalize(), Some((q, n))) as f64,
            None => 0.0,
        },
    );
    assert!(r.p_value > 1e-3, "{label}: chi2 {} dof {} p {}", r.statistic, r.dof, r.p_value);
    assert!((r.pdf_integral - 1.0).abs() < 0.02, "{label}: ∫pdf {}", r.pdf_integral);
    // The pdf reported by sample equals pdf() at the sampled point.
    for _ in 0..1000 {
        if let Some(ls) = light.sample_li(&shapes, &LightCtx::at(p), s.next_2d()) {
            let q = light.pdf_li(&shapes, &LightCtx::at(p), (ls.p - p).normalize(), Some((ls.p, ls.n)));
            assert!((q - ls.pdf).abs() <= 1e-3 * q.max(1.0), "{label}: sample pdf {} vs pdf {}", ls.pdf, q);
        }
    }
}

#[test]
fn sphere_from_outside_cone() {
    check(sphere_shape(Vec3::new(0.2, 0.1, 3.0), 1.0, false), Vec3::ZERO, "sphere outside");
    // A distant small sphere exercises the Taylor branch.
    let shapes = vec![sphere_shape(Vec3::new(0.0, 0.0, 100.0), 1.0, false)];
    let light = area_light(&shapes[0]);
    let mut s = Sampler::new(1, 0, 0);
    // E[1/pdf] over samples = solid angle 2π(1 − cos θmax).
    let n = 10_000;
    let mut sum = 0.0f64;
    for _ in 0..n {
        let ls = light.sample_li(&shapes, &LightCtx::at(Vec3::ZERO), s.next_2d()).unwrap();
        sum += 1.0 / ls.pdf as f64;
        assert!(ls.wi.z > 0.9999);
    }
    let exact = 2.0 * std::f64::consts::PI * (1.0 - (1.0 - 1e-4f64).sqrt());
    assert!((sum / n as f64 - exact).abs() < 1e-3 * exact);
}

#[test]
fn sphere_from_inside_area() {
    check(sphere_shape(Vec3::ZERO, 1.0, true), Vec3::new(0.3, -0.2, 0.1), "sphere inside");
}

#[test]
fn sphere_from_its_surface_is_consistent() {
    // A point on the sphere (as in a furnace): sample and pdf must agree it is "inside".
    let shapes = vec![sphere_shape(Vec3::ZERO, 1.0, true)];
    let light = area_light(&shapes[0]);
    let p = Vec3::new(0.6, 0.0, 0.8);
    assert!(!sphere_sees_cone(
        match &shapes[0].geom {
            ShapeGeom::Sphere(s) => s,
            ShapeGeom::Mesh(_) | ShapeGeom::SdfGrid(_) | ShapeGeom::Instanced(..) => unreachable!(),
        },
        p * 1.00001
    ));
    let mut s = Sampler::new(2, 0, 0);
    for _ in 0..1000 {
        if let Some(ls) = light.sample_li(&shapes, &LightCtx::at(p), s.next_2d()) {
            let q = light.pdf_li(&shapes, &LightCtx::at(p), (ls.p - p).normalize(), Some((ls.p, ls.n)));
            assert!((q - ls.pdf).abs() <= 1e-3 * q.max(1.0));
        }
    }
}

#[test]
fn rectangle_by_area() {
    // As a parallelogram, and by triangle.
    assert!(matches!(area_light(&rect_shape()), Light::Area { quad: Some(_), .. }));
    check(rect_shape(), Vec3::new(0.1, 0.3, 0.0), "rectangle");
    check(rect_shape(), Vec3::new(2.5, -0.3, 0.7), "rectangle grazing");
    let by_tri = |p, label| check_light(rect_shape(), by_triangles(area_light(&rect_shape())), p, label);
    by_tri(Vec3::new(0.1, 0.3, 0.0), "rectangle by triangle");
    by_tri(Vec3::new(2.5, -0.3, 0.7), "rectangle by triangle, grazing");
}

#[test]
fn two_triangle_meshes_are_parallelograms_only_when_they_are() {
    let quad = |positions: Vec<Vec3>, indices: Vec<[u32; 3]>| {
        Quad::of_mesh(&TriangleMesh { positions, indices, ..Default::default() })
    };
    let v = |x, y, z| Vec3::new(x, y, z);
    // A sheared parallelogram, its diagonal either way, in any vertex order.
    let sheared = vec![v(0.0, 0.0, 0.0), v(2.0, 0.0, 0.0), v(3.0, 1.0, 0.0), v(1.0, 1.0, 0.0)];
    for idx in [vec![[0, 1, 2], [0, 2, 3]], vec![[1, 2, 3], [1, 3, 0]], vec![[2, 3, 0], [0, 1, 2]]] {
        let q = quad(sheared.clone(), idx.clone()).unwrap_or_else(|| panic!("{idx:?}"));
        // The corners are the mesh's: c, c + ex, c + ey, c + ex + ey.
        for p in [q.c, q.c + q.ex, q.c + q.ey, q.c + q.ex + q.ey] {
            assert!(sheared.iter().any(|s| (*s - p).length() < 1e-6), "{idx:?}: {p}");
        }
        assert!((q.ex.cross(q.ey).length() - 2.0).abs() < 1e-6 && q.n.z.abs() > 0.999);
    }
    // A kite (the diagonals do not bisect each other), a fold (not planar), opposite facing,
    // disjoint triangles, three triangles, and shading normals: not parallelograms.
    let kite = vec![v(0.0, 0.0, 0.0), v(2.0, 0.0, 0.0), v(2.5, 2.5, 0.0), v(0.0, 2.0, 0.0)];
    assert!(quad(kite, vec![[0, 1, 2], [0, 2, 3]]).is_none());
    let fold = vec![v(0.0, 0.0, 0.0), v(1.0, 0.0, 0.0), v(1.0, 1.0, 0.5), v(0.0, 1.0, 0.0)];
    assert!(quad(fold, vec![[0, 1, 3], [1, 2, 3]]).is_none());
    assert!(quad(sheared.clone(), vec![[0, 1, 2], [0, 3, 2]]).is_none());
    let six = vec![
        v(0.0, 0.0, 0.0),
        v(1.0, 0.0, 0.0),
        v(0.0, 1.0, 0.0),
        v(5.0, 0.0, 0.0),
        v(6.0, 0.0, 0.0),
        v(5.0, 1.0, 0.0),
    ];
    assert!(quad(six, vec![[0, 1, 2], [3, 4, 5]]).is_none());
    assert!(quad(sheared.clone(), vec![[0, 1, 2], [0, 2, 3], [0, 1, 3]]).is_none());
    let mut with_normals =
        TriangleMesh { positions: sheared, indices: vec![[0, 1, 2], [0, 2, 3]], ..Default::default() };
    with_normals.normals = vec![Vec3::Z; 4];
    assert!(Quad::of_mesh(&with_normals).is_none());
}

#[test]
fn quads_and_other_two_triangle_meshes_by_area() {
    let v = |x, y, z| Vec3::new(x, y, z);
    // A sheared parallelogram facing −z, in z = 1, sampled as one.
    let sheared = mesh_shape(
        vec![v(-1.0, -1.0, 1.0), v(0.0, 1.0, 1.0), v(2.0, 1.0, 1.0), v(1.0, -1.0, 1.0)],
        vec![[0, 1, 2], [0, 2, 3]],
    );
    assert!(matches!(area_light(&sheared), Light::Area { quad: Some(_), .. }));
    check(sheared, Vec3::new(0.2, 0.1, 0.0), "sheared parallelogram");
    // A kite stays on triangles.
    let kite = mesh_shape(
        vec![v(-1.0, -1.0, 1.0), v(-1.0, 1.0, 1.0), v(2.0, 2.0, 1.0), v(1.0, -1.0, 1.0)],
        vec![[0, 1, 2], [0, 2, 3]],
    );
    assert!(matches!(area_light(&kite), Light::Area { quad: None, .. }));
    check(kite, Vec3::new(0.2, 0.1, 0.0), "kite");
}

#[test]
fn rectangle_by_solid_angle() {
    check(rect_shape_solid_angle(), Vec3::new(0.1, 0.3, 0.0), "rectangle solid angle");
    check(rect_shape_solid_angle(), Vec3::new(2.5, -0.3, 0.7), "rectangle solid angle grazing");
    check(rect_shape_solid_angle(), Vec3::new(0.2, 0.1, 2.0), "rectangle solid angle from behind");
    // E[1/pdf] is the solid angle itself for every sample.
    let shapes = vec![rect_shape_solid_angle()];
    let light = area_light(&shapes[0]);
    let ls = light.sample_li(&shapes, &LightCtx::at(Vec3::new(0.1, 0.3, 0.0)), Vec2::new(0.3, 0.6)).unwrap();
    let q = super::sphquad::SphQuad::new(
        Vec3::new(-1.0, -1.0, 1.0).as_dvec3(),
        Vec3::new(2.5, 0.0, 0.0).as_dvec3(),
        Vec3::new(0.0, 2.0, 0.0).as_dvec3(),
        Vec3::new(0.1, 0.3, 0.0).as_dvec3(),
    )
    .unwrap();
    assert!((1.0 / ls.pdf as f64 - q.s).abs() < 1e-4 * q.s);
}

#[test]
fn environment_uniform() {
    let shapes: Vec<Shape> = vec![];
    let light = Light::Constant { radiance: Color::ONE };
    let mut s = Sampler::new(3, 0, 0);
    let r = chi2_sphere(
        100_000,
        10,
        20,
        8,
        |_| light.sample_li(&shapes, &LightCtx::at(Vec3::ZERO), s.next_2d()).map(|l| l.wi),
        |_| INV_4PI as f64,
    );
    assert!(r.p_value > 1e-3);
}
