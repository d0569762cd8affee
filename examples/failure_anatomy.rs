//! Where a policy's random episodes fail: flies `trainer eval`'s random episodes (the standard
//! layout, the evaluation seed) with every episode recorded, and prints one line per failed
//! episode — what ended it, which vehicle, how far the leader still was from the target, how far
//! the target lies from the nearest corner — then counts by cause and vehicle. An obstacle
//! collision also gets what stood around it at the last sample: the obstacles within sonar range
//! of the vehicle that hit (`in_range`, surface distance ≤ `env.detection_range`), the surface gap
//! from the obstacle it hit to the nearest other one (`gap_m`: a gate narrower than the formation
//! is wide?), and in approach 2 the circumcircle's radius (`circle_r_m`, eq. 13); `-` elsewhere.
//! Last, two `##` lines say where the pooled formation errors sit (see `concentration`): over the
//! successful episodes only, and without the 5 % of episodes worst by each error; a third splits
//! the angle error by whether the leader held its heading (see `by_leader_turn`), and a fourth by
//! whether the follower's slot moved at a speed the follower can fly (see `by_slot_speed`), and a
//! fifth gives each vehicle's mean rudder rate (see `rudder_by_vehicle`).
//!
//! `cargo run --release --example failure_anatomy -- POLICY [EPISODES] [SEED] [current] [--baseline]`
//! (`--baseline`: the classical controller flies the same episodes, POLICY's config, instead)
//! (a bad argument or policy is one error line, exit code 2). The episodes are set up as
//! `trainer eval` sets them (its conditions, not the training config's); keep the two alike.
use std::path::PathBuf;

use burn::tensor::Device;
use shoal::eval::{Controller, Request, run};
use shoal::learn::policy::load_as;
use shoal::sim::env::event;

fn main() {
    let mut args: Vec<String> = std::env::args().skip(1).collect();
    let baseline = args.iter().any(|a| a == "--baseline");
    args.retain(|a| a != "--baseline");
    let Some(dir) = args.first() else {
        eprintln!("usage: failure_anatomy POLICY [EPISODES] [SEED] [current] [--baseline]");
        std::process::exit(2);
    };
    let fail = |msg: String| -> ! {
        eprintln!("error: failure_anatomy: {msg}");
        std::process::exit(2);
    };
    let episodes: usize = match args.get(1) {
        None => 1000,
        Some(s) => s
            .parse()
            .ok()
            .filter(|n| (1..=1_000_000).contains(n))
            .unwrap_or_else(|| fail(format!("EPISODES: expected 1..1000000 (got {s})"))),
    };
    let seed: u64 = match args.get(2) {
        None => 20261212,
        Some(s) => s
            .parse()
            .unwrap_or_else(|_| fail(format!("SEED: expected an integer (got {s})"))),
    };
    let current = match args.get(3).map(String::as_str) {
        None => false,
        Some("current") => true,
        Some(s) => fail(format!(
            "the fourth argument may only be `current` (got {s})"
        )),
    };
    let device = Device::flex();
    let policy =
        load_as(&PathBuf::from(dir), &device, "POLICY").unwrap_or_else(|e| fail(e.to_string()));
    let mut cfg = policy.meta.config.clone();
    cfg.current.enabled = current;
    cfg.current.fraction = 1.0;
    cfg.delay.enabled = false;
    cfg.nav_error.enabled = false;
    cfg.to_standard_episodes();
    let size = cfg.env.arena_size;
    let req = Request {
        cfg: &cfg,
        episodes,
        seed,
        scenario: None,
        record: episodes,
        wgsl: None,
    };
    let mut ctl = if baseline {
        Controller::Baseline
    } else {
        Controller::Policy(&policy, device.clone())
    };
    let (recs, traces) = run(&req, &mut ctl).unwrap_or_else(|e| fail(e.to_string()));
    let shell = cfg.env.shell_radius;
    let mut counts = std::collections::BTreeMap::<String, u32>::new();
    let r_det = cfg.env.detection_range;
    let approach2 = cfg.approach == shoal::config::Approach::LeaderSenses;
    println!(
        "episode cause vehicle t_s leader_to_target_m target_to_corner_m edge_m in_range gap_m circle_r_m"
    );
    for (i, (rec, tr)) in recs.iter().zip(&traces).enumerate() {
        if rec.success() {
            continue;
        }
        let last = tr.veh.last().expect("a recorded episode has samples");
        let l = last[0];
        let to_target = (tr.target[0] - l[0]).hypot(tr.target[1] - l[1]);
        let corner = [0.0, size]
            .iter()
            .flat_map(|&cx| [0.0, size].map(move |cy| (cx, cy)))
            .map(|(cx, cy)| (tr.target[0] - cx).hypot(tr.target[1] - cy))
            .fold(f32::INFINITY, f32::min);
        // Distance of each vehicle inside the arena's edge (negative: outside) at the last sample.
        let edge = |s: &[f32; 6]| s[0].min(size - s[0]).min(s[1]).min(size - s[1]);
        // The vehicle for which `f` is smallest at the last sample.
        let argmin = |f: &dyn Fn(&[f32; 6]) -> f32| {
            (0..last.len())
                .min_by(|&a, &b| f(&last[a]).total_cmp(&f(&last[b])))
                .unwrap_or(0)
        };
        let present: Vec<[f32; 3]> = tr
            .obstacles
            .iter()
            .copied()
            .filter(|o| o[2] > 0.0)
            .collect();
        let surface = |o: &[f32; 3], s: &[f32; 6]| (o[0] - s[0]).hypot(o[1] - s[1]) - o[2];
        let mut around = "- - -".to_string();
        let (cause, who, e) = if rec.events & event::OBSTACLE_COLLISION != 0 {
            let gap = |s: &[f32; 6]| {
                present
                    .iter()
                    .map(|o| surface(o, s) - shell)
                    .fold(f32::INFINITY, f32::min)
            };
            let v = argmin(&gap);
            let s = &last[v];
            let in_range = present.iter().filter(|o| surface(o, s) <= r_det).count();
            let hit = present
                .iter()
                .min_by(|a, b| surface(a, s).total_cmp(&surface(b, s)))
                .expect("an obstacle collision has an obstacle");
            let pair_gap = present
                .iter()
                .filter(|o| *o != hit)
                .map(|o| (o[0] - hit[0]).hypot(o[1] - hit[1]) - o[2] - hit[2])
                .fold(f32::INFINITY, f32::min);
            let circle = if approach2 && last.len() == 3 {
                let c = shoal::sim::geometry::circumcircle(
                    (last[0][0], last[0][1]),
                    (last[1][0], last[1][1]),
                    (last[2][0], last[2][1]),
                );
                format!("{:.1}", c.r)
            } else {
                "-".to_string()
            };
            around = format!("{in_range} {pair_gap:.1} {circle}");
            ("obstacle", v, edge(&last[v]))
        } else if rec.events & event::AUV_COLLISION != 0 {
            ("auv", 9, edge(&last[0]))
        } else if rec.events & event::LEFT_ARENA != 0 {
            let v = argmin(&edge);
            ("left_arena", v, edge(&last[v]))
        } else if rec.events & event::TIME_LIMIT != 0 {
            ("timeout", 0, edge(&last[0]))
        } else {
            ("other", 0, edge(&last[0]))
        };
        let key = if who == 9 {
            cause.to_string()
        } else {
            format!("{cause} v{who}")
        };
        *counts.entry(key).or_default() += 1;
        let t = tr.t.last().copied().unwrap_or(0.0);
        println!("{i} {cause} {who} {t:.1} {to_target:.1} {corner:.1} {e:.1} {around}");
    }
    for (k, n) in &counts {
        println!("# {k}: {n}");
    }
    concentration(&recs);
    by_leader_turn(&traces);
    by_slot_speed(&traces, &cfg);
    rudder_by_vehicle(&traces, cfg.env.decision_interval);
}

/// Each vehicle's mean rudder rate over every decision of every episode, deg/s: the evaluation's
/// `mean_rudder_rate_deg_s` (which pools the vehicles) split by vehicle, from the rudder each
/// decision ended with. `## rudder_rate_by_vehicle_deg_s v0=… v1=… …`.
fn rudder_by_vehicle(traces: &[shoal::eval::Trace], h: f32) {
    let nveh = traces
        .iter()
        .find_map(|t| t.inputs.first().map(Vec::len))
        .unwrap_or(0);
    let mut sum = vec![0.0f64; nveh];
    let mut n = 0u64;
    for tr in traces {
        // Each episode starts from a centred rudder.
        let mut prev = vec![0.0f32; nveh];
        for step in &tr.inputs {
            for v in 0..nveh {
                sum[v] += (step[v][1] - prev[v]).abs() as f64;
                prev[v] = step[v][1];
            }
            n += 1;
        }
    }
    let per: Vec<String> = sum
        .iter()
        .enumerate()
        .map(|(v, s)| format!("v{v}={:.2}", s / n.max(1) as f64 / h as f64))
        .collect();
    println!("## rudder_rate_by_vehicle_deg_s {}", per.join(" "));
}

/// Splits each follower's bearing errors (after form-up) by what its slot asked of it: the slot
/// (`d_desired` at `λ_desired` from the parent's heading) moves with the parent's velocity plus
/// its yaw rate times the slot's offset, and a follower holding it exactly must fly that speed
/// through the water (no current). `beyond` where the slot's speed left the follower's steady
/// speed range (`vehicle::steady_speeds`, as `reward.slot_speed` reads it) at this sample or within the last `RECENT_S`, `reachable`
/// elsewhere. `## angle_by_slot_speed v_range=LO..HI beyond_share=… reachable_rms_deg=…
/// beyond_rms_deg=… slot_speed_p95=…` (the 95th percentile of the slot's speed, m/s).
fn by_slot_speed(traces: &[shoal::eval::Trace], cfg: &shoal::config::Config) {
    const RECENT_S: f32 = 10.0;
    let [lo, hi] = shoal::sim::env::EnvParams::new(cfg)
        .expect("the policy's config was validated")
        .slot_speeds;
    let slots: Vec<(usize, f32, f32)> = cfg
        .formation
        .followers
        .iter()
        .map(|f| (f.leader as usize, f.distance, f.desired_angle()))
        .collect();
    let (mut reach, mut beyond) = ((0.0f64, 0u64), (0.0f64, 0u64));
    let mut speeds: Vec<f32> = Vec::new();
    for tr in traces {
        let mut last_beyond = vec![f32::NEG_INFINITY; slots.len()];
        for (i, &t) in tr.t.iter().enumerate() {
            for (k, &(parent, d, lam)) in slots.iter().enumerate() {
                let speed = shoal::sim::reward::slot_speed(&tr.veh[i][parent], d, lam, 0.0, 0.0);
                if !(lo..=hi).contains(&speed) {
                    last_beyond[k] = t;
                }
                if t < shoal::eval::FORM_UP_S || i >= tr.formation_error.len() {
                    continue;
                }
                speeds.push(speed);
                let e = tr.formation_error[i][k][1] as f64;
                let bin = if t - last_beyond[k] <= RECENT_S {
                    &mut beyond
                } else {
                    &mut reach
                };
                bin.0 += e * e;
                bin.1 += 1;
            }
        }
    }
    speeds.sort_by(f32::total_cmp);
    let p95 = speeds
        .get((speeds.len() as f64 * 0.95) as usize)
        .or(speeds.last())
        .copied()
        .unwrap_or(f32::NAN);
    let share = beyond.1 as f64 / (reach.1 + beyond.1).max(1) as f64;
    println!(
        "## angle_by_slot_speed v_range={lo:.2}..{hi:.2} beyond_share={share:.3} reachable_rms_deg={:.3} beyond_rms_deg={:.3} slot_speed_p95={p95:.2}",
        rms_of(reach),
        rms_of(beyond)
    );
}

/// The RMS of `n` squares summing to `s` (NaN for none).
fn rms_of((s, n): (f64, u64)) -> f64 {
    if n > 0 {
        (s / n as f64).sqrt()
    } else {
        f64::NAN
    }
}

/// Where the pooled formation error sits: for distance and angle, `## METRIC pooled=… (trainer
/// eval's RMS over every follower and decision after form-up) successful=… (the successful
/// episodes only) trimmed5=… (without the 5 % of episodes worst by their own RMS of that metric)
/// worst5_share=… (the share of the pooled squared error those episodes carry)`.
fn concentration(recs: &[shoal::eval::EpisodeRecord]) {
    let rms = |parts: &mut dyn Iterator<Item = (f64, u64)>| {
        rms_of(parts.fold((0.0, 0u64), |(s, n), (a, b)| (s + a, n + b)))
    };
    for (name, pick) in [("dist_rms_m", 0usize), ("angle_rms_deg", 1)] {
        let sq = |r: &shoal::eval::EpisodeRecord| {
            let f = r.formation;
            (if pick == 0 { f.0 } else { f.1 }, f.2)
        };
        let mut eps: Vec<(f64, u64)> = recs.iter().map(sq).filter(|p| p.1 > 0).collect();
        let pooled = rms(&mut eps.iter().copied());
        let successful = rms(&mut recs.iter().filter(|r| r.success()).map(sq));
        // Worst first by the episode's own mean square; 5 % of the episodes, at least one.
        eps.sort_by(|a, b| (b.0 / b.1 as f64).total_cmp(&(a.0 / a.1 as f64)));
        let k = eps.len().div_ceil(20);
        let trimmed = rms(&mut eps[k..].iter().copied());
        let total: f64 = eps.iter().map(|p| p.0).sum();
        let share = eps[..k].iter().map(|p| p.0).sum::<f64>() / total;
        println!(
            "## {name} pooled={pooled:.3} successful={successful:.3} trimmed5={trimmed:.3} worst5_share={share:.3}"
        );
    }
}

/// Splits the followers' bearing errors (after form-up) by what the leader was doing: `steady`
/// where its heading stayed within ±`STEADY_DEG` of the present one over the last `STEADY_S`,
/// `turning` elsewhere. `## angle_by_leader_turn steady_share=… steady_rms_deg=… turning_rms_deg=…`.
fn by_leader_turn(traces: &[shoal::eval::Trace]) {
    const STEADY_DEG: f32 = 5.0;
    const STEADY_S: f32 = 30.0;
    let (mut steady, mut turning) = ((0.0f64, 0u64), (0.0f64, 0u64));
    for tr in traces {
        for (i, &t) in tr.t.iter().enumerate() {
            if t < shoal::eval::FORM_UP_S || i >= tr.formation_error.len() {
                continue;
            }
            let psi = tr.veh[i][0][2];
            let held = (0..i)
                .rev()
                .take_while(|&j| tr.t[j] >= t - STEADY_S)
                .all(|j| {
                    let d = (tr.veh[j][0][2] - psi)
                        .sin()
                        .atan2((tr.veh[j][0][2] - psi).cos());
                    d.abs().to_degrees() <= STEADY_DEG
                });
            let bin = if held { &mut steady } else { &mut turning };
            for e in &tr.formation_error[i] {
                bin.0 += (e[1] as f64).powi(2);
                bin.1 += 1;
            }
        }
    }
    let share = steady.1 as f64 / (steady.1 + turning.1).max(1) as f64;
    println!(
        "## angle_by_leader_turn steady_share={share:.3} steady_rms_deg={:.3} turning_rms_deg={:.3}",
        rms_of(steady),
        rms_of(turning)
    );
}
