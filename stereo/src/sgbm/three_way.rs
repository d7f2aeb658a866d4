//! MODE_SGBM_3WAY: left, up and right paths, rows in 4 fixed stripes (OpenCV's `computeDisparity3WaySGBM<4>`).
//!
//! ```text
//! stripe_sz = ceil(H / 4);  overlap = (blockSize / 2 + 1) + ceil(0.1 · stripe_sz)     (blockSize as given)
//! stripe n runs rows [max(n·stripe_sz − overlap, 0), min((n+1)·stripe_sz, H)) from scratch (vertical sums and
//! the up path restart at its first row); output row i comes from stripe i / stripe_sz
//! per row: L = C + min(min(Lp[d−1], Lp[d+1]) + P1, min(Lp[d], m + P2)) − (m + P2)     (m + P2 saturated)
//!          S = (R + L) + T;  argmin with OpenCV's 8-lane tie rule; uniqueness S < (100·min)/(100−ratio) + 1
//! ```
//! The stripes make the result depend on them (not on the thread count): we reproduce them exactly, and since each
//! stripe restarts from scratch and owns its output rows, they run in parallel (rayon) with identical results.

use peregrine_kernels::{Image, ImageView};
use rayon::prelude::*;
use wide::i16x16;

use super::Geometry;
use super::cost::{LANES, RowCost, down1, hmin_splat, lane_index, lane0, ld, ldp, st, stp, swap_halves, two_rows, up1};
use super::sgbm5::{add_scaled, lr_check, subpixel};

const MAX: i16 = i16::MAX;

/// One path step from the previous pixel's `L[d − 1]`, `L[d]`, `L[d + 1]` chunks (OpenCV's 3WAY order).
#[inline(always)]
fn step_v(lm: i16x16, l0: i16x16, lp: i16x16, cpd: i16x16, p1: i16x16, mp2: i16x16) -> i16x16 {
    let side = lm.min(lp).saturating_add(p1);
    cpd.saturating_add(side.min(l0.min(mp2)).saturating_sub(mp2))
}

fn mp2(g: &Geometry, m: i16) -> i16x16 {
    i16x16::splat((m as i32 + g.p2).clamp(i16::MIN as i32, MAX as i32) as i16)
}

/// Per-stripe state and buffers.
struct Stripe<'a> {
    g: &'a Geometry,
    rc: RowCost,
    c: Vec<i16>,
    hsum: Vec<i16>,
    rows: usize,
    /// Left path, slots of nd + 2 with guards; slot 0 is column −1 (always 0), slot x + 1 column x.
    hor: Vec<i16>,
    top: [Vec<i16>; 2],
    top_min: [Vec<i16>; 2],
    right: [Vec<i16>; 2],
    disp2: Vec<i16>,
    disp2cost: Vec<i16>,
}

fn guarded(n: usize, nd: usize) -> Vec<i16> {
    let sl = nd + 2;
    let mut v = vec![0i16; n * sl];
    for s in 0..n {
        v[s * sl] = MAX;
        v[s * sl + nd + 1] = MAX;
    }
    v
}

impl<'a> Stripe<'a> {
    fn new(g: &'a Geometry) -> Self {
        let (nd, w1) = (g.nd, g.width1);
        let rows = 2 * g.sh2 + 2;
        Stripe {
            g,
            rc: RowCost::new(g),
            c: vec![g.p2 as i16; w1 * nd],
            hsum: vec![0; rows * w1 * nd],
            rows,
            hor: guarded(w1 + 1, nd),
            top: [guarded(w1, nd), guarded(w1, nd)],
            top_min: [vec![0; w1], vec![0; w1]],
            right: [guarded(1, nd), guarded(1, nd)],
            disp2: vec![0; g.width],
            disp2cost: vec![0; g.width],
        }
    }

    fn vertical(&mut self, left: ImageView<'_, u8>, right: ImageView<'_, u8>, y: usize, start: usize) {
        let g = self.g;
        let (h, wd) = (g.height, g.width1 * g.nd);
        let rows = self.rows;
        let hs = |r: usize| (r % rows) * wd;
        if y == start {
            for k in start..=start + g.sh2 {
                let kk = k.min(h - 1);
                if k < h {
                    self.rc.hsum_row(g, left, right, k, &mut self.hsum[hs(k)..hs(k) + wd]);
                }
                let scale = if k == start { g.sh2 as i32 + 1 } else { 1 };
                add_scaled(&mut self.c, &self.hsum[hs(kk)..hs(kk) + wd], scale);
            }
        } else {
            let k = y + g.sh2;
            let sub = hs((y as i64 - g.sh2 as i64 - 1).max(start as i64) as usize);
            let add = hs(k.min(h - 1));
            // The add and sub rows are distinct rows of the ring (2·sh2 + 1 apart, the ring has 2·sh2 + 2).
            let (addrow, subrow) = two_rows(&mut self.hsum, add, sub, wd);
            let c = &mut self.c[..wd];
            if k < h {
                let (cp, sp) = (c.as_mut_ptr(), subrow.as_ptr());
                // The vertical update folded into the horizontal pass (as OpenCV's 3WAY does).
                self.rc.hsum_row_with(g, left, right, k, addrow, |i, v| {
                    // SAFETY: hsum_row_with passes i + 16 <= width1·nd = wd, the length of c and subrow.
                    unsafe { stp(cp.add(i), ldp(cp.add(i)).saturating_add(v).saturating_sub(ldp(sp.add(i)))) }
                });
            } else {
                for i in (0..wd).step_by(LANES) {
                    let v = ld(c, i).saturating_add(ld(addrow, i)).saturating_sub(ld(subrow, i));
                    st(c, i, v);
                }
            }
        }
    }

    /// One row: aggregation and selection into `row` (already filled with the invalid value).
    fn row(&mut self, row: &mut [i16], parity: usize) {
        let g = self.g;
        let inv = g.invalid();
        self.disp2.fill(inv);
        self.disp2cost.fill(MAX);
        let (ta, tb) = self.top.split_at_mut(1);
        let (tma, tmb) = self.top_min.split_at_mut(1);
        let (tprev, tcur, tmprev, tmcur) = if parity == 0 {
            (&tb[0], &mut ta[0], &tmb[0], &mut tma[0])
        } else {
            (&ta[0], &mut tb[0], &tma[0], &mut tmb[0])
        };
        let [ra, rb] = &mut self.right;
        let (disp2, disp2cost) = (&mut self.disp2[..], &mut self.disp2cost[..]);
        aggregate(g, &self.c, &mut self.hor, tprev, tcur, tmprev, tmcur, ra, rb, disp2, disp2cost, row);
        lr_check(g, row, &self.disp2);
    }
}

/// Both passes of one row into `row` (disparities before the left-right check) and `disp2`/`disp2cost`. A
/// function of its own, called with the stripe's distinct buffers, so LLVM treats them as non-aliasing while the
/// loops use unchecked accesses.
#[inline(never)]
#[allow(clippy::too_many_arguments)]
fn aggregate(
    g: &Geometry,
    c: &[i16],
    hor: &mut [i16],
    tprev: &[i16],
    tcur: &mut [i16],
    tmprev: &[i16],
    tmcur: &mut [i16],
    ra: &mut [i16],
    rb: &mut [i16],
    disp2: &mut [i16],
    disp2cost: &mut [i16],
    row: &mut [i16],
) {
    let (nd, w1) = (g.nd, g.width1);
    let sl = nd + 2;
    let p1 = i16x16::splat(g.p1 as i16);
    let c = &c[..w1 * nd];
    let hor = &mut hor[..(w1 + 1) * sl];
    let (tprev, tcur) = (&tprev[..w1 * sl], &mut tcur[..w1 * sl]);
    let (tmprev, tmcur) = (&tmprev[..w1], &mut tmcur[..w1]);
    let (cp, hp, tpp, tcp) = (c.as_ptr(), hor.as_mut_ptr(), tprev.as_ptr(), tcur.as_mut_ptr());
    let max = i16x16::splat(MAX);
    // Forward: left and top. The left path's previous slot is read at its store offsets and shifted in
    // registers (see `down1`); the top path's comes from the previous row and is read directly.
    // P2 fits int16 (validated), so a saturating add is OpenCV's saturate_cast(min + P2).
    let p2 = i16x16::splat(g.p2 as i16);
    let mut lmin = i16x16::splat(0);
    for x in 0..w1 {
        let lm = lmin.saturating_add(p2);
        let tm = mp2(g, tmprev[x]);
        let mut ml = max;
        let mut mt = max;
        // SAFETY: slots are `sl = nd + 2` wide and every access below stays inside its slot: chunk loads at
        // d, d + 1, d + 2 (d + 16 <= nd) end by d + 18 <= sl, the look-ahead at d + 17 only when d + 32 <= nd;
        // hor has w1 + 1 slots (read x, write x + 1), tprev/tcur w1 slots, c w1 rows of nd (sliced above).
        unsafe {
            let (lp, lo) = (hp.add(x * sl).cast_const(), hp.add((x + 1) * sl));
            let (tp, to, cx) = (tpp.add(x * sl), tcp.add(x * sl), cp.add(x * nd));
            let (mut lprev, mut lcur) = (max, ldp(lp.add(1)));
            for d in (0..nd).step_by(LANES) {
                let cpd = ldp(cx.add(d));
                let lnext = if d + LANES < nd { ldp(lp.add(d + LANES + 1)) } else { max };
                let l = step_v(down1(lprev, lcur), lcur, up1(lcur, lnext), cpd, p1, lm);
                (lprev, lcur) = (lcur, lnext);
                stp(lo.add(d + 1), l);
                ml = ml.min(l);
                let t = step_v(ldp(tp.add(d)), ldp(tp.add(d + 1)), ldp(tp.add(d + 2)), cpd, p1, tm);
                stp(to.add(d + 1), t);
                mt = mt.min(t);
            }
        }
        lmin = hmin_splat(ml);
        tmcur[x] = lane0(hmin_splat(mt));
    }
    // Backward: right path, totals, selection.
    ra[1..=nd].fill(0);
    rb[1..=nd].fill(0);
    let (rap, rbp) = (ra[..sl].as_mut_ptr(), rb[..sl].as_mut_ptr());
    let mut rmin = i16x16::splat(0);
    for x in (0..w1).rev() {
        let rm = rmin.saturating_add(p2);
        let (rp, rcur) = if x % 2 == 0 { (rbp.cast_const(), rap) } else { (rap.cast_const(), rbp) };
        let mut mr = max;
        let mut lane_min = max;
        let mut lane_pos = i16x16::splat(0);
        // SAFETY: as in the forward loop; the two right slots are distinct `sl`-long buffers.
        unsafe {
            let (tot, tc, cx) = (hp.add((x + 1) * sl + 1), tcp.add(x * sl + 1), cp.add(x * nd));
            let (mut rprev, mut rcur_v) = (max, ldp(rp.add(1)));
            for d in (0..nd).step_by(LANES) {
                let cpd = ldp(cx.add(d));
                let rnext = if d + LANES < nd { ldp(rp.add(d + LANES + 1)) } else { max };
                let r = step_v(down1(rprev, rcur_v), rcur_v, up1(rcur_v, rnext), cpd, p1, rm);
                (rprev, rcur_v) = (rcur_v, rnext);
                stp(rcur.add(d + 1), r);
                mr = mr.min(r);
                let sv = r.saturating_add(ldp(tot.add(d))).saturating_add(ldp(tc.add(d)));
                stp(tot.add(d), sv);
                lane_min = lane_min.min(sv);
                lane_pos = lane_min.simd_eq(sv).select(i16x16::splat(d as i16), lane_pos);
            }
        }
        rmin = hmin_splat(mr);
        let (min_cost, best) = eight_lane_argmin(lane_min, lane_pos);
        // SAFETY: slot x + 1 of hor, past its guard: nd elements inside the slice (no other borrow of hor).
        let tot = unsafe { std::slice::from_raw_parts(hp.add((x + 1) * sl + 1).cast_const(), nd) };
        if g.uniqueness > 0 {
            let thresh = (100 * min_cost as i32) / (100 - g.uniqueness);
            let t16 = (thresh + 1) as i16;
            let (lo, hi) = (best as i32 - 1, best as i32 + 1);
            if tot.iter().enumerate().any(|(d, &v)| v < t16 && ((d as i32) < lo || (d as i32) > hi)) {
                continue;
            }
        }
        let d = best as i32;
        let x2 = x as i32 + g.min_x1 as i32 - d - g.min_d;
        if 0 <= x2 && (x2 as usize) < g.width && disp2cost[x2 as usize] > min_cost {
            disp2cost[x2 as usize] = min_cost;
            disp2[x2 as usize] = (d + g.min_d) as i16;
        }
        row[x + g.min_x1] = (subpixel(tot, d) + g.min_d * 16) as i16;
    }
}

/// OpenCV's 3WAY argmin on 8-lane vectors: per lane the last chunk reaching the lane minimum, then the smallest
/// index among lanes holding the global minimum. `lane_min`/`lane_pos` are the same per 16-lane lane (`lane_pos`
/// the chunk start of the last chunk reaching `lane_min`). The 8-lane lane `l` is our lanes `l` and `l + 8`.
#[inline(always)]
fn eight_lane_argmin(lane_min: i16x16, lane_pos: i16x16) -> (i16, i16) {
    let idx = lane_pos + lane_index();
    let m8 = lane_min.min(swap_halves(lane_min));
    let cand = lane_min.simd_eq(m8).select(idx, i16x16::splat(-1));
    let last = cand.max(swap_halves(cand));
    let m = m8.reduce_min();
    let best = m8.simd_eq(i16x16::splat(m)).select(last, i16x16::splat(MAX)).reduce_min();
    (m, best)
}

/// Scalar form of [`eight_lane_argmin`] (tests).
#[cfg(test)]
pub(crate) fn eight_lane_argmin_scalar(mn: [i16; LANES], ps: [i16; LANES]) -> (i16, i16) {
    let m8: [i16; 8] = std::array::from_fn(|l| mn[l].min(mn[l + 8]));
    let last: [i16; 8] = std::array::from_fn(|l| {
        let da = ps[l] + l as i16;
        let db = ps[l + 8] + l as i16 + 8;
        match (mn[l] == m8[l], mn[l + 8] == m8[l]) {
            (true, true) => da.max(db),
            (true, false) => da,
            _ => db,
        }
    });
    let m = *m8.iter().min().unwrap_or(&MAX);
    let best = (0..8).filter(|&l| m8[l] == m).map(|l| last[l]).min().unwrap_or(0);
    (m, best)
}

#[cfg(test)]
pub(crate) fn eight_lane_argmin_v(mn: [i16; LANES], ps: [i16; LANES]) -> (i16, i16) {
    eight_lane_argmin(i16x16::from(mn), i16x16::from(ps))
}

/// Runs stripe `n` from scratch and writes its output rows `[n·sz, min((n + 1)·sz, H))` into `dst`.
fn stripe_rows(
    g: &Geometry,
    n: i64,
    sz: i64,
    overlap: i64,
    left: ImageView<'_, u8>,
    right: ImageView<'_, u8>,
    dst: &mut [i16],
) {
    let (w, h) = (g.width, g.height);
    let inv = g.invalid();
    let start = (n * sz - overlap).min(h as i64).max(0) as usize;
    let end = ((n + 1) * sz).min(h as i64).max(0) as usize;
    let dst_offset = if n == 0 { overlap } else { 0 };
    // Output rows i of this stripe read buffer row overlap + i % sz, i.e. source row y below.
    let first_i = (n * sz).min(h as i64) as usize;
    let last_i = ((n + 1) * sz).min(h as i64) as usize;
    let wanted = |i: usize| -> Option<usize> {
        let y = start as i64 + overlap + (i as i64 - n * sz) - dst_offset;
        (y >= start as i64 && y < end as i64).then_some(y as usize)
    };
    if first_i >= last_i || start >= end {
        return;
    }
    let mut map = vec![usize::MAX; end - start];
    for i in first_i..last_i {
        if let Some(y) = wanted(i) {
            map[y - start] = i;
        }
    }
    let mut stripe = Stripe::new(g);
    let mut row = vec![inv; w];
    for y in start..end {
        stripe.vertical(left, right, y, start);
        row.fill(inv);
        stripe.row(&mut row, (y - start) % 2);
        if map[y - start] != usize::MAX {
            let o = (map[y - start] - first_i) * w;
            dst[o..o + w].copy_from_slice(&row);
        }
    }
}

/// The 4 stripes are independent (each restarts its sums and paths), so they run in parallel; each writes only
/// its own output rows, so the result does not depend on the thread count.
pub(crate) fn compute(g: &Geometry, block_size: i32, left: ImageView<'_, u8>, right: ImageView<'_, u8>) -> Image<i16> {
    let (w, h) = (g.width, g.height);
    const NSTRIPES: usize = 4;
    let sz = (h as f64 / NSTRIPES as f64).ceil() as i64;
    let overlap = (block_size / 2 + 1) as i64 + (0.1 * sz as f64).ceil() as i64;
    let mut out = Image::<i16>::filled(w, h, g.invalid());
    // Chunk n holds output rows [n·sz, (n + 1)·sz): exactly stripe n's (at most NSTRIPES chunks).
    out.as_mut_slice().par_chunks_mut(sz as usize * w).enumerate().for_each(|(n, dst)| {
        stripe_rows(g, n as i64, sz, overlap, left, right, dst);
    });
    out
}
