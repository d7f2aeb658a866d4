//! StereoBM's matching core: SAD over the window, texture and uniqueness tests, sub-pixel refinement
//! (OpenCV `findStereoCorrespondenceBM` / `findStereoCorrespondenceBM_SIMD`).
//!
//! ```text
//! for each band of output rows (in parallel; a band reads w2 real rows above and below it):
//!     for x in 0..width1 (output column X = lofs + x):            column sweep, like OpenCV
//!         hsad[r][d] += |L[r][cl(x + w2)] - R[r][cr(x + w2) + d]| - |L[r][cl(x - w2 - 1)] - R[r][cr(x - w2 - 1) + d]|
//!         htext[r]   += |L[r][cl(x + w2)] - cap| - |L[r][cl(x - w2 - 1)] - cap|
//!         for y in band: sad[d] = Σ_{|r - y| <= w2} hsad[r][d] (running), texture likewise
//!             mind = first d of least sad (largest disparity wins ties)
//!             texture < threshold -> invalid; some sad[d] <= minsad·(1 + ratio/100), |d - mind| > 1 -> invalid
//!             p, n = sad[mind ± 1] (mirrored at the ends); den = p + n - 2 sad[mind] + |p - n|
//!             disp16 = ((ndisp - 1 - mind + minD)·256 + (den ? (p - n)·256 / den : 0) + 15) >> 4
//! cl(c) = clamp(lofs + c, 0, W - 1), cr(c) = clamp(rofs + c, 0, W - ndisp)   (OpenCV's column clamps)
//! ```
//! The sums use `u16` lanes when OpenCV does (preFilterCap <= 31 and blockSize <= 21, where no sum can reach 2^15),
//! `i32` otherwise; the loops over disparities are written so that the compiler vectorises them.

use rayon::prelude::*;

/// An accumulator lane type: `u16` (OpenCV's "shorts" path) or `i32`.
pub(crate) trait Acc: Copy + Default + Send + Sync + Ord {
    fn from_u16(v: u16) -> Self;
    fn add(self, o: Self) -> Self;
    fn sub(self, o: Self) -> Self;
    fn to_i32(self) -> i32;
    /// The largest lane value.
    const MAX: Self;
    /// `v` clamped to the lane's range (so that `s <= saturating_from_i32(t)` equals `s as i32 <= t`).
    fn saturating_from_i32(v: i32) -> Self;
}
impl Acc for u16 {
    const MAX: Self = u16::MAX;
    #[inline(always)]
    fn from_u16(v: u16) -> Self {
        v
    }
    #[inline(always)]
    fn add(self, o: Self) -> Self {
        self.wrapping_add(o)
    }
    #[inline(always)]
    fn sub(self, o: Self) -> Self {
        self.wrapping_sub(o)
    }
    #[inline(always)]
    fn to_i32(self) -> i32 {
        i32::from(self)
    }
    #[inline(always)]
    fn saturating_from_i32(v: i32) -> Self {
        v.clamp(0, i32::from(u16::MAX)) as u16
    }
}
impl Acc for i32 {
    const MAX: Self = i32::MAX;
    #[inline(always)]
    fn from_u16(v: u16) -> Self {
        i32::from(v)
    }
    #[inline(always)]
    fn add(self, o: Self) -> Self {
        self.wrapping_add(o)
    }
    #[inline(always)]
    fn sub(self, o: Self) -> Self {
        self.wrapping_sub(o)
    }
    #[inline(always)]
    fn to_i32(self) -> i32 {
        self
    }
    #[inline(always)]
    fn saturating_from_i32(v: i32) -> Self {
        v
    }
}

/// Everything the matching core needs, resolved from the parameters.
pub(crate) struct Geometry {
    pub w: usize,
    #[allow(dead_code)]
    pub h: usize,
    pub ndisp: usize,
    pub min_disp: i32,
    pub w2: usize,
    pub lofs: usize,
    pub rofs: usize,
    pub width1: usize,
    pub cap: i32,
    pub texture_threshold: i32,
    pub uniqueness_ratio: i32,
    /// Output rows `[y0, y1)` (the valid ROI's rows).
    pub y0: usize,
    pub y1: usize,
}

impl Geometry {
    /// Width of one output row buffer: columns `lofs .. lofs + width1` can pass W (minD > 0: OpenCV then writes the
    /// excess into the next row, see `mod.rs`).
    pub fn ext_width(&self) -> usize {
        self.w.max(self.lofs + self.width1)
    }
}

/// Disparity and cost rows `[y0, y1)`, each `ext_width` wide (`invalid` outside computed columns).
pub(crate) fn compute<A: Acc>(
    g: &Geometry,
    left: &[u8],
    right: &[u8],
    invalid: i16,
    bands: usize,
) -> (Vec<i16>, Vec<i32>) {
    let ew = g.ext_width();
    let rows = g.y1 - g.y0;
    let mut disp = vec![invalid; rows * ew];
    let mut cost = vec![0i32; rows * ew];
    let bands = bands.clamp(1, rows.max(1));
    let per = rows.div_ceil(bands);
    disp.par_chunks_mut(per * ew).zip(cost.par_chunks_mut(per * ew)).enumerate().for_each(|(i, (dc, cc))| {
        let b0 = g.y0 + i * per;
        let b1 = (b0 + per).min(g.y1);
        band::<A>(g, left, right, b0, b1, dc, cc);
    });
    (disp, cost)
}

/// One band of output rows `[b0, b1)`.
fn band<A: Acc>(g: &Geometry, left: &[u8], right: &[u8], b0: usize, b1: usize, disp: &mut [i16], cost: &mut [i32]) {
    let (w, nd, w2) = (g.w, g.ndisp, g.w2);
    let ew = g.ext_width();
    let r0 = b0 - w2; // first context row
    let nrows = (b1 + w2) - r0;
    let mut hsad = vec![A::default(); nrows * nd];
    let mut htext = vec![0i32; nrows];
    let mut sad = vec![A::default(); nd];
    let cap = g.cap;
    let cl = |c: isize| (g.lofs as isize + c).clamp(0, w as isize - 1) as usize;
    let cr = |c: isize| (g.rofs as isize + c).clamp(0, (w - nd) as isize) as usize;
    let tab = |v: u8| (i32::from(v) - cap).abs();

    // Initial window: columns -w2-1 ..= w2-1.
    for c in -(w2 as isize) - 1..w2 as isize {
        let (lc, rc) = (cl(c), cr(c));
        for r in 0..nrows {
            let y = r0 + r;
            let lv = left[y * w + lc];
            let rrow = &right[y * w + rc..y * w + rc + nd];
            let hs = &mut hsad[r * nd..(r + 1) * nd];
            for (h, &rv) in hs.iter_mut().zip(rrow) {
                *h = h.add(A::from_u16(absdiff(lv, rv)));
            }
            htext[r] += tab(lv);
        }
    }

    let mut col_out = vec![0i16; b1 - b0];
    let mut col_cost = vec![0i32; b1 - b0];
    for x in 0..g.width1 {
        let (c1, c0) = (x as isize + w2 as isize, x as isize - w2 as isize - 1);
        let (l1c, r1c, l0c, r0c) = (cl(c1), cr(c1), cl(c0), cr(c0));
        for r in 0..nrows {
            let y = r0 + r;
            let (l1, l0) = (left[y * w + l1c], left[y * w + l0c]);
            let rr1 = &right[y * w + r1c..y * w + r1c + nd];
            let rr0 = &right[y * w + r0c..y * w + r0c + nd];
            let hs = &mut hsad[r * nd..(r + 1) * nd];
            for ((h, &a), &b) in hs.iter_mut().zip(rr1).zip(rr0) {
                *h = h.add(A::from_u16(absdiff(l1, a))).sub(A::from_u16(absdiff(l0, b)));
            }
            htext[r] += tab(l1) - tab(l0);
        }
        // Vertical window: rows [y - w2, y + w2] are context rows [y - b0, y - b0 + 2 w2].
        sad.fill(A::default());
        let mut tsum = 0i32;
        for r in 0..2 * w2 {
            for (s, &h) in sad.iter_mut().zip(&hsad[r * nd..(r + 1) * nd]) {
                *s = s.add(h);
            }
            tsum += htext[r];
        }
        for (i, y) in (b0..b1).enumerate() {
            let ra = i + 2 * w2; // row added
            let add = &hsad[ra * nd..(ra + 1) * nd];
            let minsad = add_and_min(&mut sad, add);
            tsum += htext[ra];
            let (dv, cv) = decide(g, &sad, minsad);
            col_out[i] = if tsum < g.texture_threshold { INVALID_MARK } else { dv };
            col_cost[i] = cv;
            // Leave the window: subtract the top row.
            let rs = i;
            for (s, &h) in sad.iter_mut().zip(&hsad[rs * nd..(rs + 1) * nd]) {
                *s = s.sub(h);
            }
            tsum -= htext[rs];
            let _ = y;
        }
        let xo = g.lofs + x;
        for i in 0..b1 - b0 {
            if col_out[i] != INVALID_MARK {
                disp[i * ew + xo] = col_out[i];
                cost[i * ew + xo] = col_cost[i];
            }
        }
    }
}

/// |a − b| of two bytes as two saturating subtractions (byte lanes when vectorised, rather than 32-bit lanes).
#[inline(always)]
fn absdiff(a: u8, b: u8) -> u16 {
    u16::from(a.saturating_sub(b) | b.saturating_sub(a))
}

/// `sad[d] += add[d]` for every d, returning the least new `sad[d]`: one pass with `L` independent lane minima.
#[inline]
fn add_and_min_lanes<A: Acc, const L: usize>(sad: &mut [A], add: &[A]) -> A {
    let mut m = [A::MAX; L];
    for (sl, al) in sad.chunks_exact_mut(L).zip(add.chunks_exact(L)) {
        for k in 0..L {
            sl[k] = sl[k].add(al[k]);
            m[k] = m[k].min(sl[k]);
        }
    }
    m.iter().copied().min().unwrap_or(A::MAX)
}

/// [`add_and_min_lanes`] over 32-lane chunks, then 16-lane ones (numDisparities is a multiple of 16), then a
/// scalar tail. Tracking where each lane's minimum is in the same pass measured slower than [`first_index_of`]
/// afterwards.
#[inline]
fn add_and_min<A: Acc>(sad: &mut [A], add: &[A]) -> A {
    let n32 = sad.len() / 32 * 32;
    let n16 = sad.len() / 16 * 16;
    let (s32, rest) = sad.split_at_mut(n32);
    let (s16, tail) = rest.split_at_mut(n16 - n32);
    let mut m = add_and_min_lanes::<A, 32>(s32, &add[..n32]).min(add_and_min_lanes::<A, 16>(s16, &add[n32..n16]));
    for (s, &a) in tail.iter_mut().zip(&add[n16..]) {
        *s = s.add(a);
        m = m.min(*s);
    }
    m
}

/// The first `d` with `sad[d] == v` (0 when none): a lane-wise compare on 32-wide chunks, then a scalar search in
/// the first chunk that holds it.
#[inline]
fn first_index_of<A: Acc>(sad: &[A], v: A) -> usize {
    let mut base = 0;
    for chunk in sad.chunks(32) {
        if chunk.iter().fold(false, |f, &s| f | (s == v)) {
            return base + chunk.iter().position(|&s| s == v).unwrap_or(0);
        }
        base += chunk.len();
    }
    0
}

/// How many `v[d] ≤ t` in `L`-lane chunks, with `L` independent u16 lane counters (each counts at most
/// len / L < 2^16 hits); the tail is left to the caller.
#[inline]
fn count_le_lanes<A: Acc, const L: usize>(v: &[A], t: A) -> usize {
    let mut n = [0u16; L];
    for cl in v.chunks_exact(L) {
        for k in 0..L {
            n[k] += u16::from(cl[k] <= t);
        }
    }
    n.iter().map(|&k| usize::from(k)).sum::<usize>()
}

/// How many `v[d] ≤ t`: 32-lane chunks, then 16-lane ones, then a scalar tail.
#[inline]
fn count_le<A: Acc>(v: &[A], t: A) -> usize {
    let n32 = v.len() / 32 * 32;
    let n16 = v.len() / 16 * 16;
    count_le_lanes::<A, 32>(&v[..n32], t)
        + count_le_lanes::<A, 16>(&v[n32..n16], t)
        + v[n16..].iter().filter(|&&s| s <= t).count()
}

/// Marks a pixel the texture or uniqueness test rejected (the caller leaves the invalid value there).
const INVALID_MARK: i16 = i16::MIN;

/// Winner, uniqueness and sub-pixel step for one pixel: (disp16 or INVALID_MARK, cost at the winner).
#[inline]
fn decide<A: Acc>(g: &Geometry, sad: &[A], minsad: A) -> (i16, i32) {
    let nd = g.ndisp;
    let mind = first_index_of(sad, minsad);
    let ms = minsad.to_i32();
    if g.uniqueness_ratio > 0 {
        let thresh = ms + ms * g.uniqueness_ratio / 100;
        let lo = mind.saturating_sub(1);
        let hi = (mind + 1).min(nd - 1);
        // Some d outside [mind − 1, mind + 1] with sad[d] ≤ thresh: count them all (16 u16 lane counters), then
        // take away the (at most 3) inside the window.
        let t = A::saturating_from_i32(thresh);
        let inside = sad[lo..=hi].iter().filter(|&&s| s <= t).count();
        if count_le(sad, t) > inside {
            return (INVALID_MARK, 0);
        }
    }
    let at = |d: isize| -> i32 {
        let d = if d < 0 {
            1
        } else if d as usize >= nd {
            nd as isize - 2
        } else {
            d
        };
        sad[d as usize].to_i32()
    };
    let (p, n) = (at(mind as isize + 1), at(mind as isize - 1));
    let den = p + n - 2 * ms + (p - n).abs();
    let dint = nd as i32 - 1 - mind as i32 + g.min_disp;
    let frac = if den != 0 { (p - n) * 256 / den } else { 0 };
    (((dint * 256 + frac + 15) >> 4) as i16, ms)
}
