//! Runs Peregrine's pyramid and LK kernels on the cases a parity script wrote, and writes the results beside them.
//!
//! `cargo run --release -p peregrine-kernels --example flow_parity -- <cases dir>`
//!
//! Reads `manifest.txt` (lines `case image win levels`), `<image>_{a,b,pts}.npy`, `pyr_*.npy`, `down_*.npy`,
//! `downf_*.npy`; writes `<case>_pg.npz`-style outputs as `.npy` files that the script compares with cv2.

use glam::Vec2;
use peregrine_kernels::flow::{LkParams, build_optical_flow_pyramid, calc_optical_flow_pyr_lk};
use peregrine_kernels::io::{AnyImage, read_npy, read_npy_array, write_npy, write_npy_array};
use peregrine_kernels::pyramid::{pyr_down, pyr_up};
use peregrine_kernels::{Image, Result};
use std::path::Path;

fn u8_img(p: &Path) -> Result<Image<u8>> {
    match read_npy(p)? {
        AnyImage::U8(i) => Ok(i),
        other => Ok(other.to_u8_saturating()),
    }
}

fn f32_img(p: &Path) -> Result<Image<f32>> {
    Ok(read_npy(p)?.to_f32())
}

fn main() -> Result<()> {
    let dir = std::env::args().nth(1).unwrap_or_else(|| "/work/wt/flow-scratch/cases".into());
    let d = Path::new(&dir);
    for e in std::fs::read_dir(d).map_err(|source| peregrine_kernels::Error::Io { path: d.into(), source })? {
        let name = e.map_err(|source| peregrine_kernels::Error::Io { path: d.into(), source })?.file_name();
        let name = name.to_string_lossy().to_string();
        if let Some(s) = name
            .strip_prefix("down_")
            .and_then(|s| s.strip_suffix(".npy"))
            .filter(|s| !s.ends_with("_cv") && !s.ends_with("_pg"))
        {
            let a = u8_img(&d.join(&name))?;
            write_npy(d.join(format!("down_{s}_pg.npy")), &pyr_down(a.view())?)?;
            write_npy(d.join(format!("up_{s}_pg.npy")), &pyr_up(a.view())?)?;
            let f = f32_img(&d.join(format!("downf_{s}.npy")))?;
            write_npy(d.join(format!("downf_{s}_pg.npy")), &pyr_down(f.view())?)?;
            write_npy(d.join(format!("upf_{s}_pg.npy")), &pyr_up(f.view())?)?;
        }
    }
    for name in ["camera", "coins_odd"] {
        let img = u8_img(&d.join(format!("pyr_{name}.npy")))?;
        let p = build_optical_flow_pyramid(img.view(), (21, 21), 5, true)?;
        write_npy_array(d.join(format!("pyr_{name}_pg_n.npy")), &[1], &[p.max_level() as i32])?;
        for l in 0..=p.max_level() {
            write_npy(d.join(format!("pyr_{name}_pg_img{l}.npy")), &p.image(l).to_image())?;
            let der = p.deriv(l).expect("built with derivatives").to_image();
            write_npy(d.join(format!("pyr_{name}_pg_der{l}.npy")), &der)?;
        }
    }
    // Optional second argument: another manifest; its lines may add max_count and epsilon of the criteria.
    let mname = std::env::args().nth(2).unwrap_or_else(|| "manifest.txt".into());
    let manifest = std::fs::read_to_string(d.join(&mname))
        .map_err(|source| peregrine_kernels::Error::Io { path: d.join(&mname), source })?;
    for line in manifest.lines().filter(|l| !l.trim().is_empty()) {
        let f: Vec<&str> = line.split_whitespace().collect();
        let (case, img, win, lv) = (f[0], f[1], f[2].parse::<usize>().unwrap_or(21), f[3].parse::<i32>().unwrap_or(3));
        let a = u8_img(&d.join(format!("{img}_a.npy")))?;
        let b = u8_img(&d.join(format!("{img}_b.npy")))?;
        let pa = read_npy_array(d.join(format!("{img}_pts.npy")))?;
        let pts: Vec<Vec2> = pa.data.chunks_exact(2).map(|c| Vec2::new(c[0] as f32, c[1] as f32)).collect();
        let mut params = LkParams { win_size: (win, win), max_level: lv, ..Default::default() };
        if let (Some(c), Some(e)) = (f.get(4).and_then(|s| s.parse().ok()), f.get(5).and_then(|s| s.parse().ok())) {
            params.criteria = peregrine_kernels::TermCriteria::new(c, e);
        }
        let out = calc_optical_flow_pyr_lk(a.view(), b.view(), &pts, None, &params)?;
        let flat: Vec<f32> = out.next_pts.iter().flat_map(|p| [p.x, p.y]).collect();
        let n = pts.len() as u64;
        write_npy_array(d.join(format!("{case}_pg_pts.npy")), &[n, 2], &flat)?;
        let st: Vec<u8> = out.status.iter().map(|&s| u8::from(s)).collect();
        write_npy_array(d.join(format!("{case}_pg_st.npy")), &[n], &st)?;
        write_npy_array(d.join(format!("{case}_pg_err.npy")), &[n], &out.err)?;
    }
    println!("wrote outputs to {dir}");
    Ok(())
}
