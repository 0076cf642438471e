//! The spatio-directional cache of the learned policies (EARS, ADRRS): an octree over the
//! scene's bounds whose cells hold, for each of 16 direction bins, the moments of what a
//! continuation brought back along a ray that left the cell in that direction (its radiance
//! L, L² and its cost in rays), after Rath et al.'s `octtree.h`.
//!
//! - Directions: u = (z + 1)/2, v = φ/2π on a 4×4 grid (equal area in u, v).
//! - The tree starts at 512 leaves (three levels of 8). After each training iteration,
//!   [`Trainer::build`] splits every leaf whose busiest bin has `split_at` samples, as long as
//!   the cell budget (`max_cells`, from the memory cap) allows, the children starting with an
//!   eighth of the parent's moments; interior cells hold the sums of their children; and a
//!   [`Views`] snapshot is made, in which a bin is *valid* once it has `valid_at` samples.
//! - Training statistics accumulate over all iterations (the paper's incremental training).
//! - A lookup uses the deepest cell on the way down whose bin is valid; a first-level cell
//!   (an eighth of the scene) is used even when invalid, if it has any samples; otherwise
//!   there is nothing to go by (the policy then leaves q = 1).
//!
//! Moments are f64 and added in record order (tile order), so training is deterministic.

use crate::accel::Aabb;
use crate::bytes::{Put, Reader};
use crate::math::{Color, Vec3};
use anyhow::{bail, Result};

/// A map from cache keys (or block indices) to what is gathered there, hashed by a
/// multiply-shift of the key (keys are dense indices: no adversary, no need for SipHash). Its
/// iteration order is never used for anything order-sensitive: distinct keys add to distinct
/// moments.
pub type KeyMap<V> = std::collections::HashMap<u32, V, std::hash::BuildHasherDefault<KeyHasher>>;

/// The hasher of [`KeyMap`].
#[derive(Default)]
pub struct KeyHasher(u64);

impl std::hash::Hasher for KeyHasher {
    fn write(&mut self, bytes: &[u8]) {
        for &b in bytes {
            self.0 = (self.0.rotate_left(8) ^ b as u64).wrapping_mul(0x9E37_79B9_7F4A_7C15);
        }
    }

    #[inline]
    fn write_u32(&mut self, k: u32) {
        self.0 = (k as u64 ^ self.0).wrapping_mul(0x9E37_79B9_7F4A_7C15);
    }

    #[inline]
    fn finish(&self) -> u64 {
        // The product's high bits mix every bit of the key; fold them into the low ones the
        // table indexes by.
        self.0 ^ (self.0 >> 32)
    }
}

/// Degrees of freedom of the copies' spread past which [`View::spread_per_cost`] is that
/// spread rather than the variance.
pub const WITHIN_DOF: f64 = 256.0;

/// Direction bins per cell.
pub const BINS: usize = 16;

/// Sums over the samples of one bin.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct Moments {
    pub weight: f64,
    pub sum: [f64; 3],
    pub sum_sq: [f64; 3],
    pub cost: f64,
    /// Σ (L_i − L̄)² over the copies of each decision that split (n ≥ 2), per channel, and
    /// Σ (n − 1): the spread between copies of one decision, which is the part of the
    /// variance that splitting reduces (the copies share what was decided before them).
    pub within: [f64; 3],
    pub dof: f64,
}

impl Moments {
    #[inline]
    pub fn add(&mut self, l: Color, cost: f64) {
        self.weight += 1.0;
        for c in 0..3 {
            let v = l[c] as f64;
            self.sum[c] += v;
            self.sum_sq[c] += v * v;
        }
        self.cost += cost;
    }

    /// Adds the spread of the n ≥ 2 copies `ls` of one decision.
    pub fn add_copies(&mut self, ls: impl Iterator<Item = Color> + Clone) {
        let n = ls.clone().count();
        if n < 2 {
            return;
        }
        let mean = ls.clone().fold(Color::ZERO, |a, l| a + l) / n as f32;
        for l in ls {
            for c in 0..3 {
                let d = (l[c] - mean[c]) as f64;
                self.within[c] += d * d;
            }
        }
        self.dof += (n - 1) as f64;
    }

    pub fn add_all(&mut self, o: &Moments) {
        self.weight += o.weight;
        for c in 0..3 {
            self.sum[c] += o.sum[c];
            self.sum_sq[c] += o.sum_sq[c];
            self.within[c] += o.within[c];
        }
        self.cost += o.cost;
        self.dof += o.dof;
    }

    /// Bytes [`Moments::encode`] writes.
    pub const BYTES: usize = 12 * 8;

    pub fn encode(&self, b: &mut Vec<u8>) {
        b.put_f64(self.weight);
        for v in self.sum.iter().chain(&self.sum_sq) {
            b.put_f64(*v);
        }
        b.put_f64(self.cost);
        for v in &self.within {
            b.put_f64(*v);
        }
        b.put_f64(self.dof);
    }

    pub fn decode(r: &mut Reader) -> Result<Moments> {
        let weight = r.f64()?;
        let mut v = [0f64; 6];
        for x in &mut v {
            *x = r.f64()?;
        }
        let cost = r.f64()?;
        let within = [r.f64()?, r.f64()?, r.f64()?];
        let dof = r.f64()?;
        Ok(Moments { weight, sum: [v[0], v[1], v[2]], sum_sq: [v[3], v[4], v[5]], cost, within, dof })
    }

    fn scaled(&self, k: f64) -> Moments {
        Moments {
            weight: self.weight * k,
            sum: self.sum.map(|v| v * k),
            sum_sq: self.sum_sq.map(|v| v * k),
            cost: self.cost * k,
            within: self.within.map(|v| v * k),
            dof: self.dof * k,
        }
    }

    /// What a policy reads: the mean, E\[L²\]/cost, Var\[L\]/cost and the copies' spread
    /// per cost, per channel.
    pub fn view(&self, valid_at: f64) -> View {
        if self.weight <= 0.0 {
            return View::default();
        }
        let w = self.weight;
        let cost = self.cost / w;
        let (mut mean, mut second, mut var, mut spread) = ([0f32; 3], [0f32; 3], [0f32; 3], [0f32; 3]);
        for c in 0..3 {
            let m = self.sum[c] / w;
            let m2 = self.sum_sq[c] / w;
            // Rounding of the f32 records leaves ~1e-7·m2 where the variance is zero.
            let v = m2 - m * m;
            let v = if v > 1e-6 * m2 { v } else { 0.0 };
            // Where enough splits were seen, the copies' spread (never above the variance: it
            // is a part of it); elsewhere the variance, an upper bound.
            let sp = if self.dof >= WITHIN_DOF { v.min(self.within[c] / self.dof) } else { v };
            mean[c] = m as f32;
            if cost > 0.0 {
                second[c] = (m2 / cost) as f32;
                var[c] = (v / cost) as f32;
                spread[c] = (sp / cost) as f32;
            }
        }
        View {
            mean: Color::from(mean),
            second_per_cost: Color::from(second),
            variance_per_cost: Color::from(var),
            spread_per_cost: Color::from(spread),
            weight: w as f32,
            valid: w >= valid_at,
        }
    }
}

/// One bin as the policy sees it.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct View {
    pub mean: Color,
    /// E\[L²\] / E\[cost\], per channel (the roulette form of the EARS factor).
    pub second_per_cost: Color,
    /// Var\[L\] / E\[cost\], per channel (the paper's splitting form).
    pub variance_per_cost: Color,
    /// The part of Var\[L\] that splitting reduces, per E\[cost\]: the spread between the
    /// copies of one decision (E\[Var\[L | what the copies share\]\]), where at least
    /// [`WITHIN_DOF`] degrees of freedom of it were seen; elsewhere Var\[L\].
    pub spread_per_cost: Color,
    pub weight: f32,
    pub valid: bool,
}

impl View {
    const BYTES: usize = 13 * 4 + 1;

    fn encode(&self, b: &mut Vec<u8>) {
        for c in [self.mean, self.second_per_cost, self.variance_per_cost, self.spread_per_cost] {
            for k in 0..3 {
                b.put_f32(c[k]);
            }
        }
        b.put_f32(self.weight);
        b.put_u8(self.valid as u8);
    }

    fn decode(r: &mut Reader) -> Result<View> {
        let mut c = [Color::ZERO; 4];
        for x in &mut c {
            *x = Color::new(r.f32()?, r.f32()?, r.f32()?);
        }
        let weight = r.f32()?;
        let valid = match r.u8()? {
            0 => false,
            1 => true,
            v => bail!("a cache view's flag is {v}"),
        };
        Ok(View { mean: c[0], second_per_cost: c[1], variance_per_cost: c[2], spread_per_cost: c[3], weight, valid })
    }
}

/// Sizes and thresholds of the cache.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct CacheConfig {
    /// A leaf splits once its busiest bin has this many samples (the paper: 20000).
    pub split_at: f64,
    /// A bin is used once it has this many samples (the paper: 40000).
    pub valid_at: f64,
    /// Bytes the trainer and the views may hold together (the paper: 24 MiB).
    pub memory: usize,
    /// What every moment is multiplied by after each build (the paper: 1, statistics kept
    /// for the whole render; the guide's "moving-average cache" halves them, 0.5), so that
    /// the cache follows the policy it is learning rather than the early iterations'.
    pub decay: f64,
}

impl Default for CacheConfig {
    fn default() -> Self {
        CacheConfig { split_at: 20_000.0, valid_at: 40_000.0, memory: 24 << 20, decay: 1.0 }
    }
}

/// The index of the first of a cell's 8 children (0: a leaf).
type Children = u32;

/// Maps points into the unit cube of the scene's bounds.
#[derive(Clone, Copy, Debug)]
struct Frame {
    lo: Vec3,
    inv: Vec3,
}

impl Frame {
    fn new(b: Aabb) -> Frame {
        if !(b.min.x <= b.max.x && b.min.y <= b.max.y && b.min.z <= b.max.z) {
            return Frame { lo: Vec3::ZERO, inv: Vec3::ONE };
        }
        let e = (b.max - b.min).max(Vec3::splat(1e-6));
        Frame { lo: b.min, inv: Vec3::ONE / e }
    }

    #[inline]
    fn unit(&self, p: Vec3) -> Vec3 {
        ((p - self.lo) * self.inv).clamp(Vec3::ZERO, Vec3::splat(1.0 - 1e-7))
    }
}

/// The direction bin of a world direction: u = (z + 1)/2 and v = φ/2π (φ = atan2(y, x) in
/// [0, 2π)) on a 4×4 grid. The quarters of v are the quadrants of (x, y) and those of u the
/// z slabs at −½, 0, ½, so no trigonometry is needed.
#[inline]
pub fn bin(d: Vec3) -> usize {
    let iu = (d.z >= -0.5) as usize + (d.z >= 0.0) as usize + (d.z >= 0.5) as usize;
    // φ ∈ [0, π/2): x > 0, y ≥ 0 (and the +x axis); [π/2, π): x ≤ 0, y > 0; [π, 3π/2):
    // x < 0, y ≤ 0; [3π/2, 2π): x ≥ 0, y < 0. (0, 0) has φ = 0, as atan2 gives.
    // Without branches (directions are random): y > 0 gives 0 or 1 (x ≤ 0), y < 0 gives 2 or
    // 3 (x ≥ 0), y = 0 gives 2 for x < 0, else 0.
    let (yp, yn, xp, xn) = (d.y > 0.0, d.y < 0.0, d.x > 0.0, d.x < 0.0);
    let iv = (yp & !xp) as usize + 2 * ((yn | xn) & !yp) as usize + (yn & !xn) as usize;
    iu * 4 + iv
}

/// Steps from a cell into the child that holds unit-cube point `u`, rescaling `u` into it.
#[inline]
fn octant(u: &mut Vec3) -> u32 {
    // Without branches (the halves a path's vertices fall in are random, so branches on them
    // mispredict): u·2 − 1 in the upper half, u·2 − 0 = u·2 in the lower, exactly.
    let upper = u.cmpge(Vec3::splat(0.5));
    *u = *u * 2.0 - Vec3::select(upper, Vec3::ONE, Vec3::ZERO);
    upper.bitmask()
}

/// The cells of a tree's third level (where the tree starts: 512 cells, each an eighth of
/// the bounds per axis) by their place in the 8×8×8 grid of the unit cube, x + 8y + 64z; None
/// where the tree does not have all of them (a memory cap too small for the first splits).
/// A descent starts there instead of at the root ([`descend`]).
type Grid = Option<Box<[u32; 512]>>;

fn third_level(children: &[Children]) -> Grid {
    let mut grid = Box::new([0u32; 512]);
    for (i, g) in grid.iter_mut().enumerate() {
        let (x, y, z) = (i & 7, (i >> 3) & 7, i >> 6);
        let mut c = 0usize;
        // Level 1 takes the top bit of each coordinate's grid index, level 3 the lowest,
        // as [`octant`] does with the point's halves.
        for k in (0..3).rev() {
            let first = *children.get(c)? as usize;
            if first == 0 {
                return None;
            }
            c = first + (((x >> k) & 1) | ((y >> k) & 1) << 1 | ((z >> k) & 1) << 2);
        }
        *g = u32::try_from(c).ok().filter(|&c| (c as usize) < children.len())?;
    }
    Some(grid)
}

/// The leaf of `children` that holds unit-cube point `u`, starting from the third level where
/// `grid` has it. The same leaf as a descent from the root, exactly: 8u, its integer part
/// (u < 1, so 0..=7) and 8u minus it are exact in floating point, and they are the three
/// octants and the rescaled point three steps of [`octant`] give.
#[inline(always)]
fn descend(children: &[Children], grid: &Grid, mut u: Vec3) -> usize {
    let mut c = 0usize;
    if let Some(g) = grid {
        let u8 = u * 8.0;
        let (x, y, z) = (u8.x as usize, u8.y as usize, u8.z as usize);
        c = g[(x + 8 * y + 64 * z) & 511] as usize;
        u = u8 - Vec3::new(x as f32, y as f32, z as f32);
    }
    while let Some(&first) = children.get(c).filter(|&&f| f != 0) {
        c = (first + octant(&mut u)) as usize;
    }
    c
}

/// Checks a decoded tree: every cell's children come after it and inside it.
fn check_tree(children: &[Children]) -> Result<()> {
    if children.is_empty() {
        bail!("the cache has no cells");
    }
    for (c, &first) in children.iter().enumerate() {
        if first != 0 && (first as usize <= c || first as usize + 8 > children.len()) {
            bail!("cache cell {c} names children at {first} (of {} cells)", children.len());
        }
    }
    Ok(())
}

fn encode_children(children: &[Children], b: &mut Vec<u8>) {
    b.put_u64(children.len() as u64);
    for &c in children {
        b.put_u32(c);
    }
}

/// `cells` cells of [`BINS`] values of `bytes` bytes each, read by `f`.
fn decode_bins<T: Copy + Default>(
    r: &mut Reader,
    cells: usize,
    bytes: usize,
    f: fn(&mut Reader) -> Result<T>,
) -> Result<Vec<[T; BINS]>> {
    r.vec(cells, BINS * bytes, |r| {
        let mut bins = [T::default(); BINS];
        for b in &mut bins {
            *b = f(r)?;
        }
        Ok(bins)
    })
}

fn decode_children(r: &mut Reader) -> Result<Vec<Children>> {
    let n = r.u64()? as usize;
    let children = r.vec(n, 4, |r| r.u32())?;
    check_tree(&children)?;
    Ok(children)
}

/// The training side: the tree and the moments of every cell's bins.
pub struct Trainer {
    frame: Frame,
    children: Vec<Children>,
    /// The third level's cells (which later splits do not move: cells are only appended).
    grid: Grid,
    moments: Vec<[Moments; BINS]>,
    config: CacheConfig,
}

/// Bytes one cell costs, trainer and views together.
pub const CELL_BYTES: usize =
    2 * std::mem::size_of::<Children>() + std::mem::size_of::<[Moments; BINS]>() + std::mem::size_of::<[View; BINS]>();

impl Trainer {
    pub fn new(bounds: Aabb, config: CacheConfig) -> Trainer {
        let mut t = Trainer {
            frame: Frame::new(bounds),
            children: vec![0],
            grid: None,
            moments: vec![Default::default()],
            config,
        };
        // Three levels of 8: 512 leaves, each an eighth of the bounds per axis.
        let mut level = vec![0usize];
        for _ in 0..3 {
            let mut next = Vec::new();
            for &c in &level {
                if !t.split(c) {
                    return t;
                }
                let first = t.children[c] as usize;
                next.extend(first..first + 8);
            }
            level = next;
        }
        t.grid = third_level(&t.children);
        t
    }

    fn max_cells(&self) -> usize {
        (self.config.memory / CELL_BYTES).max(9)
    }

    /// Gives leaf `c` eight children, each with an eighth of its moments; false when the
    /// cell budget is spent.
    fn split(&mut self, c: usize) -> bool {
        if self.children.len() + 8 > self.max_cells() {
            return false;
        }
        let first = self.children.len() as u32;
        let m = self.moments[c].map(|m| m.scaled(0.125));
        for _ in 0..8 {
            self.children.push(0);
            self.moments.push(m);
        }
        self.children[c] = first;
        true
    }

    fn leaf(&self, p: Vec3) -> usize {
        descend(&self.children, &self.grid, self.frame.unit(p))
    }

    /// Adds one continuation's radiance and cost to the leaf of `p`, bin of `d`.
    pub fn add(&mut self, p: Vec3, d: Vec3, l: Color, cost: f64) {
        let k = self.key(p, d);
        self.add_at(k, l, cost);
    }

    /// Where [`Trainer::add`] puts a sample (valid until the next [`Trainer::build`]), so
    /// that keys can be found in parallel and the moments added in order.
    #[inline]
    pub fn key(&self, p: Vec3, d: Vec3) -> u32 {
        (self.leaf(p) * BINS + bin(d)) as u32
    }

    #[inline]
    pub fn add_at(&mut self, key: u32, l: Color, cost: f64) {
        let (c, b) = (key as usize / BINS, key as usize % BINS);
        self.moments[c][b].add(l, cost);
    }

    /// Adds moments gathered elsewhere (e.g. per tile) at a key.
    pub fn add_moments(&mut self, key: u32, m: &Moments) {
        let (c, b) = (key as usize / BINS, key as usize % BINS);
        self.moments[c][b].add_all(m);
    }

    pub fn cells(&self) -> usize {
        self.children.len()
    }

    /// Writes the tree and its moments (the frame and the configuration are the caller's).
    pub fn encode(&self, b: &mut Vec<u8>) {
        encode_children(&self.children, b);
        for bins in &self.moments {
            for m in bins {
                m.encode(b);
            }
        }
    }

    /// A trainer over `bounds` with `config` and the tree and moments [`Trainer::encode`] wrote.
    pub fn decode(bounds: Aabb, config: CacheConfig, r: &mut Reader) -> Result<Trainer> {
        let children = decode_children(r)?;
        let moments = decode_bins(r, children.len(), Moments::BYTES, Moments::decode)?;
        let grid = third_level(&children);
        Ok(Trainer { frame: Frame::new(bounds), children, grid, moments, config })
    }

    pub fn memory_bytes(&self) -> usize {
        self.cells() * CELL_BYTES
    }

    /// Splits busy leaves, sums interior cells and makes the views the next iteration uses.
    pub fn build(&mut self) -> Views {
        // Leaves first (their moments are what was trained); then the sums upward.
        let mut stack: Vec<usize> = (0..self.children.len()).filter(|&c| self.children[c] == 0).collect();
        while let Some(c) = stack.pop() {
            let busiest = self.moments[c].iter().map(|m| m.weight).fold(0.0, f64::max);
            if busiest >= self.config.split_at && self.split(c) {
                let first = self.children[c] as usize;
                stack.extend(first..first + 8);
            }
        }
        // Children always come after their parent: a backward sweep sums bottom-up.
        for c in (0..self.children.len()).rev() {
            let first = self.children[c] as usize;
            if first != 0 {
                let mut sum = [Moments::default(); BINS];
                for k in first..first + 8 {
                    for (s, m) in sum.iter_mut().zip(&self.moments[k]) {
                        s.add_all(m);
                    }
                }
                self.moments[c] = sum;
            }
        }
        let valid_at = self.config.valid_at;
        // Each cell's bins resolved to what a lookup ending there uses: its own view where it
        // is valid (or, at the first level, has samples), else its parent's resolution.
        let own: Vec<[View; BINS]> = self.moments.iter().map(|b| b.map(|m| m.view(valid_at))).collect();
        let mut resolved = vec![[View::default(); BINS]; own.len()];
        let mut level = vec![0u8; own.len()];
        for c in 0..own.len() {
            let first = self.children[c] as usize;
            if first == 0 {
                continue;
            }
            for k in first..first + 8 {
                level[k] = level[c].saturating_add(1);
                for b in 0..BINS {
                    let v = own[k][b];
                    resolved[k][b] = if v.valid || (level[k] == 1 && v.weight > 0.0) { v } else { resolved[c][b] };
                }
            }
        }
        if self.config.decay < 1.0 {
            // Scaling every moment keeps each bin's mean, variance and cost per sample: only
            // the weight of the past against the next iteration's samples changes.
            let k = self.config.decay;
            for bins in &mut self.moments {
                *bins = bins.map(|m| m.scaled(k));
            }
        }
        Views { frame: self.frame, children: self.children.clone(), grid: self.grid.clone(), views: resolved }
    }

    /// The moments of the cell that holds `p` at tree depth `depth` (0: the root), if the tree
    /// reaches that deep there.
    pub fn moments_at(&self, p: Vec3, depth: u32) -> Option<&[Moments; BINS]> {
        let mut u = self.frame.unit(p);
        let mut c = 0usize;
        for _ in 0..depth {
            if self.children[c] == 0 {
                return None;
            }
            c = (self.children[c] + octant(&mut u)) as usize;
        }
        Some(&self.moments[c])
    }
}

/// What the policy reads during an iteration: the tree and, per cell and bin, the [`View`]
/// a lookup ending there uses (resolved when the views are built).
#[derive(Clone)]
pub struct Views {
    frame: Frame,
    children: Vec<Children>,
    grid: Grid,
    views: Vec<[View; BINS]>,
}

impl Views {
    /// The view for a ray leaving `p` in direction `d` (see the module documentation).
    #[inline]
    pub fn lookup(&self, p: Vec3, d: Vec3) -> Option<&View> {
        self.find(p, d).1
    }

    /// The leaf that holds `p`.
    #[inline(always)]
    fn leaf(&self, p: Vec3) -> usize {
        descend(&self.children, &self.grid, self.frame.unit(p))
    }

    /// [`Views::key`] and [`Views::lookup`] from one descent of the tree.
    #[inline]
    pub fn find(&self, p: Vec3, d: Vec3) -> (u32, Option<&View>) {
        let c = self.leaf(p);
        let b = bin(d);
        ((c * BINS + b) as u32, self.views.get(c).map(|v| &v[b]).filter(|v| v.weight > 0.0))
    }

    pub fn cells(&self) -> usize {
        self.children.len()
    }

    /// Writes the tree and the views (the frame is the trainer's).
    pub fn encode(&self, b: &mut Vec<u8>) {
        encode_children(&self.children, b);
        for bins in &self.views {
            for v in bins {
                v.encode(b);
            }
        }
    }

    /// The views [`Views::encode`] wrote, over `bounds`.
    pub fn decode(bounds: Aabb, r: &mut Reader) -> Result<Views> {
        let children = decode_children(r)?;
        let views = decode_bins(r, children.len(), View::BYTES, View::decode)?;
        let grid = third_level(&children);
        Ok(Views { frame: Frame::new(bounds), children, grid, views })
    }

    /// The key [`Trainer::key`] gives while the trainer's tree is the one these views were
    /// built from (until its next build).
    /// (Without reading the view: a key alone costs no cache miss on the views.)
    #[inline]
    pub fn key(&self, p: Vec3, d: Vec3) -> u32 {
        (self.leaf(p) * BINS + bin(d)) as u32
    }
}

/// Pixel blocks for the decision at the camera ray (copies share its first hit): the moments
/// of the camera rays' radiance relative to their pixel's estimate, per 8×8 block.
pub struct Blocks {
    width: u32,
    per_row: u32,
    moments: Vec<Moments>,
}

pub const BLOCK: u32 = 8;

#[inline]
fn block_index(width: u32, per_row: u32, pixel: u64) -> usize {
    let (x, y) = ((pixel % width as u64) as u32, (pixel / width as u64) as u32);
    ((y / BLOCK) * per_row + x / BLOCK) as usize
}
/// Samples a block needs before its view is used.
pub const BLOCK_VALID_AT: f64 = 256.0;

impl Blocks {
    pub fn new(width: u32, height: u32) -> Blocks {
        let per_row = width.div_ceil(BLOCK);
        Blocks { width, per_row, moments: vec![Moments::default(); (per_row * height.div_ceil(BLOCK)) as usize] }
    }

    #[inline]
    pub fn index(&self, pixel: u64) -> usize {
        block_index(self.width, self.per_row, pixel)
    }

    pub fn add(&mut self, pixel: u64, relative: Color, cost: f64) {
        let i = self.index(pixel);
        self.moments[i].add(relative, cost);
    }

    pub fn add_moments(&mut self, index: usize, m: &Moments) {
        self.moments[index].add_all(m);
    }

    /// Writes the moments (the size is the image's).
    pub fn encode(&self, b: &mut Vec<u8>) {
        for m in &self.moments {
            m.encode(b);
        }
    }

    /// The blocks of a width×height image with the moments [`Blocks::encode`] wrote.
    pub fn decode(width: u32, height: u32, r: &mut Reader) -> Result<Blocks> {
        let mut b = Blocks::new(width, height);
        r.expect(b.moments.len(), Moments::BYTES)?;
        for m in &mut b.moments {
            *m = Moments::decode(r)?;
        }
        Ok(b)
    }

    pub fn build(&self) -> BlockViews {
        BlockViews {
            width: self.width,
            per_row: self.per_row,
            views: self.moments.iter().map(|m| m.view(BLOCK_VALID_AT)).collect(),
        }
    }
}

#[derive(Clone)]
pub struct BlockViews {
    width: u32,
    per_row: u32,
    views: Vec<View>,
}

impl BlockViews {
    pub fn encode(&self, b: &mut Vec<u8>) {
        for v in &self.views {
            v.encode(b);
        }
    }

    /// The views of a width×height image's blocks that [`BlockViews::encode`] wrote.
    pub fn decode(width: u32, height: u32, r: &mut Reader) -> Result<BlockViews> {
        let per_row = width.div_ceil(BLOCK);
        let n = (per_row * height.div_ceil(BLOCK)) as usize;
        Ok(BlockViews { width, per_row, views: r.vec(n, View::BYTES, View::decode)? })
    }

    #[inline]
    pub fn lookup(&self, pixel: u64) -> Option<&View> {
        let (x, y) = ((pixel % self.width as u64) as u32, (pixel / self.width as u64) as u32);
        self.views.get(((y / BLOCK) * self.per_row + x / BLOCK) as usize).filter(|v| v.valid)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn unit_box() -> Aabb {
        Aabb { min: Vec3::ZERO, max: Vec3::ONE }
    }

    #[test]
    fn direction_bins_are_the_4x4_grid_of_z_and_atan2() {
        let mut s = crate::sampler::Sampler::new(2, 0, 0);
        let reference = |d: Vec3| {
            let u = ((d.z + 1.0) * 0.5).clamp(0.0, 1.0);
            let phi = (d.y as f64).atan2(d.x as f64);
            let v = if phi < 0.0 { phi + std::f64::consts::TAU } else { phi } / std::f64::consts::TAU;
            ((u * 4.0) as usize).min(3) * 4 + ((v * 4.0) as usize).min(3)
        };
        for _ in 0..10_000 {
            let d = Vec3::new(s.next_1d() - 0.5, s.next_1d() - 0.5, s.next_1d() - 0.5);
            assert_eq!(bin(d), reference(d), "{d}");
        }
        // (Signed zeros aside: atan2(−0, −0) is −π.)
        for d in
            [(1.0, 0.0, 0.0), (-1.0, 0.0, 0.0), (0.0, 1.0, 0.0), (0.0, -1.0, 0.0), (0.0, 0.0, 1.0), (0.0, 0.0, -1.0)]
        {
            let d = Vec3::new(d.0, d.1, d.2);
            assert_eq!(bin(d), reference(d), "{d}");
        }
    }

    #[test]
    fn direction_bins_cover_the_sphere_evenly() {
        // Uniform directions (Archimedes: z uniform, φ uniform) fill the 16 bins equally:
        // each count within 5 standard errors of n/16 (binomial).
        let n = 160_000;
        let mut counts = [0u32; BINS];
        let mut s = crate::sampler::Sampler::new(1, 0, 0);
        for _ in 0..n {
            let z = 2.0 * s.next_1d() - 1.0;
            let phi = std::f32::consts::TAU * s.next_1d();
            let r = (1.0 - z * z).max(0.0).sqrt();
            counts[bin(Vec3::new(r * phi.cos(), r * phi.sin(), z))] += 1;
        }
        let p = 1.0 / 16.0;
        let se = (n as f64 * p * (1.0 - p)).sqrt();
        for (b, &c) in counts.iter().enumerate() {
            assert!((c as f64 - n as f64 * p).abs() < 5.0 * se, "bin {b}: {c}");
        }
        assert_eq!(bin(Vec3::new(0.0, 0.0, 1.0)), 12);
        assert_eq!(bin(Vec3::new(0.0, 0.0, -1.0)), 0);
        assert_eq!(bin(Vec3::new(0.0, -1.0, 0.0)), 4 * 2 + 3);
    }

    #[test]
    fn starts_at_512_leaves_and_respects_the_memory_cap() {
        let t = Trainer::new(unit_box(), CacheConfig::default());
        assert_eq!(t.cells(), 1 + 8 + 64 + 512);
        assert!(t.moments_at(Vec3::splat(0.3), 3).is_some() && t.moments_at(Vec3::splat(0.3), 4).is_none());
        // A cap of 100 cells stops the initial tree during the third level (3 of its 64
        // cells split).
        let small = CacheConfig { memory: 100 * CELL_BYTES, ..CacheConfig::default() };
        let t = Trainer::new(unit_box(), small);
        assert_eq!(t.cells(), 1 + 8 + 64 + 3 * 8);
        assert!(t.memory_bytes() <= small.memory);
        assert!(t.grid.is_none(), "a tree without its whole third level has no grid");
    }

    #[test]
    fn a_descent_from_the_third_level_finds_the_leaf_a_descent_from_the_root_does() {
        // Splits below the third level, at a cell's corner, inside a cell and (twice) in the
        // bounds' corner, so that leaves at levels 3 to 6 and 9 are all reached.
        let cfg = CacheConfig { split_at: 10.0, valid_at: 1.0, ..CacheConfig::default() };
        let mut t = Trainer::new(unit_box(), cfg);
        assert!(t.grid.is_some());
        // (A leaf of n samples splits into children of n/8 each, again while n/8 ≥ 10: 10, 80
        // and 640 samples make leaves one, two and three levels below the third.)
        let at = [
            (Vec3::splat(0.5), 10),
            (Vec3::new(0.125, 0.875, 0.25), 80),
            (Vec3::splat(0.01), 640),
            (Vec3::splat(0.01), 640),
        ];
        for (p, n) in at {
            for _ in 0..n {
                t.add(p, Vec3::Z, Color::ONE, 1.0);
            }
            t.build();
        }
        let views = t.build();
        let mut s = crate::sampler::Sampler::new(3, 0, 0);
        // Points at random, on the grid's planes (where a coordinate's octant changes) and
        // just below them, and at the bounds' corners.
        let mut points: Vec<Vec3> = (0..20_000).map(|_| Vec3::new(s.next_1d(), s.next_1d(), s.next_1d())).collect();
        for k in 0..=16 {
            let x = k as f32 / 16.0;
            let below = f32::from_bits(x.to_bits().saturating_sub(1));
            points.extend([Vec3::new(x, 0.3, 0.7), Vec3::new(0.6, below, x), Vec3::new(below, x, below)]);
        }
        points.extend([Vec3::ZERO, Vec3::ONE, Vec3::splat(-1.0), Vec3::splat(2.0)]);
        let mut depths = [0u32; 12];
        for p in points {
            let u = t.frame.unit(p);
            let from_root = descend(&t.children, &None, u);
            assert_eq!(descend(&t.children, &t.grid, u), from_root, "{p}");
            assert_eq!(views.key(p, Vec3::Z), (from_root * BINS + bin(Vec3::Z)) as u32, "{p}");
            depths[(0..12).find(|&d| t.moments_at(p, d + 1).is_none()).unwrap_or(11) as usize] += 1;
        }
        assert!(depths[3..=6].iter().all(|&n| n > 0) && depths[9] > 0, "{depths:?}");
        // The views a decoded cache makes have the same grid.
        let mut b = Vec::new();
        views.encode(&mut b);
        let back = Views::decode(unit_box(), &mut Reader::new(&b)).unwrap();
        assert_eq!(back.grid, views.grid);
    }

    #[test]
    fn busy_leaves_split_and_interior_cells_sum_their_children() {
        let cfg = CacheConfig { split_at: 100.0, valid_at: 50.0, ..CacheConfig::default() };
        let mut t = Trainer::new(unit_box(), cfg);
        let p = Vec3::new(0.01, 0.01, 0.01);
        let d = Vec3::Z;
        // 99 samples: no split; the 100th makes the leaf split (into 8, each with 12.5, below
        // the threshold, so no deeper).
        for _ in 0..99 {
            t.add(p, d, Color::splat(2.0), 3.0);
        }
        t.build();
        assert_eq!(t.cells(), 585);
        t.add(p, d, Color::splat(2.0), 3.0);
        let views = t.build();
        assert_eq!(t.cells(), 585 + 8);
        // The root holds all 100 samples; the new level-4 cell an eighth of them.
        let root = t.moments_at(p, 0).unwrap()[bin(d)];
        assert_eq!(root.weight, 100.0);
        assert_eq!(root.sum, [200.0; 3]);
        assert_eq!(t.moments_at(p, 4).unwrap()[bin(d)].weight, 12.5);
        // The deepest valid cell is the level-3 one (100 ≥ 50); level 4 holds 12.5 < 50.
        let v = views.lookup(p, d).unwrap();
        assert_eq!((v.weight, v.mean), (100.0, Color::splat(2.0)));
        assert_eq!(v.second_per_cost, Color::splat(4.0 / 3.0));
        assert_eq!(v.variance_per_cost, Color::ZERO);
        // Another bin of the same cell has nothing: no view.
        assert!(views.lookup(p, -d).is_none());
        // A far cell with a few (invalid) samples is still used at the first level.
        let q = Vec3::splat(0.9);
        t.add(q, d, Color::splat(1.0), 1.0);
        let views = t.build();
        assert_eq!(views.lookup(q, d).unwrap().weight, 1.0);
        assert!(!views.lookup(q, d).unwrap().valid);
    }

    #[test]
    fn a_decay_scales_the_past_after_each_build_and_keeps_its_means() {
        // decay=0.5: after a build, the 100 samples of one bin count as 50, with the same
        // mean; the view of that build still saw all 100; 100 new samples then weigh twice
        // the old ones (the mean moves to (50·2 + 100·5)/150 = 4).
        let cfg = CacheConfig { split_at: 1e9, valid_at: 60.0, decay: 0.5, ..CacheConfig::default() };
        let mut t = Trainer::new(unit_box(), cfg);
        let (p, d) = (Vec3::new(0.3, 0.4, 0.5), Vec3::Z);
        for _ in 0..100 {
            t.add(p, d, Color::splat(2.0), 1.0);
        }
        let v = t.build();
        assert_eq!((v.lookup(p, d).unwrap().weight, v.lookup(p, d).unwrap().valid), (100.0, true));
        let m = t.moments_at(p, 3).unwrap()[bin(d)];
        assert_eq!((m.weight, m.sum, m.cost), (50.0, [100.0; 3], 50.0));
        for _ in 0..100 {
            t.add(p, d, Color::splat(5.0), 1.0);
        }
        let v = *t.build().lookup(p, d).unwrap();
        assert_eq!((v.weight, v.mean), (150.0, Color::splat(4.0)));
        // Without new samples a bin falls below valid-at: 75 ≥ 60, then 37.5 < 60.
        assert!(t.build().lookup(p, d).unwrap().valid);
        assert!(!t.build().lookup(p, d).unwrap().valid);
    }

    #[test]
    fn the_views_key_is_the_trainers_everywhere() {
        // A tree grown deep around one spot (a leaf splits one level per build): the views'
        // key (which the records of the next iteration carry) must be the trainer's for random
        // points, points near the deep spot, points on the cells' boundaries (multiples of
        // 2⁻⁷ of the bounds), the corners, points outside and NaN.
        let cfg = CacheConfig { split_at: 10.0, valid_at: 1.0, ..CacheConfig::default() };
        let b = Aabb { min: Vec3::new(-2.0, 0.5, -1.0), max: Vec3::new(3.0, 1.5, 7.0) };
        let mut t = Trainer::new(b, cfg);
        let mut s = crate::sampler::Sampler::new(5, 0, 0);
        let mut unit = move || Vec3::new(s.next_1d(), s.next_1d(), s.next_1d());
        let at = |u: Vec3| b.min + u * (b.max - b.min);
        let spot = Vec3::new(0.3, 0.61, 0.2);
        let mut views = t.build();
        for _ in 0..9 {
            for _ in 0..3000 {
                let near = at(spot + (unit() - Vec3::splat(0.5)) * 0.01);
                t.add(near, Vec3::Z, Color::ONE, 1.0);
                t.add(at(unit()), -Vec3::Z, Color::ONE, 1.0);
            }
            views = t.build();
        }
        assert!(t.moments_at(at(spot), 9).is_some(), "the tree did not grow deep: {} cells", t.cells());
        let mut points: Vec<Vec3> = (0..20000).map(|_| at(unit())).collect();
        points.extend((0..20000).map(|_| at(spot + (unit() - Vec3::splat(0.5)) * 0.02)));
        points.extend((0..5000).map(|_| {
            let k = unit() * 128.0;
            at(Vec3::new(k.x.floor(), k.y.floor(), k.z.floor()) / 128.0)
        }));
        points.extend([b.min, b.max, at(Vec3::splat(0.5)), b.max + Vec3::ONE, b.min - Vec3::splat(1e9)]);
        points.push(Vec3::new(f32::NAN, 1.0, 2.0));
        for (i, &p) in points.iter().enumerate() {
            let d = if i % 2 == 0 { Vec3::Z } else { Vec3::new(0.6, -0.8, 0.0) };
            assert_eq!(views.key(p, d), t.key(p, d), "point {p}");
        }
    }

    #[test]
    fn moments_give_mean_second_moment_and_variance_per_cost() {
        let mut m = Moments::default();
        for (l, c) in [(1.0, 2.0), (3.0, 4.0)] {
            m.add(Color::new(l, 0.0, 2.0 * l), c);
        }
        let v = m.view(2.0);
        assert!(v.valid);
        assert_eq!(v.mean, Color::new(2.0, 0.0, 4.0));
        // E[L²] = 5 (20 for the doubled channel), Var = 1 (4), cost 3.
        assert_eq!(v.second_per_cost, Color::new(5.0 / 3.0, 0.0, 20.0 / 3.0));
        assert_eq!(v.variance_per_cost, Color::new(1.0 / 3.0, 0.0, 4.0 / 3.0));
        assert!(!m.view(3.0).valid);
        assert_eq!(Moments::default().view(0.0), View::default());
        // No copies seen: the spread is the variance.
        assert_eq!(v.spread_per_cost, v.variance_per_cost);
    }

    #[test]
    fn the_copies_spread_is_the_variance_splitting_reduces() {
        // Exact sums: copies (1, 3) and (2, 2, 5) spread by Σ(L − L̄)² = 2 + 6 over 1 + 2
        // degrees of freedom.
        let mut m = Moments::default();
        m.add_copies([1.0, 3.0].into_iter().map(Color::splat));
        m.add_copies([2.0, 2.0, 5.0].into_iter().map(Color::splat));
        m.add_copies([7.0].into_iter().map(Color::splat));
        assert_eq!((m.within, m.dof), ([8.0; 3], 3.0));
        let mut enc = Vec::new();
        m.encode(&mut enc);
        assert_eq!(enc.len(), Moments::BYTES);
        assert_eq!(Moments::decode(&mut Reader::new(&enc)).unwrap(), m);

        // A bin whose decisions are at points x ~ U(0, 4) (Var x = 4/3), where each copy
        // brings back x + e with e = ±1 (Var e = 1): the bin's variance is 7/3, the copies'
        // spread estimates 1. Pairs of copies at 20000 points: (e₁ − e₂)²/2 is 0 or 2 with
        // equal odds (variance 1), so the spread's standard error is √(1 / 20000) = 0.0071;
        // 4 SE. The variance gets 0.1, about 6 SE (the pairs share x), far from the spread.
        let mut rng = crate::sampler::Sampler::new(5, 0, 0);
        let mut m = Moments::default();
        for _ in 0..20000 {
            let x = 4.0 * rng.next_1d();
            let mut copy = || Color::splat(x + if rng.next_1d() < 0.5 { 1.0 } else { -1.0 });
            let pair = [copy(), copy()];
            m.add(pair[0], 2.0);
            m.add(pair[1], 2.0);
            m.add_copies(pair.into_iter());
        }
        let v = m.view(1.0);
        assert!((v.variance_per_cost.x * 2.0 - 7.0 / 3.0).abs() < 0.1, "{v:?}");
        assert!((v.spread_per_cost.x * 2.0 - 1.0).abs() < 4.0 * 0.0071, "{v:?}");
        // Below WITHIN_DOF degrees of freedom the variance stands.
        let mut few = Moments::default();
        for k in 0..(WITHIN_DOF as usize - 1) {
            let pair = [Color::splat(k as f32), Color::splat(k as f32)];
            few.add(pair[0], 1.0);
            few.add(pair[1], 1.0);
            few.add_copies(pair.into_iter());
        }
        let v = few.view(1.0);
        assert_eq!(v.spread_per_cost, v.variance_per_cost);
        few.add_copies([Color::ZERO, Color::ZERO].into_iter());
        assert_eq!(few.view(1.0).spread_per_cost, Color::ZERO);
    }

    #[test]
    fn blocks_are_eight_pixels_square() {
        let mut b = Blocks::new(20, 10);
        for _ in 0..256 {
            b.add(19, Color::ONE, 1.0);
        }
        let v = b.build();
        // Pixel 19 (x 19, y 0) is in block 2 of row 0, as is pixel 16 + 20·7 = 156.
        assert!(v.lookup(156).is_some() && v.lookup(19).is_some());
        assert!(v.lookup(15).is_none() && v.lookup(8 * 20 + 19).is_none());
    }
}
