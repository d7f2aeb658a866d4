//! The f32 separable engine: row pass into an f32 ring, column pass, per band of rows.
//!
//! ```text
//! pad   = border-extended source row, converted to f32        (constant rows are all `cval`)
//! H[x]  = Σ_i kx[i] · pad[x + i]                               (anchor kx.len()/2, as OpenCV)
//! D[x]  = delta + Σ_j ky[j] · H_{y + j − ay}[x]
//! ```
//!
//! Both passes fold symmetric and antisymmetric kernels in OpenCV's order (`SymmRowSmallFilter`,
//! `SymmColumnFilter`): symmetric `s = k[c]·S[c] (+ delta); s += k[c+i]·(S[c+i] + S[c−i])`, antisymmetric
//! `s = (0 | delta); s += k[c+i]·(S[c+i] − S[c−i])`, general `s = (0 | delta); s += k[i]·S[i]`. Every operation is a
//! separate f32 multiply or add (no FMA), so the `wide` path (f32x8) equals the scalar oracle bit for bit.
//! Against OpenCV (whose vector code may fuse multiply-adds) the difference is a few f32 ulp of the sum of
//! |k|·|x|, well inside the rtol 1e-6 of the callers.

use super::engine::{self, Rows, Symmetry, symmetry};
use crate::border::Border;
use crate::image::{Image, ImageView, Pixel};
use crate::simd::SimdLevel;
use wide::f32x8;

const L: usize = 8;

#[inline(always)]
fn ld(s: &[f32], i: usize) -> f32x8 {
    let a: [f32; L] = s[i..i + L].try_into().expect("slice of 8");
    f32x8::new(a)
}

/// One 1-D pass over `n` outputs: `out[x] = init + Σ_i k[i]·src(i)[x]`, with `src(i)` the i-th input line, folded
/// per `sym`. Scalar oracle.
#[inline(always)]
fn pass_scalar<'a>(
    k: &[f32],
    sym: Symmetry,
    init: f32,
    src: &dyn Fn(usize) -> &'a [f32],
    out: &mut [f32],
    from: usize,
) {
    let n = k.len();
    let c = n / 2;
    for x in from..out.len() {
        let s = match sym {
            Symmetry::Symmetric => {
                let mut s = k[c] * src(c)[x] + init;
                for i in 1..=c {
                    s += k[c + i] * (src(c + i)[x] + src(c - i)[x]);
                }
                s
            }
            Symmetry::Antisymmetric => {
                let mut s = init;
                for i in 1..=c {
                    s += k[c + i] * (src(c + i)[x] - src(c - i)[x]);
                }
                s
            }
            Symmetry::General => {
                let mut s = init;
                for i in 0..n {
                    s += k[i] * src(i)[x];
                }
                s
            }
        };
        out[x] = s;
    }
}

/// The f32x8 version of [`pass_scalar`]; returns the number of outputs done (a multiple of 8), the caller
/// finishes the tail with the scalar code.
#[inline(always)]
fn pass_wide<'a>(
    k: &[f32],
    sym: Symmetry,
    init: f32,
    src: &dyn Fn(usize) -> &'a [f32],
    out: &mut [f32],
) -> usize {
    let done = out.len() / L * L;
    engine::with_lines(k.len(), src, |lines| {
        engine::specialize!(pass_wide_n, k, sym, init, lines, &mut out[..done])
    });
    done
}

#[inline(always)]
fn pass_wide_n<const N: usize>(
    k: &[f32],
    sym: Symmetry,
    init: f32,
    lines: &[&[f32]],
    out: &mut [f32],
) {
    let k = engine::fixed::<_, N>(k);
    let lines = engine::fixed::<_, N>(lines);
    let n = k.len();
    let c = n / 2;
    let vinit = f32x8::splat(init);
    let kv = |i: usize| f32x8::splat(k[i]);
    for x in (0..out.len()).step_by(L) {
        let s = match sym {
            Symmetry::Symmetric => {
                let mut s = kv(c) * ld(lines[c], x) + vinit;
                for i in 1..=c {
                    s += kv(c + i) * (ld(lines[c + i], x) + ld(lines[c - i], x));
                }
                s
            }
            Symmetry::Antisymmetric => {
                let mut s = vinit;
                for i in 1..=c {
                    s += kv(c + i) * (ld(lines[c + i], x) - ld(lines[c - i], x));
                }
                s
            }
            Symmetry::General => {
                let mut s = vinit;
                for i in 0..n {
                    s += kv(i) * ld(lines[i], x);
                }
                s
            }
        };
        out[x..x + L].copy_from_slice(&s.to_array());
    }
}

/// Runs one pass at `level`.
#[inline]
fn pass<'a>(
    level: SimdLevel,
    k: &[f32],
    sym: Symmetry,
    init: f32,
    src: &dyn Fn(usize) -> &'a [f32],
    out: &mut [f32],
) {
    let from = match level {
        SimdLevel::Scalar => 0,
        SimdLevel::Wide => pass_wide(k, sym, init, src, out),
    };
    pass_scalar(k, sym, init, src, out, from);
}

/// Horizontal pass of one padded line (`pad.len() == out.len() + k.len() − 1`).
pub(crate) fn row_pass(level: SimdLevel, k: &[f32], sym: Symmetry, pad: &[f32], out: &mut [f32]) {
    let w = out.len();
    pass(level, k, sym, 0.0, &|i| &pad[i..i + w], out);
}

/// Vertical pass over a window of ring rows.
pub(crate) fn col_pass(
    level: SimdLevel,
    k: &[f32],
    sym: Symmetry,
    delta: f32,
    rows: &Rows<'_, f32>,
    out: &mut [f32],
) {
    debug_assert_eq!(rows.len(), k.len());
    pass(level, k, sym, delta, &|j| rows.get(j), out);
}

/// Per-band scratch of the f32 engine.
#[derive(Default)]
pub(crate) struct Scratch {
    pad: Vec<f32>,
}

/// `sepFilter2D` into f32, then `store` converts each f32 output row into `U`.
///
/// `kx`, `ky` non-empty (checked by callers). Anchors are `len / 2`.
pub(crate) fn filter<T: Pixel, U: Pixel>(
    level: SimdLevel,
    src: ImageView<'_, T>,
    kx: &[f32],
    ky: &[f32],
    delta: f32,
    border: Border,
    store: impl Fn(&[f32], &mut [U]) + Sync + Send,
) -> Image<U> {
    let (w, h) = src.size();
    let mut out = Image::<U>::new(w, h);
    let (sx, sy) = (symmetry(kx), symmetry(ky));
    let (lo, hi) = (kx.len() / 2, kx.len() - 1 - kx.len() / 2);
    let cval = border.value() as f32;
    let store = &store;
    let row = |s: &mut Scratch, y: Option<usize>, buf: &mut [f32]| {
        engine::pad_row(
            &mut s.pad,
            y.map(|y| src.row(y)),
            w,
            lo,
            hi,
            border,
            cval,
            |v: T| v.to_f32(),
        );
        row_pass(level, kx, sx, &s.pad, buf);
    };
    let col = |rows: &Rows<'_, f32>, dst: &mut [U]| {
        // The f32 output row is staged in a per-thread buffer only when U is not f32.
        thread_local! { static TMP: std::cell::RefCell<Vec<f32>> = const { std::cell::RefCell::new(Vec::new()) }; }
        TMP.with_borrow_mut(|t| {
            t.resize(dst.len(), 0.0);
            col_pass(level, ky, sy, delta, rows, t);
            store(t, dst);
        });
    };
    engine::run::<f32, U, Scratch, _, _>(out.as_mut_slice(), w, h, ky.len(), border, row, col);
    out
}

/// [`filter`] for an f32 output: the column pass writes straight into the output row (no staging copy).
pub(crate) fn filter_f32<T: Pixel>(
    level: SimdLevel,
    src: ImageView<'_, T>,
    kx: &[f32],
    ky: &[f32],
    delta: f32,
    border: Border,
) -> Image<f32> {
    let (w, h) = src.size();
    let mut out = Image::<f32>::new(w, h);
    let (sx, sy) = (symmetry(kx), symmetry(ky));
    let (lo, hi) = (kx.len() / 2, kx.len() - 1 - kx.len() / 2);
    let cval = border.value() as f32;
    let row = |s: &mut Scratch, y: Option<usize>, buf: &mut [f32]| {
        engine::pad_row(
            &mut s.pad,
            y.map(|y| src.row(y)),
            w,
            lo,
            hi,
            border,
            cval,
            |v: T| v.to_f32(),
        );
        row_pass(level, kx, sx, &s.pad, buf);
    };
    let col = |rows: &Rows<'_, f32>, dst: &mut [f32]| col_pass(level, ky, sy, delta, rows, dst);
    engine::run::<f32, f32, Scratch, _, _>(out.as_mut_slice(), w, h, ky.len(), border, row, col);
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    fn lines(n: usize, len: usize, seed: u32) -> Vec<Vec<f32>> {
        let mut s = seed;
        (0..n)
            .map(|_| {
                (0..len)
                    .map(|_| {
                        s = s.wrapping_mul(1664525).wrapping_add(1013904223);
                        (s >> 8) as f32 / (1u32 << 24) as f32 - 0.3
                    })
                    .collect()
            })
            .collect()
    }

    #[test]
    fn wide_pass_equals_scalar_bit_for_bit() {
        // Tolerance: exact. Both paths do the same f32 multiplies and adds in the same order (no FMA).
        let kernels: [&[f32]; 5] = [
            &[1.0],
            &[0.25, 0.5, 0.25],
            &[-1.0, 0.0, 1.0],
            &[0.1, 0.7, -0.3, 0.2],
            &[0.05, 0.2, 0.5, 0.2, 0.05],
        ];
        for k in kernels {
            let sym = symmetry(k);
            for w in 0..=3 * L + 3 {
                let pad = lines(1, w + k.len() - 1, w as u32 + 7).remove(0);
                let (mut a, mut b) = (vec![0.0; w], vec![0.0; w]);
                row_pass(SimdLevel::Scalar, k, sym, &pad, &mut a);
                row_pass(SimdLevel::Wide, k, sym, &pad, &mut b);
                assert_eq!(a, b, "row k={k:?} w={w}");
                let ls = lines(k.len(), w, 3 + w as u32);
                let f = |j: usize| ls[j].as_slice();
                pass(SimdLevel::Scalar, k, sym, 0.5, &f, &mut a);
                pass(SimdLevel::Wide, k, sym, 0.5, &f, &mut b);
                assert_eq!(a, b, "col k={k:?} w={w}");
            }
        }
    }

    #[test]
    fn symmetry_classes() {
        assert_eq!(symmetry(&[1.0f32, 2.0, 1.0]), Symmetry::Symmetric);
        assert_eq!(symmetry(&[-1.0f32, 0.0, 1.0]), Symmetry::Antisymmetric);
        assert_eq!(symmetry(&[1.0f32, 2.0]), Symmetry::General);
        assert_eq!(symmetry(&[1.0f32, 2.0, 3.0]), Symmetry::General);
    }
}
