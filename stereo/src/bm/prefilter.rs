//! StereoBM's two prefilters (OpenCV `prefilterXSobel`, `prefilterNorm` in `modules/stereo/src/stereobm.cpp`).
//!
//! ```text
//! xsobel(x, y) = clamp(Σ_{r=-1..1} w_r (I[y+r][x+1] - I[y+r][x-1]), -cap, cap) + cap,  w = (1, 2, 1)
//!     rows reflect-101 at the top/bottom, columns 0 and W-1 = cap;
//!     rows are done in pairs, so when H is odd the last row is all cap (OpenCV's rule, kept).
//! norm(x, y)   = clamp(((4c + l + r + u + d) * g - box(x, y) * s) >> 10, -cap, cap) + cap
//!     box = sum over the ws×ws window (replicated borders), g = s·(ws²/8), s = (1024 + ws²/8) / (2·ws²/8);
//!     at x = 0 and x = W-1 the missing horizontal neighbour is replaced by the centre (5c).
//! ```
//! Exact integer arithmetic, bit-exact with OpenCV.

/// `clamp(v, -cap, cap) + cap` as u8.
#[inline]
fn tab(v: i32, cap: i32) -> u8 {
    (v.clamp(-cap, cap) + cap) as u8
}

/// The XSOBEL prefilter of a packed `w × h` image into `dst` (packed, same size).
pub(crate) fn xsobel(src: &[u8], w: usize, h: usize, cap: i32, dst: &mut [u8]) {
    let val0 = cap as u8;
    let mut y = 0;
    while y + 1 < h {
        let r1 = y;
        let r0 = if y > 0 { y - 1 } else { y + 1 };
        let r2 = y + 1;
        let r3 = if y + 2 < h { y + 2 } else { y };
        let (s0, s1, s2, s3) =
            (&src[r0 * w..r0 * w + w], &src[r1 * w..r1 * w + w], &src[r2 * w..r2 * w + w], &src[r3 * w..r3 * w + w]);
        let (d0, d1) = dst[y * w..(y + 2) * w].split_at_mut(w);
        d0[0] = val0;
        d1[0] = val0;
        d0[w - 1] = val0;
        d1[w - 1] = val0;
        for x in 1..w.saturating_sub(1) {
            let g0 = i32::from(s0[x + 1]) - i32::from(s0[x - 1]);
            let g1 = i32::from(s1[x + 1]) - i32::from(s1[x - 1]);
            let g2 = i32::from(s2[x + 1]) - i32::from(s2[x - 1]);
            let g3 = i32::from(s3[x + 1]) - i32::from(s3[x - 1]);
            d0[x] = tab(g0 + 2 * g1 + g2, cap);
            d1[x] = tab(g1 + 2 * g2 + g3, cap);
        }
        y += 2;
    }
    for row in y..h {
        dst[row * w..row * w + w].fill(val0);
    }
}

/// The NORMALIZED_RESPONSE prefilter (window `ws`, odd) of a packed `w × h` image into `dst`.
pub(crate) fn normalized(src: &[u8], w: usize, h: usize, ws: usize, cap: i32, dst: &mut [u8]) {
    let w2 = ws / 2;
    let sg0 = (ws * ws / 8) as i32;
    let scale_s = (1024 + sg0) / (sg0 * 2);
    let scale_g = sg0 * scale_s;
    let row = |r: usize| &src[r * w..r * w + w];
    // vsum[x] = column sum over rows clamp(y - w2 .. y + w2), kept incrementally like OpenCV (top row weighted).
    let mut vsum = vec![0i32; w];
    for x in 0..w {
        vsum[x] = i32::from(src[x]) * (w2 as i32 + 2);
    }
    for yy in 1..w2 {
        let r = row(yy.min(h - 1));
        for x in 0..w {
            vsum[x] += i32::from(r[x]);
        }
    }
    for y in 0..h {
        let top = row(y.saturating_sub(w2 + 1));
        let bottom = row((y + w2).min(h - 1));
        let prev = row(y.saturating_sub(1));
        let curr = row(y);
        let next = row((y + 1).min(h - 1));
        for x in 0..w {
            vsum[x] += i32::from(bottom[x]) - i32::from(top[x]);
        }
        // Columns outside the image replicate the border column.
        let at = |x: isize| vsum[x.clamp(0, w as isize - 1) as usize];
        let mut sum = vsum[0] * (w2 as i32 + 1);
        for x in 1..=w2 {
            sum += at(x as isize);
        }
        let d = &mut dst[y * w..y * w + w];
        let c = |x: usize| i32::from(curr[x]);
        let v =
            ((c(0) * 5 + c(1.min(w - 1)) + i32::from(prev[0]) + i32::from(next[0])) * scale_g - sum * scale_s) >> 10;
        d[0] = tab(v, cap);
        let mut x = 1usize;
        while x + 1 < w {
            sum += at((x + w2) as isize) - at(x as isize - w2 as isize - 1);
            let v = ((c(x) * 4 + c(x - 1) + c(x + 1) + i32::from(prev[x]) + i32::from(next[x])) * scale_g
                - sum * scale_s)
                >> 10;
            d[x] = tab(v, cap);
            x += 1;
        }
        if w > 1 {
            sum += at((x + w2) as isize) - at(x as isize - w2 as isize - 1);
            let v = ((c(x) * 5 + c(x - 1) + i32::from(prev[x]) + i32::from(next[x])) * scale_g - sum * scale_s) >> 10;
            d[x] = tab(v, cap);
        }
    }
}
