//! MODE_SGBM: five aggregation directions in one top-to-bottom pass (OpenCV's `computeDisparitySGBM`, npasses 1).
//!
//! ```text
//! C  = running vertical sum of hsum rows, in place, started at P2        (saturating, OpenCV's order)
//! forward  x = 0..width1:   L0 from (x−1, y), L1 (x−1, y−1), L2 (x, y−1), L3 (x+1, y−1);  S = L0+L1+L2+L3
//! backward x = width1−1..0: L4 from (x+1, y);  S += L4;  d* = first argmin S;  uniqueness; disp2; sub-pixel
//! left-right check against disp2 (the best left column per right column, by cost)
//! ```
//! Outside the image the previous path costs and their minima are 0; `L[−1] = L[D] = 32767`.

use peregrine_kernels::{Image, ImageView};
use wide::i16x16;

use super::Geometry;
use super::cost::{LANES, RowCost, down1, lane_index, ld, ldp, st, stp, two_rows, up1};

const MAX: i16 = i16::MAX;

/// One path step for a vector of disparities from the previous pixel's `L[d − 1]`, `L[d]`, `L[d + 1]` chunks:
/// `C + min(Lp[d], Lp[d−1]+P1, Lp[d+1]+P1, delta) − delta`, saturating in OpenCV's order.
#[inline(always)]
fn step_v(lm: i16x16, l0: i16x16, lp: i16x16, cpd: i16x16, p1: i16x16, delta: i16x16) -> i16x16 {
    let m = l0.min(lm.saturating_add(p1)).min(lp.saturating_add(p1)).min(delta);
    m.saturating_sub(delta).saturating_add(cpd)
}

/// Saturating `a + b * scale` in i16, as OpenCV's `v_add(a, v_mul(b, scale))` (both saturating).
pub(crate) fn add_scaled(c: &mut [i16], h: &[i16], scale: i32) {
    for (c, &h) in c.iter_mut().zip(h) {
        let m = (h as i32 * scale).clamp(i16::MIN as i32, i16::MAX as i32) as i16;
        *c = c.saturating_add(m);
    }
}

/// First index of the minimum in OpenCV's `min_pos` form: `(min, index)`, index −1 when all are 32767.
#[inline(always)]
pub(crate) fn first_min(minv: i16x16, best: i16x16) -> (i16, i16) {
    let m = minv.reduce_min();
    let pos = minv.simd_eq(i16x16::splat(m)).select(best + lane_index(), i16x16::splat(MAX)).reduce_min();
    (m, pos)
}

/// Scalar form of [`first_min`] (tests).
#[cfg(test)]
pub(crate) fn first_min_scalar(mv: [i16; LANES], bv: [i16; LANES]) -> (i16, i16) {
    let m = *mv.iter().min().unwrap_or(&MAX);
    let pos = (0..LANES).filter(|&l| mv[l] == m).map(|l| bv[l].wrapping_add(l as i16)).min().unwrap_or(MAX);
    (m, pos)
}

/// Uniqueness: true when some `d` with `|d − best| > 1` has `S[d]·(100 − ratio) < min·100`.
pub(crate) fn not_unique(s: &[i16], best: i32, min: i32, ratio: i32, tmp: &mut [i16]) -> bool {
    if ratio == 0 {
        return false;
    }
    let t = (min * 100 - 1).div_euclid(100 - ratio);
    let nd = s.len();
    tmp.copy_from_slice(s);
    for d in (best - 1).max(0)..=(best + 1).min(nd as i32 - 1) {
        tmp[d as usize] = MAX;
    }
    let mut m = i16x16::splat(MAX);
    for d in (0..nd).step_by(LANES) {
        m = m.min(ld(tmp, d));
    }
    // nd >= 16, so some d lies outside the window and `m` is a real value (or 32767 = a real one).
    m.reduce_min() as i32 <= t
}

/// Sub-pixel disparity ×16 (before adding minD·16) from the summed costs, OpenCV's parabola.
#[inline]
pub(crate) fn subpixel(s: &[i16], d: i32) -> i32 {
    let nd = s.len() as i32;
    if 0 < d && d < nd - 1 {
        let (a, b, c) = (s[d as usize - 1] as i32, s[d as usize] as i32, s[d as usize + 1] as i32);
        let denom2 = (a + c - 2 * b).max(1);
        d * 16 + ((a - c) * 16 + denom2) / (denom2 * 2)
    } else {
        d * 16
    }
}

/// OpenCV's per-row left-right check.
pub(crate) fn lr_check(g: &Geometry, row: &mut [i16], disp2: &[i16]) {
    let inv = g.invalid();
    let w = g.width as i32;
    for x in g.min_x1..g.max_x1 {
        let d1 = row[x] as i32;
        if d1 == inv as i32 {
            continue;
        }
        let d_lo = d1 >> 4;
        let d_hi = (d1 + 15) >> 4;
        let (x_lo, x_hi) = (x as i32 - d_lo, x as i32 - d_hi);
        let bad = |xx: i32, dd: i32| {
            0 <= xx && xx < w && {
                let v = disp2[xx as usize] as i32;
                v >= g.min_d && (v - dd).abs() > g.disp12
            }
        };
        if bad(x_lo, d_lo) && bad(x_hi, d_hi) {
            row[x] = inv;
        }
    }
}

/// The forward pass of one row (directions 0..3) into `cur` (path slots), `mcur` (their minima) and `s` (their
/// sums), from the previous row's `prev`/`mprev`. A function of its own so that the distinct buffers reach LLVM
/// as non-aliasing arguments while the loop body uses unchecked accesses.
#[inline(never)]
fn forward(g: &Geometry, cur: &mut [i16], prev: &[i16], mcur: &mut [i16], mprev: &[i16], c: &[i16], s: &mut [i16]) {
    let (nd, w1) = (g.nd, g.width1);
    let sl = nd + 2;
    let sidx = |x: usize, dir: usize| x * 4 + dir;
    let nslots = (w1 + 2) * 4;
    assert!(cur.len() >= nslots * sl && prev.len() >= nslots * sl && mcur.len() >= nslots && mprev.len() >= nslots);
    assert!(c.len() >= w1 * nd && s.len() >= w1 * nd);
    let p1 = i16x16::splat(g.p1 as i16);
    let max = i16x16::splat(MAX);
    let (curp, prevp, cp, sp) = (cur.as_mut_ptr(), prev.as_ptr(), c.as_ptr(), s.as_mut_ptr());
    for x in 0..w1 {
        let xs = x + 1;
        let pr = [sidx(xs - 1, 1), sidx(xs, 2), sidx(xs + 1, 3)];
        let deltas = [
            i16x16::splat((g.p2 + mcur[sidx(xs - 1, 0)] as i32) as i16),
            i16x16::splat((g.p2 + mprev[pr[0]] as i32) as i16),
            i16x16::splat((g.p2 + mprev[pr[1]] as i32) as i16),
            i16x16::splat((g.p2 + mprev[pr[2]] as i32) as i16),
        ];
        let mut mins = [max; 4];
        // SAFETY: every slot index used is below (w1 + 2)·4 = nslots (asserted lengths) and every access stays
        // inside its `sl = nd + 2` slot (loads at d..d + 2 with d + 16 <= nd end by d + 18 <= sl; the look-ahead
        // at d + 17 only when d + 32 <= nd); the slots written, (xs, 0..3), differ from the one read in `cur`,
        // (xs − 1, 0); c and s hold w1 rows of nd.
        unsafe {
            let p0 = curp.add(sidx(xs - 1, 0) * sl).cast_const();
            let o = curp.add(sidx(xs, 0) * sl + 1);
            let (q1, q2, q3) = (prevp.add(pr[0] * sl), prevp.add(pr[1] * sl), prevp.add(pr[2] * sl));
            let (cx, sx) = (cp.add(x * nd), sp.add(x * nd));
            // Direction 0's previous slot is read at its store offsets and shifted in registers (see `down1`).
            let (mut qprev, mut qcur) = (max, ldp(p0.add(1)));
            for d in (0..nd).step_by(LANES) {
                let cpd = ldp(cx.add(d));
                let qnext = if d + LANES < nd { ldp(p0.add(d + LANES + 1)) } else { max };
                let l0 = step_v(down1(qprev, qcur), qcur, up1(qcur, qnext), cpd, p1, deltas[0]);
                (qprev, qcur) = (qcur, qnext);
                let l1 = step_v(ldp(q1.add(d)), ldp(q1.add(d + 1)), ldp(q1.add(d + 2)), cpd, p1, deltas[1]);
                let l2 = step_v(ldp(q2.add(d)), ldp(q2.add(d + 1)), ldp(q2.add(d + 2)), cpd, p1, deltas[2]);
                let l3 = step_v(ldp(q3.add(d)), ldp(q3.add(d + 1)), ldp(q3.add(d + 2)), cpd, p1, deltas[3]);
                stp(o.add(d), l0);
                stp(o.add(sl + d), l1);
                stp(o.add(2 * sl + d), l2);
                stp(o.add(3 * sl + d), l3);
                mins[0] = mins[0].min(l0);
                mins[1] = mins[1].min(l1);
                mins[2] = mins[2].min(l2);
                mins[3] = mins[3].min(l3);
                stp(sx.add(d), l0.saturating_add(l1).saturating_add(l2).saturating_add(l3));
            }
        }
        for (k, m) in mins.iter().enumerate() {
            mcur[sidx(xs, k)] = m.reduce_min();
        }
    }
}

pub(crate) fn compute(g: &Geometry, left: ImageView<'_, u8>, right: ImageView<'_, u8>) -> Image<i16> {
    let (w, h, nd, w1) = (g.width, g.height, g.nd, g.width1);
    let sl = nd + 2;
    let nslots = (w1 + 2) * 4;
    let sidx = |x: usize, dir: usize| x * 4 + dir; // x is column + 1
    let mut lr = [vec![0i16; nslots * sl], vec![0i16; nslots * sl]];
    for b in lr.iter_mut() {
        for s in 0..nslots {
            b[s * sl] = MAX;
            b[s * sl + nd + 1] = MAX;
        }
    }
    let mut minlr = [vec![0i16; nslots], vec![0i16; nslots]];
    let rows = 2 * g.sh2 + 3;
    let mut hsum = vec![0i16; rows * w1 * nd];
    let hs = |r: usize| (r % rows) * w1 * nd;
    let mut c = vec![g.p2 as i16; w1 * nd];
    let mut s = vec![0i16; w1 * nd];
    let mut tmp = vec![0i16; nd];
    let mut rc = RowCost::new(g);
    let inv = g.invalid();
    let mut out = Image::<i16>::filled(w, h, inv);
    let mut disp2 = vec![inv; w];
    let mut disp2cost = vec![MAX; w];
    let p1 = i16x16::splat(g.p1 as i16);
    let wd = w1 * nd;

    for y in 0..h {
        // Vertical sums.
        if y == 0 {
            for k in 0..=g.sh2 {
                let kk = k.min(h - 1);
                if k < h {
                    rc.hsum_row(g, left, right, k, &mut hsum[hs(k)..hs(k) + wd]);
                }
                add_scaled(&mut c, &hsum[hs(kk)..hs(kk) + wd], if k == 0 { g.sh2 as i32 + 1 } else { 1 });
            }
        } else {
            let k = y + g.sh2;
            let sub = hs(y.saturating_sub(g.sh2 + 1));
            let add = hs(k.min(h - 1));
            if k < h {
                // The vertical update folded into the horizontal pass, in OpenCV's order (column 0: + add − sub,
                // the others: − sub + add). The add and sub rows are distinct rows of the ring (2·sh2 + 1 apart,
                // the ring has 2·sh2 + 3).
                let (addrow, subrow) = two_rows(&mut hsum, add, sub, wd);
                let (cp, sp) = (c[..wd].as_mut_ptr(), subrow.as_ptr());
                rc.hsum_row_with(g, left, right, k, addrow, |i, v| {
                    // SAFETY: hsum_row_with passes i + 16 <= width1·nd = wd, the length of c and subrow.
                    unsafe {
                        let (cv, sv) = (ldp(cp.add(i)), ldp(sp.add(i)));
                        let r = if i < nd {
                            cv.saturating_add(v).saturating_sub(sv)
                        } else {
                            cv.saturating_sub(sv).saturating_add(v)
                        };
                        stp(cp.add(i), r);
                    }
                });
            } else {
                for i in (0..wd).step_by(LANES) {
                    let v = ld(&c, i).saturating_sub(ld(&hsum, sub + i)).saturating_add(ld(&hsum, add + i));
                    st(&mut c, i, v);
                }
            }
        }

        let (b0, b1) = lr.split_at_mut(1);
        let (m0, m1) = minlr.split_at_mut(1);
        let (cur, prev, mcur, mprev) = if y % 2 == 0 {
            (&mut b0[0], &b1[0], &mut m0[0], &m1[0])
        } else {
            (&mut b1[0], &b0[0], &mut m1[0], &m0[0])
        };

        // Forward: directions 0..3.
        forward(g, cur, prev, mcur, mprev, &c[..wd], &mut s[..wd]);

        // Backward: direction 4 (right to left), selection.
        disp2.fill(inv);
        disp2cost.fill(MAX);
        let orow = out.row_mut(y);
        for x in (0..w1).rev() {
            let xs = x + 1;
            let delta = i16x16::splat((g.p2 + mcur[sidx(xs + 1, 0)] as i32) as i16);
            let (before, after) = cur.split_at_mut(sidx(xs + 1, 0) * sl);
            let p = &after[..sl];
            let o = &mut before[sidx(xs, 0) * sl..sidx(xs, 0) * sl + sl];
            let mut minl = i16x16::splat(MAX);
            let mut mins = i16x16::splat(MAX);
            let mut best = i16x16::splat(-1);
            let (mut qprev, mut qcur) = (i16x16::splat(MAX), ld(p, 1));
            for d in (0..nd).step_by(LANES) {
                let cpd = ld(&c, x * nd + d);
                let qnext = if d + LANES < nd { ld(p, d + LANES + 1) } else { i16x16::splat(MAX) };
                let l = step_v(down1(qprev, qcur), qcur, up1(qcur, qnext), cpd, p1, delta);
                (qprev, qcur) = (qcur, qnext);
                st(o, d + 1, l);
                minl = minl.min(l);
                let sv = l.saturating_add(ld(&s, x * nd + d));
                st(&mut s, x * nd + d, sv);
                best = mins.simd_gt(sv).select(i16x16::splat(d as i16), best);
                mins = mins.min(sv);
            }
            mcur[sidx(xs, 0)] = minl.reduce_min();
            let (min_s, best_d) = first_min(mins, best);
            let sp = &s[x * nd..x * nd + nd];
            if not_unique(sp, best_d as i32, min_s as i32, g.uniqueness, &mut tmp) {
                continue;
            }
            let d = best_d as i32;
            if d >= 0 {
                let x2 = (x as i32 + g.min_x1 as i32 - d - g.min_d) as usize;
                if disp2cost[x2] > min_s {
                    disp2cost[x2] = min_s;
                    disp2[x2] = (d + g.min_d) as i16;
                }
            }
            orow[x + g.min_x1] = (subpixel(sp, d) + g.min_d * 16) as i16;
        }
        lr_check(g, orow, &disp2);
    }
    out
}
