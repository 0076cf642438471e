//! A bounding volume hierarchy: binned surface-area-heuristic build (12 bins on the centroid
//! axis of largest extent; Wald 2007), built in parallel with rayon as a binary tree, then
//! collapsed into 4-wide nodes whose four boxes one SSE slab test checks, traversed
//! nearest child first with a small stack. Leaves hold up to four triangles, side by side
//! for one SSE watertight test (`mesh::intersect_triangles4`), where the SAH with that cost
//! (one test per four) prefers them to a split; other primitives keep a leaf each.
//! The slab test widens the far t of the slabs and tmax by 1 + 2γ(3) so that floating-point
//! error never culls a box the ray really enters (pbrt-v4 Bounds3::IntersectP).

use super::{distinct_groups, group_primitives, instances, primitives, ray_to_local, Aabb, Accel, Grids, PrimGeom};
use crate::geometry::mesh::{intersect_triangles4, RayShear, Triangles4};
use crate::geometry::shape::Shape;
use crate::geometry::transform::Transform;
use crate::geometry::{Hit, Ray};
use crate::math::{gamma, Vec2, Vec3};
use std::sync::Arc;

#[derive(Clone, Copy, Debug)]
#[repr(C)]
struct Node {
    min: [f32; 3],
    /// Leaf: first primitive slot. Interior: index of the second child (the first is next).
    offset: u32,
    max: [f32; 3],
    /// Number of primitives; 0 for an interior node.
    count: u16,
    axis: u16,
}

pub struct Bvh {
    wide: Vec<WideNode>,
    /// The leaves whose primitives are all triangles, their vertices side by side for one
    /// SSE test of all of them: a leaf child with [`TRIANGLES`] set in its count names one.
    tris: Vec<LeafTriangles>,
    /// Primitive geometry of the other leaves, in leaf order.
    geom: Vec<PrimGeom>,
    /// Their slots → (shape, primitive within the shape).
    order: Vec<(u32, u32)>,
    /// The SDF grids the primitives point at.
    _grids: Grids,
    /// The instances that [`PrimGeom::Instance`] primitives index: each traced through its
    /// group's own BVH (shared by the group's instances), the ray moved into its space.
    instances: Vec<BvhInstance>,
}

/// A leaf's triangles for [`intersect_triangles4`], and what each lane is (shape, primitive).
struct LeafTriangles {
    v: Triangles4,
    ids: [(u32, u32); 4],
}

/// Set in a leaf child's count when its child index names a [`LeafTriangles`].
const TRIANGLES: u32 = 1 << 31;

struct BvhInstance {
    /// The shape index of the instance's first member.
    base: u32,
    to_world: Transform,
    blas: Arc<Bvh>,
}

const BINS: usize = 12;
const MAX_LEAF: usize = 4;
const PARALLEL_THRESHOLD: usize = 8192;
const MAX_SAH_DEPTH: u32 = 64;
/// Pending subtrees: a visit pushes at most three, and the 4-wide tree is no deeper than the
/// binary one (at most MAX_SAH_DEPTH levels of SAH splits, then at most 32 of median splits).
const STACK: usize = 3 * (MAX_SAH_DEPTH as usize + 33);

struct BuildPrim {
    bounds: Aabb,
    centroid: Vec3,
    index: u32,
    /// Triangles share leaves (four to a SIMD test); other primitives keep their own box.
    triangle: bool,
}

impl Bvh {
    /// Builds over every primitive of `shapes`: a two-level hierarchy where shapes are
    /// instanced (one BVH per shape group, and the instances as primitives of the top).
    pub fn build(shapes: &[Shape]) -> Bvh {
        let (mut prims, mut ids) = primitives(shapes);
        let inst = instances(shapes);
        let (groups, which) = distinct_groups(&inst);
        let blas: Vec<Arc<Bvh>> = groups
            .iter()
            .map(|g| {
                let (p, i) = group_primitives(g);
                Arc::new(Self::build_prims(&p, &i, Grids(Vec::new()), &[]))
            })
            .collect();
        let mut bounds = Vec::with_capacity(inst.len());
        let mut instances = Vec::with_capacity(inst.len());
        for (k, ((base, i), g)) in inst.iter().zip(which).enumerate() {
            let local = groups[g].bounds.iter().fold(Aabb::EMPTY, |b, m| b.union(m));
            bounds.push(i.to_world.bounds(&local));
            prims.push(PrimGeom::Instance(k as u32));
            ids.push((*base, 0));
            instances.push(BvhInstance { base: *base, to_world: i.to_world, blas: blas[g].clone() });
        }
        let mut bvh = Self::build_prims(&prims, &ids, Grids::of(shapes), &bounds);
        bvh.instances = instances;
        bvh
    }

    /// `instance_bounds[k]`: the world bounds of `PrimGeom::Instance(k)`.
    fn build_prims(prims: &[PrimGeom], ids: &[(u32, u32)], grids: Grids, instance_bounds: &[Aabb]) -> Bvh {
        let mut bp: Vec<BuildPrim> = prims
            .iter()
            .enumerate()
            .map(|(i, p)| {
                let b = match p {
                    PrimGeom::Instance(k) => instance_bounds[*k as usize],
                    _ => p.bounds(),
                };
                BuildPrim {
                    bounds: b,
                    centroid: b.centroid(),
                    index: i as u32,
                    triangle: matches!(p, PrimGeom::Triangle(_)),
                }
            })
            .collect();
        let nodes = if bp.is_empty() { Vec::new() } else { build_rec(&mut bp, 0, 0) };
        let order: Vec<(u32, u32)> = bp.iter().map(|p| ids[p.index as usize]).collect();
        let geom: Vec<PrimGeom> = bp.iter().map(|p| prims[p.index as usize]).collect();
        let mut wide = widen(&nodes);
        let (tris, geom, order) = gather_triangles(&mut wide, &geom, &order);
        Bvh { wide, tris, geom, order, _grids: grids, instances: Vec::new() }
    }

    /// Bytes used by nodes and primitive copies.
    pub fn memory_bytes(&self) -> usize {
        let mut groups: Vec<&Arc<Bvh>> = Vec::new();
        for i in &self.instances {
            if !groups.iter().any(|g| Arc::ptr_eq(g, &i.blas)) {
                groups.push(&i.blas);
            }
        }
        self.wide.len() * std::mem::size_of::<WideNode>()
            + self.tris.len() * std::mem::size_of::<LeafTriangles>()
            + self.geom.len() * std::mem::size_of::<PrimGeom>()
            + self.order.len() * 8
            + self.instances.len() * std::mem::size_of::<BvhInstance>()
            + groups.iter().map(|g| g.memory_bytes()).sum::<usize>()
    }

    #[inline]
    fn traverse<const ANY: bool>(&self, ray: &Ray, tmax: f32) -> Option<Hit> {
        if self.wide.is_empty() {
            return None;
        }
        let sh = RayShear::new(ray.d);
        let inv = Vec3::ONE / ray.d;
        let o = ray.o.to_array();
        // The side of each axis whose planes the ray meets first: the lower ones where the
        // direction's component is positive (or +0), the upper ones where it is negative.
        let near = [inv.x.is_sign_negative(), inv.y.is_sign_negative(), inv.z.is_sign_negative()].map(usize::from);
        let inv = inv.to_array();
        let mut tmax = tmax;
        let mut best: Option<Hit> = None;
        let mut stack = [std::mem::MaybeUninit::<(u32, f32)>::uninit(); STACK];
        let mut sp = 0usize;
        let mut idx = 0u32;
        let widen = 1.0 + 2.0 * gamma(3);
        // A hit found: the answer for an any-hit query, else the nearest so far.
        macro_rules! found {
            ($hit:expr) => {{
                let hit: Hit = $hit;
                if ANY {
                    return Some(hit);
                }
                tmax = hit.t;
                best = Some(hit);
            }};
        }
        loop {
            let n = &self.wide[idx as usize];
            let (tn, mut mask) = slab4(n, o, inv, near, tmax * widen, widen);
            // Leaf children are tested at once; interior ones gathered to be visited nearest
            // first.
            let mut kids = [(0u32, 0f32); 4];
            let mut nk = 0usize;
            while mask != 0 {
                let k = mask.trailing_zeros() as usize;
                mask &= mask - 1;
                if n.count[k] == 0 {
                    kids[nk] = (n.child[k], tn[k]);
                    nk += 1;
                    continue;
                }
                if n.count[k] & TRIANGLES != 0 {
                    let q = &self.tris[n.child[k] as usize];
                    let count = (n.count[k] & !TRIANGLES) as usize;
                    if let Some((lane, t, b1, b2)) = intersect_triangles4(ray, &sh, tmax, &q.v, count) {
                        let (shape, prim) = q.ids[lane];
                        found!(Hit { t, shape, prim, uv: Vec2::new(b1, b2) });
                    }
                    continue;
                }
                let first = n.child[k] as usize;
                for slot in first..first + n.count[k] as usize {
                    if let PrimGeom::Instance(i) = self.geom[slot] {
                        let inst = &self.instances[i as usize];
                        if let Some(h) = inst.blas.traverse::<ANY>(&ray_to_local(&inst.to_world, ray), tmax) {
                            found!(Hit { shape: inst.base + h.shape, ..h });
                        }
                        continue;
                    }
                    if let Some((t, uv)) = self.geom[slot].intersect(ray, &sh, tmax) {
                        let (shape, prim) = self.order[slot];
                        found!(Hit { t, shape, prim, uv });
                    }
                }
            }
            if nk > 0 {
                // Nearest first: sort the (at most four) by entry distance, push all but the
                // nearest, farthest first, and go on with the nearest.
                for i in 1..nk {
                    let mut j = i;
                    while j > 0 && kids[j - 1].1 > kids[j].1 {
                        kids.swap(j - 1, j);
                        j -= 1;
                    }
                }
                for k in (1..nk).rev() {
                    stack[sp] = std::mem::MaybeUninit::new(kids[k]);
                    sp += 1;
                }
                idx = kids[0].0;
                continue;
            }
            // Pop the nearest pending subtree that may still hold a closer hit.
            let mut found = false;
            while sp > 0 {
                sp -= 1;
                // SAFETY: every entry below sp was written before sp was raised past it.
                let (i, t) = unsafe { stack[sp].assume_init() };
                if t <= tmax * widen {
                    idx = i;
                    found = true;
                    break;
                }
            }
            if !found {
                break;
            }
        }
        best
    }
}

/// An interior node holding the boxes of up to four children (per axis, the lower planes of
/// all four side by side, then the upper), so that one visit tests them all with one SIMD
/// slab test and descends into the nearest first. A lane without a child has an empty box
/// (lower +∞, upper −∞), which no ray enters.
#[derive(Clone, Copy, Debug)]
#[repr(C, align(64))]
struct WideNode {
    /// `planes[axis][0]`: the children's lower bounds on the axis; `planes[axis][1]`: upper.
    planes: [[[f32; 4]; 2]; 3],
    /// Interior child: node index. Leaf child: first primitive slot.
    child: [u32; 4],
    /// Primitives in a leaf child; 0 for an interior child (and an empty lane).
    count: [u32; 4],
}

const NO_NODE: WideNode =
    WideNode { planes: [[[f32::INFINITY; 4], [f32::NEG_INFINITY; 4]]; 3], child: [0; 4], count: [0; 4] };

/// The slab test of a node's four boxes: each lane's entry distance and, as a bit mask,
/// whether the ray enters it before `tlim`. For each axis the entry t is (near plane − o)·inv
/// and the exit t (far plane − o)·inv, widened by `widen` (the rounding bound, pbrt-v4
/// Bounds3::IntersectP); the entry is the largest of 0 and the three axes' entries, the exit
/// the smallest of `tlim` and their exits. A NaN (0·∞: the origin on a slab plane of an axis
/// the ray runs parallel to) leaves the running value as it is, so that axis does not cull:
/// SSE's max and min return their second operand when either is NaN, and the running value
/// is that operand.
#[inline(always)]
fn slab4(n: &WideNode, o: [f32; 3], inv: [f32; 3], near: [usize; 3], tlim: f32, widen: f32) -> ([f32; 4], u32) {
    #[cfg(target_arch = "x86_64")]
    {
        use std::arch::x86_64::*;
        // SAFETY: SSE is part of every x86_64 target; the loads read four f32 at a 16-byte
        // aligned offset of a 64-byte aligned node, the store four into tn.
        unsafe {
            let mut t0 = _mm_setzero_ps();
            let mut t1 = _mm_set1_ps(tlim);
            let w = _mm_set1_ps(widen);
            for a in 0..3 {
                let (oa, ia) = (_mm_set1_ps(o[a]), _mm_set1_ps(inv[a]));
                let lo = _mm_load_ps(n.planes[a][near[a]].as_ptr());
                let hi = _mm_load_ps(n.planes[a][1 - near[a]].as_ptr());
                let entry = _mm_mul_ps(_mm_sub_ps(lo, oa), ia);
                let exit = _mm_mul_ps(_mm_mul_ps(_mm_sub_ps(hi, oa), ia), w);
                t0 = _mm_max_ps(entry, t0);
                t1 = _mm_min_ps(exit, t1);
            }
            let mask = _mm_movemask_ps(_mm_cmple_ps(t0, t1)) as u32;
            let mut tn = [0f32; 4];
            _mm_storeu_ps(tn.as_mut_ptr(), t0);
            (tn, mask)
        }
    }
    #[cfg(not(target_arch = "x86_64"))]
    {
        slab4_scalar(n, o, inv, near, tlim, widen)
    }
}

/// [`slab4`] one lane at a time, with SSE's max and min written out (`a > b ? a : b`,
/// `a < b ? a : b`): the same bits. The build on other targets, and the SIMD test's oracle.
#[cfg_attr(target_arch = "x86_64", allow(dead_code))]
fn slab4_scalar(n: &WideNode, o: [f32; 3], inv: [f32; 3], near: [usize; 3], tlim: f32, widen: f32) -> ([f32; 4], u32) {
    let mut tn = [0f32; 4];
    let mut mask = 0u32;
    for (k, t) in tn.iter_mut().enumerate() {
        let (mut t0, mut t1) = (0f32, tlim);
        for a in 0..3 {
            let entry = (n.planes[a][near[a]][k] - o[a]) * inv[a];
            let exit = (n.planes[a][1 - near[a]][k] - o[a]) * inv[a] * widen;
            t0 = if entry > t0 { entry } else { t0 };
            t1 = if exit < t1 { exit } else { t1 };
        }
        *t = t0;
        mask |= ((t0 <= t1) as u32) << k;
    }
    (tn, mask)
}

/// Re-packs the depth-first binary nodes into 4-wide nodes: each takes a binary node's two
/// children and opens the interior child of largest surface area into its two until it has
/// four (or only leaves), the usual collapse of a binary SAH tree.
fn widen(nodes: &[Node]) -> Vec<WideNode> {
    let mut out = Vec::with_capacity(nodes.len() / 3 + 1);
    if nodes.is_empty() {
        return out;
    }
    if nodes[0].count > 0 {
        // A single leaf: a root holding it, the other lanes empty.
        let mut w = NO_NODE;
        set_child(&mut w, 0, &nodes[0], nodes[0].offset);
        out.push(w);
        return out;
    }
    fn area(n: &Node) -> f32 {
        let e = [n.max[0] - n.min[0], n.max[1] - n.min[1], n.max[2] - n.min[2]];
        e[0] * e[1] + e[1] * e[2] + e[2] * e[0]
    }
    fn rec(nodes: &[Node], i: usize, out: &mut Vec<WideNode>) -> u32 {
        let me = out.len();
        out.push(NO_NODE);
        let mut kids = [i + 1, nodes[i].offset as usize, 0, 0];
        let mut nk = 2;
        while nk < 4 {
            let mut open: Option<usize> = None;
            for k in 0..nk {
                let c = &nodes[kids[k]];
                if c.count == 0 && open.is_none_or(|o| area(c) > area(&nodes[kids[o]])) {
                    open = Some(k);
                }
            }
            let Some(k) = open else { break };
            let c = kids[k];
            kids[k] = c + 1;
            kids[nk] = nodes[c].offset as usize;
            nk += 1;
        }
        for (k, &c) in kids[..nk].iter().enumerate() {
            let cn = &nodes[c];
            let target = if cn.count > 0 { cn.offset } else { rec(nodes, c, out) };
            set_child(&mut out[me], k, cn, target);
        }
        me as u32
    }
    rec(nodes, 0, &mut out);
    out
}

/// Moves every leaf of at most four triangles (and nothing else) into a [`LeafTriangles`],
/// marking its child in `wide` with [`TRIANGLES`]; the other leaves' primitives are
/// returned packed (geometry and ids), their children renumbered into them. (Each
/// primitive is stored once: a triangle in its leaf, the rest in the packed arrays.)
#[allow(clippy::type_complexity)]
fn gather_triangles(
    wide: &mut [WideNode],
    geom: &[PrimGeom],
    order: &[(u32, u32)],
) -> (Vec<LeafTriangles>, Vec<PrimGeom>, Vec<(u32, u32)>) {
    let (mut tris, mut rest, mut rest_order) = (Vec::new(), Vec::new(), Vec::new());
    for n in wide.iter_mut() {
        for k in 0..4 {
            let (first, count) = (n.child[k] as usize, n.count[k] as usize);
            if count == 0 {
                continue;
            }
            let slots = first..first + count;
            if count > 4 || !geom[slots.clone()].iter().all(|g| matches!(g, PrimGeom::Triangle(_))) {
                n.child[k] = rest.len() as u32;
                rest.extend_from_slice(&geom[slots.clone()]);
                rest_order.extend_from_slice(&order[slots]);
                continue;
            }
            let mut v: Triangles4 = [[[0.0; 4]; 3]; 3];
            let mut ids = [(0, 0); 4];
            for (lane, slot) in slots.enumerate() {
                if let PrimGeom::Triangle(p) = &geom[slot] {
                    for (i, p) in p.iter().enumerate() {
                        for a in 0..3 {
                            v[i][a][lane] = p[a];
                        }
                    }
                }
                ids[lane] = order[slot];
            }
            n.child[k] = tris.len() as u32;
            n.count[k] = count as u32 | TRIANGLES;
            tris.push(LeafTriangles { v, ids });
        }
    }
    (tris, rest, rest_order)
}

fn set_child(w: &mut WideNode, k: usize, n: &Node, target: u32) {
    for a in 0..3 {
        w.planes[a][0][k] = n.min[a];
        w.planes[a][1][k] = n.max[a];
    }
    w.child[k] = target;
    w.count[k] = n.count as u32;
}

impl Accel for Bvh {
    fn intersect(&self, ray: &Ray, tmax: f32) -> Option<Hit> {
        if !super::valid_ray(ray, tmax) {
            return None;
        }
        self.traverse::<false>(ray, tmax)
    }
    fn occluded(&self, ray: &Ray, tmax: f32) -> bool {
        !super::valid_ray(ray, tmax) || self.traverse::<true>(ray, tmax).is_some()
    }
    fn memory_bytes(&self) -> usize {
        Bvh::memory_bytes(self)
    }
}

fn make_leaf(prims: &[BuildPrim], bounds: Aabb, first: usize) -> Vec<Node> {
    vec![Node {
        min: bounds.min.into(),
        offset: first as u32,
        max: bounds.max.into(),
        count: prims.len() as u16,
        axis: 0,
    }]
}

/// Builds the subtree of `prims` (which occupy slots first.. of the final order).
fn build_rec(prims: &mut [BuildPrim], first: usize, depth: u32) -> Vec<Node> {
    let bounds = prims.iter().fold(Aabb::EMPTY, |b, p| b.union(&p.bounds));
    let n = prims.len();
    // Up to four triangles in a leaf cost one SIMD test (as Embree's leaves of four do);
    // other primitives (spheres, SDF voxels, instances) cost a test each. The SAH below
    // weighs a leaf against a split with those costs.
    if n <= 1 {
        return make_leaf(prims, bounds, first);
    }
    let triangles = n <= MAX_LEAF && prims.iter().all(|p| p.triangle);
    let cb = prims.iter().fold(Aabb::EMPTY, |b, p| b.grow(p.centroid));
    let ext = cb.max - cb.min;
    let axis = if ext.x >= ext.y && ext.x >= ext.z {
        0
    } else if ext.y >= ext.z {
        1
    } else {
        2
    };
    let mid = if ext[axis] <= 0.0 || !ext[axis].is_finite() || depth >= MAX_SAH_DEPTH {
        // Past MAX_SAH_DEPTH, median splits bound the depth by log2(n) so the stack can't overflow.
        // All centroids coincide: split in the middle of the list (or make a leaf).
        if n <= MAX_LEAF {
            return make_leaf(prims, bounds, first);
        }
        n / 2
    } else {
        let lo = cb.min[axis];
        let scale = BINS as f32 / ext[axis];
        let bin_of = |p: &BuildPrim| (((p.centroid[axis] - lo) * scale) as usize).min(BINS - 1);
        let mut counts = [0usize; BINS];
        let mut bb = [Aabb::EMPTY; BINS];
        for p in prims.iter() {
            let b = bin_of(p);
            counts[b] += 1;
            bb[b] = bb[b].union(&p.bounds);
        }
        // Sweep: cost of splitting after bin i.
        let mut left_area = [0.0f32; BINS - 1];
        let mut left_count = [0usize; BINS - 1];
        let mut acc = Aabb::EMPTY;
        let mut cnt = 0;
        for i in 0..BINS - 1 {
            acc = acc.union(&bb[i]);
            cnt += counts[i];
            left_area[i] = acc.area();
            left_count[i] = cnt;
        }
        let mut best = (f32::INFINITY, 0usize);
        // The same with the children's triangles costing one SIMD test per four.
        let mut best_blocks = f32::INFINITY;
        let mut acc = Aabb::EMPTY;
        let mut cnt = 0;
        for i in (0..BINS - 1).rev() {
            acc = acc.union(&bb[i + 1]);
            cnt += counts[i + 1];
            if left_count[i] == 0 || cnt == 0 {
                continue;
            }
            let cost = left_area[i] * left_count[i] as f32 + acc.area() * cnt as f32;
            if cost < best.0 {
                best = (cost, i);
            }
            let blocks = left_area[i] * left_count[i].div_ceil(4) as f32 + acc.area() * cnt.div_ceil(4) as f32;
            best_blocks = best_blocks.min(blocks);
        }
        // Traversal cost 1/8 relative to one primitive test; up to four triangles cost one
        // SIMD test (as Embree's leaves of four do), other primitives one test each.
        let area = bounds.area().max(f32::MIN_POSITIVE);
        let (leaf_cost, split_cost) =
            if triangles { (1.0, 0.125 + best_blocks / area) } else { (n as f32, 0.125 + best.0 / area) };
        if n <= MAX_LEAF && leaf_cost <= split_cost {
            return make_leaf(prims, bounds, first);
        }
        if best.0.is_infinite() {
            n / 2
        } else {
            let split = best.1;
            let mut i = 0;
            let mut j = n;
            while i < j {
                if bin_of(&prims[i]) <= split {
                    i += 1;
                } else {
                    j -= 1;
                    prims.swap(i, j);
                }
            }
            if i == 0 || i == n {
                n / 2
            } else {
                i
            }
        }
    };
    let (left, right) = prims.split_at_mut(mid);
    let (mut ln, rn) = if n > PARALLEL_THRESHOLD {
        rayon::join(|| build_rec(left, first, depth + 1), || build_rec(right, first + mid, depth + 1))
    } else {
        (build_rec(left, first, depth + 1), build_rec(right, first + mid, depth + 1))
    };
    let mut nodes = Vec::with_capacity(1 + ln.len() + rn.len());
    let second = 1 + ln.len();
    nodes.push(Node {
        min: bounds.min.into(),
        offset: second as u32,
        max: bounds.max.into(),
        count: 0,
        axis: axis as u16,
    });
    for node in ln.iter_mut() {
        if node.count == 0 {
            node.offset += 1;
        }
    }
    nodes.extend(ln);
    nodes.extend(rn.into_iter().map(|mut node| {
        if node.count == 0 {
            node.offset += second as u32;
        }
        node
    }));
    nodes
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::sampler::Sampler;

    /// The SSE slab test gives the scalar one's bits (entry distances and mask) on random
    /// boxes and rays, on empty lanes, and where a ray runs parallel to an axis with its
    /// origin on a slab plane (0·∞ = NaN, which must not cull), so that the two builds trace
    /// the same rays alike.
    #[test]
    fn the_simd_slab_test_is_the_scalar_one() {
        let mut s = Sampler::new(11, 1, 0);
        let mut u = || s.next_1d();
        let mut inside_plane = 0;
        for i in 0..20000 {
            let mut n = NO_NODE;
            for k in 0..4 {
                if i % 7 == 0 && k == 3 {
                    continue; // an empty lane
                }
                for a in 0..3 {
                    let (x, y) = (u() * 4.0 - 2.0, u() * 4.0 - 2.0);
                    // Some boxes flat on one axis (an axis-aligned quad's), on the grid of
                    // half-integers the parallel rays' origins use.
                    let (x, y) = if i % 5 == 0 && a == i % 3 {
                        ((x * 2.0).round() / 2.0, (x * 2.0).round() / 2.0)
                    } else {
                        (x, y)
                    };
                    n.planes[a][0][k] = x.min(y);
                    n.planes[a][1][k] = x.max(y);
                }
            }
            let mut o = [u() * 6.0 - 3.0, u() * 6.0 - 3.0, u() * 6.0 - 3.0];
            let mut d = Vec3::new(u() * 2.0 - 1.0, u() * 2.0 - 1.0, u() * 2.0 - 1.0);
            if i % 3 == 0 {
                // Parallel to one or two axes (±0 components: infinite inverses), the origin
                // on the grid of half-integers where the flat boxes' planes lie.
                let a = i % 2;
                d[a] = if u() < 0.5 { 0.0 } else { -0.0 };
                if i % 9 == 0 {
                    d[2] = 0.0;
                }
                o = o.map(|x| (x * 2.0).round() / 2.0);
            }
            let inv = Vec3::ONE / d;
            let near = [inv.x.is_sign_negative(), inv.y.is_sign_negative(), inv.z.is_sign_negative()].map(usize::from);
            let tlim = if i % 2 == 0 { f32::INFINITY } else { u() * 4.0 };
            let widen = 1.0 + 2.0 * gamma(3);
            let (a, ma) = slab4(&n, o, inv.to_array(), near, tlim, widen);
            let (b, mb) = slab4_scalar(&n, o, inv.to_array(), near, tlim, widen);
            assert_eq!(ma, mb, "case {i}: masks differ");
            for k in 0..4 {
                assert_eq!(a[k].to_bits(), b[k].to_bits(), "case {i} lane {k}: {} vs {}", a[k], b[k]);
                if i % 7 == 0 && k == 3 {
                    assert_eq!(ma >> 3 & 1, 0, "case {i}: a ray entered an empty lane");
                }
            }
            // A ray parallel to an axis, its origin inside a box's slab on that axis or on
            // one of its planes, is culled by that axis never.
            for k in 0..4 {
                let on_or_in = (0..3).all(|a| d[a] != 0.0 || (n.planes[a][0][k] <= o[a] && o[a] <= n.planes[a][1][k]));
                let plane = (0..3).any(|a| d[a] == 0.0 && (n.planes[a][0][k] == o[a] || n.planes[a][1][k] == o[a]));
                if plane && on_or_in {
                    inside_plane += 1;
                    // What the other axes say alone: the same test with the parallel axes'
                    // slabs made infinite.
                    let mut m = n;
                    for a in 0..3 {
                        if d[a] == 0.0 {
                            m.planes[a][0][k] = f32::NEG_INFINITY;
                            m.planes[a][1][k] = f32::INFINITY;
                        }
                    }
                    let (_, mm) = slab4_scalar(&m, o, inv.to_array(), near, tlim, widen);
                    assert_eq!(ma >> k & 1, mm >> k & 1, "case {i} lane {k}: an origin on a plane culled the box");
                }
            }
        }
        assert!(inside_plane > 100, "only {inside_plane} rays ran along a box's plane");
    }
}
