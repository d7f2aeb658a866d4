//! Timing (and parity dump) of the linear filters, for comparison with OpenCV.
//!
//! ```text
//! cargo run --release -p peregrine-kernels --example filters_timing -- IMG.png [IMG2.png ...]
//! cargo run --release -p peregrine-kernels --example filters_timing -- --dump DIR IMG.png
//! ```
//!
//! Timing: each case runs inside `par::with_threads(1, ..)`, 5 warm-up runs, then the median of 41 runs, printed
//! as `case<TAB>width×height<TAB>median ms<TAB>min ms` (`FILTERS_ONLY=<case>` runs one case). `--dump DIR` instead writes every case's output (and a set of
//! parity cases over borders and sizes) to `DIR/<name>.npy` for `benches`-style comparison scripts.

use peregrine_kernels::filter::{
    ScharrParams, SobelParams, box_filter, gaussian_blur, scharr_f32, scharr_i16, sep_filter_2d, sobel_f32, sobel_i16,
};
use peregrine_kernels::{Border, Image, io, par};
use std::time::Instant;

/// One timed case.
type Case<'a> = Box<dyn Fn() + Send + Sync + 'a>;

/// (median, minimum) wall time in ms over 41 runs after 5 warm-up runs.
fn median_ms(mut f: impl FnMut()) -> (f64, f64) {
    for _ in 0..5 {
        f();
    }
    let mut t: Vec<f64> = (0..41)
        .map(|_| {
            let s = Instant::now();
            f();
            s.elapsed().as_secs_f64() * 1e3
        })
        .collect();
    t.sort_by(f64::total_cmp);
    (t[t.len() / 2], t[0])
}

fn borders() -> [(&'static str, Border); 5] {
    [
        ("r101", Border::Reflect101),
        ("reflect", Border::Reflect),
        ("replicate", Border::Replicate),
        ("const", Border::Constant(77.0)),
        ("const0", Border::Constant(0.0)),
    ]
}

fn dump(dir: &str, img: &Image<u8>) -> Result<(), peregrine_kernels::Error> {
    let f = img.map(|v| f32::from(v) / 255.0);
    let u16img = img.map(|v| u16::from(v) * 257);
    let w = |name: String| format!("{dir}/{name}.npy");
    for (bn, b) in borders() {
        for (ks, s) in [
            ((3, 3), 0.0),
            ((5, 5), 0.0),
            ((7, 7), 0.0),
            ((9, 9), 0.0),
            ((0, 0), 1.6),
            ((3, 7), 0.0),
            ((13, 13), 2.5),
            ((0, 0), 0.7),
            ((11, 11), 0.0),
        ] {
            let tag = format!("{}x{}_{s}_{bn}", ks.0, ks.1);
            io::write_npy(w(format!("gauss_u8_{tag}")), &gaussian_blur(img.view(), ks, s, 0.0, b)?)?;
            io::write_npy(w(format!("gauss_u16_{tag}")), &gaussian_blur(u16img.view(), ks, s, 0.0, b)?)?;
            io::write_npy(w(format!("gauss_f32_{tag}")), &gaussian_blur(f.view(), ks, s, 0.0, b)?)?;
        }
        for (dx, dy, k) in
            [(1, 0, 3), (0, 1, 3), (1, 1, 3), (2, 0, 5), (1, 0, 7), (0, 2, 1), (1, 0, 1), (1, 0, -1), (0, 1, -1)]
        {
            let p = SobelParams { dx, dy, ksize: k, border: b, ..Default::default() };
            let tag = format!("{dx}{dy}_{k}_{bn}");
            io::write_npy(w(format!("sobel_i16_{tag}")), &sobel_i16(img.view(), &p)?)?;
            io::write_npy(w(format!("sobel_f32u8_{tag}")), &sobel_f32(img.view(), &p)?)?;
            io::write_npy(w(format!("sobel_f32_{tag}")), &sobel_f32(f.view(), &p)?)?;
        }
        for (sc, de) in [(0.5, 0.0), (1.0, 0.5), (0.3, 1.5), (2.0, -3.0), (0.25, 0.5)] {
            for k in [3, 7] {
                let p = SobelParams { ksize: k, scale: sc, delta: de, border: b, ..Default::default() };
                io::write_npy(w(format!("sobelsd_i16_{k}_{sc}_{de}_{bn}")), &sobel_i16(img.view(), &p)?)?;
            }
            let p = ScharrParams { dx: 0, dy: 1, scale: sc, delta: de, border: b };
            io::write_npy(w(format!("scharrsd_i16_{sc}_{de}_{bn}")), &scharr_i16(img.view(), &p)?)?;
            io::write_npy(w(format!("scharrsd_f32_{sc}_{de}_{bn}")), &scharr_f32(f.view(), &p)?)?;
        }
        for (ks, norm) in [((3, 3), true), ((4, 4), false), ((5, 2), true), ((1, 6), false)] {
            io::write_npy(w(format!("box_{}x{}_{norm}_{bn}", ks.0, ks.1)), &box_filter(f.view(), ks, norm, b)?)?;
        }
        let kx = [0.1f32, -0.2, 0.5, 0.7];
        let ky = [0.25f32, 0.5, 0.25];
        io::write_npy(w(format!("sep_{bn}")), &sep_filter_2d(f.view(), &kx, &ky, 0.125, b)?)?;
    }
    Ok(())
}

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let args: Vec<String> = std::env::args().skip(1).collect();
    if args.first().map(String::as_str) == Some("--dump") {
        let dir = args.get(1).ok_or("--dump DIR IMG")?;
        let img = io::load_gray_u8(args.get(2).ok_or("--dump DIR IMG")?)?;
        dump(dir, &img)?;
        return Ok(());
    }
    for path in &args {
        let img = io::load_gray_u8(path)?;
        let f = img.map(|v| f32::from(v) / 255.0);
        let (w, h) = img.size();
        let cases: Vec<(&str, Case)> = vec![
            ("gauss_u8_5x5", Box::new(|| drop(gaussian_blur(img.view(), (5, 5), 0.0, 0.0, Border::Reflect101)))),
            ("gauss_u8_s1.6", Box::new(|| drop(gaussian_blur(img.view(), (0, 0), 1.6, 0.0, Border::Reflect101)))),
            ("gauss_f32_5x5", Box::new(|| drop(gaussian_blur(f.view(), (5, 5), 0.0, 0.0, Border::Reflect101)))),
            ("sobel_i16_dx", Box::new(|| drop(sobel_i16(img.view(), &SobelParams::default())))),
            ("scharr_i16_dx", Box::new(|| drop(scharr_i16(img.view(), &ScharrParams::default())))),
            ("sobel_f32_dx", Box::new(|| drop(sobel_f32(f.view(), &SobelParams::default())))),
            ("box_f32_3x3", Box::new(|| drop(box_filter(f.view(), (3, 3), true, Border::Reflect101)))),
        ];
        let only = std::env::var("FILTERS_ONLY").ok();
        for (name, f) in &cases {
            if only.as_deref().is_some_and(|o| o != *name) {
                continue;
            }
            let (ms, min) = par::with_threads(1, || median_ms(f));
            println!("{name}\t{w}x{h}\t{ms:.4}\tmin {min:.4}");
        }
    }
    Ok(())
}
