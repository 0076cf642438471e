//! Every backend equals brute force: on random and degenerate triangles, spheres, an SDF
//! grid and instances of a group of them (moved, stretched, mirrored), the nearest hit has the same t, its (shape, primitive) really is hit at that t, and
//! occlusion agrees. Add a backend to `BACKENDS` and it is checked the same way.

use super::*;
use crate::geometry::mesh::TriangleMesh;
use crate::geometry::shape::{Group, Instance};
use crate::geometry::transform::Transform;
use crate::math::Vec3;
use crate::sampler::Sampler;

const BACKENDS: &[AccelKind] =
    if AccelKind::EMBREE { &[AccelKind::Bvh, AccelKind::Embree, AccelKind::EmbreeFast] } else { &[AccelKind::Bvh] };

/// A shape of material 0 with no light, medium or name.
fn plain(geom: ShapeGeom) -> Shape {
    Shape {
        geom,
        material: 0,
        light: None,
        flip_normals: false,
        name: String::new(),
        rect: None,
        axes: None,
        medium: None,
    }
}

/// One mesh of (possibly degenerate) triangles and one shape per sphere.
fn random_scene(seed: u64, n: usize, degenerate: bool) -> Vec<Shape> {
    let mut s = Sampler::new(seed, 0, 0);
    let v = |s: &mut Sampler| Vec3::new(s.next_1d(), s.next_1d(), s.next_1d()) * 4.0 - 2.0;
    let mut mesh = TriangleMesh::default();
    let mut shapes = Vec::new();
    let tri = |m: &mut TriangleMesh, t: [Vec3; 3]| {
        let b = m.positions.len() as u32;
        m.positions.extend(t);
        m.indices.push([b, b + 1, b + 2]);
    };
    for i in 0..n {
        let a = v(&mut s);
        if i % 17 == 0 {
            let sp = Sphere { center: a, radius: 0.05 + 0.2 * s.next_1d() };
            shapes.push(plain(ShapeGeom::Sphere(sp)));
        } else if degenerate && i % 5 == 0 {
            // Zero-area triangles: a repeated vertex or collinear points.
            let b = v(&mut s);
            if i % 2 == 0 {
                tri(&mut mesh, [a, a, b]);
            } else {
                tri(&mut mesh, [a, (a + b) * 0.5, b]);
            }
        } else if degenerate && i % 7 == 0 {
            // Many triangles sharing one centroid.
            tri(&mut mesh, [Vec3::ZERO, Vec3::X, Vec3::Y]);
        } else {
            let b = a + (v(&mut s) * 0.2);
            let c = a + (v(&mut s) * 0.2);
            tri(&mut mesh, [a, b, c]);
        }
    }
    if !mesh.indices.is_empty() {
        shapes.insert(0, plain(ShapeGeom::Mesh(mesh)));
    }
    // An SDF grid (a sampled sphere, under a rotating and scaling to_world) among them.
    let n = 12u32;
    let data = (0..n * n * n)
        .map(|i| {
            let p = Vec3::new((i % n) as f32, (i / n % n) as f32, (i / (n * n)) as f32) / (n - 1) as f32;
            (p - Vec3::splat(0.5)).length() - 0.35
        })
        .collect();
    let m = crate::math::Mat4::from_translation(v(&mut s))
        * crate::math::Mat4::from_rotation_x(0.6)
        * crate::math::Mat4::from_scale(Vec3::new(1.5, 1.0, 1.2));
    let grid =
        crate::geometry::sdfgrid::SdfGrid::new([n; 3], data, crate::geometry::transform::Transform::new(m), true);
    let grid = std::sync::Arc::new(grid.unwrap());
    shapes.push(plain(ShapeGeom::SdfGrid(grid.clone())));
    // A shape group (a few triangles, a sphere, the grid) and three instances of it: moved,
    // rotated and stretched, and mirrored.
    let mut tris = TriangleMesh::default();
    for _ in 0..20 {
        let a = v(&mut s) * 0.5;
        tri(&mut tris, [a, a + v(&mut s) * 0.2, a + v(&mut s) * 0.2]);
    }
    let group = std::sync::Arc::new(Group::new(vec![
        ShapeGeom::Mesh(tris),
        ShapeGeom::Sphere(Sphere { center: Vec3::new(0.3, -0.2, 0.1), radius: 0.25 }),
        ShapeGeom::SdfGrid(grid),
    ]));
    use crate::math::Mat4;
    for m in [
        Mat4::from_translation(v(&mut s)),
        Mat4::from_translation(v(&mut s)) * Mat4::from_rotation_y(0.8) * Mat4::from_scale(Vec3::new(1.7, 0.6, 1.0)),
        Mat4::from_translation(v(&mut s)) * Mat4::from_scale(Vec3::new(-1.0, 1.0, 1.0)),
    ] {
        let inst = std::sync::Arc::new(Instance { group: group.clone(), to_world: Transform::new(m) });
        for k in 0..3 {
            shapes.push(plain(ShapeGeom::Instanced(inst.clone(), k)));
        }
    }
    shapes
}

fn prim_t(shapes: &[Shape], h: &Hit, ray: &Ray) -> Option<f32> {
    geom_t(&shapes[h.shape as usize].geom, h.prim, ray)
}

/// Where `ray` meets primitive `prim` of `geom` (an instance's member in its space).
fn geom_t(geom: &ShapeGeom, prim: u32, ray: &Ray) -> Option<f32> {
    let sh = RayShear::new(ray.d);
    let g = match geom {
        ShapeGeom::Mesh(m) => PrimGeom::Triangle(m.triangle(prim as usize)),
        ShapeGeom::Sphere(s) => PrimGeom::Sphere(*s),
        ShapeGeom::SdfGrid(g) => return g.intersect_voxel(ray, prim, f32::INFINITY),
        ShapeGeom::Instanced(inst, k) => {
            return geom_t(&inst.group.members[*k as usize], prim, &ray_to_local(&inst.to_world, ray))
        }
    };
    g.intersect(ray, &sh, f32::INFINITY).map(|(t, _)| t)
}

fn check(shapes: Vec<Shape>, seed: u64) {
    let brute = build(AccelKind::BruteForce, &shapes).0;
    for &kind in BACKENDS {
        let (accel, used, _) = build(kind, &shapes);
        assert_eq!(used, kind);
        let mut s = Sampler::new(seed, 1, 0);
        for i in 0..4000 {
            let o = Vec3::new(s.next_1d(), s.next_1d(), s.next_1d()) * 6.0 - 3.0;
            let mut d = Vec3::new(s.next_1d(), s.next_1d(), s.next_1d()) * 2.0 - 1.0;
            if i % 10 == 0 {
                d = Vec3::new(0.0, 0.0, d.z.signum()); // axis-aligned rays: infinite inverse components
            }
            let ray = Ray::new(o, d);
            let tmax = if i % 3 == 0 { 2.0 } else { f32::INFINITY };
            let a = accel.intersect(&ray, tmax);
            let b = brute.intersect(&ray, tmax);
            match (a, b) {
                (None, None) => {}
                (Some(a), Some(b)) if matches!(kind, AccelKind::Embree | AccelKind::EmbreeFast) => {
                    // Embree's own triangle test rounds differently: t to a few ulps, and the
                    // primitive it names is hit there by roulette's test too. In an instance
                    // it also moves the ray into the instance's space itself (its own inverse
                    // of to_world): that rounding moves the hit along the surface's normal by
                    // ~10⁻⁷ relative, so along a grazing ray by that over |cos θ|.
                    let slack = match &shapes[a.shape as usize].geom {
                        ShapeGeom::Instanced(..) => {
                            let si =
                                shapes[a.shape as usize].interaction(a.shape, a.prim, a.uv, &ray, a.t, false, false);
                            1.0 / si.ng.dot(ray.d.normalize()).abs().max(1e-3)
                        }
                        _ => 1.0,
                    };
                    let close = |x: f32, y: f32| (x - y).abs() <= 1e-5 * slack * x.abs().max(1.0);
                    assert!(close(a.t, b.t), "{kind:?} ray {i}: nearest t {} vs brute force {}", a.t, b.t);
                    let t = prim_t(&shapes, &a, &ray);
                    assert!(t.is_some_and(|t| close(t, a.t)), "{kind:?} ray {i}: wrong primitive reported");
                    let ok_uv = a.uv.x >= -1e-6 && a.uv.y >= -1e-6 && a.uv.x + a.uv.y <= 1.0 + 1e-6;
                    assert!(ok_uv, "{kind:?} ray {i}: barycentrics {:?}", a.uv);
                    if a.shape == b.shape
                        && a.prim == b.prim
                        && matches!(shapes[a.shape as usize].geom, ShapeGeom::Mesh(_) | ShapeGeom::Instanced(_, 0))
                    {
                        assert!((a.uv - b.uv).abs().max_element() < 1e-4, "{kind:?} ray {i}: {:?} vs {:?}", a.uv, b.uv);
                    }
                }
                (Some(a), Some(b)) => {
                    assert_eq!(a.t, b.t, "{kind:?} ray {i}: different nearest t");
                    assert_eq!(prim_t(&shapes, &a, &ray), Some(a.t), "{kind:?} ray {i}: wrong primitive reported");
                }
                _ => panic!("{kind:?} ray {i}: {:?} vs brute force {:?}", a, b),
            }
            assert_eq!(accel.occluded(&ray, tmax), brute.occluded(&ray, tmax), "{kind:?} ray {i}");
        }
    }
}

#[test]
fn embree_is_built_where_required() {
    // CI installs Embree and sets ROULETTE_REQUIRE_EMBREE=1: a build that silently lost it
    // (build.rs not finding the library) fails here instead of testing the BVH twice.
    if std::env::var("ROULETTE_REQUIRE_EMBREE").is_ok_and(|v| v == "1") {
        assert!(
            std::hint::black_box(AccelKind::EMBREE),
            "ROULETTE_REQUIRE_EMBREE=1 but this build has no Embree backend"
        );
    }
    assert_eq!("bvh".parse::<AccelKind>(), Ok(AccelKind::Bvh));
    assert_eq!("embree".parse::<AccelKind>().is_ok(), AccelKind::EMBREE);
    assert!("kd-tree".parse::<AccelKind>().is_err());
    assert_eq!("auto".parse::<AccelKind>(), Ok(AccelKind::Auto));
}

/// `auto` (the default) is the BVH below the threshold and robust Embree from it (the BVH
/// at any size without Embree), and `build` reports the backend it chose, never `auto`.
#[test]
fn auto_picks_by_triangle_count() {
    let n = AccelKind::AUTO_BVH_BELOW;
    assert_eq!(AccelKind::Auto.resolve(0), AccelKind::Bvh);
    assert_eq!(AccelKind::Auto.resolve(n - 1), AccelKind::Bvh);
    let large = if AccelKind::EMBREE { AccelKind::Embree } else { AccelKind::Bvh };
    assert_eq!(AccelKind::Auto.resolve(n), large);
    assert_eq!(AccelKind::Auto.resolve(usize::MAX), large);
    for k in [AccelKind::Bvh, AccelKind::BruteForce] {
        assert_eq!(k.resolve(0), k);
        assert_eq!(k.resolve(usize::MAX), k);
    }
    if AccelKind::EMBREE {
        assert_eq!(AccelKind::EmbreeFast.resolve(0), AccelKind::EmbreeFast);
    }
    // Built over shapes (random scenes of 600 and 3000 primitives: spheres, triangles and
    // instances of them), by the triangles they hold.
    for (prims, want) in [(600, AccelKind::Bvh), (3000, large)] {
        let shapes = random_scene(7, prims, false);
        let tris = shapes.iter().map(|s| s.geom.triangle_count()).sum::<usize>();
        assert_eq!(tris < n, prims == 600, "{tris} triangles");
        assert_eq!(build(AccelKind::Auto, &shapes).1, want, "{tris} triangles");
    }
}

#[test]
fn equals_brute_force_random() {
    check(random_scene(1, 3000, false), 2);
}

#[test]
fn equals_brute_force_degenerate() {
    check(random_scene(3, 3000, true), 4);
}

#[test]
fn rays_from_a_surface_point_do_not_hit_it_at_zero() {
    // A spawned ray's origin can lie exactly on its surface: a coordinate 0 has no rounding
    // error, so a floor at y = 0 gets no offset. Every backend must then report what lies
    // beyond (the ceiling at y = 1), not the floor at t = 0 (which Embree's closed interval
    // would give, and which once read as a miss made 77% of the paths of Veach's door leak).
    let mut m = TriangleMesh::default();
    for y in [0.0f32, 1.0] {
        let b = m.positions.len() as u32;
        m.positions.extend([Vec3::new(-100.0, y, -100.0), Vec3::new(100.0, y, -100.0), Vec3::new(0.0, y, 100.0)]);
        m.indices.push([b, b + 1, b + 2]);
    }
    let shapes = vec![plain(ShapeGeom::Mesh(m))];
    let mut s = Sampler::new(11, 0, 0);
    for &kind in BACKENDS.iter().chain([AccelKind::BruteForce].iter()) {
        let accel = build(kind, &shapes).0;
        for i in 0..200 {
            let o = Vec3::new(s.next_1d() * 2.0 - 1.0, 0.0, s.next_1d() * 2.0 - 1.0);
            let d = Vec3::new(s.next_1d() - 0.5, 0.2 + s.next_1d(), s.next_1d() - 0.5).normalize();
            let h = accel.intersect(&Ray::new(o, d), f32::INFINITY);
            assert!(h.is_some_and(|h| h.prim == 1 && (h.t * d.y - 1.0).abs() < 1e-5), "{kind:?} ray {i}: {h:?}");
            assert!(!accel.occluded(&Ray::new(o, d), 0.5 / d.y), "{kind:?} ray {i}: occluded by its own floor");
            assert!(accel.occluded(&Ray::new(o, d), 2.0 / d.y), "{kind:?} ray {i}: the ceiling is missed");
        }
    }
}

#[test]
fn rays_aimed_at_shared_edges_leak_only_through_embree() {
    // A closed box of 6 × 2 × 12² triangles (in-plane jittered grids: edges in every
    // direction), rays from inside aimed at points on its triangles' edges. roulette's own
    // triangle test is watertight and its BVH's slab test conservative: the BVH and brute
    // force find a wall for every ray (the BVH let 33 of these through before its slabs' far
    // t was widened as pbrt-v4 widens it). Embree in its robust mode let 3 of 6 million such
    // rays through in bench/embree_leaks.cpp (12 to 12.6 M triangles; 0.2–3% of rays aimed at
    // vertices), and without it (`embree-fast`) 6% (20–26% at vertices): here the robust mode
    // must let far fewer through, which also says that the two kinds are the two modes.
    let n = 12;
    let mut m = TriangleMesh::default();
    let mut s = Sampler::new(21, 0, 0);
    for face in 0..6 {
        let (axis, side) = (face / 2, if face % 2 == 0 { -1.0 } else { 1.0 });
        let base = m.positions.len() as u32;
        for i in 0..=n {
            for j in 0..=n {
                // Inner vertices only: the border's are shared with the next face.
                let inner = i > 0 && i < n && j > 0 && j < n;
                let mut jitter = || if inner { (s.next_1d() - 0.5) * 0.8 } else { 0.0 };
                let (a, b) = ((i as f32 + jitter()) / n as f32, (j as f32 + jitter()) / n as f32);
                let mut p = [0.0; 3];
                p[axis] = side;
                p[(axis + 1) % 3] = 2.0 * a - 1.0;
                p[(axis + 2) % 3] = 2.0 * b - 1.0;
                m.positions.push(Vec3::from(p));
            }
        }
        let at = |i: usize, j: usize| base + (i * (n + 1) + j) as u32;
        for i in 0..n {
            for j in 0..n {
                m.indices.push([at(i, j), at(i + 1, j), at(i + 1, j + 1)]);
                m.indices.push([at(i, j), at(i + 1, j + 1), at(i, j + 1)]);
            }
        }
    }
    let tris: Vec<[Vec3; 3]> = (0..m.indices.len()).map(|t| m.triangle(t)).collect();
    let shapes = vec![plain(ShapeGeom::Mesh(m))];
    let rays = 20000;
    let leaks = |kind: AccelKind| {
        let accel = build(kind, &shapes).0;
        let mut s = Sampler::new(22, 0, 0);
        let mut leaks = 0;
        for _ in 0..rays {
            let o = Vec3::new(s.next_1d(), s.next_1d(), s.next_1d()) * 1.8 - 0.9;
            let t = &tris[((s.next_1d() * tris.len() as f32) as usize).min(tris.len() - 1)];
            let e = ((s.next_1d() * 3.0) as usize).min(2);
            let target = t[e] + (t[(e + 1) % 3] - t[e]) * (0.01 + 0.98 * s.next_1d());
            let ray = Ray::new(o, target - o);
            if accel.intersect(&ray, f32::INFINITY).is_none() || !accel.occluded(&ray, f32::INFINITY) {
                leaks += 1;
            }
        }
        leaks
    };
    for kind in [AccelKind::Bvh, AccelKind::BruteForce] {
        assert_eq!(leaks(kind), 0, "{kind:?}: rays aimed at shared edges left the closed box");
    }
    if AccelKind::EMBREE {
        let (robust, fast) = (leaks(AccelKind::Embree), leaks(AccelKind::EmbreeFast));
        assert!(4 * robust < fast, "embree lets {robust} of {rays} rays through, embree-fast {fast}");
    }
}

#[test]
fn small_and_empty() {
    check(random_scene(5, 1, false), 6);
    check(random_scene(7, 3, true), 8);
    for &kind in BACKENDS {
        let empty = build(kind, &[]).0;
        assert!(empty.intersect(&Ray::new(Vec3::ZERO, Vec3::X), f32::INFINITY).is_none());
    }
}

#[test]
fn rays_that_are_not_rays_hit_nothing_and_see_no_light() {
    // A NaN direction once reached Embree from a GGX sample at the edge of the visible disk
    // (fixed in microfacet.rs) and aborted the process on its assertion: every backend must
    // take such a ray without crashing, finding no hit (Embree: none; the BVH's slab tests
    // fail on NaN).
    let shapes = random_scene(3, 40, false);
    for &kind in BACKENDS {
        let accel = build(kind, &shapes).0;
        for (o, d, t) in [
            (Vec3::ZERO, Vec3::splat(f32::NAN), f32::INFINITY),
            (Vec3::new(f32::NAN, 0.0, 0.0), Vec3::X, f32::INFINITY),
            (Vec3::ZERO, Vec3::new(f32::INFINITY, 0.0, 0.0), 1.0),
            (Vec3::ZERO, Vec3::X, f32::NAN),
        ] {
            let r = Ray { o, d };
            assert!(accel.intersect(&r, t).is_none(), "{kind:?}: {o} {d} {t}");
            assert!(accel.occluded(&r, t), "{kind:?}: light arrives along {o} {d} {t}");
        }
    }
}
