//! The plane-to-image homography used to initialise planar PnP: normalised DLT on all points.
//!
//! ```text
//! src, dst ← translated to their centroids and scaled so the mean |x| and |y| are 1 (Hartley's normalisation)
//! AᵀA = Σ over points of the two DLT rows' outer products (9×9, never forming A)
//! h = eigenvector of AᵀA's smallest eigenvalue;  H = T_dst⁻¹ · H' · T_src;  H /= H₂₂
//! ```
//! OpenCV's `findHomography(method = 0)` rounds the points to f32, runs the same least-squares estimate and then
//! refines it with 10 LevMarq iterations; we keep f64 and skip that refinement because the pose LM that follows
//! starts from this H and converges to the same minimum (an f64 start is also closer to it on exact data).

use glam::DVec2;

use super::linalg::sym_eigen;

fn normaliser(p: &[DVec2]) -> (f64, f64, f64, f64) {
    let n = p.len() as f64;
    let (mut mx, mut my) = (0.0, 0.0);
    for q in p {
        mx += q.x;
        my += q.y;
    }
    mx /= n;
    my /= n;
    let (mut sx, mut sy) = (0.0, 0.0);
    for q in p {
        sx += (q.x - mx).abs();
        sy += (q.y - my).abs();
    }
    let sx = if sx > 0.0 { n / sx } else { 1.0 };
    let sy = if sy > 0.0 { n / sy } else { 1.0 };
    (mx, my, sx, sy)
}

/// Row-major H with `dst ~ H·src`, or `None` if it is not finite.
pub(crate) fn find_homography(src: &[DVec2], dst: &[DVec2]) -> Option<[[f64; 3]; 3]> {
    let (smx, smy, ssx, ssy) = normaliser(src);
    let (dmx, dmy, dsx, dsy) = normaliser(dst);
    let mut ata = [[0.0; 9]; 9];
    for (s, d) in src.iter().zip(dst) {
        let (x, y) = ((s.x - smx) * ssx, (s.y - smy) * ssy);
        let (u, v) = ((d.x - dmx) * dsx, (d.y - dmy) * dsy);
        let r1 = [x, y, 1.0, 0.0, 0.0, 0.0, -u * x, -u * y, -u];
        let r2 = [0.0, 0.0, 0.0, x, y, 1.0, -v * x, -v * y, -v];
        for i in 0..9 {
            for j in i..9 {
                ata[i][j] += r1[i] * r1[j] + r2[i] * r2[j];
            }
        }
    }
    let (_, vecs) = sym_eigen(ata);
    let h: [f64; 9] = std::array::from_fn(|i| vecs[i][0]);
    // H = T_dst⁻¹ · H' · T_src, with T = [s 0 −s·m; 0 s −s·m; 0 0 1].
    let hp = [[h[0], h[1], h[2]], [h[3], h[4], h[5]], [h[6], h[7], h[8]]];
    let ts = [[ssx, 0.0, -ssx * smx], [0.0, ssy, -ssy * smy], [0.0, 0.0, 1.0]];
    let tdi = [[1.0 / dsx, 0.0, dmx], [0.0, 1.0 / dsy, dmy], [0.0, 0.0, 1.0]];
    let m = super::linalg::mul3(&tdi, &super::linalg::mul3(&hp, &ts));
    let s = m[2][2];
    if s == 0.0 || !s.is_finite() {
        return None;
    }
    let out = m.map(|row| row.map(|v| v / s));
    out.iter().flatten().all(|v| v.is_finite()).then_some(out)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn recovers_an_exact_homography() {
        let h = [[1.1, 0.05, 0.2], [-0.03, 0.95, -0.1], [0.02, -0.01, 1.0]];
        let src: Vec<DVec2> =
            (0..12).map(|i| DVec2::new((i % 4) as f64 * 0.3 - 0.4, (i / 4) as f64 * 0.25 - 0.2)).collect();
        let dst: Vec<DVec2> = src
            .iter()
            .map(|p| {
                let w = h[2][0] * p.x + h[2][1] * p.y + h[2][2];
                DVec2::new((h[0][0] * p.x + h[0][1] * p.y + h[0][2]) / w, (h[1][0] * p.x + h[1][1] * p.y + h[1][2]) / w)
            })
            .collect();
        let got = find_homography(&src, &dst).unwrap();
        for i in 0..3 {
            for j in 0..3 {
                assert!((got[i][j] - h[i][j]).abs() < 1e-12, "{i} {j}");
            }
        }
    }
}
