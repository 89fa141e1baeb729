//! Pictures in the manner of the seed's figures: the bodies split in half by the plane that
//! contains ẑ, the target's centre and the contact point, seen from the cut. Every particle
//! behind the plane is drawn, back to front (painter's order), so the cut face is on top.
//!
//! Each material has its colour (rock in warm greys, water ice in blue), shaded by damage:
//! intact material in its own colour, fully damaged material darkened towards brown-black,
//! with one legend bar per material. A run whose materials are all strengthless carries no
//! damage, so its picture shades by speed instead (relative to the drawn particles' centre of
//! mass, dark slow to light fast): material and motion rather than an empty damage map. Axes
//! in metres or kilometres from the target's centre, a scale bar and the time complete it.

use super::font::glyph;
use nalgebra::Vector3;
use sph::Particles;
use std::path::Path;

const WIDTH: usize = 960;
const HEIGHT: usize = 680;
const MARGIN: usize = 40;
/// Room left of the plot for the vertical axis's labels, and below it for the horizontal's.
const AXIS_ROOM: usize = 70;
const LEGEND_WIDTH: usize = 150;
const PLOT_LEFT: usize = MARGIN + AXIS_ROOM;
const PLOT_TOP: usize = 2 * MARGIN;
const PLOT_RIGHT: usize = WIDTH - MARGIN - LEGEND_WIDTH;
const PLOT_BOTTOM: usize = HEIGHT - MARGIN - AXIS_ROOM / 2;
const BAR_WIDTH: usize = 18;
const INK: [u8; 3] = [0, 0, 0];

/// How particles are shaded within their material's colour.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Shading {
    /// By damage D: intact 0 → destroyed 1.
    Damage,
    /// By speed relative to the drawn particles' centre of mass (strengthless runs).
    Speed,
}

/// One material as drawn.
#[derive(Clone, Debug, PartialEq)]
pub struct MaterialStyle {
    pub name: String,
    pub colour: [u8; 3],
}

/// What a picture shows.
pub struct View<'a> {
    pub particles: &'a Particles,
    pub centre: Vector3<f64>,
    /// Unit normal of the cut plane; the half with (x − centre)·n ≤ 0 is drawn.
    pub normal: Vector3<f64>,
    /// Lattice spacing, for the dot size.
    pub spacing: f64,
    /// The label, e.g. "t = 0.600 ms".
    pub label: String,
    /// By material code.
    pub materials: Vec<MaterialStyle>,
    pub shading: Shading,
}

/// Colours for materials that are not water, in the order rock materials appear: basalt-like
/// warm grey, then sand, terracotta and olive.
const ROCK: [[u8; 3]; 4] = [[150, 128, 110], [196, 170, 110], [176, 104, 80], [130, 140, 90]];
const WATER: [u8; 3] = [110, 170, 230];

/// The styles of `names` (by material code), water materials in blue.
pub fn material_styles(names: &[String], is_water: &[bool]) -> Vec<MaterialStyle> {
    let mut rock = 0;
    names
        .iter()
        .zip(is_water)
        .map(|(name, &water)| {
            let colour = if water {
                WATER
            } else {
                rock += 1;
                ROCK[(rock - 1) % ROCK.len()]
            };
            MaterialStyle { name: name.clone(), colour }
        })
        .collect()
}

fn lerp(a: [u8; 3], b: [u8; 3], t: f64) -> [u8; 3] {
    let t = t.clamp(0.0, 1.0);
    let mix = |x: u8, y: u8| (f64::from(x) + (f64::from(y) - f64::from(x)) * t).round() as u8;
    [mix(a[0], b[0]), mix(a[1], b[1]), mix(a[2], b[2])]
}

/// A material's colour at shading value `s` (0–1): damage darkens towards brown-black; speed
/// goes from a dark to a light version of the colour.
fn shade(base: [u8; 3], shading: Shading, s: f64) -> [u8; 3] {
    match shading {
        Shading::Damage => lerp(base, [45, 22, 18], 0.8 * s),
        Shading::Speed => lerp(lerp(base, [0, 0, 0], 0.55), lerp(base, [255, 255, 255], 0.55), s),
    }
}

/// A "nice" step (1, 2 or 5 × 10^k) near `span / target`.
fn nice_step(span: f64, target: f64) -> f64 {
    let raw = span / target;
    let power = 10f64.powf(raw.log10().floor());
    let mantissa = raw / power;
    let nice = if mantissa < 1.5 {
        1.0
    } else if mantissa < 3.5 {
        2.0
    } else if mantissa < 7.5 {
        5.0
    } else {
        10.0
    };
    nice * power
}

/// A length in the unit that fits `span`: km from 5 km up, else m.
fn length_unit(span: f64) -> (f64, &'static str) {
    if span >= 5e3 {
        (1e3, "km")
    } else {
        (1.0, "m")
    }
}

fn number(x: f64) -> String {
    let rounded = (x * 1e6).round() / 1e6;
    if rounded == rounded.trunc() {
        format!("{rounded:.0}")
    } else {
        let s = format!("{rounded}");
        s.trim_end_matches('0').to_owned()
    }
}

/// `x` to three significant digits, for the speed scale.
fn significant(x: f64) -> String {
    if x <= 0.0 || !x.is_finite() {
        return "0".to_owned();
    }
    let digits = (2 - x.log10().floor() as i32).max(0) as usize;
    format!("{x:.digits$}")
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

    fn rect(&mut self, x0: usize, y0: usize, x1: usize, y1: usize, c: [u8; 3]) {
        for y in y0..y1 {
            for x in x0..x1 {
                self.set(x as i64, y as i64, c);
            }
        }
    }

    fn text(&mut self, x: usize, y: usize, scale: usize, s: &str) {
        for (k, ch) in s.chars().enumerate() {
            let g = match glyph(ch) {
                blank if blank == [0; 7] => glyph(ch.to_ascii_lowercase()),
                g => g,
            };
            for (row, bits) in g.iter().enumerate() {
                for col in 0..5 {
                    if bits & (0x10 >> col) != 0 {
                        for sy in 0..scale {
                            for sx in 0..scale {
                                let px = x + (k * 6 + col) * scale + sx;
                                let py = y + row * scale + sy;
                                self.set(px as i64, py as i64, INK);
                            }
                        }
                    }
                }
            }
        }
    }

    /// Text whose right end is at `x`.
    fn text_right(&mut self, x: usize, y: usize, scale: usize, s: &str) {
        let width = s.chars().count() * 6 * scale;
        self.text(x.saturating_sub(width), y, scale, s);
    }
}

/// One drawn particle: depth behind the cut, in-plane coordinates, material, shading value.
struct Dot {
    depth: f64,
    u: f64,
    w: f64,
    material: usize,
    s: f64,
}

/// Renders the view to a PNG file.
pub fn write_damage_picture(path: &Path, view: &View) -> anyhow::Result<()> {
    let p = view.particles;
    let up = Vector3::z();
    let across = view.normal.cross(&up);
    let behind: Vec<usize> =
        (0..p.len()).filter(|&a| (p.pos[a] - view.centre).dot(&view.normal) <= 0.0).collect();
    // Speeds relative to the drawn particles' centre of mass, scaled by their largest.
    let (mut m, mut momentum) = (0.0, Vector3::zeros());
    for &a in &behind {
        m += p.mass[a];
        momentum += p.vel[a] * p.mass[a];
    }
    let v_cm = if m > 0.0 { momentum / m } else { Vector3::zeros() };
    let speed: Vec<f64> = behind.iter().map(|&a| (p.vel[a] - v_cm).norm()).collect();
    let v_max = speed.iter().copied().fold(0.0, f64::max);
    let mut dots: Vec<Dot> = behind
        .iter()
        .zip(&speed)
        .map(|(&a, &v)| {
            let r = p.pos[a] - view.centre;
            let s = match view.shading {
                Shading::Damage => p.damage_cbrt.get(a).map_or(0.0, |d| d.powi(3)),
                Shading::Speed => {
                    if v_max > 0.0 {
                        v / v_max
                    } else {
                        0.0
                    }
                }
            };
            Dot {
                depth: r.dot(&view.normal),
                u: r.dot(&across),
                w: r.dot(&up),
                material: p.material[a] as usize,
                s,
            }
        })
        .collect();
    dots.sort_by(|a, b| a.depth.total_cmp(&b.depth));
    let mut canvas = Canvas::new();
    let (plot_w, plot_h) = ((PLOT_RIGHT - PLOT_LEFT) as f64, (PLOT_BOTTOM - PLOT_TOP) as f64);
    if !dots.is_empty() {
        // The frame holds 98 % of the particles (by distance from the centre), so that a few
        // far ejecta do not shrink the bodies to a dot; the rest fall outside it.
        let mut reach: Vec<f64> = dots.iter().map(|d| d.u.abs().max(d.w.abs())).collect();
        reach.sort_by(f64::total_cmp);
        let half = reach[((reach.len() - 1) as f64 * 0.98) as usize] + view.spacing;
        let scale = (plot_w / (2.0 * half)).min(plot_h / (2.0 * half));
        let (cx, cy) = (PLOT_LEFT as f64 + plot_w / 2.0, PLOT_TOP as f64 + plot_h / 2.0);
        let radius = 0.6 * view.spacing * scale;
        for d in &dots {
            let (x, y) = (cx + d.u * scale, cy - d.w * scale);
            if x >= PLOT_LEFT as f64
                && x <= PLOT_RIGHT as f64
                && y >= PLOT_TOP as f64
                && y <= PLOT_BOTTOM as f64
            {
                let base = view.materials.get(d.material).map_or([128, 128, 128], |m| m.colour);
                canvas.disc(x, y, radius, shade(base, view.shading, d.s));
            }
        }
        draw_axes(&mut canvas, half, scale, cx, cy);
    }
    draw_legend(&mut canvas, view, v_max);
    canvas.text(PLOT_LEFT, MARGIN / 2, 3, &view.label);
    let file = std::io::BufWriter::new(std::fs::File::create(path)?);
    let mut encoder = png::Encoder::new(file, WIDTH as u32, HEIGHT as u32);
    encoder.set_color(png::ColorType::Rgb);
    encoder.set_depth(png::BitDepth::Eight);
    encoder.write_header()?.write_image_data(&canvas.rgb)?;
    Ok(())
}

/// The plot's frame with ticks and labels (distance from the target's centre along the
/// horizontal in-plane direction and along ẑ) and a scale bar in its lower left corner.
fn draw_axes(canvas: &mut Canvas, half: f64, scale: f64, cx: f64, cy: f64) {
    let (unit, name) = length_unit(2.0 * half);
    for x in PLOT_LEFT..=PLOT_RIGHT {
        canvas.set(x as i64, PLOT_TOP as i64, INK);
        canvas.set(x as i64, PLOT_BOTTOM as i64, INK);
    }
    for y in PLOT_TOP..=PLOT_BOTTOM {
        canvas.set(PLOT_LEFT as i64, y as i64, INK);
        canvas.set(PLOT_RIGHT as i64, y as i64, INK);
    }
    let step = nice_step(2.0 * half, 5.0);
    let k_max = (half / step).ceil() as i64;
    for k in -k_max..=k_max {
        let value = k as f64 * step;
        let x = cx + value * scale;
        if x >= PLOT_LEFT as f64 && x <= PLOT_RIGHT as f64 {
            for t in 0..6 {
                canvas.set(x as i64, (PLOT_BOTTOM - t) as i64, INK);
            }
            let label = number(value / unit);
            let width = label.chars().count() * 12;
            canvas.text((x as usize).saturating_sub(width / 2), PLOT_BOTTOM + 8, 2, &label);
        }
        let y = cy - value * scale;
        if y >= PLOT_TOP as f64 && y <= PLOT_BOTTOM as f64 {
            for t in 0..6 {
                canvas.set((PLOT_LEFT + t) as i64, y as i64, INK);
            }
            canvas.text_right(PLOT_LEFT - 6, (y as usize).saturating_sub(7), 2, &number(value / unit));
        }
    }
    canvas.text_right(PLOT_RIGHT, PLOT_BOTTOM + 30, 2, name);
    canvas.text(MARGIN / 2, PLOT_TOP - 24, 2, &format!("z ({name})"));
    // The scale bar: one tick step, drawn thick above the lower left corner.
    let length = (step * scale).round() as usize;
    let (x0, y0) = (PLOT_LEFT + 12, PLOT_BOTTOM - 20);
    canvas.rect(x0, y0, x0 + length, y0 + 4, INK);
    canvas.text(x0, y0 - 20, 2, &format!("{} {name}", number(step / unit)));
}

/// One bar per material: its colour from 0 (bottom) to 1 (top) of the shading, labelled with
/// the material's name; the scale (D, or speed in m/s) beside the last bar.
fn draw_legend(canvas: &mut Canvas, view: &View, v_max: f64) {
    let (top, bottom) = (PLOT_TOP + 30, PLOT_BOTTOM - 40);
    let left = PLOT_RIGHT + 30;
    let n = view.materials.len().max(1);
    for (k, m) in view.materials.iter().enumerate() {
        let x = left + k * (BAR_WIDTH + 6);
        for y in top..bottom {
            let s = (bottom - y) as f64 / (bottom - top) as f64;
            for dx in 0..BAR_WIDTH {
                canvas.set((x + dx) as i64, y as i64, shade(m.colour, view.shading, s));
            }
        }
        // Names run down the page below the bars, one per line.
        canvas.text(left, bottom + 8 + 16 * k, 2, &format!("{}:{}", k + 1, m.name));
        canvas.text(x + 4, top - 18, 2, &(k + 1).to_string());
    }
    let right = left + n * (BAR_WIDTH + 6);
    let (lo, mid, hi, title) = match view.shading {
        Shading::Damage => ("0".to_owned(), "0.5".to_owned(), "1".to_owned(), "D".to_owned()),
        Shading::Speed => {
            ("0".to_owned(), significant(v_max / 2.0), significant(v_max), "|v| m/s".to_owned())
        }
    };
    canvas.text(left, top - 44, 2, &title);
    canvas.text(right + 2, top - 7, 2, &hi);
    canvas.text(right + 2, (top + bottom) / 2 - 7, 2, &mid);
    canvas.text(right + 2, bottom - 7, 2, &lo);
}

#[cfg(test)]
mod tests {
    use super::*;
    use sph::particles::ParticleInit;

    fn pixel(rgb: &[u8], x: usize, y: usize) -> [u8; 3] {
        let i = (y * WIDTH + x) * 3;
        [rgb[i], rgb[i + 1], rgb[i + 2]]
    }

    fn render(view: &View) -> Vec<u8> {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("p.png");
        write_damage_picture(&path, view).unwrap();
        let decoder = png::Decoder::new(std::fs::File::open(&path).unwrap());
        let mut reader = decoder.read_info().unwrap();
        let mut buf = vec![0; reader.output_buffer_size()];
        reader.next_frame(&mut buf).unwrap();
        buf
    }

    /// Two particles in the cut plane, 1 km either side of the centre: rock on the left and
    /// ice on the right.
    fn pair(damage: [f64; 2], speeds: [f64; 2]) -> Particles {
        let mut p = Particles::default();
        for (k, (x, v)) in [(-1000.0, speeds[0]), (1000.0, speeds[1])].into_iter().enumerate() {
            p.push(ParticleInit {
                pos: Vector3::new(x, 0.0, 0.0),
                vel: Vector3::new(v, 0.0, 0.0),
                mass: 1.0,
                density: 1.0,
                energy: 0.0,
                h: 100.0,
                material: k as u16,
                body: k as u32,
            });
        }
        p.damage_cbrt = damage.iter().map(|d: &f64| d.cbrt()).collect();
        p
    }

    fn view(p: &Particles, shading: Shading) -> View<'_> {
        View {
            particles: p,
            centre: Vector3::zeros(),
            // The plane x·(−ŷ)... any normal ⟂ ẑ: the horizontal axis is normal × ẑ.
            normal: Vector3::new(0.0, -1.0, 0.0),
            spacing: 100.0,
            label: "t = 1.00 s".into(),
            materials: material_styles(&["basalt".into(), "ice".into()], &[false, true]),
            shading,
        }
    }

    /// Where the particle at in-plane coordinate u lands (v = 0), for this frame.
    fn spot(u: f64) -> (usize, usize) {
        let (plot_w, plot_h) = ((PLOT_RIGHT - PLOT_LEFT) as f64, (PLOT_BOTTOM - PLOT_TOP) as f64);
        let half = 1000.0 + 100.0;
        let scale = (plot_w / (2.0 * half)).min(plot_h / (2.0 * half));
        ((PLOT_LEFT as f64 + plot_w / 2.0 + u * scale) as usize, (PLOT_TOP as f64 + plot_h / 2.0) as usize)
    }

    #[test]
    fn both_bodies_are_drawn_in_their_materials_colours_darkened_by_damage() {
        let intact = pair([0.0, 0.0], [0.0, 0.0]);
        let rgb = render(&view(&intact, Shading::Damage));
        // The horizontal axis is n × ẑ = (−ŷ) × ẑ = −x̂: x = −1000 m is at u = +1000 m.
        let (rock, ice) = (spot(1000.0), spot(-1000.0));
        assert_eq!(pixel(&rgb, rock.0, rock.1), ROCK[0]);
        assert_eq!(pixel(&rgb, ice.0, ice.1), WATER);
        let broken = pair([1.0, 0.5], [0.0, 0.0]);
        let rgb = render(&view(&broken, Shading::Damage));
        assert_eq!(pixel(&rgb, rock.0, rock.1), shade(ROCK[0], Shading::Damage, 1.0));
        assert_eq!(pixel(&rgb, ice.0, ice.1), shade(WATER, Shading::Damage, 0.5));
        let [r, g, b] = pixel(&rgb, rock.0, rock.1);
        assert!(r < ROCK[0][0] && g < ROCK[0][1] && b < ROCK[0][2], "damage darkens");
    }

    #[test]
    fn a_strengthless_picture_shades_by_speed_about_the_centre_of_mass() {
        // Equal masses at ±100 m/s about a centre of mass moving at 50 m/s: both at full speed.
        let p = pair([0.0, 0.0], [150.0, -50.0]);
        let rgb = render(&view(&p, Shading::Speed));
        let (rock, ice) = (spot(1000.0), spot(-1000.0));
        assert_eq!(pixel(&rgb, rock.0, rock.1), shade(ROCK[0], Shading::Speed, 1.0));
        assert_eq!(pixel(&rgb, ice.0, ice.1), shade(WATER, Shading::Speed, 1.0));
        let still = pair([0.0, 0.0], [20.0, 20.0]);
        let rgb = render(&view(&still, Shading::Speed));
        assert_eq!(pixel(&rgb, rock.0, rock.1), shade(ROCK[0], Shading::Speed, 0.0), "no relative motion");
    }

    #[test]
    fn axes_take_nice_steps_in_the_unit_that_fits() {
        assert_eq!(nice_step(2200.0, 5.0), 500.0);
        assert_eq!(nice_step(9.0e5, 5.0), 2.0e5);
        assert_eq!(length_unit(2200.0), (1.0, "m"));
        assert_eq!(length_unit(3.0e5), (1e3, "km"));
        assert_eq!(number(0.5), "0.5");
        assert_eq!(number(-200.0), "-200");
        assert_eq!(significant(372.5689), "373");
        assert_eq!(significant(18.62), "18.6");
        assert_eq!(significant(0.5), "0.500");
    }
}
