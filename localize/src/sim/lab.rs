//! The default "laboratory": an 8 × 6 m room with walls, tables with legs and boxes under them, chairs, shelves,
//! a wall cabinet, floor boxes (one turned), a pillar and a waste bin, after the paper's test room.
//!
//! The middle of the room (an ellipse of semi-axes 2.2 × 1.4 m around (4, 3), minus a small central table) is kept
//! free for the robot's paths, see [`crate::sim::Trajectory::lab_loop`].

use super::scene::{Object, Room, Scene};

fn bx(min: [f64; 3], max: [f64; 3], albedo: f64) -> Object {
    Object::Box { min, max, albedo }
}

/// A table: top `[x0, x1] × [y0, y1]` at height `h` (4 cm thick), 5 cm square legs at the corners.
fn table(out: &mut Vec<Object>, x0: f64, y0: f64, x1: f64, y1: f64, h: f64) {
    out.push(bx([x0, y0, h - 0.04], [x1, y1, h], 0.7));
    // Legs inset 2 cm from the edges of the top.
    for lx in [x0 + 0.02, x1 - 0.07] {
        for ly in [y0 + 0.02, y1 - 0.07] {
            out.push(bx([lx, ly, 0.0], [lx + 0.05, ly + 0.05, h - 0.04], 0.5));
        }
    }
}

/// A chair with its seat centred at `(x, y)`, 44 cm square at 45 cm, and a back on the side `back` (±1 along y).
fn chair(out: &mut Vec<Object>, x: f64, y: f64, back: f64) {
    let s = 0.22;
    out.push(bx([x - s, y - s, 0.42], [x + s, y + s, 0.46], 0.4));
    for (dx, dy) in [(-1.0, -1.0), (1.0, -1.0), (-1.0, 1.0), (1.0, 1.0)] {
        let (lx, ly) = (x + dx * (s - 0.02), y + dy * (s - 0.02));
        out.push(bx([lx - 0.02, ly - 0.02, 0.0], [lx + 0.02, ly + 0.02, 0.42], 0.5));
    }
    let by = y + back * (s - 0.02);
    out.push(bx([x - s, by - 0.02, 0.46], [x + s, by + 0.02, 0.90], 0.4));
}

/// A shelf unit `[x0, x1] × [y0, y1]`, `h` tall: two sides, a back on side `back_y`, `boards` boards.
fn shelf(out: &mut Vec<Object>, x0: f64, y0: f64, x1: f64, y1: f64, h: f64, boards: usize, along_x: bool) {
    let t = 0.03;
    if along_x {
        out.push(bx([x0, y0, 0.0], [x0 + t, y1, h], 0.6));
        out.push(bx([x1 - t, y0, 0.0], [x1, y1, h], 0.6));
    } else {
        out.push(bx([x0, y0, 0.0], [x1, y0 + t, h], 0.6));
        out.push(bx([x0, y1 - t, 0.0], [x1, y1, h], 0.6));
    }
    for i in 0..boards {
        let z = 0.1 + (h - 0.12) * i as f64 / (boards - 1).max(1) as f64;
        out.push(bx([x0, y0, z], [x1, y1, z + t], 0.6));
    }
}

impl Scene {
    /// The default laboratory (see the module doc of [`crate::sim::lab`]).
    ///
    /// ```
    /// let lab = peregrine_localize::sim::Scene::laboratory();
    /// assert!(lab.objects.len() > 50);
    /// lab.validate(std::path::Path::new("<lab>")).unwrap();
    /// ```
    #[must_use]
    pub fn laboratory() -> Scene {
        let mut o = Vec::new();
        let (w, d, h) = (8.0, 6.0, 2.5);
        // Floor and walls (10 cm thick, inner faces at x = 0, x = 8, y = 0, y = 6).
        o.push(Object::Plane { point: [0.0, 0.0, 0.0], normal: [0.0, 0.0, 1.0], albedo: 0.3 });
        o.push(bx([-0.1, -0.1, 0.0], [0.0, d + 0.1, h], 0.8));
        o.push(bx([w, -0.1, 0.0], [w + 0.1, d + 0.1, h], 0.8));
        o.push(bx([0.0, -0.1, 0.0], [w, 0.0, h], 0.8));
        o.push(bx([0.0, d, 0.0], [w, d + 0.1, h], 0.8));
        // South wall: three tables with a box under each and a chair in front of two.
        for (i, x0) in [1.0, 3.4, 5.8].into_iter().enumerate() {
            table(&mut o, x0, 0.2, x0 + 1.2, 0.9, 0.75);
            let bw = 0.3 + 0.1 * i as f64;
            o.push(bx([x0 + 0.3, 0.3, 0.0], [x0 + 0.3 + bw, 0.65, 0.25 + 0.05 * i as f64], 0.5));
        }
        chair(&mut o, 1.6, 1.25, -1.0);
        chair(&mut o, 4.0, 1.25, -1.0);
        // North wall: two shelves, a table with a chair and a box under it, a stack of boxes in the corner.
        shelf(&mut o, 0.8, 5.6, 1.8, 6.0, 1.8, 4, true);
        shelf(&mut o, 5.5, 5.6, 6.5, 6.0, 1.6, 3, true);
        table(&mut o, 3.0, 5.1, 4.4, 5.8, 0.75);
        o.push(bx([3.2, 5.3, 0.0], [3.7, 5.7, 0.35], 0.5));
        chair(&mut o, 3.7, 4.75, 1.0);
        o.push(bx([7.3, 5.3, 0.0], [7.9, 5.9, 0.6], 0.5));
        o.push(bx([7.4, 5.4, 0.6], [7.8, 5.8, 0.9], 0.5));
        // West wall: a shelf and a floor box.
        shelf(&mut o, 0.0, 2.0, 0.4, 3.2, 1.8, 4, false);
        o.push(bx([0.3, 4.0, 0.0], [0.9, 4.6, 0.5], 0.5));
        // East wall: a table, a wall cabinet, a turned box.
        table(&mut o, 7.2, 2.2, 7.9, 3.6, 0.75);
        o.push(bx([7.6, 4.0, 1.2], [8.0, 5.0, 1.8], 0.6));
        o.push(Object::OrientedBox {
            center: [6.7, 1.5, 0.25],
            half_size: [0.3, 0.2, 0.25],
            yaw_deg: 30.0,
            albedo: 0.5,
        });
        // Middle: a small table with a box on it; a pillar and a waste bin.
        table(&mut o, 3.7, 2.75, 4.3, 3.25, 0.7);
        o.push(bx([3.85, 2.85, 0.7], [4.1, 3.1, 0.9], 0.5));
        o.push(Object::Cylinder { center: [6.9, 4.7], z_min: 0.0, z_max: h, radius: 0.15, albedo: 0.7 });
        o.push(Object::Cylinder { center: [1.2, 1.5], z_min: 0.0, z_max: 0.5, radius: 0.18, albedo: 0.5 });
        Scene { name: "laboratory".into(), room: Some(Room { min: [0.0, 0.0], max: [w, d] }), objects: o }
    }
}
