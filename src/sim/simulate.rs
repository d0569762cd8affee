//! `trainer simulate`: one vehicle, open loop, from rest at the origin with ψ = 0, driven by a
//! piecewise-constant input schedule read from CSV, written as CSV every integration step.
//!
//! Input rows are `t_end,x_prop,rudder_deg` (a header line is optional): the input holds from the
//! previous row's `t_end` (or 0) until this `t_end`. Output columns are `t,x,y,psi,u,v,r` in SI
//! units and radians; ψ is not wrapped, so a turn shows as a steadily growing heading.

use std::io::Write;
use std::path::Path;

use crate::error::InputError;
use crate::sim::vehicle::{ActuatorLimits, Plant, Preset, VehicleState, rk4_step};

/// One segment of the input schedule.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Segment {
    /// End time of the segment, s.
    pub t_end: f32,
    /// Propeller thrust, N.
    pub x_prop: f32,
    /// Rudder angle, rad.
    pub rudder: f32,
}

/// Smallest integration step `--dt` accepts, s (as `vehicle.dt`).
pub const MIN_DT: f32 = 1e-3;
/// Largest integration step, s.
pub const MAX_DT: f32 = 1.0;
/// Most integration steps one schedule may ask for (10 million rows, about 0.8 GB of CSV).
pub const MAX_STEPS: u64 = 10_000_000;

/// Parses an action schedule for integration step `dt`; `origin` names the file in errors. Inputs
/// outside the actuator limits are an error, never clipped; so is a segment shorter than one step
/// (it would never be in force) and a schedule longer than [`MAX_STEPS`] steps.
pub fn parse_schedule(text: &str, origin: &str, dt: f32) -> Result<Vec<Segment>, InputError> {
    let text = crate::config::strip_bom(text);
    let limits = ActuatorLimits::default();
    let max_deg = limits.rudder_max.to_degrees();
    let mut out: Vec<Segment> = Vec::new();
    for (i, raw) in text.lines().enumerate() {
        let line_no = i + 1;
        let line = raw.trim();
        if line.is_empty() || line.starts_with('#') {
            continue;
        }
        let fields: Vec<&str> = line.split(',').map(str::trim).collect();
        if out.is_empty()
            && fields.iter().any(|f| f.parse::<f32>().is_err())
            && fields.first() == Some(&"t_end")
        {
            continue; // header
        }
        let err = |msg: String| InputError::new(format!("{origin}:{line_no}: {msg}"));
        if fields.len() != 3 {
            return Err(err(format!(
                "expected 3 columns t_end,x_prop,rudder_deg, found {}",
                fields.len()
            )));
        }
        let mut vals = [0f32; 3];
        for (j, name) in ["t_end", "x_prop", "rudder_deg"].iter().enumerate() {
            vals[j] = fields[j]
                .parse::<f32>()
                .ok()
                .filter(|v| v.is_finite())
                .ok_or_else(|| {
                    err(format!(
                        "column `{name}`: `{}` is not a finite number",
                        fields[j].escape_debug()
                    ))
                })?;
        }
        let [t_end, x_prop, rudder_deg] = vals;
        let prev = out.last().map_or(0.0, |s| s.t_end);
        if t_end <= prev {
            return Err(err(format!(
                "column `t_end`: must increase (got {t_end} after {prev})"
            )));
        }
        // Half a step of tolerance, as the integrator switches segments (`simulate`).
        if t_end - prev < 0.5 * dt {
            return Err(err(format!(
                "column `t_end`: the segment from {prev} to {t_end} s is shorter than one integration step (--dt {dt} s), so its input would never act"
            )));
        }
        if (t_end as f64 / dt as f64).round() > MAX_STEPS as f64 {
            return Err(err(format!(
                "column `t_end`: {t_end} s is more than {MAX_STEPS} integration steps of {dt} s"
            )));
        }
        if x_prop < limits.thrust[0] || x_prop > limits.thrust[1] {
            return Err(err(format!(
                "column `x_prop`: must be in [{}, {}] N (got {x_prop})",
                limits.thrust[0], limits.thrust[1]
            )));
        }
        if rudder_deg.abs() > max_deg + 1e-4 {
            return Err(err(format!(
                "column `rudder_deg`: must be in [-{max_deg}, {max_deg}] (got {rudder_deg})"
            )));
        }
        out.push(Segment {
            t_end,
            x_prop,
            rudder: rudder_deg.to_radians(),
        });
    }
    if out.is_empty() {
        return Err(InputError::new(format!(
            "{origin}: no input rows (expected t_end,x_prop,rudder_deg)"
        )));
    }
    Ok(out)
}

/// Reads a schedule file for integration step `dt`.
pub fn read_schedule(path: &Path, dt: f32) -> Result<Vec<Segment>, InputError> {
    let origin = path.display().to_string();
    let text = std::fs::read_to_string(path)
        .map_err(|e| InputError::new(format!("{origin}: cannot read action file: {e}")))?;
    parse_schedule(&text, &origin, dt)
}

/// Integrates the schedule from rest at the origin, handing `(t, state)` of every step to `f`,
/// `t = 0` first, until the schedule ends or `f` returns false. At most [`MAX_STEPS`] steps.
pub fn for_each_step(
    plant: &Plant,
    schedule: &[Segment],
    dt: f32,
    current: (f32, f32),
    mut f: impl FnMut(f32, &VehicleState) -> bool,
) {
    let t_final = schedule.last().map_or(0.0, |s| s.t_end);
    let steps = ((t_final as f64 / dt as f64).round()).min(MAX_STEPS as f64) as u64;
    let mut s: VehicleState = [0.0; 6];
    if !f(0.0, &s) {
        return;
    }
    let mut seg = 0;
    for k in 0..steps {
        let t = k as f32 * dt;
        // The segment in force at the start of this step (half-step tolerance for rounding).
        while seg + 1 < schedule.len() && t + 0.5 * dt > schedule[seg].t_end {
            seg += 1;
        }
        let g = schedule[seg];
        s = rk4_step(plant, &s, g.x_prop, g.rudder, current.0, current.1, dt);
        if !f((k + 1) as f32 * dt, &s) {
            return;
        }
    }
}

/// The whole trajectory in memory (for tests and short schedules; `trainer simulate` streams).
pub fn simulate(
    plant: &Plant,
    schedule: &[Segment],
    dt: f32,
    current: (f32, f32),
) -> Vec<(f32, VehicleState)> {
    let mut out = Vec::new();
    for_each_step(plant, schedule, dt, current, |t, s| {
        out.push((t, *s));
        true
    });
    out
}

/// Streams the trajectory as CSV with the header `t,x,y,psi,u,v,r` to `w` (named `sink` in
/// errors), row by row. A state that becomes non-finite stops it with an error naming `origin`
/// and the time; a closed pipe (`| head`) ends it quietly.
pub fn write(
    w: &mut dyn Write,
    plant: &Plant,
    schedule: &[Segment],
    dt: f32,
    current: (f32, f32),
    origin: &str,
    sink: &str,
) -> Result<(), InputError> {
    let mut io: std::io::Result<()> = writeln!(w, "t,x,y,psi,u,v,r");
    let mut bad_t = None;
    if io.is_ok() {
        for_each_step(plant, schedule, dt, current, |t, s| {
            if s.iter().any(|x| !x.is_finite()) {
                bad_t = Some(t);
                return false;
            }
            io = writeln!(
                w,
                "{t:.4},{},{},{},{},{},{}",
                s[0], s[1], s[2], s[3], s[4], s[5]
            );
            io.is_ok()
        });
    }
    let io = io.and_then(|_| w.flush());
    if let Some(t) = bad_t {
        return Err(InputError::new(format!(
            "{origin}: state became non-finite at t = {t} s"
        )));
    }
    match io {
        Err(e) if e.kind() == std::io::ErrorKind::BrokenPipe => Ok(()),
        Err(e) => Err(InputError::new(format!("{sink}: {e}"))),
        Ok(()) => Ok(()),
    }
}

/// Streams the trajectory into `path` through a temporary file and a rename: an existing file is
/// replaced only by a complete trajectory, and left as it was on any error.
pub fn write_file(
    path: &Path,
    plant: &Plant,
    schedule: &[Segment],
    dt: f32,
    current: (f32, f32),
    origin: &str,
) -> Result<(), InputError> {
    let sink = path.display().to_string();
    let mut tmp_name = path.file_name().unwrap_or_default().to_os_string();
    tmp_name.push(format!(".tmp{}", std::process::id()));
    let tmp = path.with_file_name(tmp_name);
    let file = std::fs::File::create(&tmp)
        .map_err(|e| InputError::new(format!("{sink}: cannot write: {e}")))?;
    let mut w = std::io::BufWriter::new(file);
    let done = write(&mut w, plant, schedule, dt, current, origin, &sink)
        .and_then(|_| {
            w.into_inner()
                .map_err(|e| e.into_error())
                .and_then(|f| f.sync_all())
                .map_err(|e| InputError::new(format!("{sink}: cannot write: {e}")))
        })
        .and_then(|_| {
            std::fs::rename(&tmp, path)
                .map_err(|e| InputError::new(format!("{sink}: cannot write: {e}")))
        });
    if done.is_err() {
        let _ = std::fs::remove_file(&tmp);
    }
    done
}

/// Parses `--current SPEED,DIR_DEG` into (m/s, rad).
pub fn parse_current(arg: &str) -> Result<(f32, f32), InputError> {
    let bad = || {
        InputError::new(format!(
            "--current: expected SPEED,DIR_DEG with SPEED in [0, 3] m/s (got `{arg}`)"
        ))
    };
    let (a, b) = arg.split_once(',').ok_or_else(bad)?;
    let speed: f32 = a.trim().parse().map_err(|_| bad())?;
    let dir: f32 = b.trim().parse().map_err(|_| bad())?;
    if !(0.0..=3.0).contains(&speed) || !dir.is_finite() {
        return Err(bad());
    }
    Ok((speed, dir.to_radians()))
}

/// The plant of a preset with the centre of gravity at the origin.
pub fn plant_of(preset: Preset) -> Plant {
    Plant::new(preset.coefficients(0.0, 0.0))
}

#[cfg(test)]
mod tests {
    //! Schedule parsing accepts the documented format and rejects what it must, naming the line.
    use super::*;

    #[test]
    fn parses_with_and_without_header() {
        let a = parse_schedule(
            "t_end,x_prop,rudder_deg\n10,3.64,0\n20,8,-5\n",
            "a.csv",
            0.1,
        )
        .unwrap();
        let b = parse_schedule("10,3.64,0\n20,8,-5\n", "b.csv", 0.1).unwrap();
        assert_eq!(a, b);
        assert_eq!(a[1].rudder, (-5f32).to_radians());
    }

    #[test]
    fn rejects_out_of_range_and_malformed_rows_naming_the_line() {
        let e = parse_schedule("10,14,0\n", "f.csv", 0.1)
            .unwrap_err()
            .to_string();
        assert!(e.starts_with("f.csv:1:") && e.contains("x_prop"), "{e}");
        let e = parse_schedule("10,5,0\n20,5,25\n", "f.csv", 0.1)
            .unwrap_err()
            .to_string();
        assert!(e.starts_with("f.csv:2:") && e.contains("rudder_deg"), "{e}");
        let e = parse_schedule("10,5\n", "f.csv", 0.1)
            .unwrap_err()
            .to_string();
        assert!(e.contains("3 columns"), "{e}");
        let e = parse_schedule("10,5,0\n5,5,0\n", "f.csv", 0.1)
            .unwrap_err()
            .to_string();
        assert!(e.contains("must increase"), "{e}");
        let e = parse_schedule("10,abc,0\n", "f.csv", 0.1)
            .unwrap_err()
            .to_string();
        assert!(e.contains("not a finite number"), "{e}");
        assert!(parse_schedule("\n", "f.csv", 0.1).is_err());
    }

    #[test]
    fn schedule_switches_inputs_at_segment_ends() {
        let plant = plant_of(Preset::Paper);
        let sched = parse_schedule("5,13,0\n10,3,0\n", "s.csv", 0.1).unwrap();
        let traj = simulate(&plant, &sched, 0.1, (0.0, 0.0));
        assert_eq!(traj.len(), 101);
        assert!((traj[100].0 - 10.0).abs() < 1e-4);
        // Full thrust accelerates for 5 s, then minimum thrust decelerates.
        let u5 = traj[50].1[3];
        assert!(traj[49].1[3] < u5 && traj[100].1[3] < u5);
    }
}
