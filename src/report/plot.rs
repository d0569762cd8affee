//! Figures without a plotting dependency: a [`Figure`] of line-plot [`Panel`]s (series, circles,
//! markers, legend, titled and labelled axes with units) drawn by one layout routine onto two
//! canvases — SVG text and an RGB raster written as PNG (deflate by `miniz_oxide`, text in a
//! built-in 5×7 bitmap font). Labels are ASCII so both renderings read the same.

use std::fmt::Write as _;

/// Line colours: L, F1, F2, F3, F4, then more.
pub const PALETTE: [[u8; 3]; 8] = [
    [31, 119, 180],
    [255, 127, 14],
    [44, 160, 44],
    [214, 39, 40],
    [148, 103, 189],
    [140, 86, 75],
    [227, 119, 194],
    [23, 190, 207],
];
const GREY: [u8; 3] = [150, 150, 150];
const LIGHT: [u8; 3] = [225, 225, 225];
const BLACK: [u8; 3] = [30, 30, 30];
const WHITE: [u8; 3] = [255, 255, 255];

/// One line.
#[derive(Clone, Debug)]
pub struct Series {
    /// Legend text (empty: not in the legend).
    pub label: String,
    /// Index into [`PALETTE`].
    pub color: usize,
    /// Dashed instead of solid.
    pub dashed: bool,
    /// Points in data units.
    pub pts: Vec<(f64, f64)>,
}

/// A filled circle in data units (obstacles), or an outline.
#[derive(Clone, Debug)]
pub struct Circle {
    /// Centre and radius.
    pub x: f64,
    /// Centre y.
    pub y: f64,
    /// Radius.
    pub r: f64,
    /// Filled grey, else an outline in the series colour 0.
    pub filled: bool,
}

/// A labelled point marker (target, start).
#[derive(Clone, Debug)]
pub struct Marker {
    /// Position.
    pub x: f64,
    /// Position.
    pub y: f64,
    /// Text beside it.
    pub label: String,
}

/// One set of axes.
#[derive(Clone, Debug, Default)]
pub struct Panel {
    /// Title above the axes.
    pub title: String,
    /// X-axis label with unit.
    pub xlabel: String,
    /// Y-axis label with unit.
    pub ylabel: String,
    /// Lines.
    pub series: Vec<Series>,
    /// Circles.
    pub circles: Vec<Circle>,
    /// Markers.
    pub markers: Vec<Marker>,
    /// Same scale on both axes (trajectories).
    pub equal: bool,
}

/// Panels in a grid under a title.
#[derive(Clone, Debug, Default)]
pub struct Figure {
    /// Title.
    pub title: String,
    /// Panels, row-major.
    pub panels: Vec<Panel>,
    /// Columns of the grid.
    pub cols: usize,
}

const PW: f64 = 600.0;
const PH: f64 = 420.0;
const TITLE_H: f64 = 36.0;
const ML: f64 = 78.0;
const MR: f64 = 18.0;
const MT: f64 = 34.0;
const MB: f64 = 56.0;

/// What a renderer draws.
trait Canvas {
    fn clip(&mut self, rect: Option<[f64; 4]>);
    fn polyline(&mut self, pts: &[(f64, f64)], color: [u8; 3], width: f64, dashed: bool);
    fn circle(&mut self, cx: f64, cy: f64, r: f64, fill: Option<[u8; 3]>, stroke: Option<[u8; 3]>);
    fn rect(&mut self, r: [f64; 4], fill: Option<[u8; 3]>, stroke: Option<[u8; 3]>);
    /// `anchor`: 0 left, 1 centre, 2 right; text height ~ `size` px; `vertical`: rotated 90° CCW.
    fn text(&mut self, x: f64, y: f64, s: &str, size: f64, anchor: u8, vertical: bool);
}

/// "Nice" tick positions covering `[lo, hi]`.
fn ticks(lo: f64, hi: f64, target: usize) -> Vec<f64> {
    let span = (hi - lo).max(1e-12);
    let raw = span / target as f64;
    let mag = 10f64.powf(raw.log10().floor());
    let step = [1.0, 2.0, 2.5, 5.0, 10.0]
        .iter()
        .map(|m| m * mag)
        .find(|s| span / s <= target as f64 + 0.5)
        .unwrap_or(10.0 * mag);
    let mut t = (lo / step).ceil() * step;
    let mut out = Vec::new();
    while t <= hi + 1e-9 * span {
        out.push(if t.abs() < 1e-12 * span { 0.0 } else { t });
        t += step;
    }
    out
}

fn fmt_tick(v: f64, step: f64) -> String {
    let dec = if step >= 1.0 {
        0
    } else {
        (-step.log10()).ceil() as usize
    };
    if v.abs() >= 1e5 {
        format!("{:.0}k", v / 1e3)
    } else {
        format!("{v:.dec$}")
    }
}

fn bounds(p: &Panel) -> ([f64; 2], [f64; 2]) {
    let mut x = [f64::INFINITY, f64::NEG_INFINITY];
    let mut y = x;
    let mut add = |a: f64, b: f64| {
        if a.is_finite() && b.is_finite() {
            x = [x[0].min(a), x[1].max(a)];
            y = [y[0].min(b), y[1].max(b)];
        }
    };
    for s in &p.series {
        for &(a, b) in &s.pts {
            add(a, b);
        }
    }
    for c in &p.circles {
        add(c.x - c.r, c.y - c.r);
        add(c.x + c.r, c.y + c.r);
    }
    for m in &p.markers {
        add(m.x, m.y);
    }
    if !x[0].is_finite() {
        return ([0.0, 1.0], [0.0, 1.0]);
    }
    let pad = |r: [f64; 2]| {
        let w = (r[1] - r[0]).abs().max(1e-9 + 1e-3 * r[1].abs().max(1.0));
        [r[0] - 0.05 * w, r[1] + 0.05 * w]
    };
    (pad(x), pad(y))
}

fn draw_panel(c: &mut dyn Canvas, p: &Panel, ox: f64, oy: f64) {
    let (plot_w, plot_h) = (PW - ML - MR, PH - MT - MB);
    let (x0, y0) = (ox + ML, oy + MT);
    let (mut xr, mut yr) = bounds(p);
    if p.equal {
        // Same metres per pixel on both axes, centred.
        let sx = (xr[1] - xr[0]) / plot_w;
        let sy = (yr[1] - yr[0]) / plot_h;
        let s = sx.max(sy);
        let (cx, cy) = (0.5 * (xr[0] + xr[1]), 0.5 * (yr[0] + yr[1]));
        xr = [cx - 0.5 * s * plot_w, cx + 0.5 * s * plot_w];
        yr = [cy - 0.5 * s * plot_h, cy + 0.5 * s * plot_h];
    }
    let fx = |x: f64| x0 + (x - xr[0]) / (xr[1] - xr[0]) * plot_w;
    let fy = |y: f64| y0 + plot_h - (y - yr[0]) / (yr[1] - yr[0]) * plot_h;
    c.rect([x0, y0, plot_w, plot_h], Some(WHITE), None);
    // Grid and ticks.
    let xt = ticks(xr[0], xr[1], 6);
    let yt = ticks(yr[0], yr[1], 6);
    let xs = if xt.len() > 1 { xt[1] - xt[0] } else { 1.0 };
    let ys = if yt.len() > 1 { yt[1] - yt[0] } else { 1.0 };
    for &t in &xt {
        c.polyline(&[(fx(t), y0), (fx(t), y0 + plot_h)], LIGHT, 1.0, false);
        c.text(fx(t), y0 + plot_h + 8.0, &fmt_tick(t, xs), 12.0, 1, false);
    }
    for &t in &yt {
        c.polyline(&[(x0, fy(t)), (x0 + plot_w, fy(t))], LIGHT, 1.0, false);
        c.text(x0 - 6.0, fy(t) - 6.0, &fmt_tick(t, ys), 12.0, 2, false);
    }
    // Data, clipped to the axes.
    c.clip(Some([x0, y0, plot_w, plot_h]));
    for ci in &p.circles {
        let r = ci.r / (xr[1] - xr[0]) * plot_w;
        if ci.filled {
            c.circle(fx(ci.x), fy(ci.y), r, Some(GREY), Some(BLACK));
        } else {
            c.circle(fx(ci.x), fy(ci.y), r, None, Some(GREY));
        }
    }
    for s in &p.series {
        let pts: Vec<(f64, f64)> = s
            .pts
            .iter()
            .filter(|(a, b)| a.is_finite() && b.is_finite())
            .map(|&(a, b)| (fx(a), fy(b)))
            .collect();
        c.polyline(&pts, PALETTE[s.color % PALETTE.len()], 2.0, s.dashed);
    }
    for m in &p.markers {
        let (mx, my) = (fx(m.x), fy(m.y));
        c.circle(mx, my, 5.0, Some(PALETTE[3]), Some(BLACK));
        c.text(mx + 8.0, my - 14.0, &m.label, 12.0, 0, false);
    }
    c.clip(None);
    c.rect([x0, y0, plot_w, plot_h], None, Some(BLACK));
    // Labels.
    c.text(x0 + 0.5 * plot_w, oy + 8.0, &p.title, 14.0, 1, false);
    c.text(
        x0 + 0.5 * plot_w,
        y0 + plot_h + 30.0,
        &p.xlabel,
        12.0,
        1,
        false,
    );
    c.text(ox + 10.0, y0 + 0.5 * plot_h, &p.ylabel, 12.0, 1, true);
    // Legend, top right inside the axes.
    let items: Vec<&Series> = {
        let mut seen: Vec<&Series> = Vec::new();
        for s in &p.series {
            if !s.label.is_empty() && !seen.iter().any(|o| o.label == s.label) {
                seen.push(s);
            }
        }
        seen
    };
    if !items.is_empty() {
        let w = 44.0 + 12.0 * items.iter().map(|s| s.label.len()).max().unwrap_or(0) as f64;
        let h = 8.0 + 18.0 * items.len() as f64;
        // The corner that hides the fewest data points.
        let corners = [
            (x0 + plot_w - w - 6.0, y0 + 6.0),
            (x0 + 6.0, y0 + 6.0),
            (x0 + plot_w - w - 6.0, y0 + plot_h - h - 6.0),
            (x0 + 6.0, y0 + plot_h - h - 6.0),
        ];
        let hidden = |(lx, ly): (f64, f64)| {
            p.series
                .iter()
                .flat_map(|s| s.pts.iter())
                .filter(|(a, b)| {
                    let (px, py) = (fx(*a), fy(*b));
                    px >= lx && px <= lx + w && py >= ly && py <= ly + h
                })
                .count()
                + p.markers
                    .iter()
                    .filter(|m| {
                        let (px, py) = (fx(m.x), fy(m.y));
                        px >= lx - 10.0 && px <= lx + w && py >= ly - 10.0 && py <= ly + h + 10.0
                    })
                    .count()
                    * 1000
        };
        let (lx, ly) = corners
            .iter()
            .copied()
            .min_by_key(|c| hidden(*c))
            .expect("four corners");
        c.rect([lx, ly, w, h], Some(WHITE), Some(GREY));
        for (k, s) in items.iter().enumerate() {
            let yy = ly + 13.0 + 18.0 * k as f64;
            c.polyline(
                &[(lx + 6.0, yy), (lx + 28.0, yy)],
                PALETTE[s.color % PALETTE.len()],
                2.0,
                s.dashed,
            );
            c.text(lx + 34.0, yy - 6.0, &s.label, 12.0, 0, false);
        }
    }
}

fn layout(f: &Figure) -> (f64, f64, Vec<(f64, f64)>) {
    let cols = f.cols.max(1).min(f.panels.len().max(1));
    let rows = f.panels.len().div_ceil(cols).max(1);
    let w = cols as f64 * PW;
    let h = TITLE_H + rows as f64 * PH;
    let origins = (0..f.panels.len())
        .map(|i| ((i % cols) as f64 * PW, TITLE_H + (i / cols) as f64 * PH))
        .collect();
    (w, h, origins)
}

fn draw(c: &mut dyn Canvas, f: &Figure, w: f64) {
    c.text(0.5 * w, 10.0, &f.title, 16.0, 1, false);
    let (_, _, origins) = layout(f);
    for (p, (ox, oy)) in f.panels.iter().zip(origins) {
        draw_panel(c, p, ox, oy);
    }
}

// ── SVG ──

struct Svg {
    out: String,
    clip_id: usize,
    clipped: bool,
}

fn hex(c: [u8; 3]) -> String {
    format!("#{:02x}{:02x}{:02x}", c[0], c[1], c[2])
}

fn esc(s: &str) -> String {
    s.replace('&', "&amp;")
        .replace('<', "&lt;")
        .replace('>', "&gt;")
}

impl Canvas for Svg {
    fn clip(&mut self, rect: Option<[f64; 4]>) {
        if self.clipped {
            self.out.push_str("</g>\n");
            self.clipped = false;
        }
        if let Some(r) = rect {
            self.clip_id += 1;
            let _ = writeln!(
                self.out,
                r#"<clipPath id="c{}"><rect x="{:.1}" y="{:.1}" width="{:.1}" height="{:.1}"/></clipPath><g clip-path="url(#c{})">"#,
                self.clip_id, r[0], r[1], r[2], r[3], self.clip_id
            );
            self.clipped = true;
        }
    }
    fn polyline(&mut self, pts: &[(f64, f64)], color: [u8; 3], width: f64, dashed: bool) {
        if pts.len() < 2 {
            return;
        }
        let mut d = String::new();
        for (x, y) in pts {
            let _ = write!(d, "{x:.1},{y:.1} ");
        }
        let dash = if dashed {
            r#" stroke-dasharray="8,5""#
        } else {
            ""
        };
        let _ = writeln!(
            self.out,
            r#"<polyline fill="none" stroke="{}" stroke-width="{width}"{dash} points="{}"/>"#,
            hex(color),
            d.trim_end()
        );
    }
    fn circle(&mut self, cx: f64, cy: f64, r: f64, fill: Option<[u8; 3]>, stroke: Option<[u8; 3]>) {
        let _ = writeln!(
            self.out,
            r#"<circle cx="{cx:.1}" cy="{cy:.1}" r="{r:.1}" fill="{}" stroke="{}"/>"#,
            fill.map_or("none".into(), hex),
            stroke.map_or("none".into(), hex)
        );
    }
    fn rect(&mut self, r: [f64; 4], fill: Option<[u8; 3]>, stroke: Option<[u8; 3]>) {
        let _ = writeln!(
            self.out,
            r#"<rect x="{:.1}" y="{:.1}" width="{:.1}" height="{:.1}" fill="{}" stroke="{}"/>"#,
            r[0],
            r[1],
            r[2],
            r[3],
            fill.map_or("none".into(), hex),
            stroke.map_or("none".into(), hex)
        );
    }
    fn text(&mut self, x: f64, y: f64, s: &str, size: f64, anchor: u8, vertical: bool) {
        let a = ["start", "middle", "end"][anchor.min(2) as usize];
        // `y` is the top of the text box; SVG places the baseline.
        let (tx, ty) = if vertical {
            (x + size, y)
        } else {
            (x, y + size)
        };
        let rot = if vertical {
            format!(r#" transform="rotate(-90 {tx:.1} {ty:.1})""#)
        } else {
            String::new()
        };
        let _ = writeln!(
            self.out,
            r#"<text x="{tx:.1}" y="{ty:.1}" font-family="DejaVu Sans, Arial, sans-serif" font-size="{size}" text-anchor="{a}"{rot}>{}</text>"#,
            esc(s)
        );
    }
}

/// The figure as an SVG document.
pub fn svg(f: &Figure) -> String {
    let (w, h, _) = layout(f);
    let mut c = Svg {
        out: format!(
            "<svg xmlns=\"http://www.w3.org/2000/svg\" width=\"{w}\" height=\"{h}\" viewBox=\"0 0 {w} {h}\">\n<rect width=\"{w}\" height=\"{h}\" fill=\"#ffffff\"/>\n"
        ),
        clip_id: 0,
        clipped: false,
    };
    draw(&mut c, f, w);
    c.clip(None);
    c.out.push_str("</svg>\n");
    c.out
}

// ── raster / PNG ──

struct Raster {
    w: usize,
    h: usize,
    px: Vec<u8>,
    clip: [f64; 4],
}

impl Raster {
    fn set(&mut self, x: i64, y: i64, c: [u8; 3]) {
        let [cx, cy, cw, ch] = self.clip;
        if x < 0 || y < 0 || x as usize >= self.w || y as usize >= self.h {
            return;
        }
        if (x as f64) < cx || (y as f64) < cy || (x as f64) > cx + cw || (y as f64) > cy + ch {
            return;
        }
        let i = 3 * (y as usize * self.w + x as usize);
        self.px[i..i + 3].copy_from_slice(&c);
    }
    fn dot(&mut self, x: f64, y: f64, r: f64, c: [u8; 3]) {
        let ri = r.ceil() as i64;
        for dy in -ri..=ri {
            for dx in -ri..=ri {
                let (px, py) = (x.round() as i64 + dx, y.round() as i64 + dy);
                let (ex, ey) = (px as f64 - x, py as f64 - y);
                if ex * ex + ey * ey <= r * r + 0.25 {
                    self.set(px, py, c);
                }
            }
        }
    }
}

impl Canvas for Raster {
    fn clip(&mut self, rect: Option<[f64; 4]>) {
        self.clip = rect.unwrap_or([0.0, 0.0, self.w as f64, self.h as f64]);
    }
    fn polyline(&mut self, pts: &[(f64, f64)], color: [u8; 3], width: f64, dashed: bool) {
        let mut along = 0.0;
        for w in pts.windows(2) {
            let ((x1, y1), (x2, y2)) = (w[0], w[1]);
            let len = ((x2 - x1).powi(2) + (y2 - y1).powi(2)).sqrt();
            if len > 1e5 {
                continue;
            }
            let steps = (len * 2.0).ceil().max(1.0) as usize;
            for k in 0..=steps {
                let t = k as f64 / steps as f64;
                let d = along + t * len;
                if dashed && d % 13.0 > 8.0 {
                    continue;
                }
                self.dot(x1 + t * (x2 - x1), y1 + t * (y2 - y1), 0.5 * width, color);
            }
            along += len;
        }
    }
    fn circle(&mut self, cx: f64, cy: f64, r: f64, fill: Option<[u8; 3]>, stroke: Option<[u8; 3]>) {
        if let Some(f) = fill {
            let ri = r.ceil() as i64 + 1;
            for dy in -ri..=ri {
                for dx in -ri..=ri {
                    let (px, py) = (cx.round() as i64 + dx, cy.round() as i64 + dy);
                    let (ex, ey) = (px as f64 - cx, py as f64 - cy);
                    if ex * ex + ey * ey <= r * r {
                        self.set(px, py, f);
                    }
                }
            }
        }
        if let Some(s) = stroke {
            let n = (r * 8.0).ceil().max(16.0) as usize;
            let pts: Vec<(f64, f64)> = (0..=n)
                .map(|k| {
                    let a = k as f64 / n as f64 * std::f64::consts::TAU;
                    (cx + r * a.cos(), cy + r * a.sin())
                })
                .collect();
            self.polyline(&pts, s, 1.0, false);
        }
    }
    fn rect(&mut self, r: [f64; 4], fill: Option<[u8; 3]>, stroke: Option<[u8; 3]>) {
        if let Some(f) = fill {
            for y in r[1].round() as i64..(r[1] + r[3]).round() as i64 {
                for x in r[0].round() as i64..(r[0] + r[2]).round() as i64 {
                    self.set(x, y, f);
                }
            }
        }
        if let Some(s) = stroke {
            let (a, b, w, h) = (r[0], r[1], r[2], r[3]);
            self.polyline(
                &[(a, b), (a + w, b), (a + w, b + h), (a, b + h), (a, b)],
                s,
                1.0,
                false,
            );
        }
    }
    fn text(&mut self, x: f64, y: f64, s: &str, size: f64, anchor: u8, vertical: bool) {
        // 5×7 glyphs on a 6-column pitch, scaled to the requested height.
        let scale = (size / 7.0).round().max(1.0) as i64;
        let pitch = 6 * scale;
        let width = pitch * s.chars().count() as i64;
        let start = match anchor {
            0 => 0,
            1 => -width / 2,
            _ => -width,
        };
        for (k, ch) in s.chars().enumerate() {
            let g = glyph(ch);
            for (row, bits) in g.iter().enumerate() {
                for col in 0..5 {
                    if bits >> (4 - col) & 1 == 0 {
                        continue;
                    }
                    for sy in 0..scale {
                        for sx in 0..scale {
                            let u = start + k as i64 * pitch + col * scale + sx;
                            let v = row as i64 * scale + sy;
                            let (px, py) = if vertical {
                                (x.round() as i64 + v, y.round() as i64 - u)
                            } else {
                                (x.round() as i64 + u, y.round() as i64 + v)
                            };
                            self.set(px, py, BLACK);
                        }
                    }
                }
            }
        }
    }
}

/// The figure rasterised: `(width, height, 8-bit RGB pixels row-major)`.
pub fn rgb(f: &Figure) -> (usize, usize, Vec<u8>) {
    let (w, h, _) = layout(f);
    let (w, h) = (w as usize, h as usize);
    let mut c = Raster {
        w,
        h,
        px: vec![255; w * h * 3],
        clip: [0.0, 0.0, w as f64, h as f64],
    };
    draw(&mut c, f, w as f64);
    (w, h, c.px)
}

/// The figure as PNG bytes (8-bit RGB).
pub fn png(f: &Figure) -> Vec<u8> {
    let (w, h, px) = rgb(f);
    encode_png(w, h, &px)
}

/// PNG file bytes of an 8-bit RGB image.
pub fn encode_png(w: usize, h: usize, rgb: &[u8]) -> Vec<u8> {
    let mut raw = Vec::with_capacity(h * (1 + 3 * w));
    for row in rgb.chunks(3 * w) {
        raw.push(0); // filter: none
        raw.extend_from_slice(row);
    }
    let mut out = vec![0x89, b'P', b'N', b'G', 0x0d, 0x0a, 0x1a, 0x0a];
    let mut ihdr = Vec::new();
    ihdr.extend_from_slice(&(w as u32).to_be_bytes());
    ihdr.extend_from_slice(&(h as u32).to_be_bytes());
    ihdr.extend_from_slice(&[8, 2, 0, 0, 0]);
    chunk(&mut out, b"IHDR", &ihdr);
    chunk(
        &mut out,
        b"IDAT",
        &miniz_oxide::deflate::compress_to_vec_zlib(&raw, 9),
    );
    chunk(&mut out, b"IEND", &[]);
    out
}

fn chunk(out: &mut Vec<u8>, kind: &[u8; 4], data: &[u8]) {
    out.extend_from_slice(&(data.len() as u32).to_be_bytes());
    let start = out.len();
    out.extend_from_slice(kind);
    out.extend_from_slice(data);
    let crc = crc32(&out[start..]);
    out.extend_from_slice(&crc.to_be_bytes());
}

/// CRC-32 (ISO-HDLC, as PNG uses).
pub fn crc32(bytes: &[u8]) -> u32 {
    let mut c = 0xffff_ffffu32;
    for &b in bytes {
        c ^= b as u32;
        for _ in 0..8 {
            c = if c & 1 != 0 {
                0xedb8_8320 ^ (c >> 1)
            } else {
                c >> 1
            };
        }
    }
    !c
}

/// Writes `<stem>.svg` and `<stem>.png`; returns the two paths.
pub fn save(f: &Figure, stem: &std::path::Path) -> std::io::Result<[std::path::PathBuf; 2]> {
    let s = stem.with_extension("svg");
    let p = stem.with_extension("png");
    std::fs::write(&s, svg(f))?;
    std::fs::write(&p, png(f))?;
    Ok([s, p])
}

/// Rows of a 5×7 glyph (bit 4 = leftmost column); unknown characters draw as `?`.
fn glyph(c: char) -> [u8; 7] {
    let i = c as u32;
    if (32..127).contains(&i) {
        FONT[(i - 32) as usize]
    } else {
        FONT[('?' as u32 - 32) as usize]
    }
}

#[rustfmt::skip]
const FONT: [[u8; 7]; 95] = [
    [0x00,0x00,0x00,0x00,0x00,0x00,0x00], [0x04,0x04,0x04,0x04,0x04,0x00,0x04], // space !
    [0x0A,0x0A,0x00,0x00,0x00,0x00,0x00], [0x0A,0x0A,0x1F,0x0A,0x1F,0x0A,0x0A], // " #
    [0x04,0x0F,0x14,0x0E,0x05,0x1E,0x04], [0x18,0x19,0x02,0x04,0x08,0x13,0x03], // $ %
    [0x0C,0x12,0x14,0x08,0x15,0x12,0x0D], [0x04,0x04,0x00,0x00,0x00,0x00,0x00], // & '
    [0x02,0x04,0x08,0x08,0x08,0x04,0x02], [0x08,0x04,0x02,0x02,0x02,0x04,0x08], // ( )
    [0x00,0x04,0x15,0x0E,0x15,0x04,0x00], [0x00,0x04,0x04,0x1F,0x04,0x04,0x00], // * +
    [0x00,0x00,0x00,0x00,0x0C,0x04,0x08], [0x00,0x00,0x00,0x1F,0x00,0x00,0x00], // , -
    [0x00,0x00,0x00,0x00,0x00,0x0C,0x0C], [0x00,0x01,0x02,0x04,0x08,0x10,0x00], // . /
    [0x0E,0x11,0x13,0x15,0x19,0x11,0x0E], [0x04,0x0C,0x04,0x04,0x04,0x04,0x0E], // 0 1
    [0x0E,0x11,0x01,0x02,0x04,0x08,0x1F], [0x1F,0x02,0x04,0x02,0x01,0x11,0x0E], // 2 3
    [0x02,0x06,0x0A,0x12,0x1F,0x02,0x02], [0x1F,0x10,0x1E,0x01,0x01,0x11,0x0E], // 4 5
    [0x06,0x08,0x10,0x1E,0x11,0x11,0x0E], [0x1F,0x01,0x02,0x04,0x08,0x08,0x08], // 6 7
    [0x0E,0x11,0x11,0x0E,0x11,0x11,0x0E], [0x0E,0x11,0x11,0x0F,0x01,0x02,0x0C], // 8 9
    [0x00,0x0C,0x0C,0x00,0x0C,0x0C,0x00], [0x00,0x0C,0x0C,0x00,0x0C,0x04,0x08], // : ;
    [0x02,0x04,0x08,0x10,0x08,0x04,0x02], [0x00,0x00,0x1F,0x00,0x1F,0x00,0x00], // < =
    [0x08,0x04,0x02,0x01,0x02,0x04,0x08], [0x0E,0x11,0x01,0x02,0x04,0x00,0x04], // > ?
    [0x0E,0x11,0x01,0x0D,0x15,0x15,0x0E], [0x0E,0x11,0x11,0x11,0x1F,0x11,0x11], // @ A
    [0x1E,0x11,0x11,0x1E,0x11,0x11,0x1E], [0x0E,0x11,0x10,0x10,0x10,0x11,0x0E], // B C
    [0x1C,0x12,0x11,0x11,0x11,0x12,0x1C], [0x1F,0x10,0x10,0x1E,0x10,0x10,0x1F], // D E
    [0x1F,0x10,0x10,0x1E,0x10,0x10,0x10], [0x0E,0x11,0x10,0x17,0x11,0x11,0x0F], // F G
    [0x11,0x11,0x11,0x1F,0x11,0x11,0x11], [0x0E,0x04,0x04,0x04,0x04,0x04,0x0E], // H I
    [0x07,0x02,0x02,0x02,0x02,0x12,0x0C], [0x11,0x12,0x14,0x18,0x14,0x12,0x11], // J K
    [0x10,0x10,0x10,0x10,0x10,0x10,0x1F], [0x11,0x1B,0x15,0x15,0x11,0x11,0x11], // L M
    [0x11,0x11,0x19,0x15,0x13,0x11,0x11], [0x0E,0x11,0x11,0x11,0x11,0x11,0x0E], // N O
    [0x1E,0x11,0x11,0x1E,0x10,0x10,0x10], [0x0E,0x11,0x11,0x11,0x15,0x12,0x0D], // P Q
    [0x1E,0x11,0x11,0x1E,0x14,0x12,0x11], [0x0F,0x10,0x10,0x0E,0x01,0x01,0x1E], // R S
    [0x1F,0x04,0x04,0x04,0x04,0x04,0x04], [0x11,0x11,0x11,0x11,0x11,0x11,0x0E], // T U
    [0x11,0x11,0x11,0x11,0x11,0x0A,0x04], [0x11,0x11,0x11,0x15,0x15,0x15,0x0A], // V W
    [0x11,0x11,0x0A,0x04,0x0A,0x11,0x11], [0x11,0x11,0x11,0x0A,0x04,0x04,0x04], // X Y
    [0x1F,0x01,0x02,0x04,0x08,0x10,0x1F], [0x0E,0x08,0x08,0x08,0x08,0x08,0x0E], // Z [
    [0x00,0x10,0x08,0x04,0x02,0x01,0x00], [0x0E,0x02,0x02,0x02,0x02,0x02,0x0E], // \ ]
    [0x04,0x0A,0x11,0x00,0x00,0x00,0x00], [0x00,0x00,0x00,0x00,0x00,0x00,0x1F], // ^ _
    [0x08,0x04,0x02,0x00,0x00,0x00,0x00], [0x00,0x00,0x0E,0x01,0x0F,0x11,0x0F], // ` a
    [0x10,0x10,0x16,0x19,0x11,0x11,0x1E], [0x00,0x00,0x0E,0x10,0x10,0x11,0x0E], // b c
    [0x01,0x01,0x0D,0x13,0x11,0x11,0x0F], [0x00,0x00,0x0E,0x11,0x1F,0x10,0x0E], // d e
    [0x06,0x09,0x08,0x1C,0x08,0x08,0x08], [0x00,0x0F,0x11,0x11,0x0F,0x01,0x0E], // f g
    [0x10,0x10,0x16,0x19,0x11,0x11,0x11], [0x04,0x00,0x0C,0x04,0x04,0x04,0x0E], // h i
    [0x02,0x00,0x06,0x02,0x02,0x12,0x0C], [0x10,0x10,0x12,0x14,0x18,0x14,0x12], // j k
    [0x0C,0x04,0x04,0x04,0x04,0x04,0x0E], [0x00,0x00,0x1A,0x15,0x15,0x11,0x11], // l m
    [0x00,0x00,0x16,0x19,0x11,0x11,0x11], [0x00,0x00,0x0E,0x11,0x11,0x11,0x0E], // n o
    [0x00,0x00,0x1E,0x11,0x1E,0x10,0x10], [0x00,0x00,0x0D,0x13,0x0F,0x01,0x01], // p q
    [0x00,0x00,0x16,0x19,0x10,0x10,0x10], [0x00,0x00,0x0E,0x10,0x0E,0x01,0x1E], // r s
    [0x08,0x08,0x1C,0x08,0x08,0x09,0x06], [0x00,0x00,0x11,0x11,0x11,0x13,0x0D], // t u
    [0x00,0x00,0x11,0x11,0x11,0x0A,0x04], [0x00,0x00,0x11,0x11,0x15,0x15,0x0A], // v w
    [0x00,0x00,0x11,0x0A,0x04,0x0A,0x11], [0x00,0x00,0x11,0x11,0x0F,0x01,0x0E], // x y
    [0x00,0x00,0x1F,0x02,0x04,0x08,0x1F], [0x02,0x04,0x04,0x08,0x04,0x04,0x02], // z {
    [0x04,0x04,0x04,0x04,0x04,0x04,0x04], [0x08,0x04,0x04,0x02,0x04,0x04,0x08], // | }
    [0x00,0x00,0x08,0x15,0x02,0x00,0x00],                                       // ~
];

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn crc32_matches_the_standard_check_value() {
        assert_eq!(crc32(b"123456789"), 0xcbf4_3926);
    }

    #[test]
    fn ticks_are_round_and_cover_the_range() {
        let t = ticks(0.0, 500.0, 6);
        assert_eq!(t, vec![0.0, 100.0, 200.0, 300.0, 400.0, 500.0]);
        let t = ticks(-0.37, 0.81, 6);
        assert!(t[0] >= -0.37 && *t.last().unwrap() <= 0.81 && t.len() >= 4);
    }
}
