//! The paper's section-5 figures from evaluation traces and a run's `metrics.csv`:
//! training curves (Figs 8, 14), trajectories with obstacles and target and the formation errors
//! over time (Figs 9–11, 15; with and without disturbances as solid and dashed, Figs 17, 19),
//! state variables and control signals (Figs 12, 13, 16), navigation errors (Fig 18).

use std::path::{Path, PathBuf};

use crate::error::InputError;
use crate::eval::Trace;
use crate::report::plot::{Circle, Figure, Marker, Panel, Series, save};

/// Vehicle names in the figures: L, F1, F2, ...
pub fn vehicle_name(v: usize) -> String {
    if v == 0 { "L".into() } else { format!("F{v}") }
}

fn series(label: String, color: usize, dashed: bool, pts: Vec<(f64, f64)>) -> Series {
    Series {
        label,
        color,
        dashed,
        pts,
    }
}

/// Trajectories (top left), formation distance and angle errors over time: `main` solid,
/// `nominal` (the same scenario without disturbances) dashed.
pub fn trajectory(main: &Trace, nominal: Option<&Trace>, title: &str) -> Figure {
    let nveh = main.veh.first().map_or(0, Vec::len);
    let mut traj = Panel {
        title: "Trajectories".into(),
        xlabel: "x (east), m".into(),
        ylabel: "y (north), m".into(),
        equal: true,
        ..Panel::default()
    };
    let mut dist = Panel {
        title: "Formation distance error d - d_desired".into(),
        xlabel: "time, s".into(),
        ylabel: "distance error, m".into(),
        ..Panel::default()
    };
    let mut ang = Panel {
        title: "Formation angle error".into(),
        xlabel: "time, s".into(),
        ylabel: "angle error, deg".into(),
        ..Panel::default()
    };
    let suffix = if nominal.is_some() { " disturbed" } else { "" };
    let mut add = |tr: &Trace, dashed: bool, tag: &str| {
        for v in 0..nveh {
            let pts = tr
                .veh
                .iter()
                .map(|s| (s[v][0] as f64, s[v][1] as f64))
                .collect();
            traj.series
                .push(series(format!("{}{tag}", vehicle_name(v)), v, dashed, pts));
            if v > 0 {
                let e = |k: usize| {
                    tr.t.iter()
                        .zip(&tr.formation_error)
                        .map(|(t, f)| (*t as f64, f[v - 1][k] as f64))
                        .collect()
                };
                dist.series
                    .push(series(format!("{}{tag}", vehicle_name(v)), v, dashed, e(0)));
                ang.series
                    .push(series(format!("{}{tag}", vehicle_name(v)), v, dashed, e(1)));
            }
        }
    };
    add(main, false, suffix);
    if let Some(n) = nominal {
        add(n, true, " nominal");
    }
    traj.circles = main
        .obstacles
        .iter()
        .map(|o| Circle {
            x: o[0] as f64,
            y: o[1] as f64,
            r: o[2] as f64,
            filled: true,
        })
        .collect();
    traj.markers.push(Marker {
        x: main.target[0] as f64,
        y: main.target[1] as f64,
        label: "target".into(),
    });
    Figure {
        title: title.into(),
        panels: vec![traj, dist, ang],
        cols: 3,
    }
}

/// One panel of a per-vehicle quantity `f(sample, vehicle)` over time.
fn time_panel(tr: &Trace, title: &str, ylabel: &str, f: &dyn Fn(usize, usize) -> f64) -> Panel {
    let nveh = tr.veh.first().map_or(0, Vec::len);
    Panel {
        title: title.into(),
        xlabel: "time, s".into(),
        ylabel: ylabel.into(),
        series: (0..nveh)
            .map(|v| {
                let pts = (0..tr.t.len()).map(|k| (tr.t[k] as f64, f(k, v))).collect();
                series(vehicle_name(v), v, false, pts)
            })
            .collect(),
        ..Panel::default()
    }
}

/// Surge, sway, yaw rate, heading, thrust and rudder of every vehicle over time.
pub fn states(tr: &Trace, title: &str) -> Figure {
    let deg = |x: f32| (x as f64).to_degrees();
    Figure {
        title: title.into(),
        panels: vec![
            time_panel(tr, "Surge velocity u", "u, m/s", &|k, v| {
                tr.veh[k][v][3] as f64
            }),
            time_panel(tr, "Sway velocity v", "v, m/s", &|k, v| {
                tr.veh[k][v][4] as f64
            }),
            time_panel(tr, "Yaw rate r", "r, deg/s", &|k, v| deg(tr.veh[k][v][5])),
            time_panel(tr, "Heading psi", "psi, deg", &|k, v| deg(tr.veh[k][v][2])),
            time_panel(tr, "Propeller thrust X_prop", "X_prop, N", &|k, v| {
                tr.inputs[k][v][0] as f64
            }),
            time_panel(tr, "Rudder angle delta_r", "delta_r, deg", &|k, v| {
                tr.inputs[k][v][1] as f64
            }),
        ],
        cols: 3,
    }
}

/// Navigation errors on x, y and ψ of every vehicle.
pub fn nav_errors(tr: &Trace, title: &str) -> Figure {
    let e = |k: usize, v: usize, a: usize| tr.nav_error[k][v][a] as f64;
    Figure {
        title: title.into(),
        panels: vec![
            time_panel(tr, "Navigation error in x", "e_x, m", &|k, v| e(k, v, 0)),
            time_panel(tr, "Navigation error in y", "e_y, m", &|k, v| e(k, v, 1)),
            time_panel(tr, "Navigation error in psi", "e_psi, deg", &|k, v| {
                e(k, v, 2).to_degrees()
            }),
        ],
        cols: 3,
    }
}

fn running_mean(pts: &[(f64, f64)], window: usize) -> Vec<(f64, f64)> {
    let mut out = Vec::new();
    let finite: Vec<(f64, f64)> = pts.iter().copied().filter(|p| p.1.is_finite()).collect();
    for i in 0..finite.len() {
        let lo = i.saturating_sub(window - 1);
        let s: f64 = finite[lo..=i].iter().map(|p| p.1).sum();
        out.push((finite[i].0, s / (i - lo + 1) as f64));
    }
    out
}

/// Training curves of a run (Figs 8, 14): each agent's episodic return with its running mean, and
/// the success and collision rates of training episodes.
pub fn training(header: &[String], rows: &[Vec<f64>], title: &str) -> Figure {
    let col = |name: &str| header.iter().position(|h| h == name);
    let pts = |c: usize| -> Vec<(f64, f64)> { rows.iter().map(|r| (r[0], r[c])).collect() };
    let mut panels = Vec::new();
    for (k, (role, label)) in [
        ("leader", "L"),
        ("left", "F1 (left)"),
        ("right", "F2 (right)"),
    ]
    .iter()
    .enumerate()
    {
        if let Some(c) = col(&crate::runlog::metrics::episodic_return(role)) {
            let p = pts(c);
            panels.push(Panel {
                title: format!("Episodic return, {label}"),
                xlabel: "batched environment step".into(),
                ylabel: "return".into(),
                series: vec![
                    series(
                        "per log interval".into(),
                        7,
                        false,
                        p.iter().copied().filter(|x| x.1.is_finite()).collect(),
                    ),
                    series("running mean (10)".into(), k, false, running_mean(&p, 10)),
                ],
                ..Panel::default()
            });
        }
    }
    let mut rates = Panel {
        title: "Training episodes".into(),
        xlabel: "batched environment step".into(),
        ylabel: "rate, %".into(),
        ..Panel::default()
    };
    for (name, label, color) in [
        (crate::runlog::metrics::SUCCESS_RATE, "success", 2),
        (crate::runlog::metrics::COLLISION_RATE, "collision", 3),
    ] {
        if let Some(c) = col(name) {
            let p: Vec<(f64, f64)> = pts(c).iter().map(|(x, y)| (*x, 100.0 * y)).collect();
            rates.series.push(series(
                format!("{label} (running mean)"),
                color,
                false,
                running_mean(&p, 10),
            ));
        }
    }
    panels.push(rates);
    Figure {
        title: title.into(),
        panels,
        cols: 2,
    }
}

/// Validation during training against wall time, one line per run (`runs`: label and its
/// `validation.csv` rows): deterministic success with the 95 % level dashed, and the formation
/// distance RMS.
pub fn validation(runs: &[(String, Vec<crate::train::validate::Row>)], title: &str) -> Figure {
    let mut success = Panel {
        title: "Validation success (deterministic policy)".into(),
        xlabel: "training wall time, min".into(),
        ylabel: "success, %".into(),
        ..Panel::default()
    };
    let mut dist = Panel {
        title: "Validation formation distance RMS".into(),
        xlabel: "training wall time, min".into(),
        ylabel: "RMS, m (log10)".into(),
        ..Panel::default()
    };
    let mut t_max: f64 = 0.0;
    for (k, (label, rows)) in runs.iter().enumerate() {
        let pts = |f: &dyn Fn(&crate::train::validate::Row) -> f64| -> Vec<(f64, f64)> {
            rows.iter()
                .map(|r| (r.wall_s / 60.0, f(r)))
                .filter(|p| p.1.is_finite())
                .collect()
        };
        t_max = t_max.max(rows.iter().map(|r| r.wall_s / 60.0).fold(0.0, f64::max));
        success
            .series
            .push(series(label.clone(), k, false, pts(&|r| 100.0 * r.success)));
        dist.series.push(series(
            label.clone(),
            k,
            false,
            pts(&|r| r.dist_rmse.max(1e-3).log10()),
        ));
    }
    success.series.push(series(
        "95 %".into(),
        7,
        true,
        vec![(0.0, 95.0), (t_max.max(1e-3), 95.0)],
    ));
    Figure {
        title: title.into(),
        panels: vec![success, dist],
        cols: 2,
    }
}

/// Writes a trace as CSV (`t`, then per vehicle x, y, psi, u, v, r, X_prop, delta_r_deg, then per
/// follower d_err, angle_err_deg) for replotting elsewhere.
pub fn trace_csv(tr: &Trace) -> String {
    let nveh = tr.veh.first().map_or(0, Vec::len);
    let mut s = String::from("t");
    for v in 0..nveh {
        let n = vehicle_name(v);
        for c in ["x", "y", "psi", "u", "v", "r", "X_prop", "delta_r_deg"] {
            s.push_str(&format!(",{n}_{c}"));
        }
    }
    for v in 1..nveh {
        let n = vehicle_name(v);
        s.push_str(&format!(",{n}_d_err,{n}_angle_err_deg"));
    }
    s.push('\n');
    for k in 0..tr.t.len() {
        s.push_str(&format!("{}", tr.t[k]));
        for v in 0..nveh {
            for x in tr.veh[k][v] {
                s.push_str(&format!(",{x}"));
            }
            s.push_str(&format!(",{},{}", tr.inputs[k][v][0], tr.inputs[k][v][1]));
        }
        for v in 1..nveh {
            let f = tr.formation_error[k][v - 1];
            s.push_str(&format!(",{},{}", f[0], f[1]));
        }
        s.push('\n');
    }
    s
}

/// Writes the figures of one scenario's trace into `dir`; returns the files written.
pub fn write_scenario(
    dir: &Path,
    tr: &Trace,
    nominal: Option<&Trace>,
    what: &str,
    with_nav: bool,
) -> Result<Vec<PathBuf>, InputError> {
    let err = |p: &Path, e: std::io::Error| {
        InputError::new(format!("{}: cannot write: {e}", p.display()))
    };
    std::fs::create_dir_all(dir).map_err(|e| err(dir, e))?;
    let stem = format!("{}_{}", tr.scenario, tr.controller);
    let mut files = Vec::new();
    let f = trajectory(
        tr,
        nominal,
        &format!("{what}: {} ({})", tr.scenario, tr.controller),
    );
    files.extend(save(&f, &dir.join(format!("{stem}_trajectory"))).map_err(|e| err(dir, e))?);
    let f = states(
        tr,
        &format!(
            "{what}: {} ({}) - states and controls",
            tr.scenario, tr.controller
        ),
    );
    files.extend(save(&f, &dir.join(format!("{stem}_states"))).map_err(|e| err(dir, e))?);
    if with_nav {
        let f = nav_errors(tr, &format!("{what}: {} - navigation errors", tr.scenario));
        files.extend(save(&f, &dir.join(format!("{stem}_nav_error"))).map_err(|e| err(dir, e))?);
    }
    let csv = dir.join(format!("{stem}_trace.csv"));
    std::fs::write(&csv, trace_csv(tr)).map_err(|e| err(&csv, e))?;
    files.push(csv);
    Ok(files)
}
