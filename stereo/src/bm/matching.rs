//! StereoBM's matching core: SAD over the window, texture and uniqueness tests, sub-pixel refinement
//! (OpenCV `findStereoCorrespondenceBM` / `findStereoCorrespondenceBM_SIMD`: same results, another loop order).
//!
//! ```text
//! for each band of output rows (in parallel; a band reads w2 real rows above and below it):
//!     vsad[c][d] = Σ_{|r - b0| <= w2} |L[r][cl(c)] - R[r][cr(c) + d]|,  vtext[c] = Σ_r |L[r][cl(c)] - cap|
//!     for y in band:                                                               row sweep
//!         y > b0: vsad[c][d] += |L[y+w2][cl(c)] - R[y+w2][cr(c)+d]| - |L[y-w2-1][cl(c)] - R[y-w2-1][cr(c)+d]|
//!         for x in 0..width1 (output column X = lofs + x), window columns c ∈ [x - w2, x + w2]:
//!             sad[d] = Σ_c vsad[c][d], texture = Σ_c vtext[c]   (running: c = x + w2 enters, x - w2 - 1 leaves)
//!             texture < threshold -> invalid
//!             mind = first d of least sad (largest disparity wins ties)
//!             some sad[d] <= minsad·(1 + ratio/100), |d - mind| > 1 -> invalid
//!             p, n = sad[mind ± 1] (mirrored at the ends); den = p + n - 2 sad[mind] + |p - n|
//!             disp16 = ((ndisp - 1 - mind + minD)·256 + (den ? (p - n)·256 / den : 0) + 15) >> 4
//! cl(c) = clamp(lofs + c, 0, W - 1), cr(c) = clamp(rofs + c, 0, W - ndisp)   (OpenCV's column clamps)
//! ```
//! OpenCV sweeps columns and keeps per-row horizontal sums. Sweeping rows instead keeps one row of vertical sums
//! (`(width1 + 2·w2 + 1) × ndisp`: 87 KiB at 741 px and 64 disparities in `u16`, L2-resident), reads both images
//! row by row, and keeps the horizontal window's running `sad` in registers. The sums are exact integers, so the
//! order does not change them. A band's first window (2·w2 + 1 rows) is summed by the portable code (an AVX-512
//! version of that step measured no faster).
//!
//! The sums use `u16` lanes when OpenCV does (preFilterCap <= 31 and blockSize <= 21, where no sum can reach 2^15;
//! intermediate wrapping cancels), `i32` otherwise. For `u16` with 32 or 64 disparities an AVX-512BW build runs
//! `z512`'s row pass and an AVX2 build without AVX-512BW `z256`'s; everything else runs the portable row pass `row`,
//! whose loops over disparities the compiler vectorises and which `bm::tests` checks both against.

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
    /// `v` as `u16` lanes when `Self` is `u16` (for the AVX-512 and AVX2 row passes).
    #[cfg_attr(not(all(target_arch = "x86_64", target_feature = "avx2")), allow(dead_code))]
    fn as_u16_mut(v: &mut [Self]) -> Option<&mut [u16]>;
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
    #[inline(always)]
    fn as_u16_mut(v: &mut [Self]) -> Option<&mut [u16]> {
        Some(v)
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
    #[inline(always)]
    fn as_u16_mut(_: &mut [Self]) -> Option<&mut [u16]> {
        None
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
    /// Keep the cost at each pixel's winner (for the left–right check).
    pub need_cost: bool,
    /// Use the AVX-512 or AVX2 row pass where the build has it (`false`: the portable pass, for tests).
    #[cfg_attr(not(all(target_arch = "x86_64", target_feature = "avx2")), allow(dead_code))]
    pub simd: bool,
}

impl Geometry {
    /// Width of one output row buffer: columns `lofs .. lofs + width1` can pass W (minD > 0: OpenCV then writes the
    /// excess into the next row, see `mod.rs`).
    pub fn ext_width(&self) -> usize {
        self.w.max(self.lofs + self.width1)
    }
    /// Width of one cost row buffer: `ext_width` when the left–right check needs the costs, else 0.
    pub fn cost_width(&self) -> usize {
        if self.need_cost { self.ext_width() } else { 0 }
    }
}

/// Disparity and cost rows `[y0, y1)`, each `ext_width` wide (`invalid` outside computed columns); the cost rows
/// are empty unless `g.need_cost`.
pub(crate) fn compute<A: Acc>(
    g: &Geometry,
    left: &[u8],
    right: &[u8],
    invalid: i16,
    bands: usize,
) -> (Vec<i16>, Vec<i32>) {
    let ew = g.ext_width();
    let cw = g.cost_width();
    let rows = g.y1 - g.y0;
    let mut disp = vec![invalid; rows * ew];
    let mut cost = vec![0i32; rows * cw];
    let bands = bands.clamp(1, rows.max(1));
    let per = rows.div_ceil(bands);
    let mut cost_chunks: Vec<&mut [i32]> = cost.chunks_mut((per * cw).max(1)).collect();
    cost_chunks.resize_with(rows.div_ceil(per), || &mut []);
    disp.par_chunks_mut(per * ew).zip(cost_chunks).enumerate().for_each(|(i, (dc, cc))| {
        let b0 = g.y0 + i * per;
        let b1 = (b0 + per).min(g.y1);
        band::<A>(g, left, right, b0, b1, dc, cc);
    });
    (disp, cost)
}

/// The rows entering (`ln`, `rn`: row y + w2) and leaving (`lo`, `ro`: row y − w2 − 1) the vertical window, and
/// each window column's clamped left / right column.
pub(crate) struct RowSrc<'a> {
    pub ln: &'a [u8],
    pub rn: &'a [u8],
    pub lo: &'a [u8],
    pub ro: &'a [u8],
    pub lcol: &'a [usize],
    pub rcol: &'a [usize],
}

/// One band of output rows `[b0, b1)`, row by row (see the module doc): `vsad[j]` holds column `j`'s vertical
/// window sums for every disparity, kept up to date by adding the row entering the window and subtracting the one
/// leaving it; a running horizontal window over `vsad` then gives each pixel's `sad` in the same column pass.
fn band<A: Acc>(g: &Geometry, left: &[u8], right: &[u8], b0: usize, b1: usize, disp: &mut [i16], cost: &mut [i32]) {
    let (w, nd, w2) = (g.w, g.ndisp, g.w2);
    let (ew, cw) = (g.ext_width(), g.cost_width());
    let win = 2 * w2 + 1;
    let ncols = g.width1 + win;
    // Column j is window column c = j − w2 − 1 (x's window is j ∈ x + 1 ..= x + win).
    let col = |j: usize, ofs: usize, hi: usize| (ofs as isize + j as isize - w2 as isize - 1).clamp(0, hi as isize);
    let lcol: Vec<usize> = (0..ncols).map(|j| col(j, g.lofs, w - 1) as usize).collect();
    let rcol: Vec<usize> = (0..ncols).map(|j| col(j, g.rofs, w - nd) as usize).collect();
    let mut vsad = vec![A::default(); ncols * nd];
    let mut vtext = vec![0i32; ncols];
    let cap = g.cap;
    let tab = |v: u8| (i32::from(v) - cap).abs();

    // Rows b0 − w2 ..= b0 + w2: the first output row's vertical window.
    for y in b0 - w2..=b0 + w2 {
        let (lrow, rrow) = (&left[y * w..(y + 1) * w], &right[y * w..(y + 1) * w]);
        for j in 0..ncols {
            let lv = lrow[lcol[j]];
            let rr = &rrow[rcol[j]..rcol[j] + nd];
            for (v, &rv) in vsad[j * nd..(j + 1) * nd].iter_mut().zip(rr) {
                *v = v.add(A::from_u16(absdiff(lv, rv)));
            }
            vtext[j] += tab(lv);
        }
    }

    for (i, y) in (b0..b1).enumerate() {
        // None for the band's first row: its window is already summed.
        let src = (i > 0).then(|| RowSrc {
            ln: &left[(y + w2) * w..(y + w2 + 1) * w],
            rn: &right[(y + w2) * w..(y + w2 + 1) * w],
            lo: &left[(y - w2 - 1) * w..(y - w2) * w],
            ro: &right[(y - w2 - 1) * w..(y - w2) * w],
            lcol: &lcol,
            rcol: &rcol,
        });
        let drow = &mut disp[i * ew..(i + 1) * ew];
        let crow = &mut cost[i * cw..(i + 1) * cw];
        #[cfg(all(target_arch = "x86_64", target_feature = "avx512bw"))]
        if g.simd
            && let Some(v16) = A::as_u16_mut(&mut vsad)
        {
            if nd == 64 {
                // SAFETY: this build enables AVX-512F and AVX-512BW (the cfg above).
                unsafe { super::z512::row::<2>(g, v16, &mut vtext, src.as_ref(), drow, crow) };
                continue;
            } else if nd == 32 {
                // SAFETY: as above.
                unsafe { super::z512::row::<1>(g, v16, &mut vtext, src.as_ref(), drow, crow) };
                continue;
            }
        }
        #[cfg(all(target_arch = "x86_64", target_feature = "avx2", not(target_feature = "avx512bw")))]
        if g.simd
            && let Some(v16) = A::as_u16_mut(&mut vsad)
        {
            if nd == 64 {
                // SAFETY: this build enables AVX2 (the cfg above).
                unsafe { super::z256::row::<4>(g, v16, &mut vtext, src.as_ref(), drow, crow) };
                continue;
            } else if nd == 32 {
                // SAFETY: as above.
                unsafe { super::z256::row::<2>(g, v16, &mut vtext, src.as_ref(), drow, crow) };
                continue;
            }
        }
        row(g, &mut vsad, &mut vtext, src.as_ref(), drow, crow);
    }
}

/// One output row (portable): moves every column of `vsad` / `vtext` down a row when `src` is given, runs the
/// horizontal window and writes the accepted pixels into `drow` / `crow` at `lofs + x`.
fn row<A: Acc>(
    g: &Geometry,
    vsad: &mut [A],
    vtext: &mut [i32],
    src: Option<&RowSrc<'_>>,
    drow: &mut [i16],
    crow: &mut [i32],
) {
    let (nd, win, cap) = (g.ndisp, 2 * g.w2 + 1, g.cap);
    let tab = |v: u8| (i32::from(v) - cap).abs();
    let update = |vsad: &mut [A], vtext: &mut [i32], j: usize| {
        if let Some(s) = src {
            let (a, b, rc) = (s.ln[s.lcol[j]], s.lo[s.lcol[j]], s.rcol[j]);
            update_col(&mut vsad[j * nd..(j + 1) * nd], a, &s.rn[rc..rc + nd], b, &s.ro[rc..rc + nd]);
            vtext[j] += tab(a) - tab(b);
        }
    };
    // x = 0's window plus the column it drops (j = 0): columns 0..win.
    let mut sad = vec![A::default(); nd];
    let mut tsum = 0i32;
    for j in 0..win {
        update(vsad, vtext, j);
        for (s, &v) in sad.iter_mut().zip(&vsad[j * nd..(j + 1) * nd]) {
            *s = s.add(v);
        }
        tsum += vtext[j];
    }
    for x in 0..g.width1 {
        // Column x + win enters the horizontal window, column x leaves it.
        let ja = x + win;
        update(vsad, vtext, ja);
        let (lo_part, hi_part) = vsad.split_at(ja * nd);
        let minsad = slide_and_min(&mut sad, &hi_part[..nd], &lo_part[x * nd..(x + 1) * nd]);
        tsum += vtext[ja] - vtext[x];
        if tsum < g.texture_threshold {
            continue;
        }
        let (dv, cv) = decide(g, &sad, minsad);
        if dv != INVALID_MARK {
            drow[g.lofs + x] = dv;
            if let Some(c) = crow.get_mut(g.lofs + x) {
                *c = cv;
            }
        }
    }
}

/// `vs[d] += |ln − rn[d]| − |lo − ro[d]|` for every d (one column's vertical window moves down a row).
#[inline(always)]
fn update_col<A: Acc>(vs: &mut [A], ln: u8, rn: &[u8], lo: u8, ro: &[u8]) {
    for ((v, &a), &b) in vs.iter_mut().zip(rn).zip(ro) {
        *v = v.add(A::from_u16(absdiff(ln, a))).sub(A::from_u16(absdiff(lo, b)));
    }
}

/// `sad[d] += add[d] − sub[d]` for every d, returning the least new `sad[d]`, with `L` lane minima.
#[inline]
fn slide_and_min_lanes<A: Acc, const L: usize>(sad: &mut [A], add: &[A], sub: &[A]) -> A {
    let mut m = [A::MAX; L];
    for ((sl, al), bl) in sad.chunks_exact_mut(L).zip(add.chunks_exact(L)).zip(sub.chunks_exact(L)) {
        for k in 0..L {
            sl[k] = sl[k].add(al[k]).sub(bl[k]);
            m[k] = m[k].min(sl[k]);
        }
    }
    m.iter().copied().min().unwrap_or(A::MAX)
}

/// [`slide_and_min_lanes`] over 32-lane chunks, then 16-lane ones, then a scalar tail.
#[inline]
fn slide_and_min<A: Acc>(sad: &mut [A], add: &[A], sub: &[A]) -> A {
    let n32 = sad.len() / 32 * 32;
    let n16 = sad.len() / 16 * 16;
    let (s32, rest) = sad.split_at_mut(n32);
    let (s16, tail) = rest.split_at_mut(n16 - n32);
    let mut m = slide_and_min_lanes::<A, 32>(s32, &add[..n32], &sub[..n32]).min(slide_and_min_lanes::<A, 16>(
        s16,
        &add[n32..n16],
        &sub[n32..n16],
    ));
    for ((s, &a), &b) in tail.iter_mut().zip(&add[n16..]).zip(&sub[n16..]) {
        *s = s.add(a).sub(b);
        m = m.min(*s);
    }
    m
}

/// |a − b| of two bytes as two saturating subtractions (byte lanes when vectorised, rather than 32-bit lanes).
#[inline(always)]
fn absdiff(a: u8, b: u8) -> u16 {
    u16::from(a.saturating_sub(b) | b.saturating_sub(a))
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
    let (pi, ni) = neighbours(mind, nd);
    subpixel(g, mind, ms, sad[pi].to_i32(), sad[ni].to_i32())
}

/// 32 bytes of `s` from `at` (for the SIMD row passes).
#[cfg(all(target_arch = "x86_64", target_feature = "avx2"))]
#[inline]
#[target_feature(enable = "avx2")]
pub(super) fn load32(s: &[u8], at: usize) -> core::arch::x86_64::__m256i {
    let s = &s[at..at + 32];
    // SAFETY: `s` holds 32 bytes; unaligned loads are allowed.
    unsafe { core::arch::x86_64::_mm256_loadu_si256(s.as_ptr().cast()) }
}

/// |a − b| of 32 bytes (for the SIMD row passes).
#[cfg(all(target_arch = "x86_64", target_feature = "avx2"))]
#[inline]
#[target_feature(enable = "avx2")]
pub(super) fn absdiff8(a: core::arch::x86_64::__m256i, b: core::arch::x86_64::__m256i) -> core::arch::x86_64::__m256i {
    use core::arch::x86_64::{_mm256_or_si256, _mm256_subs_epu8};
    _mm256_or_si256(_mm256_subs_epu8(a, b), _mm256_subs_epu8(b, a))
}

/// The body of the SIMD row passes (`z512::row`, `z256::row`): `$n` vectors of `$lanes` `u16` disparities each,
/// `$zero` / `$add` / `$sub` the vector zero, add and subtract; the expanding module provides `column!`, `load` and
/// `decide`. Updates every column of `vsad` and `vtext` when `src` is given, runs the horizontal window and writes
/// the accepted pixels into `drow` / `crow` at `lofs + x`.
#[cfg(all(target_arch = "x86_64", target_feature = "avx2"))]
macro_rules! simd_row {
    ($n:expr, $lanes:expr, $zero:expr, $add:ident, $sub:ident, $g:expr, $vsad:expr, $vtext:expr, $src:expr, $drow:expr,
     $crow:expr) => {{
        let (g, vsad, vtext, src, drow, crow): (
            &Geometry,
            &mut [u16],
            &mut [i32],
            Option<&RowSrc<'_>>,
            &mut [i16],
            &mut [i32],
        ) = ($g, $vsad, $vtext, $src, $drow, $crow);
        let win = 2 * g.w2 + 1;
        let cap = g.cap;
        let tab = |v: u8| (i32::from(v) - cap).abs();
        // Column j's texture sum, moved down a row when `src` is given.
        macro_rules! text {
            ($j:expr) => {{
                let j = $j;
                if let Some(s) = src {
                    let lc = s.lcol[j];
                    vtext[j] += tab(s.ln[lc]) - tab(s.lo[lc]);
                }
                vtext[j]
            }};
        }
        let mut sad = [$zero; $n];
        let mut tsum = 0i32;
        for j in 0..win {
            let v = column!($n, &mut *vsad, j, src);
            for k in 0..$n {
                sad[k] = $add(sad[k], v[k]);
            }
            tsum += text!(j);
        }
        for x in 0..g.width1 {
            let ja = x + win;
            let a = column!($n, &mut *vsad, ja, src);
            for (k, sk) in sad.iter_mut().enumerate() {
                *sk = $sub($add(*sk, a[k]), load(vsad, (x * $n + k) * $lanes));
            }
            tsum += text!(ja) - vtext[x];
            if tsum < g.texture_threshold {
                continue;
            }
            let (unique, dv, cv) = decide::<{ $n }>(g, &sad);
            let xo = g.lofs + x;
            drow[xo] = if unique { dv } else { drow[xo] };
            if let Some(c) = crow.get_mut(xo) {
                *c = if unique { cv } else { *c };
            }
        }
    }};
}
#[cfg(all(target_arch = "x86_64", target_feature = "avx2"))]
pub(super) use simd_row;

/// The costs the sub-pixel step reads, as disparity indices: `(mind + 1, mind − 1)`, mirrored at the ends.
#[inline]
pub(crate) fn neighbours(mind: usize, nd: usize) -> (usize, usize) {
    (if mind + 1 >= nd { nd - 2 } else { mind + 1 }, if mind == 0 { 1 } else { mind - 1 })
}

/// Uniqueness from `le`, the bit mask of the disparities whose cost is within the threshold: true when none of them
/// lies outside `[mind − 1, mind + 1]` (`nd` ≤ 64).
#[cfg(all(target_arch = "x86_64", target_feature = "avx2"))]
#[inline]
pub(super) fn unique_outside(le: u64, mind: usize, nd: usize) -> bool {
    let (lo, hi) = (mind.saturating_sub(1), (mind + 1).min(nd - 1));
    let inside = (u64::MAX >> (63 - (hi - lo))) << lo;
    le & !inside == 0
}

/// Sub-pixel step from the winner `mind`, its cost `ms` and the costs `p`, `n` at `mind + 1`, `mind − 1` (mirrored
/// at the ends): `(disp16, ms)`.
#[inline]
pub(crate) fn subpixel(g: &Geometry, mind: usize, ms: i32, p: i32, n: i32) -> (i16, i32) {
    let den = p + n - 2 * ms + (p - n).abs();
    let dint = g.ndisp as i32 - 1 - mind as i32 + g.min_disp;
    let frac = if den != 0 { (p - n) * 256 / den } else { 0 };
    (((dint * 256 + frac + 15) >> 4) as i16, ms)
}
