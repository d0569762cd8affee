//! Replays people can watch: an episode's trace as an animated GIF, drawn frame by frame on the
//! figures' raster — the vehicles with their heading, their wakes, the obstacles, each sensing
//! vehicle's sonar range, the target, the followers' desired formation slots, and the time.

use std::collections::HashMap;

use crate::config::{Approach, Config};
use crate::error::InputError;
use crate::eval::Trace;
use crate::report::figures::vehicle_name;
use crate::report::plot::{Circle, Figure, Marker, Panel, Series, rgb};

/// Frames of a replay at most (long episodes are sampled evenly).
pub const MAX_FRAMES: usize = 120;
/// Length of the heading tick drawn ahead of each vehicle, m.
const HEADING_M: f64 = 12.0;

/// Follower `v`'s desired slot at sample `k`: its parent's pose plus the desired distance and
/// angle.
fn slot(tr: &Trace, cfg: &Config, k: usize, v: usize) -> [f64; 2] {
    let f = &cfg.formation.followers[v - 1];
    let lead = tr.veh[k][f.leader as usize];
    let b = lead[2] as f64 + f.desired_angle() as f64;
    [
        lead[0] as f64 + f.distance as f64 * b.cos(),
        lead[1] as f64 + f.distance as f64 * b.sin(),
    ]
}

/// The scene at sample `k` of `tr` under `cfg`.
fn frame(tr: &Trace, cfg: &Config, k: usize) -> Figure {
    let nveh = tr.veh[k].len();
    let a = tr.arena as f64;
    let mut p = Panel {
        title: format!(
            "{} ({}) | t = {:5.1} s",
            tr.scenario, tr.controller, tr.t[k]
        ),
        xlabel: "x (east), m".into(),
        ylabel: "y (north), m".into(),
        equal: true,
        ..Panel::default()
    };
    // The arena's edge keeps the axes still from frame to frame.
    p.series.push(Series {
        label: String::new(),
        color: 7,
        dashed: true,
        pts: vec![(0.0, 0.0), (a, 0.0), (a, a), (0.0, a), (0.0, 0.0)],
    });
    for v in 0..nveh {
        let wake: Vec<(f64, f64)> = tr.veh[..=k]
            .iter()
            .map(|s| (s[v][0] as f64, s[v][1] as f64))
            .collect();
        p.series.push(Series {
            label: vehicle_name(v),
            color: v,
            dashed: false,
            pts: wake,
        });
        let s = tr.veh[k][v];
        let (x, y, psi) = (s[0] as f64, s[1] as f64, s[2] as f64);
        p.series.push(Series {
            label: String::new(),
            color: v,
            dashed: false,
            pts: vec![
                (x, y),
                (x + HEADING_M * psi.cos(), y + HEADING_M * psi.sin()),
            ],
        });
        let senses = v == 0 || cfg.approach == Approach::AllSense;
        if senses {
            p.circles.push(Circle {
                x,
                y,
                r: cfg.env.detection_range as f64,
                filled: false,
            });
        }
        if v > 0 {
            let [x, y] = slot(tr, cfg, k, v);
            p.markers.push(Marker {
                x,
                y,
                label: format!("s{v}"),
            });
        }
    }
    p.circles.extend(tr.obstacles.iter().map(|o| Circle {
        x: o[0] as f64,
        y: o[1] as f64,
        r: o[2] as f64,
        filled: true,
    }));
    p.markers.push(Marker {
        x: tr.target[0] as f64,
        y: tr.target[1] as f64,
        label: "target".into(),
    });
    Figure {
        title: String::new(),
        panels: vec![p],
        cols: 1,
    }
}

/// The episode of `tr` (flown under `cfg`) as an animated GIF, at most [`MAX_FRAMES`] frames
/// spread evenly over it, each shown for its share of the episode at 10× speed, looping.
pub fn gif(tr: &Trace, cfg: &Config) -> Result<Vec<u8>, InputError> {
    let n = tr.t.len();
    if n == 0 {
        return Err(InputError::new(format!(
            "animate: the trace of `{}` is empty",
            tr.scenario
        )));
    }
    let every = n.div_ceil(MAX_FRAMES).max(1);
    let mut samples: Vec<usize> = (0..n).step_by(every).collect();
    if samples.last() != Some(&(n - 1)) {
        samples.push(n - 1);
    }
    let dt = cfg.env.decision_interval as f64 * every as f64;
    // Hundredths of a second per frame at 10× speed.
    let delay = ((dt * 100.0 / 10.0).round() as u16).max(2);
    let (w, h, _) = rgb(&frame(tr, cfg, 0));
    let mut out = Vec::new();
    {
        let err = |e: gif::EncodingError| InputError::new(format!("animate: {e}"));
        let mut enc = gif::Encoder::new(&mut out, w as u16, h as u16, &[]).map_err(err)?;
        enc.set_repeat(gif::Repeat::Infinite).map_err(err)?;
        for (i, k) in samples.iter().enumerate() {
            let (fw, fh, px) = rgb(&frame(tr, cfg, *k));
            debug_assert_eq!((fw, fh), (w, h));
            let (palette, indices) = indexed(&px);
            let mut f = gif::Frame::from_palette_pixels(w as u16, h as u16, indices, palette, None);
            // Hold the last frame a moment before the loop starts again.
            f.delay = if i + 1 == samples.len() { 200 } else { delay };
            enc.write_frame(&f).map_err(err)?;
        }
    }
    Ok(out)
}

/// The same replay as one self-contained HTML page: the trace as JSON and a canvas that draws it,
/// with play/pause, a scrub bar and the speed; no network, no library. Opening it with
/// `#t=SECONDS` shows that moment paused (the browser test uses it).
pub fn html(tr: &Trace, cfg: &Config) -> String {
    let n = tr.t.len();
    let nveh = tr.veh.first().map_or(0, Vec::len);
    let round = |x: f32| (x * 100.0).round() / 100.0;
    let scene = serde_json::json!({
        "scenario": tr.scenario,
        "controller": tr.controller,
        "arena": tr.arena,
        "target": tr.target,
        "target_radius": cfg.env.target_radius,
        "obstacles": tr.obstacles,
        "detection_range": cfg.env.detection_range,
        "sensing": (0..nveh).map(|v| v == 0 || cfg.approach == Approach::AllSense).collect::<Vec<_>>(),
        "names": (0..nveh).map(vehicle_name).collect::<Vec<_>>(),
        "t": tr.t,
        "pose": tr.veh.iter().map(|s| s.iter().map(|p| [round(p[0]), round(p[1]), (p[2] * 1000.0).round() / 1000.0]).collect::<Vec<_>>()).collect::<Vec<_>>(),
        "slots": (0..n).map(|k| (1..nveh).map(|v| slot(tr, cfg, k, v).map(|x| (x * 100.0).round() / 100.0)).collect::<Vec<_>>()).collect::<Vec<_>>(),
    });
    HTML_TEMPLATE
        .replace("{{TITLE}}", &format!("{} ({})", tr.scenario, tr.controller))
        .replace("{{SCENE}}", &scene.to_string().replace("</", "<\\/"))
}

/// The replay page; `{{SCENE}}` is the trace as JSON.
const HTML_TEMPLATE: &str = r##"<!doctype html>
<html lang="en"><head><meta charset="utf-8"><title>shoal replay: {{TITLE}}</title>
<style>
body { font: 14px system-ui, sans-serif; margin: 12px; color: #222; }
#bar { display: flex; gap: 10px; align-items: center; margin: 6px 0; }
#scrub { width: 420px; } canvas { border: 1px solid #ccc; }
</style></head><body>
<div><b>shoal replay</b>: {{TITLE}}</div>
<div id="bar"><button id="play">pause</button><input id="scrub" type="range" min="0" value="0">
<label>speed <select id="speed"><option>1</option><option>5</option><option selected>10</option><option>30</option></select>×</label>
<span id="clock"></span></div>
<canvas id="c" width="640" height="640"></canvas>
<div id="status"></div>
<script>
const S = {{SCENE}};
const C = ["#1f77b4", "#ff7f0e", "#2ca02c", "#d62728", "#9467bd", "#8c564b"];
const cv = document.getElementById("c"), g = cv.getContext("2d");
const scrub = document.getElementById("scrub"), playBtn = document.getElementById("play");
const n = S.t.length; scrub.max = n - 1;
const m = 20, sc = (cv.width - 2 * m) / S.arena;
const X = x => m + x * sc, Y = y => cv.height - m - y * sc;
let k = 0, playing = true, last = null, drawn = 0;
function circle(x, y, r, fill, stroke, dash) {
  g.beginPath(); g.setLineDash(dash || []); g.arc(X(x), Y(y), r * sc, 0, 2 * Math.PI);
  if (fill) { g.fillStyle = fill; g.fill(); }
  if (stroke) { g.strokeStyle = stroke; g.stroke(); }
  g.setLineDash([]);
}
function draw() {
  g.clearRect(0, 0, cv.width, cv.height);
  g.strokeStyle = "#999"; g.setLineDash([6, 4]); g.strokeRect(X(0), Y(S.arena), S.arena * sc, S.arena * sc); g.setLineDash([]);
  for (const o of S.obstacles) circle(o[0], o[1], o[2], "#999", null);
  circle(S.target[0], S.target[1], Math.max(S.target_radius, 3), "#d62728", null);
  const P = S.pose[k];
  P.forEach((p, v) => {
    g.strokeStyle = C[v % C.length]; g.lineWidth = 1.5; g.beginPath();
    for (let j = 0; j <= k; j++) { const q = S.pose[j][v]; j ? g.lineTo(X(q[0]), Y(q[1])) : g.moveTo(X(q[0]), Y(q[1])); }
    g.stroke();
    if (S.sensing[v]) circle(p[0], p[1], S.detection_range, null, "rgba(120,120,120,0.6)", [3, 3]);
    const h = p[2], s = 9;
    g.fillStyle = C[v % C.length]; g.beginPath();
    g.moveTo(X(p[0]) + s * Math.cos(h), Y(p[1]) - s * Math.sin(h));
    g.lineTo(X(p[0]) + s * Math.cos(h + 2.5), Y(p[1]) - s * Math.sin(h + 2.5));
    g.lineTo(X(p[0]) + s * Math.cos(h - 2.5), Y(p[1]) - s * Math.sin(h - 2.5));
    g.fill();
  });
  S.slots[k].forEach((q, i) => { circle(q[0], q[1], 2.5, null, C[(i + 1) % C.length], [2, 2]); });
  g.fillStyle = "#222"; g.font = "14px monospace";
  g.fillText("t = " + S.t[k].toFixed(1) + " s", X(0) + 6, Y(S.arena) + 18);
  S.names.forEach((nm, v) => { g.fillStyle = C[v % C.length]; g.fillText(nm, X(S.arena) - 40, Y(S.arena) + 18 + 16 * v); });
  scrub.value = k; document.getElementById("clock").textContent = "t = " + S.t[k].toFixed(1) + " / " + S.t[n - 1].toFixed(1) + " s";
  drawn++; document.getElementById("status").textContent = "drew frame " + k + " of " + n + " (" + drawn + " drawn)";
}
function tick(now) {
  if (playing && last !== null) {
    const dt = (now - last) / 1000 * Number(document.getElementById("speed").value);
    let t = S.t[k] + dt; while (k < n - 1 && S.t[k + 1] <= t) k++;
    if (k >= n - 1) playing = false, playBtn.textContent = "play";
  }
  last = now; draw(); if (playing) requestAnimationFrame(tick);
}
playBtn.onclick = () => { if (k >= n - 1) k = 0; playing = !playing; playBtn.textContent = playing ? "pause" : "play"; last = null; if (playing) requestAnimationFrame(tick); };
scrub.oninput = () => { k = Number(scrub.value); playing = false; playBtn.textContent = "play"; draw(); };
const at = /#t=([0-9.]+)/.exec(location.hash);
if (at) { const t = Number(at[1]); while (k < n - 1 && S.t[k + 1] <= t) k++; playing = false; playBtn.textContent = "play"; draw(); }
else requestAnimationFrame(tick);
</script></body></html>
"##;

/// An RGB image as a palette (≤ 256 colours, RGB triples) and one index per pixel; colours past
/// the 256th go to the nearest one already in the palette (the raster draws few colours).
fn indexed(px: &[u8]) -> (Vec<u8>, Vec<u8>) {
    let mut map: HashMap<[u8; 3], u8> = HashMap::new();
    let mut palette: Vec<[u8; 3]> = Vec::new();
    let mut idx = Vec::with_capacity(px.len() / 3);
    for c in px.chunks(3) {
        let c = [c[0], c[1], c[2]];
        let i = match map.get(&c) {
            Some(i) => *i,
            None if palette.len() < 256 => {
                palette.push(c);
                let i = (palette.len() - 1) as u8;
                map.insert(c, i);
                i
            }
            None => {
                let d = |p: &[u8; 3]| {
                    (0..3)
                        .map(|j| (p[j] as i32 - c[j] as i32).pow(2))
                        .sum::<i32>()
                };
                let (i, _) = palette
                    .iter()
                    .enumerate()
                    .min_by_key(|(_, p)| d(p))
                    .expect("a full palette");
                i as u8
            }
        };
        idx.push(i);
    }
    (palette.concat(), idx)
}

#[cfg(test)]
mod tests {
    //! The replay must be a GIF with one frame per sample (capped), the right size, looping.
    use super::*;

    fn trace(n: usize) -> Trace {
        Trace {
            scenario: "test".into(),
            controller: "baseline".into(),
            t: (0..n).map(|k| k as f32 * 0.5).collect(),
            veh: (0..n)
                .map(|k| {
                    (0..3)
                        .map(|v| {
                            [
                                200.0 + 10.0 * v as f32,
                                100.0 + k as f32,
                                1.57,
                                1.5,
                                0.0,
                                0.0,
                            ]
                        })
                        .collect()
                })
                .collect(),
            target: [250.0, 450.0],
            obstacles: vec![[250.0, 300.0, 14.0]],
            arena: 500.0,
            ..Trace::default()
        }
    }

    #[test]
    fn a_replay_is_a_looping_gif_with_a_frame_per_sample_up_to_the_cap() {
        let cfg = Config::default();
        for (n, frames) in [(10, 10), (400, MAX_FRAMES)] {
            let bytes = gif(&trace(n), &cfg).unwrap();
            assert_eq!(&bytes[..6], b"GIF89a");
            let mut opts = gif::DecodeOptions::new();
            opts.set_color_output(gif::ColorOutput::Indexed);
            let mut dec = opts.read_info(&bytes[..]).unwrap();
            let (w, h) = (dec.width(), dec.height());
            let mut count = 0;
            while let Some(f) = dec.read_next_frame().unwrap() {
                assert_eq!((f.width, f.height), (w, h));
                count += 1;
            }
            assert!(
                count <= frames + 1 && count * 5 >= frames * 4,
                "{n} samples: {count} frames (cap {MAX_FRAMES})"
            );
        }
        assert!(gif(&Trace::default(), &cfg).is_err());
    }
}
