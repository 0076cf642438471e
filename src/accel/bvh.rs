//! A binary bounding volume hierarchy: binned surface-area-heuristic build (12 bins on the
//! centroid axis of largest extent; Wald 2007), built in parallel with rayon, flattened
//! depth-first into 32-byte nodes, traversed front-to-back with a small stack.
//! The slab test widens the far t of the slabs and tmax by 1 + 2γ(3) so that floating-point
//! error never culls a box the ray really enters (pbrt-v4 Bounds3::IntersectP).

use super::{distinct_groups, group_primitives, instances, primitives, ray_to_local, Aabb, Accel, Grids, PrimGeom};
use crate::geometry::mesh::RayShear;
use crate::geometry::shape::Shape;
use crate::geometry::transform::Transform;
use crate::geometry::{Hit, Ray};
use crate::math::{gamma, Vec3};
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
    /// Primitive geometry in leaf order.
    geom: Vec<PrimGeom>,
    /// Leaf slot → (shape, primitive within the shape).
    order: Vec<(u32, u32)>,
    /// The SDF grids the primitives point at.
    _grids: Grids,
    /// The instances that [`PrimGeom::Instance`] primitives index: each traced through its
    /// group's own BVH (shared by the group's instances), the ray moved into its space.
    instances: Vec<BvhInstance>,
}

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
const STACK: usize = 128;

struct BuildPrim {
    bounds: Aabb,
    centroid: Vec3,
    index: u32,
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
                BuildPrim { bounds: b, centroid: b.centroid(), index: i as u32 }
            })
            .collect();
        let nodes = if bp.is_empty() { Vec::new() } else { build_rec(&mut bp, 0, 0) };
        let order: Vec<(u32, u32)> = bp.iter().map(|p| ids[p.index as usize]).collect();
        let geom = bp.iter().map(|p| prims[p.index as usize]).collect();
        Bvh { wide: widen(&nodes), geom, order, _grids: grids, instances: Vec::new() }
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
        let o = ray.o;
        let mut tmax = tmax;
        let mut best: Option<Hit> = None;
        let mut stack = [std::mem::MaybeUninit::<(u32, f32)>::uninit(); STACK];
        let mut sp = 0usize;
        let mut idx = 0u32;
        let widen = 1.0 + 2.0 * gamma(3);
        loop {
            let n = &self.wide[idx as usize];
            // Slab test of both children: (b − o)·inv, whose rounding error the 1 + 2γ(3)
            // widening of the slabs' far t bounds (pbrt-v4 Bounds3::IntersectP), and the
            // same widening of tmax.
            let mut tn = [0f32; 2];
            let mut hit = [false; 2];
            let tlim = tmax * widen;
            for k in 0..2 {
                let x0 = (n.lo[0][k] - o.x) * inv.x;
                let x1 = (n.hi[0][k] - o.x) * inv.x;
                let y0 = (n.lo[1][k] - o.y) * inv.y;
                let y1 = (n.hi[1][k] - o.y) * inv.y;
                let z0 = (n.lo[2][k] - o.z) * inv.z;
                let z1 = (n.hi[2][k] - o.z) * inv.z;
                // NaN (0·∞ when the origin lies on a slab plane) must not cull: min/max skip NaN.
                let near = x0.min(x1).max(y0.min(y1)).max(z0.min(z1)).max(0.0);
                let far = (x0.max(x1).min(y0.max(y1)).min(z0.max(z1)) * widen).min(tlim);
                tn[k] = near;
                hit[k] = near <= far;
            }
            let mut next = [u32::MAX; 2];
            for k in 0..2 {
                if !hit[k] {
                    continue;
                }
                if n.count[k] == 0 {
                    next[k] = n.child[k];
                    continue;
                }
                let first = n.child[k] as usize;
                for slot in first..first + n.count[k] as usize {
                    if let PrimGeom::Instance(i) = self.geom[slot] {
                        let inst = &self.instances[i as usize];
                        if let Some(h) = inst.blas.traverse::<ANY>(&ray_to_local(&inst.to_world, ray), tmax) {
                            let hit = Hit { shape: inst.base + h.shape, ..h };
                            if ANY {
                                return Some(hit);
                            }
                            tmax = h.t;
                            best = Some(hit);
                        }
                        continue;
                    }
                    if let Some((t, uv)) = self.geom[slot].intersect(ray, &sh, tmax) {
                        let (shape, prim) = self.order[slot];
                        if ANY {
                            return Some(Hit { t, shape, prim, uv });
                        }
                        tmax = t;
                        best = Some(Hit { t, shape, prim, uv });
                    }
                }
            }
            match (next[0] != u32::MAX, next[1] != u32::MAX) {
                (true, true) => {
                    let (near, far, tfar) =
                        if tn[0] <= tn[1] { (next[0], next[1], tn[1]) } else { (next[1], next[0], tn[0]) };
                    stack[sp] = std::mem::MaybeUninit::new((far, tfar));
                    sp += 1;
                    idx = near;
                    continue;
                }
                (true, false) => {
                    idx = next[0];
                    continue;
                }
                (false, true) => {
                    idx = next[1];
                    continue;
                }
                (false, false) => {}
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

/// An interior node holding the boxes of both children (per axis, both children side by
/// side), so that one visit tests both and descends into the nearer first.
#[derive(Clone, Copy, Debug)]
#[repr(C, align(64))]
struct WideNode {
    lo: [[f32; 2]; 3],
    hi: [[f32; 2]; 3],
    /// Interior child: node index. Leaf child: first primitive slot.
    child: [u32; 2],
    /// Primitives in a leaf child; 0 for an interior child.
    count: [u32; 2],
}

const NO_NODE: WideNode = WideNode { lo: [[0.0; 2]; 3], hi: [[0.0; 2]; 3], child: [0; 2], count: [0; 2] };

/// Re-packs the depth-first binary nodes into child-bound nodes.
fn widen(nodes: &[Node]) -> Vec<WideNode> {
    let mut out = Vec::with_capacity(nodes.len() / 2 + 1);
    if nodes.is_empty() {
        return out;
    }
    if nodes[0].count > 0 {
        // A single leaf: a root holding it and an empty box that no ray enters.
        let mut w = NO_NODE;
        set_child(&mut w, 0, &nodes[0], nodes[0].offset);
        let empty = Node { min: [f32::INFINITY; 3], offset: 0, max: [f32::NEG_INFINITY; 3], count: 1, axis: 0 };
        set_child(&mut w, 1, &empty, 0);
        out.push(w);
        return out;
    }
    fn rec(nodes: &[Node], i: usize, out: &mut Vec<WideNode>) -> u32 {
        let me = out.len();
        out.push(NO_NODE);
        let kids = [i + 1, nodes[i].offset as usize];
        for (k, &c) in kids.iter().enumerate() {
            let cn = &nodes[c];
            let target = if cn.count > 0 { cn.offset } else { rec(nodes, c, out) };
            set_child(&mut out[me], k, cn, target);
        }
        me as u32
    }
    rec(nodes, 0, &mut out);
    out
}

fn set_child(w: &mut WideNode, k: usize, n: &Node, target: u32) {
    for a in 0..3 {
        w.lo[a][k] = n.min[a];
        w.hi[a][k] = n.max[a];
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
    if n <= 1 {
        return make_leaf(prims, bounds, first);
    }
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
        }
        // Traversal cost 1 relative to one primitive test.
        let leaf_cost = n as f32;
        let split_cost = 0.125 + best.0 / bounds.area().max(f32::MIN_POSITIVE);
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
