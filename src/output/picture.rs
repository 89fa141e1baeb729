//! Damage pictures in the manner of the seed's figures: the target split in half by the
//! plane that contains ẑ, the target's centre and the contact point, seen from the cut, with
//! particles coloured by damage, a colour bar and the time.
//!
//! The half behind the plane is drawn back to front (painter's order), so the cut face is on
//! top and the silhouette of the half body shows behind it.

use super::font::glyph;
use nalgebra::Vector3;
use sph::Particles;
use std::path::Path;

const WIDTH: usize = 900;
const HEIGHT: usize = 640;
const MARGIN: usize = 40;
const BAR_WIDTH: usize = 24;
const PLOT_WIDTH: usize = WIDTH - 4 * MARGIN - BAR_WIDTH;

/// What a picture shows.
pub struct View<'a> {
    pub particles: &'a Particles,
    /// The body to cut (the target).
    pub body: u32,
    pub centre: Vector3<f64>,
    /// Unit normal of the cut plane; the half with (x − centre)·n ≤ 0 is drawn.
    pub normal: Vector3<f64>,
    /// Lattice spacing, for the dot size.
    pub spacing: f64,
    /// The label, e.g. "t = 0.600 ms".
    pub label: String,
}

/// Damage 0 → 1 as blue → white → red (a diverging map that keeps the undamaged shell and
/// the destroyed core apart at a glance).
fn colour(d: f64) -> [u8; 3] {
    let d = d.clamp(0.0, 1.0);
    let lerp = |a: f64, b: f64, t: f64| (a + (b - a) * t).round() as u8;
    if d < 0.5 {
        let t = d / 0.5;
        [lerp(40.0, 245.0, t), lerp(70.0, 245.0, t), lerp(200.0, 245.0, t)]
    } else {
        let t = (d - 0.5) / 0.5;
        [lerp(245.0, 200.0, t), lerp(245.0, 30.0, t), lerp(245.0, 30.0, t)]
    }
}

struct Canvas {
    rgb: Vec<u8>,
}

impl Canvas {
    fn new() -> Self {
        Self { rgb: vec![255; WIDTH * HEIGHT * 3] }
    }

    fn set(&mut self, x: i64, y: i64, c: [u8; 3]) {
        if x >= 0 && y >= 0 && (x as usize) < WIDTH && (y as usize) < HEIGHT {
            let i = (y as usize * WIDTH + x as usize) * 3;
            self.rgb[i..i + 3].copy_from_slice(&c);
        }
    }

    fn disc(&mut self, cx: f64, cy: f64, r: f64, c: [u8; 3]) {
        let r = r.max(0.7);
        let (x0, x1) = ((cx - r).floor() as i64, (cx + r).ceil() as i64);
        let (y0, y1) = ((cy - r).floor() as i64, (cy + r).ceil() as i64);
        for y in y0..=y1 {
            for x in x0..=x1 {
                let (dx, dy) = (x as f64 + 0.5 - cx, y as f64 + 0.5 - cy);
                if dx * dx + dy * dy <= r * r {
                    self.set(x, y, c);
                }
            }
        }
    }

    fn text(&mut self, x: usize, y: usize, scale: usize, s: &str) {
        for (k, ch) in s.chars().enumerate() {
            let g = glyph(ch);
            for (row, bits) in g.iter().enumerate() {
                for col in 0..5 {
                    if bits & (0x10 >> col) != 0 {
                        for sy in 0..scale {
                            for sx in 0..scale {
                                let px = x + (k * 6 + col) * scale + sx;
                                let py = y + row * scale + sy;
                                self.set(px as i64, py as i64, [0, 0, 0]);
                            }
                        }
                    }
                }
            }
        }
    }
}

/// Renders the view to a PNG file.
pub fn write_damage_picture(path: &Path, view: &View) -> anyhow::Result<()> {
    let p = view.particles;
    let up = Vector3::z();
    let across = view.normal.cross(&up);
    let mut drawn: Vec<(f64, f64, f64, f64)> = (0..p.len())
        .filter(|&a| p.body[a] == view.body)
        .filter_map(|a| {
            let r = p.pos[a] - view.centre;
            let depth = r.dot(&view.normal);
            (depth <= 0.0).then(|| (depth, r.dot(&across), r.dot(&up), p.damage_cbrt[a].powi(3)))
        })
        .collect();
    drawn.sort_by(|a, b| a.0.total_cmp(&b.0));
    let mut canvas = Canvas::new();
    if !drawn.is_empty() {
        let (mut umin, mut umax, mut wmin, mut wmax) = (f64::MAX, f64::MIN, f64::MAX, f64::MIN);
        for &(_, u, w, _) in &drawn {
            umin = umin.min(u);
            umax = umax.max(u);
            wmin = wmin.min(w);
            wmax = wmax.max(w);
        }
        let pad = view.spacing;
        let span_u = (umax - umin + 2.0 * pad).max(f64::MIN_POSITIVE);
        let span_w = (wmax - wmin + 2.0 * pad).max(f64::MIN_POSITIVE);
        let plot_h = (HEIGHT - 3 * MARGIN) as f64;
        let scale = (PLOT_WIDTH as f64 / span_u).min(plot_h / span_w);
        let (ox, oy) = (MARGIN as f64, 2.0 * MARGIN as f64);
        let radius = 0.6 * view.spacing * scale;
        for &(_, u, w, d) in &drawn {
            let x = ox + (u - umin + pad) * scale;
            let y = oy + (wmax + pad - w) * scale;
            canvas.disc(x, y, radius, colour(d));
        }
    }
    let bar_x = WIDTH - 2 * MARGIN - BAR_WIDTH;
    let (bar_top, bar_bottom) = (2 * MARGIN, HEIGHT - MARGIN);
    for y in bar_top..bar_bottom {
        let d = (bar_bottom - y) as f64 / (bar_bottom - bar_top) as f64;
        for x in bar_x..bar_x + BAR_WIDTH {
            canvas.set(x as i64, y as i64, colour(d));
        }
    }
    canvas.text(bar_x - 4, bar_top - 24, 2, "D");
    canvas.text(bar_x + BAR_WIDTH + 6, bar_top - 7, 2, "1");
    canvas.text(bar_x + BAR_WIDTH + 6, (bar_top + bar_bottom) / 2 - 7, 2, "0.5");
    canvas.text(bar_x + BAR_WIDTH + 6, bar_bottom - 7, 2, "0");
    canvas.text(MARGIN, MARGIN / 2, 3, &view.label);
    let file = std::io::BufWriter::new(std::fs::File::create(path)?);
    let mut encoder = png::Encoder::new(file, WIDTH as u32, HEIGHT as u32);
    encoder.set_color(png::ColorType::Rgb);
    encoder.set_depth(png::BitDepth::Eight);
    encoder.write_header()?.write_image_data(&canvas.rgb)?;
    Ok(())
}
