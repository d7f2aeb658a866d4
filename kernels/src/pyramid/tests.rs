//! Tests of `pyr_down` / `pyr_up`. The literal tables were produced with the installed cv2 5.1.0 wheel
//! (`cv2.pyrDown` / `cv2.pyrUp` on the inputs written next to them). Tolerance: u8 exact; f32 fast == scalar exact
//! (same operation order, no FMA).

use super::*;
use crate::image::ImageView;
use crate::test_util::noise;

#[test]
fn pyr_down_matches_cv2_tables() {
    // a = np.arange(15, dtype=np.uint8).reshape(3, 5) * 17
    let a: Vec<u8> = (0..15).map(|v| v * 17).collect();
    let v = ImageView::from_slice(&a, 5, 3).unwrap();
    assert_eq!(pyr_down(v).unwrap().as_slice(), &[77, 98, 119, 119, 140, 162]);
    assert_eq!(pyr_down_border(v, Border::Reflect).unwrap().as_slice(), &[45, 71, 98, 140, 167, 193]);
    assert_eq!(pyr_down_border(v, Border::Replicate).unwrap().as_slice(), &[38, 66, 94, 145, 172, 200]);
    // b = np.arange(7) * 37 as a 1×7 row and as a 7×1 column
    let b: Vec<u8> = (0..7).map(|v| v * 37).collect();
    let row = pyr_down(ImageView::from_slice(&b, 7, 1).unwrap()).unwrap();
    assert_eq!((row.size(), row.as_slice()), ((4, 1), &[28u8, 74, 148, 194][..]));
    let col = pyr_down(ImageView::from_slice(&b, 1, 7).unwrap()).unwrap();
    assert_eq!((col.size(), col.as_slice()), ((1, 4), &[28u8, 74, 148, 194][..]));
    assert!(pyr_down_border(v, Border::Constant(0.0)).is_err());
}

#[test]
fn pyr_up_matches_cv2_table() {
    let a: Vec<u8> = (0..15).map(|v| v * 17).collect();
    let up = pyr_up(ImageView::from_slice(&a, 5, 3).unwrap()).unwrap();
    #[rustfmt::skip]
    let want: [u8; 60] = [
        26, 30, 38, 47, 55, 64, 72, 81, 87, 89,
        47, 51, 60, 68, 77, 85, 94, 102, 108, 111,
        89, 94, 102, 111, 119, 128, 136, 145, 151, 153,
        132, 136, 145, 153, 162, 170, 179, 187, 193, 196,
        164, 168, 176, 185, 193, 202, 210, 219, 225, 227,
        174, 179, 187, 196, 204, 213, 221, 230, 236, 238,
    ];
    assert_eq!(up.size(), (10, 6));
    assert_eq!(up.as_slice(), &want[..]);
}

#[test]
fn empty_is_an_error() {
    let e: Vec<u8> = vec![];
    assert!(pyr_down(ImageView::from_slice(&e, 0, 3).unwrap()).is_err());
    assert!(pyr_up(ImageView::from_slice(&e, 4, 0).unwrap()).is_err());
}

fn both_levels<T: PyrPixel>(v: ImageView<'_, T>, border: Border) -> (Vec<T>, Vec<T>) {
    let (dw, dh) = pyr_down_size(v.width(), v.height());
    let mut a = vec![T::default(); dw * dh];
    let mut b = a.clone();
    down_into(v, border, SimdLevel::Scalar, &mut a, dw, 0);
    down_into(v, border, SimdLevel::Wide, &mut b, dw, 0);
    (a, b)
}

#[test]
fn fast_equals_scalar_u8_and_f32() {
    // u8 lanes: up to 32 outputs = 64 source pixels per step (`z256.rs`); widths up to 3·64 + 3 source pixels
    // cover every tail of every path.
    for w in 1..=3 * 64 + 3 {
        for h in 1..=5 {
            let stride = w + 5;
            let buf = noise(stride * h + 3, (w * 7 + h) as u64);
            let v = ImageView::new(&buf[3..], w, h, stride).unwrap();
            for border in [Border::Reflect101, Border::Reflect, Border::Replicate] {
                let (a, b) = both_levels(v, border);
                assert_eq!(a, b, "u8 {w}×{h} {border:?}");
            }
            let f: Vec<f32> = buf.iter().map(|&x| f32::from(x) * 0.37 - 20.0).collect();
            let vf = ImageView::new(&f[3..], w, h, stride).unwrap();
            let (a, b) = both_levels(vf, Border::Reflect101);
            assert_eq!(a, b, "f32 {w}×{h}");
        }
    }
}

#[test]
fn scalar_equals_direct_definition() {
    // Direct 5×5 sum with Border::index: an oracle for the oracle, on odd and tiny sizes.
    let k = [1u32, 4, 6, 4, 1];
    for (w, h) in [(1, 1), (2, 2), (3, 5), (7, 1), (1, 7), (33, 64), (101, 77)] {
        let buf = noise(w * h, (w * h) as u64);
        let v = ImageView::from_slice(&buf, w, h).unwrap();
        let (a, _) = both_levels(v, Border::Reflect101);
        let (dw, dh) = pyr_down_size(w, h);
        for y in 0..dh {
            for x in 0..dw {
                let mut s = 0u32;
                for j in 0..5 {
                    for i in 0..5 {
                        let sy = Border::Reflect101.index(2 * y as isize + j as isize - 2, h).unwrap();
                        let sx = Border::Reflect101.index(2 * x as isize + i as isize - 2, w).unwrap();
                        s += k[i] * k[j] * u32::from(buf[sy * w + sx]);
                    }
                }
                assert_eq!(u32::from(a[y * dw + x]), (s + 128) >> 8, "{w}×{h} at ({x}, {y})");
            }
        }
    }
}

#[test]
fn parallel_equals_sequential() {
    let (w, h) = (641, 483);
    let buf = noise(w * h, 5);
    let v = ImageView::from_slice(&buf, w, h).unwrap();
    let a = crate::par::with_threads(1, || pyr_down(v).unwrap());
    // 2 threads: one pair sharing the rows; 3: a band alone plus a pair; 4: two pairs.
    for t in [2, 3, 4] {
        let b = crate::par::with_threads(t, || pyr_down(v).unwrap());
        assert_eq!(a, b, "{t} threads");
    }
    let a = crate::par::with_threads(1, || pyr_up(v).unwrap());
    let b = crate::par::with_threads(3, || pyr_up(v).unwrap());
    assert_eq!(a, b);
}
