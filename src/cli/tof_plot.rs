//! The top-view plot of `peregrine tof locate --plot` and `peregrine demo`: the room seen from above.
//!
//! ```text
//! scale  = min(560 / room width, 400 / room depth) px a metre; world y points up in the picture
//! white background; room outline black; object footprints grey; true path green; estimated path red
//!     (consecutive localized frames joined, each frame a dot); identified map corners blue crosses
//! legend under the room: a colour swatch and a label (3 × 5 pixel capitals, drawn at 2×) per item
//! ```

use std::path::Path;

use peregrine::Image;
use peregrine::localize::tof::eval::TopView;

use super::CliError;
use super::draw::Canvas;

const MARGIN: f64 = 16.0;
const LEGEND_H: usize = 28;
const BLACK: [u8; 3] = [0, 0, 0];
const GREY: [u8; 3] = [150, 150, 150];
const GREEN: [u8; 3] = [20, 160, 40];
const RED: [u8; 3] = [220, 30, 30];
const BLUE: [u8; 3] = [30, 60, 230];

/// 3 × 5 capitals for the legend: one row a byte, bit 2 = left column.
fn glyph(c: char) -> [u8; 5] {
    match c {
        'A' => [0b010, 0b101, 0b111, 0b101, 0b101],
        'B' => [0b110, 0b101, 0b110, 0b101, 0b110],
        'C' => [0b011, 0b100, 0b100, 0b100, 0b011],
        'D' => [0b110, 0b101, 0b101, 0b101, 0b110],
        'E' => [0b111, 0b100, 0b110, 0b100, 0b111],
        'H' => [0b101, 0b101, 0b111, 0b101, 0b101],
        'I' => [0b111, 0b010, 0b010, 0b010, 0b111],
        'J' => [0b001, 0b001, 0b001, 0b101, 0b010],
        'L' => [0b100, 0b100, 0b100, 0b100, 0b111],
        'M' => [0b101, 0b111, 0b111, 0b101, 0b101],
        'N' => [0b110, 0b101, 0b101, 0b101, 0b101],
        'O' => [0b010, 0b101, 0b101, 0b101, 0b010],
        'P' => [0b110, 0b101, 0b110, 0b100, 0b100],
        'R' => [0b110, 0b101, 0b110, 0b101, 0b101],
        'S' => [0b011, 0b100, 0b010, 0b001, 0b110],
        'T' => [0b111, 0b010, 0b010, 0b010, 0b010],
        'U' => [0b101, 0b101, 0b101, 0b101, 0b111],
        'Y' => [0b101, 0b101, 0b010, 0b010, 0b010],
        _ => [0; 5],
    }
}

/// Writes `text` (capitals and spaces) with its top-left corner at (x, y), each font pixel 2 × 2.
fn text(c: &mut Canvas, x: i64, y: i64, s: &str, color: [u8; 3]) {
    for (k, ch) in s.chars().enumerate() {
        let g = glyph(ch);
        let x0 = x + 8 * k as i64;
        for (row, bits) in g.iter().enumerate() {
            for col in 0..3 {
                if bits & (0b100 >> col) != 0 {
                    for (dx, dy) in [(0, 0), (1, 0), (0, 1), (1, 1)] {
                        c.put(x0 + 2 * col + dx, y + 2 * row as i64 + dy, color);
                    }
                }
            }
        }
    }
}

/// Draws `view` into the PNG `path` (module doc).
pub fn draw_top_view(view: &TopView, path: &Path) -> Result<(), CliError> {
    let canvas = render_top_view(view);
    canvas.save_png(path)?;
    Ok(())
}

/// The canvas of [`draw_top_view`].
pub fn render_top_view(view: &TopView) -> Canvas {
    let [lo, hi] = view.room.unwrap_or([[0.0, 0.0], [1.0, 1.0]]);
    let (rw, rh) = ((hi[0] - lo[0]).max(0.1), (hi[1] - lo[1]).max(0.1));
    let s = (560.0 / rw).min(400.0 / rh);
    let (w, h) = ((rw * s + 2.0 * MARGIN).ceil() as usize, (rh * s + 2.0 * MARGIN).ceil() as usize);
    let mut c = Canvas::from_gray(&Image::filled(w.max(200), h + LEGEND_H, 255u8));
    let px =
        |p: [f64; 2]| -> (f32, f32) { ((MARGIN + (p[0] - lo[0]) * s) as f32, (MARGIN + (hi[1] - p[1]) * s) as f32) };
    let poly = |c: &mut Canvas, pts: &[[f64; 2]], color: [u8; 3]| {
        for i in 0..pts.len() {
            let (a, b) = (px(pts[i]), px(pts[(i + 1) % pts.len()]));
            c.line(a.0, a.1, b.0, b.1, color);
        }
    };
    for f in &view.footprints {
        poly(&mut c, f, GREY);
    }
    if view.room.is_some() {
        poly(&mut c, &[lo, [hi[0], lo[1]], hi, [lo[0], hi[1]]], BLACK);
    }
    let path = |c: &mut Canvas, pts: &[[f64; 2]], color: [u8; 3]| {
        for win in pts.windows(2) {
            let (a, b) = (px(win[0]), px(win[1]));
            c.line(a.0, a.1, b.0, b.1, color);
        }
    };
    path(&mut c, &view.truth, GREEN);
    path(&mut c, &view.estimate, RED);
    for &p in &view.estimate {
        let (x, y) = px(p);
        c.cross(x, y, 1, RED);
    }
    for q in &view.identified {
        let (x, y) = px([q[0], q[1]]);
        c.cross(x, y, 3, BLUE);
    }
    // Legend.
    let y = (h + 8) as i64;
    let mut x = MARGIN as i64;
    for (label, color) in [("TRUE PATH", GREEN), ("ESTIMATE", RED), ("CORNERS", BLUE), ("OBJECTS", GREY)] {
        for d in 0..14 {
            for t in 3..7 {
                c.put(x + d, y + t, color);
            }
        }
        text(&mut c, x + 20, y, label, BLACK);
        x += 20 + 8 * label.len() as i64 + 18;
    }
    c
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn plot_draws_paths_corners_and_legend() {
        let view = TopView {
            room: Some([[0.0, 0.0], [8.0, 6.0]]),
            footprints: vec![vec![[1.0, 1.0], [2.0, 1.0], [2.0, 2.0], [1.0, 2.0]]],
            truth: vec![[4.0, 3.0], [5.0, 3.0]],
            estimate: vec![[4.0, 3.5], [5.0, 3.5]],
            identified: vec![[6.0, 5.0, 0.5]],
        };
        let c = render_top_view(&view);
        let rgb = c.as_rgb();
        let count = |col: [u8; 3]| rgb.chunks_exact(3).filter(|p| *p == col).count();
        // Each legend swatch is 14 × 4 = 56 px; 1 m is 66.7 px (400 / 6): each path adds a ~67-px line, the
        // corner a 13-px cross, the footprint 4 × 67 px.
        assert!(count(GREEN) > 56 + 60 && count(RED) > 56 + 60 && count(BLUE) >= 56 + 13);
        assert!(count(GREY) > 56 + 250);
        assert!(count(BLACK) > 4 * 400, "room outline and legend text");
    }
}
