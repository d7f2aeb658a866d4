//! The matching cost of one image row and its horizontal block sum.
//!
//! ```text
//! prefilter(row):  sob[x] = clamp(2(I[y][x+1] − I[y][x−1]) + I[y−1][x+1] − I[y−1][x−1] + I[y+1][x+1] − I[y+1][x−1],
//!                                 −ftzero, ftzero) + ftzero          (rows y±1 clamped to the image)
//!                  raw[x] = I[y][x];   both channels are ftzero at x = 0 and x = W − 1 (as OpenCV)
//! BT(a, b) per channel (Birchfield–Tomasi with half-pixel neighbours (a + a[x±1]) / 2):
//!                  min(max(0, a − b_max, b_min − a), max(0, b − a_max, a_min − b))
//! pix(x, d)   = BT_sob(left x, right x − minD − d) + BT_raw(...) >> 2
//! hsum(x, d)  = Σ_{|j| <= sw2} pix(clamp(x + j, 0, width1 − 1), d)
//! ```
//! Matches `calcPixelCostBT` and the horizontal sums of OpenCV's `stereosgbm.cpp` (exact: small integers). On AVX2
//! builds the BT cost runs on 32 u8 lanes (all values fit: channels <= 255, cost <= 126 + 63), as OpenCV computes
//! it in 8 bits, and is widened to i16 when stored.

use peregrine_kernels::ImageView;
use wide::i16x16;

use super::Geometry;

/// Lanes per vector; `num_disparities` is a multiple of 16, so a row of costs is a whole number of vectors.
pub(crate) const LANES: usize = 16;

#[inline(always)]
pub(crate) fn ld(s: &[i16], o: usize) -> i16x16 {
    i16x16::from(&s[o..o + LANES])
}

#[inline(always)]
pub(crate) fn st(s: &mut [i16], o: usize, v: i16x16) {
    let a: [i16; LANES] = v.into();
    s[o..o + LANES].copy_from_slice(&a);
}

/// Unchecked load of the 16 lanes at `p` (the path loops, whose bounds are asserted once per row).
///
/// # Safety
/// `p..p + 16` must be readable `i16`s.
#[inline(always)]
pub(crate) unsafe fn ldp(p: *const i16) -> i16x16 {
    // SAFETY: the caller guarantees the 16 elements are readable; unaligned reads are allowed.
    i16x16::from(unsafe { p.cast::<[i16; LANES]>().read_unaligned() })
}

/// Unchecked store of 16 lanes at `p`.
///
/// # Safety
/// `p..p + 16` must be writable `i16`s not borrowed elsewhere.
#[inline(always)]
pub(crate) unsafe fn stp(p: *mut i16, v: i16x16) {
    // SAFETY: the caller guarantees the 16 elements are writable and unaliased.
    unsafe { p.cast::<[i16; LANES]>().write_unaligned(v.into()) }
}

/// The lanes of `v` as an AVX2 register.
#[cfg(all(target_arch = "x86_64", target_feature = "avx2"))]
#[inline(always)]
fn to_m(v: i16x16) -> core::arch::x86_64::__m256i {
    // SAFETY: both types are 32 bytes of plain integers; the transmute only reinterprets the lanes.
    unsafe { core::mem::transmute::<i16x16, core::arch::x86_64::__m256i>(v) }
}

/// An AVX2 register as 16 i16 lanes.
#[cfg(all(target_arch = "x86_64", target_feature = "avx2"))]
#[inline(always)]
fn from_m(v: core::arch::x86_64::__m256i) -> i16x16 {
    // SAFETY: as in `to_m`.
    unsafe { core::mem::transmute::<core::arch::x86_64::__m256i, i16x16>(v) }
}

/// `[prev[15], cur[0], …, cur[14]]`: the chunk of a cost row one disparity down (`L[d − 1]`).
///
/// Path values of the previous pixel are read back at exactly the offsets they were stored at and shifted in
/// registers: an unaligned reload straddling two fresh stores defeats store-to-load forwarding and stalls the
/// serial left/right paths (measured: the dominant cost of both modes before this).
#[inline(always)]
pub(crate) fn down1(prev: i16x16, cur: i16x16) -> i16x16 {
    #[cfg(all(target_arch = "x86_64", target_feature = "avx2"))]
    {
        use core::arch::x86_64::*;
        // SAFETY: AVX2 is enabled for the whole build (the cfg above), which is all these intrinsics need.
        unsafe {
            let (p, c) = (to_m(prev), to_m(cur));
            let t = _mm256_permute2x128_si256::<0x03>(c, p); // [prev.hi, cur.lo]
            from_m(_mm256_alignr_epi8::<14>(c, t))
        }
    }
    #[cfg(not(all(target_arch = "x86_64", target_feature = "avx2")))]
    {
        let (p, c): ([i16; LANES], [i16; LANES]) = (prev.into(), cur.into());
        i16x16::from(std::array::from_fn::<i16, LANES, _>(|l| if l == 0 { p[LANES - 1] } else { c[l - 1] }))
    }
}

/// `[cur[1], …, cur[15], next[0]]`: the chunk one disparity up (`L[d + 1]`), see [`down1`].
#[inline(always)]
pub(crate) fn up1(cur: i16x16, next: i16x16) -> i16x16 {
    #[cfg(all(target_arch = "x86_64", target_feature = "avx2"))]
    {
        use core::arch::x86_64::*;
        // SAFETY: as in `down1`.
        unsafe {
            let (c, n) = (to_m(cur), to_m(next));
            let t = _mm256_permute2x128_si256::<0x21>(c, n); // [cur.hi, next.lo]
            from_m(_mm256_alignr_epi8::<2>(t, c))
        }
    }
    #[cfg(not(all(target_arch = "x86_64", target_feature = "avx2")))]
    {
        let (c, n): ([i16; LANES], [i16; LANES]) = (cur.into(), next.into());
        i16x16::from(std::array::from_fn::<i16, LANES, _>(|l| if l + 1 < LANES { c[l + 1] } else { n[0] }))
    }
}

/// The two 8-lane halves of `v` exchanged.
#[inline(always)]
pub(crate) fn swap_halves(v: i16x16) -> i16x16 {
    #[cfg(all(target_arch = "x86_64", target_feature = "avx2"))]
    {
        use core::arch::x86_64::*;
        // SAFETY: as in `down1`.
        unsafe {
            let a = to_m(v);
            from_m(_mm256_permute2x128_si256::<0x01>(a, a))
        }
    }
    #[cfg(not(all(target_arch = "x86_64", target_feature = "avx2")))]
    {
        let a: [i16; LANES] = v.into();
        i16x16::from(std::array::from_fn::<i16, LANES, _>(|l| a[l ^ 8]))
    }
}

/// The minimum lane of `v` broadcast to all lanes, without a round trip through a general register (the left and
/// right paths carry it from pixel to pixel, so its latency is the paths' critical chain): `phminposuw` on the
/// lanes biased to unsigned order.
#[inline(always)]
pub(crate) fn hmin_splat(v: i16x16) -> i16x16 {
    #[cfg(all(target_arch = "x86_64", target_feature = "avx2"))]
    {
        use core::arch::x86_64::*;
        // SAFETY: AVX2 (and so SSE4.1) is enabled for the whole build.
        unsafe {
            let a = to_m(v);
            let m = _mm_min_epi16(_mm256_castsi256_si128(a), _mm256_extracti128_si256::<1>(a));
            let bias = _mm_set1_epi16(i16::MIN);
            let p = _mm_xor_si128(_mm_minpos_epu16(_mm_xor_si128(m, bias)), bias);
            from_m(_mm256_broadcastw_epi16(p))
        }
    }
    #[cfg(not(all(target_arch = "x86_64", target_feature = "avx2")))]
    {
        i16x16::splat(v.reduce_min())
    }
}

/// Lane 0 of `v`.
#[inline(always)]
pub(crate) fn lane0(v: i16x16) -> i16 {
    v.as_array()[0]
}

/// Lane indices 0..16.
#[inline(always)]
pub(crate) fn lane_index() -> i16x16 {
    i16x16::from([0, 1, 2, 3, 4, 5, 6, 7, 8, 9, 10, 11, 12, 13, 14, 15])
}

/// Rows `a` (mutable) and `b` (shared) of `len` elements from one buffer; `a != b`.
pub(crate) fn two_rows(buf: &mut [i16], a: usize, b: usize, len: usize) -> (&mut [i16], &[i16]) {
    assert!(a != b);
    if a < b {
        let (lo, hi) = buf.split_at_mut(b);
        (&mut lo[a..a + len], &hi[..len])
    } else {
        let (lo, hi) = buf.split_at_mut(a);
        (&mut hi[..len], &lo[b..b + len])
    }
}

/// Whether the u8 pixel-cost loop is compiled in.
const AVX2: bool = cfg!(all(target_arch = "x86_64", target_feature = "avx2"));

/// Scratch rows for [`RowCost::hsum_row`].
pub(crate) struct RowCost {
    sob: Vec<i16>,
    raw: Vec<i16>,
    /// Right image, reversed (index W − 1 − x): value, min and max of the half-pixel neighbourhood, per channel.
    rv: [Vec<i16>; 6],
    /// The same six rows in u8 (all values are in 0..=255) for the AVX2 loop.
    rv8: [Vec<u8>; 6],
    pix: Vec<i16>,
}

fn prefilter(img: ImageView<'_, u8>, y: usize, ftzero: i32, sob: &mut [i16], raw: &mut [i16]) {
    let w = img.width();
    let h = img.height();
    let r = img.row(y);
    let n = img.row(y.saturating_sub(1));
    let s = img.row(if y + 1 < h { y + 1 } else { y });
    let ft = ftzero as i16;
    sob[0] = ft;
    sob[w - 1] = ft;
    raw[0] = ft;
    raw[w - 1] = ft;
    for x in 1..w.saturating_sub(1) {
        let v = 2 * (r[x + 1] as i32 - r[x - 1] as i32) + n[x + 1] as i32 - n[x - 1] as i32 + s[x + 1] as i32
            - s[x - 1] as i32;
        sob[x] = (v.clamp(-ftzero, ftzero) + ftzero) as i16;
        raw[x] = r[x] as i16;
    }
}

/// Value, half-pixel minimum and maximum at `x` of a prefiltered row.
#[inline(always)]
fn bt_triple(p: &[i16], x: usize) -> (i16, i16, i16) {
    let w = p.len();
    let v = p[x] as i32;
    let vl = if x > 0 { (v + p[x - 1] as i32) / 2 } else { v };
    let vr = if x + 1 < w { (v + p[x + 1] as i32) / 2 } else { v };
    (v as i16, v.min(vl).min(vr) as i16, v.max(vl).max(vr) as i16)
}

impl RowCost {
    pub fn new(g: &Geometry) -> Self {
        let w = g.width;
        RowCost {
            sob: vec![0; w],
            raw: vec![0; w],
            rv: std::array::from_fn(|_| vec![0; w]),
            rv8: std::array::from_fn(|_| vec![0; w]),
            pix: vec![0; g.width1 * g.nd],
        }
    }

    /// Pixel costs of row `y` for every column of the disparity range, `width1 × nd`, in `self.pix`.
    fn pixel_cost(&mut self, g: &Geometry, left: ImageView<'_, u8>, right: ImageView<'_, u8>, y: usize) {
        let w = g.width;
        prefilter(right, y, g.ftzero, &mut self.sob, &mut self.raw);
        for (c, chan) in [&self.sob, &self.raw].into_iter().enumerate() {
            for x in 0..w {
                let (v, v0, v1) = bt_triple(chan, x);
                let r = w - 1 - x;
                if AVX2 {
                    self.rv8[3 * c][r] = v as u8;
                    self.rv8[3 * c + 1][r] = v0 as u8;
                    self.rv8[3 * c + 2][r] = v1 as u8;
                } else {
                    self.rv[3 * c][r] = v;
                    self.rv[3 * c + 1][r] = v0;
                    self.rv[3 * c + 2][r] = v1;
                }
            }
        }
        prefilter(left, y, g.ftzero, &mut self.sob, &mut self.raw);
        #[cfg(all(target_arch = "x86_64", target_feature = "avx2"))]
        {
            self.pixel_cost_u8(g);
        }
        #[cfg(not(all(target_arch = "x86_64", target_feature = "avx2")))]
        {
            self.pixel_cost_i16(g);
        }
    }

    /// The pixel-cost loop in i16 lanes (builds without AVX2).
    #[cfg(not(all(target_arch = "x86_64", target_feature = "avx2")))]
    fn pixel_cost_i16(&mut self, g: &Geometry) {
        let (w, nd) = (g.width, g.nd);
        let zero = i16x16::splat(0);
        // Reversed right index of column x − minD − d is base(x) + d; over x in [min_x1, max_x1) and d < nd it
        // stays in [0, w) because min_x1 >= minD + nd and max_x1 <= w + min(minD, 0).
        let base = |x: usize| w as i64 - 1 - x as i64 + g.min_d as i64;
        assert!(base(g.min_x1) + nd as i64 <= w as i64 && base(g.max_x1 - 1) >= 0 && self.pix.len() >= g.width1 * nd);
        let rv: [*const i16; 6] = std::array::from_fn(|k| self.rv[k][..w].as_ptr());
        let pix = self.pix.as_mut_ptr();
        for x in g.min_x1..g.max_x1 {
            let (us, us0, us1) = bt_triple(&self.sob, x);
            let (ur, ur0, ur1) = bt_triple(&self.raw, x);
            let (us, us0, us1) = (i16x16::splat(us), i16x16::splat(us0), i16x16::splat(us1));
            let (ur, ur0, ur1) = (i16x16::splat(ur), i16x16::splat(ur0), i16x16::splat(ur1));
            let b = base(x) as usize;
            let out = (x - g.min_x1) * nd;
            for d in (0..nd).step_by(LANES) {
                // SAFETY: b + d + 16 <= b + nd <= w (asserted above for the extreme x) for the six rows of length
                // w, and out + d + 16 <= width1·nd <= pix.len().
                unsafe {
                    let bt = |u: i16x16, u0: i16x16, u1: i16x16, k: usize| {
                        let v = ldp(rv[k].add(b + d));
                        let v0 = ldp(rv[k + 1].add(b + d));
                        let v1 = ldp(rv[k + 2].add(b + d));
                        let c0 = (u - v1).max(v0 - u).max(zero);
                        let c1 = (v - u1).max(u0 - v).max(zero);
                        c0.min(c1)
                    };
                    let cs = bt(us, us0, us1, 0);
                    let cr = bt(ur, ur0, ur1, 3);
                    stp(pix.add(out + d), cs + (cr >> 2u32));
                }
            }
        }
    }

    /// The pixel-cost loop on 32 u8 lanes, as OpenCV's `calcPixelCostBT` computes it in 8 bits: every channel
    /// value is in 0..=255 (the prefiltered one in 0..=2·ftzero <= 126), so `max(0, a − b, c − a)` is
    /// `max(a ⊖ b, c ⊖ a)` with unsigned saturating subtraction, and the cost `BT_sob + BT_raw >> 2 <= 126 + 63`
    /// fits u8; it is widened to i16 when stored. Same integers as the i16 loop.
    #[cfg(all(target_arch = "x86_64", target_feature = "avx2"))]
    fn pixel_cost_u8(&mut self, g: &Geometry) {
        use core::arch::x86_64::*;
        let (w, nd) = (g.width, g.nd);
        let base = |x: usize| w as i64 - 1 - x as i64 + g.min_d as i64;
        assert!(base(g.min_x1) + nd as i64 <= w as i64 && base(g.max_x1 - 1) >= 0 && self.pix.len() >= g.width1 * nd);
        let rv: [*const u8; 6] = std::array::from_fn(|k| self.rv8[k][..w].as_ptr());
        let pix = self.pix.as_mut_ptr();
        for x in g.min_x1..g.max_x1 {
            let (us, us0, us1) = bt_triple(&self.sob, x);
            let (ur, ur0, ur1) = bt_triple(&self.raw, x);
            let b = base(x) as usize;
            // SAFETY: AVX2 is enabled for the whole build (the cfg above). Loads read rv[k][b + d .. b + d + 32]
            // (or + 16) with b + d + 32 <= b + nd <= w (asserted for the extreme x); stores write
            // pix[out + d .. out + d + 32] with out + nd <= width1·nd <= pix.len().
            unsafe {
                let out = pix.add((x - g.min_x1) * nd);
                let sp = |v: i16| _mm256_set1_epi8(v as u8 as i8);
                let (us, us0, us1, ur, ur0, ur1) = (sp(us), sp(us0), sp(us1), sp(ur), sp(ur0), sp(ur1));
                let mask = _mm256_set1_epi8(0x3f);
                let ld8 = |k: usize, o: usize| _mm256_loadu_si256(rv[k].add(o).cast());
                let bt = |u: __m256i, u0: __m256i, u1: __m256i, k: usize, o: usize| {
                    let (v, v0, v1) = (ld8(k, o), ld8(k + 1, o), ld8(k + 2, o));
                    let c0 = _mm256_max_epu8(_mm256_subs_epu8(u, v1), _mm256_subs_epu8(v0, u));
                    let c1 = _mm256_max_epu8(_mm256_subs_epu8(v, u1), _mm256_subs_epu8(u0, v));
                    _mm256_min_epu8(c0, c1)
                };
                let mut d = 0;
                while d + 32 <= nd {
                    let cs = bt(us, us0, us1, 0, b + d);
                    let cr = bt(ur, ur0, ur1, 3, b + d);
                    let c = _mm256_add_epi8(cs, _mm256_and_si256(_mm256_srli_epi16::<2>(cr), mask));
                    _mm256_storeu_si256(out.add(d).cast(), _mm256_cvtepu8_epi16(_mm256_castsi256_si128(c)));
                    _mm256_storeu_si256(out.add(d + 16).cast(), _mm256_cvtepu8_epi16(_mm256_extracti128_si256::<1>(c)));
                    d += 32;
                }
                if d < nd {
                    // The last 16 disparities (nd is a multiple of 16), same operations on 128 bits.
                    let h = _mm256_castsi256_si128;
                    let ld16 = |k: usize| _mm_loadu_si128(rv[k].add(b + d).cast());
                    let bt16 = |u: __m128i, u0: __m128i, u1: __m128i, k: usize| {
                        let (v, v0, v1) = (ld16(k), ld16(k + 1), ld16(k + 2));
                        let c0 = _mm_max_epu8(_mm_subs_epu8(u, v1), _mm_subs_epu8(v0, u));
                        let c1 = _mm_max_epu8(_mm_subs_epu8(v, u1), _mm_subs_epu8(u0, v));
                        _mm_min_epu8(c0, c1)
                    };
                    let cs = bt16(h(us), h(us0), h(us1), 0);
                    let cr = bt16(h(ur), h(ur0), h(ur1), 3);
                    let c = _mm_add_epi8(cs, _mm_and_si128(_mm_srli_epi16::<2>(cr), h(mask)));
                    _mm256_storeu_si256(out.add(d).cast(), _mm256_cvtepu8_epi16(c));
                }
            }
        }
    }

    /// Horizontal block sums of row `y` (`width1 × nd`) into `out`.
    pub fn hsum_row(
        &mut self,
        g: &Geometry,
        left: ImageView<'_, u8>,
        right: ImageView<'_, u8>,
        y: usize,
        out: &mut [i16],
    ) {
        self.hsum_row_with(g, left, right, y, out, |_, _| {});
    }

    /// [`RowCost::hsum_row`], also handing each stored chunk to `each(i, sums)` (`i` its offset in `out`, a
    /// multiple of 16 with `i + 16 <= width1·nd`), so callers fold the vertical sums into the same pass.
    pub fn hsum_row_with(
        &mut self,
        g: &Geometry,
        left: ImageView<'_, u8>,
        right: ImageView<'_, u8>,
        y: usize,
        out: &mut [i16],
        mut each: impl FnMut(usize, i16x16),
    ) {
        self.pixel_cost(g, left, right, y);
        let nd = g.nd;
        let w1 = g.width1;
        let sw2 = g.sw2;
        let (pix, out) = (&self.pix[..w1 * nd], &mut out[..w1 * nd]);
        let (pp, op) = (pix.as_ptr(), out.as_mut_ptr());
        // Exact in i16: at most 127 · (2·63 + 63) < 32767.
        for d in (0..nd).step_by(LANES) {
            // SAFETY: every row index used is below w1 (clamped), so each access is inside the w1·nd slices.
            unsafe {
                let mut acc = ldp(pp.add(d)) * i16x16::splat(sw2 as i16 + 1);
                for j in 1..=sw2 {
                    acc += ldp(pp.add(j.min(w1 - 1) * nd + d));
                }
                stp(op.add(d), acc);
                each(d, acc);
            }
        }
        for x in 1..w1 {
            let add = (x + sw2).min(w1 - 1) * nd;
            let sub = x.saturating_sub(sw2 + 1) * nd;
            for d in (0..nd).step_by(LANES) {
                // SAFETY: as above (add, sub and x are rows below w1).
                unsafe {
                    let v = ldp(op.add((x - 1) * nd + d)) + ldp(pp.add(add + d)) - ldp(pp.add(sub + d));
                    stp(op.add(x * nd + d), v);
                    each(x * nd + d, v);
                }
            }
        }
    }
}

/// Scalar reference of one pixel cost (tests).
#[cfg(test)]
pub(crate) fn pixel_cost_scalar(
    g: &Geometry,
    left: ImageView<'_, u8>,
    right: ImageView<'_, u8>,
    y: usize,
    x: usize,
    d: usize,
) -> i16 {
    let w = g.width;
    let mut ls = vec![0; w];
    let mut lr = vec![0; w];
    let mut rs = vec![0; w];
    let mut rr = vec![0; w];
    prefilter(left, y, g.ftzero, &mut ls, &mut lr);
    prefilter(right, y, g.ftzero, &mut rs, &mut rr);
    let xr = (x as i64 - g.min_d as i64 - d as i64) as usize;
    let bt = |a: &[i16], b: &[i16]| -> i32 {
        let (u, u0, u1) = bt_triple(a, x);
        let (v, v0, v1) = bt_triple(b, xr);
        let c0 = 0.max(u as i32 - v1 as i32).max(v0 as i32 - u as i32);
        let c1 = 0.max(v as i32 - u1 as i32).max(u0 as i32 - v as i32);
        c0.min(c1)
    };
    (bt(&ls, &rs) + (bt(&lr, &rr) >> 2)) as i16
}
