//! `trainer eval`: picks the controller (a policy folder, a run directory, the shipped policy of
//! the approach, or `--baseline`), the episodes (the config's random distribution or scenarios),
//! runs them batched, and reports the metrics as a table or one JSON object; `--plots` also draws
//! each scenario's figures.

use std::path::PathBuf;

use burn::tensor::Device;

use shoal::config::{Approach, Config};
use shoal::error::InputError;
use shoal::eval::scenario::{self, Scenario};
use shoal::eval::seeds::SavedSeed;
use shoal::eval::{Controller, EvalMetrics, Request, Trace, metrics, run};
use shoal::gpu::device::{DeviceChoice, Opened, open};
use shoal::learn::policy::{Policy, load, read_meta, shipped_dir};
use shoal::report::figures::write_scenario;

/// Flags of `trainer eval` (parsed by clap in `main.rs`).
#[derive(Clone, Debug, clap::Args)]
pub struct EvalOptions {
    /// Policy folder (`metadata.toml` + safetensors), run directory or checkpoint; default: the
    /// shipped policy of the approach (`policies/approach<A>`). Repeat it (one per training seed
    /// of a recipe) to evaluate them all on the same episodes and aggregate across the seeds.
    #[arg(long)]
    pub policy: Vec<PathBuf>,
    /// The classical controller instead of a learned policy.
    #[arg(long)]
    pub baseline: bool,
    /// Obstacle-avoidance approach, 1 or 2 (picks the shipped policy).
    #[arg(long)]
    pub approach: Option<Approach>,
    /// Episodes (per scenario unless the scenario sets its own).
    #[arg(long, default_value_t = 1000)]
    pub episodes: usize,
    /// A named scenario or group of the paper's registry (`all`, `fig9`, `fig11`, ...).
    #[arg(long)]
    pub scenario: Option<String>,
    /// A scenario file (TOML, `[[scenario]]` tables).
    #[arg(long)]
    pub scenarios: Option<PathBuf>,
    /// Ocean current (the config's random 0-0.3 m/s law) in every episode.
    #[arg(long)]
    pub current: bool,
    /// Communication delay in every episode.
    #[arg(long)]
    pub delay: bool,
    /// Navigation error in every episode.
    #[arg(long)]
    pub nav_error: bool,
    /// Seed of the evaluation episodes.
    #[arg(long, default_value_t = 20261212)]
    pub seed: u64,
    /// Print exactly one JSON object instead of a table.
    #[arg(long)]
    pub json: bool,
    /// Also draw each scenario's figures (PNG and SVG) and write its trace CSV here.
    #[arg(long)]
    pub plots: Option<PathBuf>,
    /// Also write each scenario's first episode (or the first random one) as an animated GIF here.
    #[arg(long)]
    pub animate: Option<PathBuf>,
    /// With --baseline: the episodes' config (default: the shipped policy's).
    #[arg(long)]
    pub config: Option<PathBuf>,
    /// Random episodes with five vehicles (F1 leads F3, F2 leads F4) on the three-role policies.
    #[arg(long)]
    pub five_vehicles: bool,
    /// Where episodes and actors run: cpu (the CPU reference), gpu, software, or auto (the GPU
    /// if there is one, else the CPU reference).
    #[arg(long, default_value = "cpu")]
    pub device: DeviceChoice,
    /// Override one key of the episodes' config, `key.path=value` (repeatable; keys the policy's
    /// observation depends on must match its training).
    #[arg(long)]
    pub set: Vec<String>,
    /// A saved `--json` report of learned policies on the same episodes (repeatable, at least two
    /// seeds in all): aggregate them across the seeds as if evaluated together; runs no episodes.
    #[arg(long)]
    pub merge: Vec<PathBuf>,
}

/// Runs `trainer eval`; returns what goes to stdout.
pub fn eval_command(o: &EvalOptions) -> Result<String, InputError> {
    if !o.merge.is_empty() {
        return merge_command(o);
    }
    let opened = open(o.device)?;
    let (device, wgsl) = match &opened {
        Opened::Wgpu(d) => (d.device.clone(), Some((&d.device, d.max_binding))),
        Opened::Cpu => (Device::flex(), None),
    };
    // The controllers and the configuration their episodes run under.
    if !o.policy.is_empty() && o.baseline {
        return Err(InputError::new("--policy and --baseline: give one of them"));
    }
    let mut policies: Vec<Policy> = Vec::new();
    for dir in &o.policy {
        policies.push(load(dir, &device)?);
    }
    if o.policy.is_empty() && !o.baseline {
        let dir = shipped_dir(o.approach.unwrap_or(Approach::AllSense));
        if !dir.join("metadata.toml").exists() {
            return Err(InputError::new(format!(
                "{}: no shipped policy for approach {} (train one, or give --policy DIR or --baseline)",
                dir.display(),
                o.approach.unwrap_or(Approach::AllSense)
            )));
        }
        policies.push(load(&dir, &device)?);
    }
    // Several policies are seeds of one recipe: they must have been trained on the same task.
    let task = |c: &Config| Config {
        seed: 0,
        train: Default::default(),
        ..c.clone()
    };
    if let Some((first, rest)) = policies.split_first() {
        if let Some(other) = rest
            .iter()
            .find(|p| task(&p.meta.config) != task(&first.meta.config))
        {
            return Err(InputError::new(format!(
                "--policy {}: trained on another task than --policy {} (their configs differ beyond `seed` and `[train]`), so they cannot share episodes",
                other.dir.display(),
                first.dir.display()
            )));
        }
    }
    let policy = policies.first();
    if o.config.is_some() && policy.is_some() {
        return Err(InputError::new(
            "--config: only with --baseline (a policy runs under the config it was trained with)",
        ));
    }
    let mut cfg = match &policy {
        Some(p) => {
            if let Some(a) = o.approach.filter(|a| *a != p.meta.config.approach) {
                return Err(InputError::new(format!(
                    "--approach {a}: the policy in {} was trained for approach {}",
                    p.dir.display(),
                    p.meta.config.approach
                )));
            }
            p.meta.config.clone()
        }
        None => {
            // The baseline runs the episodes the shipped policy of the approach is measured on,
            // unless a config is given.
            let a = o.approach.unwrap_or(Approach::AllSense);
            let mut c = match &o.config {
                Some(f) => Config::from_file(f)?,
                None => {
                    read_meta(&shipped_dir(a)).map_or_else(|_| Config::embedded(), |m| m.config)
                }
            };
            if o.config.is_none() || o.approach.is_some() {
                c.approach = a;
            }
            c
        }
    };
    if !(1..=1_000_000).contains(&o.episodes) {
        return Err(InputError::new(format!(
            "--episodes: must be in [1, 1000000] (got {})",
            o.episodes
        )));
    }
    if o.five_vehicles {
        cfg.formation = scenario::five_vehicle_formation();
    }
    // The random episodes are the standard layout (six obstacles of 14 m, two on the path) without
    // displaced starts, not the training distribution's variety, so recipes compare on the same
    // episodes; `--set obstacles.…` or `--set env.displaced_fraction=…` measures on others.
    cfg.to_standard_episodes();
    if !o.set.is_empty() {
        let changed = cfg.with_sets(&o.set)?;
        if let Some(p) = policy {
            let dims = |c: &Config| {
                (0..c.num_vehicles())
                    .map(|v| shoal::sim::env::obs_dim(c, v))
                    .collect::<Vec<_>>()
            };
            if dims(&changed) != dims(&cfg)
                || changed.approach != cfg.approach
                || changed.train.td3.hidden != cfg.train.td3.hidden
            {
                return Err(InputError::new(format!(
                    "--set: changes what the policy in {} observes or how its networks are shaped; set only keys of the episodes",
                    p.dir.display()
                )));
            }
        }
        cfg = changed;
    }
    // The conditions are the flags' (and a scenario's), not the training config's: a policy
    // trained with a current is still measured without one unless `--current` is given.
    cfg.current.enabled = o.current;
    cfg.current.fraction = 1.0;
    cfg.delay.enabled = o.delay;
    cfg.nav_error.enabled = o.nav_error;
    let scenarios: Vec<Scenario> = match (&o.scenario, &o.scenarios) {
        (Some(_), Some(_)) => {
            return Err(InputError::new(
                "--scenario and --scenarios: give one of them",
            ));
        }
        (Some(name), None) => scenario::named(name)?,
        (None, Some(file)) => {
            let list = scenario::read(file)?;
            for s in &list {
                s.config(&cfg, &file.display().to_string())?;
            }
            list
        }
        (None, None) => Vec::new(),
    };
    if policies.len() > 1 {
        return across_seeds(o, &cfg, &scenarios, &policies, &device, wgsl, &opened);
    }
    let mut ctl = match policy {
        Some(p) => Controller::Policy(p, device.clone()),
        None => Controller::Baseline,
    };
    let record = (o.plots.is_some() || o.animate.is_some()) as usize;
    let animate =
        |tr: &Trace, flown: &Config, files: &mut Vec<PathBuf>| -> Result<(), InputError> {
            let Some(dir) = &o.animate else {
                return Ok(());
            };
            std::fs::create_dir_all(dir)
                .map_err(|e| InputError::new(format!("{}: {e}", dir.display())))?;
            let path = dir.join(format!("{}_{}.gif", tr.scenario, tr.controller));
            std::fs::write(&path, shoal::report::animate::gif(tr, flown)?)
                .map_err(|e| InputError::new(format!("{}: cannot write: {e}", path.display())))?;
            files.push(path);
            let page = dir.join(format!("{}_{}.html", tr.scenario, tr.controller));
            std::fs::write(&page, shoal::report::animate::html(tr, flown))
                .map_err(|e| InputError::new(format!("{}: cannot write: {e}", page.display())))?;
            files.push(page);
            Ok(())
        };
    let mut all = Vec::new();
    let mut per: Vec<(String, EvalMetrics)> = Vec::new();
    let mut files = Vec::new();
    if scenarios.is_empty() {
        let req = Request {
            cfg: &cfg,
            episodes: o.episodes,
            seed: o.seed,
            scenario: None,
            record,
            wgsl,
        };
        let (recs, traces) = run(&req, &mut ctl)?;
        all.extend(recs);
        if let Some(tr) = traces.first() {
            animate(tr, &cfg, &mut files)?;
        }
        if let (Some(dir), Some(tr)) = (&o.plots, traces.first()) {
            files.extend(write_scenario(
                dir,
                tr,
                None,
                "random episode",
                cfg.nav_error.enabled,
            )?);
        }
    }
    for s in &scenarios {
        let scfg = s.config(&cfg, "scenario")?;
        let req = Request {
            cfg: &cfg,
            episodes: s.episodes_or(o.episodes, &cfg),
            seed: o.seed,
            scenario: Some(s),
            record,
            wgsl,
        };
        let (recs, traces) = run(&req, &mut ctl)?;
        per.push((s.name.clone(), metrics(&recs, scfg.env.decision_interval)));
        all.extend(recs);
        if let Some(tr) = traces.first() {
            animate(tr, &scfg, &mut files)?;
        }
        if let (Some(dir), Some(tr)) = (&o.plots, traces.first()) {
            let disturbed = s.disturbed(&cfg);
            let nominal: Option<Trace> = if disturbed {
                let mut n = s.clone();
                n.current = None;
                n.delay = false;
                n.nav_error = false;
                let mut ncfg = cfg.clone();
                ncfg.current.enabled = false;
                ncfg.delay.enabled = false;
                ncfg.nav_error.enabled = false;
                let req = Request {
                    cfg: &ncfg,
                    episodes: 1,
                    seed: o.seed,
                    scenario: Some(&n),
                    record: 1,
                    wgsl,
                };
                run(&req, &mut ctl)?.1.into_iter().next()
            } else {
                None
            };
            files.extend(write_scenario(
                dir,
                tr,
                nominal.as_ref(),
                &s.description,
                scfg.nav_error.enabled,
            )?);
        }
    }
    let total = metrics(&all, cfg.env.decision_interval);
    let controller = match policy {
        Some(p) => format!("learned ({})", p.dir.display()),
        None => "baseline (LOS + PID leader, slot tracking, potential field)".into(),
    };
    let mut out = String::new();
    if o.json {
        let mut obj = serde_json::to_value(&total).expect("metrics serialise");
        let m = obj.as_object_mut().expect("object");
        m.insert("controller".into(), controller.into());
        if let Some(p) = policy {
            m.insert("policy".into(), p.dir.display().to_string().into());
            m.insert("training_seed".into(), p.meta.seed.into());
        }
        m.insert("approach".into(), cfg.approach.number().into());
        m.insert("seed".into(), o.seed.into());
        m.insert("vehicles".into(), cfg.num_vehicles().into());
        m.insert("device".into(), opened.describe().into());
        m.insert(
            "disturbances".into(),
            serde_json::json!({
                "current": cfg.current.enabled,
                "delay": cfg.delay.enabled,
                "nav_error": cfg.nav_error.enabled,
            }),
        );
        if !per.is_empty() {
            let mut s = serde_json::Map::new();
            for (name, mm) in &per {
                s.insert(
                    name.clone(),
                    serde_json::to_value(mm).expect("metrics serialise"),
                );
            }
            m.insert("scenarios".into(), s.into());
        }
        out.push_str(&obj.to_string());
        out.push('\n');
        for f in &files {
            eprintln!("wrote {}", f.display());
        }
    } else {
        out.push_str(&format!(
            "eval: {controller} | {} | approach {} | {} vehicles | current {} | delay {} | nav error {}\n",
            opened.describe(),
            cfg.approach,
            cfg.num_vehicles(),
            cfg.current.enabled,
            cfg.delay.enabled,
            cfg.nav_error.enabled
        ));
        for (name, mm) in &per {
            out.push_str(&format!(
                "  {name:<16} {:>5} episodes | success {:5.1}% | collision {:5.1}% | timeout {:5.1}% | formation RMS {:.2} m, {:.1} deg\n",
                mm.episodes,
                100.0 * mm.success_rate.value,
                100.0 * mm.collision_rate.value,
                100.0 * mm.timeout_rate.value,
                mm.formation_dist_rmse_m.value,
                mm.formation_angle_rmse_deg.value
            ));
        }
        out.push_str(if per.is_empty() {
            "all episodes:\n"
        } else {
            "pooled over the scenarios:\n"
        });
        out.push_str(&total.table());
        for f in &files {
            out.push_str(&format!("wrote {}\n", f.display()));
        }
    }
    Ok(out)
}

/// Several policies (training seeds of one recipe) on the same episodes: each seed's pooled
/// metrics, then each metric's IQM across the seeds with its bootstrap interval
/// (`shoal::eval::seeds`), as a table or one JSON object.
fn across_seeds(
    o: &EvalOptions,
    cfg: &Config,
    scenarios: &[Scenario],
    policies: &[Policy],
    device: &Device,
    wgsl: Option<(&Device, u64)>,
    opened: &Opened,
) -> Result<String, InputError> {
    if o.plots.is_some() || o.animate.is_some() {
        return Err(InputError::new(
            "--plots, --animate: draw one policy's episodes; give a single --policy",
        ));
    }
    let mut rows = Vec::new();
    for p in policies {
        let mut ctl = Controller::Policy(p, device.clone());
        let mut all = Vec::new();
        if scenarios.is_empty() {
            let req = Request {
                cfg,
                episodes: o.episodes,
                seed: o.seed,
                scenario: None,
                record: 0,
                wgsl,
            };
            all.extend(run(&req, &mut ctl)?.0);
        }
        for s in scenarios {
            let req = Request {
                cfg,
                episodes: s.episodes_or(o.episodes, cfg),
                seed: o.seed,
                scenario: Some(s),
                record: 0,
                wgsl,
            };
            all.extend(run(&req, &mut ctl)?.0);
        }
        rows.push(SavedSeed {
            policy: p.dir.display().to_string(),
            training_seed: Some(p.meta.seed),
            metrics: metrics(&all, cfg.env.decision_interval),
        });
    }
    let header = Header {
        approach: cfg.approach.number() as u64,
        seed: o.seed,
        vehicles: cfg.num_vehicles() as u64,
        device: opened.describe(),
        disturbances: serde_json::json!({
            "current": cfg.current.enabled,
            "delay": cfg.delay.enabled,
            "nav_error": cfg.nav_error.enabled,
        }),
        scenarios: scenarios.iter().map(|s| s.name.clone()).collect(),
        merged_from: None,
    };
    Ok(across_report(&header, &rows, o.json))
}

/// What an across-seeds report says about the episodes, beside the seeds.
struct Header {
    approach: u64,
    seed: u64,
    vehicles: u64,
    device: String,
    disturbances: serde_json::Value,
    scenarios: Vec<String>,
    merged_from: Option<Vec<String>>,
}

/// The across-seeds report — each seed's pooled metrics, then each metric's IQM across the seeds
/// with its bootstrap interval (`shoal::eval::seeds`) — as a table or one JSON object.
fn across_report(h: &Header, rows: &[SavedSeed], json: bool) -> String {
    use shoal::eval::seeds::aggregate;
    let per_seed: Vec<EvalMetrics> = rows.iter().map(|r| r.metrics.clone()).collect();
    let across = aggregate(&per_seed);
    if json {
        let seeds: Vec<serde_json::Value> = rows
            .iter()
            .map(|r| {
                let mut v = serde_json::to_value(&r.metrics).expect("metrics serialise");
                let obj = v.as_object_mut().expect("object");
                obj.insert("policy".into(), r.policy.clone().into());
                obj.insert("training_seed".into(), r.training_seed.into());
                v
            })
            .collect();
        let mut agg = serde_json::Map::new();
        for (name, a) in &across {
            agg.insert(name.clone(), serde_json::to_value(a).expect("serialise"));
        }
        let mut obj = serde_json::json!({
            "controller": "learned",
            "approach": h.approach,
            "seed": h.seed,
            "vehicles": h.vehicles,
            "device": h.device,
            "disturbances": h.disturbances,
            "scenarios": h.scenarios,
            "policies": seeds,
            "across_seeds": agg,
        });
        if let Some(files) = &h.merged_from {
            obj["merged_from"] = files.clone().into();
        }
        return format!("{obj}\n");
    }
    let flag = |k: &str| {
        h.disturbances
            .get(k)
            .and_then(|v| v.as_bool())
            .unwrap_or(false)
    };
    let mut out = format!(
        "eval: {} policies (training seeds) on the same {} episodes each | {} | approach {} | current {} | delay {} | nav error {}\n",
        rows.len(),
        per_seed[0].episodes,
        h.device,
        h.approach,
        flag("current"),
        flag("delay"),
        flag("nav_error")
    );
    if let Some(files) = &h.merged_from {
        out.push_str(&format!("merged from {}\n", files.join(", ")));
    }
    for r in rows {
        let m = &r.metrics;
        let seed = r.training_seed.map_or("?".to_string(), |s| s.to_string());
        out.push_str(&format!(
            "  seed {seed:<6} success {:5.1}% | collision {:5.1}% | formation RMS {:.2} m, {:.1} deg | rudder {:.1} deg/s | {}\n",
            100.0 * m.success_rate.value,
            100.0 * m.collision_rate.value,
            m.formation_dist_rmse_m.value,
            m.formation_angle_rmse_deg.value,
            m.mean_rudder_rate_deg_s.value,
            r.policy
        ));
    }
    out.push_str(&format!(
        "across the {} seeds: interquartile mean [95 % bootstrap interval over the seeds]\n",
        rows.len()
    ));
    for (name, a) in &across {
        out.push_str(&format!(
            "  {name:<26} {:10.4} [{:.4}, {:.4}]\n",
            a.iqm, a.ci95[0], a.ci95[1]
        ));
    }
    out
}

/// `trainer eval --merge FILE …`: saved reports of seeds evaluated apart on the same episodes,
/// aggregated across the seeds as if they had been evaluated together.
fn merge_command(o: &EvalOptions) -> Result<String, InputError> {
    let others = [
        (!o.policy.is_empty(), "--policy"),
        (o.baseline, "--baseline"),
        (o.scenario.is_some(), "--scenario"),
        (o.scenarios.is_some(), "--scenarios"),
        (o.current, "--current"),
        (o.delay, "--delay"),
        (o.nav_error, "--nav-error"),
        (o.plots.is_some(), "--plots"),
        (o.animate.is_some(), "--animate"),
        (o.config.is_some(), "--config"),
        (o.five_vehicles, "--five-vehicles"),
        (!o.set.is_empty(), "--set"),
    ];
    if let Some((_, flag)) = others.iter().find(|(given, _)| *given) {
        return Err(InputError::new(format!(
            "--merge and {flag}: --merge reads saved reports, it runs no episodes (only --json goes with it)"
        )));
    }
    let mut reports = Vec::new();
    for f in &o.merge {
        let text = std::fs::read_to_string(f)
            .map_err(|e| InputError::new(format!("{}: cannot read: {e}", f.display())))?;
        reports.push((f.display().to_string(), text));
    }
    let (ep, seeds) = shoal::eval::seeds::merge_reports(&reports)?;
    let header = Header {
        approach: ep.approach,
        seed: ep.seed,
        vehicles: ep.vehicles,
        device: ep.devices.join(" + "),
        disturbances: ep.disturbances,
        scenarios: ep.scenarios,
        merged_from: Some(reports.into_iter().map(|(f, _)| f).collect()),
    };
    Ok(across_report(&header, &seeds, o.json))
}
