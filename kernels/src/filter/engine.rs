//! The band driver shared by every separable filter of this module.
//!
//! ```text
//! for each band of output rows y0..y1 (par::row_bands, independent of the thread count):
//!     ring = ky rows of the row-pass buffer type B
//!     for y in y0..y1:
//!         for j in 0..ky:  p = y + j − anchor_y
//!             if ring slot p mod ky does not hold p:  row_pass(border.index(p, h), slot)   (None = constant row)
//!         col_pass(the ky ring rows in order j = 0..ky, out row y)
//! ```
//!
//! Each band recomputes the `ky − 1` rows it shares with its neighbours, so a row of the output depends only on
//! the input, never on where a band starts: results are identical for every thread count.

use crate::border::Border;
use crate::par;

/// The ring rows a column pass reads: `rows(j)` is the row-pass output of source row `y + j − anchor`.
pub(crate) struct Rows<'a, B> {
    ring: &'a [B],
    slots: &'a [usize],
    width: usize,
}

impl<'a, B> Rows<'a, B> {
    /// Row `j` of the window (`j < len()`).
    #[inline]
    pub(crate) fn get(&self, j: usize) -> &'a [B] {
        let s = self.slots[j] * self.width;
        &self.ring[s..s + self.width]
    }
    /// Number of rows in the window (the column kernel length).
    #[inline]
    pub(crate) fn len(&self) -> usize {
        self.slots.len()
    }
}

/// Runs a separable filter over `out` (`width × height`, packed).
///
/// * `ky_len`: column kernel length; the anchor is `ky_len / 2`, as OpenCV's default anchor.
/// * `row_pass(scratch, src_row, buf)`: fills `buf` (`width` elements) with the row pass of source row `src_row`,
///   or of a constant-border row when `src_row` is `None`. `scratch` is per-band reusable memory.
/// * `col_pass(rows, out_row)`: combines the window of row-pass rows into one output row.
pub(crate) fn run<B, U, P, R, C>(
    out: &mut [U],
    width: usize,
    height: usize,
    ky_len: usize,
    border: Border,
    row_pass: R,
    col_pass: C,
) where
    B: Copy + Default + Send,
    U: Send,
    P: Default,
    R: Fn(&mut P, Option<usize>, &mut [B]) + Sync + Send,
    C: Fn(&Rows<'_, B>, &mut [U]) + Sync + Send,
{
    debug_assert!(ky_len > 0 && out.len() == width * height);
    let anchor = (ky_len / 2) as isize;
    par::row_bands(out, width, |rows, band| {
        let mut scratch = P::default();
        let mut ring = vec![B::default(); ky_len * width];
        let mut tags: Vec<Option<isize>> = vec![None; ky_len];
        let mut slots = vec![0usize; ky_len];
        for (i, y) in rows.enumerate() {
            for (j, slot_out) in slots.iter_mut().enumerate() {
                let p = y as isize + j as isize - anchor;
                let slot = p.rem_euclid(ky_len as isize) as usize;
                if tags[slot] != Some(p) {
                    let src = border.index(p, height);
                    row_pass(&mut scratch, src, &mut ring[slot * width..(slot + 1) * width]);
                    tags[slot] = Some(p);
                }
                *slot_out = slot;
            }
            let window = Rows { ring: &ring, slots: &slots, width };
            col_pass(&window, &mut band[i * width..(i + 1) * width]);
        }
    });
}

/// Per-band state of [`run_image`]: the ring of row-pass rows, which source row each slot holds, and the
/// caller's scratch.
pub(crate) struct Band<B, P> {
    ring: Vec<B>,
    /// Where the ring's rows start in `ring` (see [`run_image`]).
    off: usize,
    tags: Vec<Option<isize>>,
    slots: Vec<usize>,
    scratch: P,
}

impl<B, P: Default> Default for Band<B, P> {
    fn default() -> Self {
        Band { ring: Vec::new(), off: 0, tags: Vec::new(), slots: Vec::new(), scratch: P::default() }
    }
}

/// [`run`] that builds its output image without zero-filling it and without a staging row (see
/// [`super::vfirst::build_rows_uninit`]): `col_pass(rows, out)` must write every element of the uninitialised
/// output row `out`. The same ring, the same row and column passes, the same results for every thread count.
pub(crate) fn run_image<B, U, P, R, C>(
    width: usize,
    height: usize,
    ky_len: usize,
    border: Border,
    row_pass: R,
    col_pass: C,
) -> crate::image::Image<U>
where
    B: Copy + Default + Send,
    U: crate::image::Pixel,
    P: Default,
    R: Fn(&mut P, Option<usize>, &mut [B]) + Sync + Send,
    C: Fn(&Rows<'_, B>, &mut [std::mem::MaybeUninit<U>]) + Sync + Send,
{
    debug_assert!(ky_len > 0);
    let anchor = (ky_len / 2) as isize;
    super::vfirst::build_rows_uninit(width, height, |st: &mut Band<B, P>, y, out| {
        if st.tags.is_empty() {
            // The ring starts at the offset that gives its element x the address of the output row's element x
            // modulo 64 (when ring and output elements have the same size): where the row bytes are a multiple
            // of 64, every ring row then has the phase of every output row, and a column pass whose stores
            // start at a cache-line boundary of the output loads whole lines of the ring too (`separable.rs`).
            let e = std::mem::size_of::<B>().max(1);
            let extra = 64 / e;
            st.ring = vec![B::default(); ky_len * width + extra];
            st.off = if std::mem::size_of::<B>() == std::mem::size_of::<U>() && 64 % e == 0 {
                crate::simd::phase_offset(st.ring.as_ptr() as usize, out.as_ptr() as usize, e)
            } else {
                0
            };
            st.tags = vec![None; ky_len];
            st.slots = vec![0; ky_len];
        }
        let ring = &mut st.ring[st.off..st.off + ky_len * width];
        // One division per row: the slots of p, p + 1, … follow by increment and wrap.
        let p0 = y as isize - anchor;
        let mut slot = p0.rem_euclid(ky_len as isize) as usize;
        for j in 0..ky_len {
            let p = p0 + j as isize;
            if st.tags[slot] != Some(p) {
                let src = border.index(p, height);
                row_pass(&mut st.scratch, src, &mut ring[slot * width..(slot + 1) * width]);
                st.tags[slot] = Some(p);
            }
            st.slots[j] = slot;
            slot += 1;
            if slot == ky_len {
                slot = 0;
            }
        }
        let window = Rows { ring, slots: &st.slots, width };
        col_pass(&window, out);
    })
}

/// Fills `pad` (`width + lo + hi` elements) with a source row and its horizontal border: `pad[lo + x] = row[x]`,
/// and the padding per `border` (`cval` where the border is constant). With `row = None` the whole line of
/// `width + lo + hi` elements is `cval`.
pub(crate) fn pad_row<T: Copy, S: Copy>(
    pad: &mut Vec<T>,
    row: Option<&[S]>,
    width: usize,
    lo: usize,
    hi: usize,
    border: Border,
    cval: T,
    conv: impl Fn(S) -> T,
) {
    let Some(row) = row else {
        pad.clear();
        pad.resize(width + lo + hi, cval);
        return;
    };
    let w = row.len();
    pad.clear();
    pad.reserve(w + lo + hi);
    for i in 0..lo {
        pad.push(border.index(i as isize - lo as isize, w).map_or(cval, |s| conv(row[s])));
    }
    pad.extend(row.iter().map(|&v| conv(v)));
    for i in 0..hi {
        pad.push(border.index((w + i) as isize, w).map_or(cval, |s| conv(row[s])));
    }
}

/// Symmetry of a 1-D kernel, which decides how the passes fold it.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(crate) enum Symmetry {
    /// `k[i] == k[n-1-i]`, odd length.
    Symmetric,
    /// `k[i] == -k[n-1-i]` (so the centre is 0), odd length.
    Antisymmetric,
    /// Anything else (or even length).
    General,
}

/// Classifies a kernel.
pub(crate) fn symmetry<T: Copy + PartialEq + std::ops::Neg<Output = T>>(k: &[T]) -> Symmetry {
    let n = k.len();
    if n.is_multiple_of(2) {
        return Symmetry::General;
    }
    if (0..n / 2).all(|i| k[i] == k[n - 1 - i]) {
        Symmetry::Symmetric
    } else if (0..=n / 2).all(|i| k[i] == -k[n - 1 - i]) {
        Symmetry::Antisymmetric
    } else {
        Symmetry::General
    }
}

#[cfg(test)]
impl<'a, B> Rows<'a, B> {
    /// A window over an explicit ring (tests).
    pub(crate) fn for_test(ring: &'a [B], slots: &'a [usize], width: usize) -> Self {
        Rows { ring, slots, width }
    }
}

/// Calls `f` with the slices `get(0..n)`, gathered on the stack when `n ≤ 32` (no allocation per row; an 8-slot
/// array when `n ≤ 8`).
#[inline(always)]
pub(crate) fn with_lines<'a, T: 'a, R>(n: usize, get: impl Fn(usize) -> &'a [T], f: impl FnOnce(&[&'a [T]]) -> R) -> R {
    if n <= 8 {
        // The common short kernels: a small array to fill per call (each call is one row of a pass).
        let mut a: [&'a [T]; 8] = [&[]; 8];
        for (i, s) in a.iter_mut().enumerate().take(n) {
            *s = get(i);
        }
        f(&a[..n])
    } else if n <= 32 {
        let mut a: [&'a [T]; 32] = [&[]; 32];
        for (i, s) in a.iter_mut().enumerate().take(n) {
            *s = get(i);
        }
        f(&a[..n])
    } else {
        let v: Vec<&'a [T]> = (0..n).map(get).collect();
        f(&v)
    }
}

/// Dispatches `$f::<N>(&kernel_array, SYM, args…)` with the kernel length and symmetry as constants for the
/// common small kernels (3 and 5 taps), so the tap loops unroll; other kernels take the `N = 0` slice form.
macro_rules! specialize {
    ($f:ident, $k:expr, $sym:expr, $($arg:expr),*) => {{
        use $crate::filter::engine::Symmetry as S;
        let k = $k;
        match (k.len(), $sym) {
            (3, S::Symmetric) => $f::<3>(k, S::Symmetric, $($arg),*),
            (3, S::Antisymmetric) => $f::<3>(k, S::Antisymmetric, $($arg),*),
            (5, S::Symmetric) => $f::<5>(k, S::Symmetric, $($arg),*),
            (5, S::Antisymmetric) => $f::<5>(k, S::Antisymmetric, $($arg),*),
            (_, s) => $f::<0>(k, s, $($arg),*),
        }
    }};
}
pub(crate) use specialize;

/// The kernel as a fixed-length slice when `N > 0` (then `k.len() == N` is known to the optimizer).
#[inline(always)]
pub(crate) fn fixed<T, const N: usize>(k: &[T]) -> &[T] {
    if N > 0 { &k[..N] } else { k }
}
