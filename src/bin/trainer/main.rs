//! `trainer`: the command line of shoal. Raw flags are parsed here (clap); resolving them against
//! the config file and the defaults happens in `Config::resolve`. Every input error prints one line
//! and exits with code 2.

use std::path::PathBuf;
use std::process::ExitCode;

use clap::{Parser, Subcommand, ValueEnum};

mod eval;

use shoal::config::{Approach, Config, ObservationKind, Overrides};
use shoal::error::{INPUT_ERROR_EXIT, InputError};
use shoal::gpu::device::DeviceChoice;
use shoal::sim::simulate;
use shoal::sim::vehicle::Preset;

#[derive(Parser)]
#[command(
    name = "trainer",
    version,
    about = "Batched formation simulator and TD3 trainer for REMUS AUVs",
    args_conflicts_with_subcommands = true
)]
struct Cli {
    #[command(subcommand)]
    command: Option<Command>,
    /// Without a subcommand, `trainer` trains (`trainer --envs 4096 --approach 1`).
    #[command(flatten)]
    train: TrainArgs,
}

/// Flags of `trainer train`.
#[derive(clap::Args, Clone, Default)]
struct TrainArgs {
    /// Formations stepped together.
    #[arg(long)]
    envs: Option<u32>,
    /// Obstacle-avoidance approach, 1 or 2.
    #[arg(long)]
    approach: Option<Approach>,
    /// Config file (TOML); the embedded default without it (or the run's own with --resume).
    #[arg(long)]
    config: Option<PathBuf>,
    /// Batched environment steps to train for.
    #[arg(long)]
    steps: Option<u64>,
    /// Wall-clock limit in minutes.
    #[arg(long)]
    minutes: Option<f64>,
    /// Run seed.
    #[arg(long)]
    seed: Option<u64>,
    /// Where to run: auto (the GPU if there is one, else the CPU), gpu, software or cpu.
    #[arg(long, default_value = "auto")]
    device: DeviceChoice,
    /// Folder for run directories.
    #[arg(long, default_value = "runs")]
    out: PathBuf,
    /// Continue the run in this directory from its latest checkpoint.
    #[arg(long)]
    resume: Option<PathBuf>,
    /// Observation variant.
    #[arg(long, value_enum)]
    observation: Option<ObservationArg>,
    /// Override one config key, `key.path=value` (repeatable; recorded in the run's config.toml).
    #[arg(long)]
    set: Vec<String>,
}

#[derive(Subcommand)]
enum Command {
    /// Trains the three TD3 agents (leader, left and right followers).
    Train(TrainArgs),
    /// One vehicle, open loop, from rest at the origin: CSV inputs in, CSV trajectory out.
    Simulate {
        /// Input schedule: rows `t_end,x_prop,rudder_deg` (header optional).
        #[arg(long)]
        actions: PathBuf,
        /// Coefficient set.
        #[arg(long, value_enum, default_value_t = PresetArg::Paper)]
        preset: PresetArg,
        /// Integration step, s.
        #[arg(long, default_value_t = 0.1)]
        dt: f32,
        /// Constant current `SPEED,DIR_DEG` (m/s; direction it flows toward, degrees counter-clockwise from +x).
        #[arg(long)]
        current: Option<String>,
        /// Output file (stdout without it).
        #[arg(long)]
        out: Option<PathBuf>,
    },
    /// Steps a batch of formations with a random policy and reports throughput and episode ends.
    Rollout {
        /// Config file (TOML); the embedded default without it.
        #[arg(long)]
        config: Option<PathBuf>,
        /// Formations stepped together.
        #[arg(long)]
        envs: Option<u32>,
        /// Batched steps.
        #[arg(long, default_value_t = 400)]
        steps: u32,
        /// Run seed.
        #[arg(long)]
        seed: Option<u64>,
        /// Obstacle-avoidance approach, 1 or 2.
        #[arg(long)]
        approach: Option<Approach>,
        /// Observation variant.
        #[arg(long, value_enum)]
        observation: Option<ObservationArg>,
        /// Worker threads (0 = one per core).
        #[arg(long, default_value_t = 0)]
        threads: usize,
        /// Override one config key, `key.path=value` (repeatable).
        #[arg(long)]
        set: Vec<String>,
        /// Also write the resolved configuration to this file.
        #[arg(long)]
        write_config: Option<PathBuf>,
        /// Print the statistics as one JSON object (the fields of `sim::rollout::RolloutStats`).
        #[arg(long)]
        json: bool,
    },
    /// Measures a trained policy (or the classical baseline) over many batched episodes.
    Eval(eval::EvalOptions),
    /// Copies a run's latest actors into a policy folder (safetensors + metadata.toml).
    Export {
        /// Run directory.
        #[arg(long)]
        run: PathBuf,
        /// Policy folder to write (e.g. policies/approach1).
        #[arg(long)]
        out: PathBuf,
        /// Where it trained, for runs that did not record it (before summary.json existed).
        #[arg(long)]
        trained_on: Option<String>,
        /// burn (a policy folder `trainer eval` reads), onnx (`<role>.onnx`) or safetensors-torch
        /// (`<role>.torch.safetensors`, nn.Linear layout); the last two with `contract.json`.
        #[arg(long, default_value = "burn")]
        format: shoal::learn::deploy::Format,
        /// Also record this many observations per role from the policy's own episodes, with its
        /// actions on them, into `parity/` (for `scripts/onnx_parity.sh`).
        #[arg(long)]
        parity: Option<usize>,
    },
    /// Draws training curves (PNG and SVG) from each run's metrics.csv, and validation success
    /// against wall time across the runs that validated (validation.csv).
    Plot {
        /// Run directory (repeatable: one line per run in the validation figure).
        #[arg(long, required = true)]
        run: Vec<PathBuf>,
        /// Folder for the figures (default: the first run's directory).
        #[arg(long)]
        out: Option<PathBuf>,
    },
    /// Environment throughput: the WGSL kernels and the CPU reference at several batch sizes.
    Bench {
        /// Where the WGSL kernels run: auto (the GPU if there is one, else none), gpu, software,
        /// or cpu (none); the CPU reference (all cores) is always measured too.
        #[arg(long, default_value = "auto")]
        device: DeviceChoice,
        /// Batch sizes, comma-separated.
        #[arg(long, value_delimiter = ',', default_values_t = [256usize, 1024, 4096, 16384, 65536])]
        envs: Vec<usize>,
        /// Seconds timed per measurement (at least 5 steps).
        #[arg(long, default_value_t = 1.0)]
        secs: f64,
        /// Config file (TOML); the embedded default without it.
        #[arg(long)]
        config: Option<PathBuf>,
        /// Print exactly one JSON object instead of a table.
        #[arg(long)]
        json: bool,
        /// Also measure TD3 updates per second at batch 256 and 4096 on each device.
        #[arg(long)]
        learner: bool,
    },
}

#[derive(Clone, Copy, ValueEnum)]
enum PresetArg {
    Paper,
    Prestero,
}

#[derive(Clone, Copy, ValueEnum)]
enum ObservationArg {
    Paper,
    Extended,
}

fn main() -> ExitCode {
    let cli = match Cli::try_parse() {
        Ok(cli) => cli,
        Err(e) => return usage_error(e),
    };
    match run(cli) {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("error: {e}");
            ExitCode::from(e.exit_code() as u8)
        }
    }
}

/// `--help` and `--version` print as clap writes them; every usage error is one line, as every
/// other input error is: clap's first line, its tip if any, and where the usage is, exit code 2.
fn usage_error(e: clap::Error) -> ExitCode {
    use clap::error::ErrorKind;
    if matches!(
        e.kind(),
        ErrorKind::DisplayHelp
            | ErrorKind::DisplayVersion
            | ErrorKind::DisplayHelpOnMissingArgumentOrSubcommand
    ) {
        let _ = e.print();
        return if e.kind() == ErrorKind::DisplayHelpOnMissingArgumentOrSubcommand {
            ExitCode::from(INPUT_ERROR_EXIT as u8)
        } else {
            ExitCode::SUCCESS
        };
    }
    eprintln!("error: {}", one_line_usage(&e.render().to_string()));
    ExitCode::from(INPUT_ERROR_EXIT as u8)
}

/// clap's rendered error (`error: …`, a blank line, `tip: …`, `Usage: …`, `For more information,
/// try '--help'.`) folded into one line.
fn one_line_usage(rendered: &str) -> String {
    let mut parts = Vec::new();
    for line in rendered.lines().map(str::trim).filter(|l| !l.is_empty()) {
        let line = line.strip_prefix("error: ").unwrap_or(line);
        if line.starts_with("For more information") {
            continue;
        }
        parts.push(line.to_string());
    }
    format!("{} (see `trainer --help`)", parts.join("; "))
}

fn run(cli: Cli) -> Result<(), InputError> {
    let command = cli.command.unwrap_or(Command::Train(cli.train));
    match command {
        Command::Train(a) => train(a),
        Command::Simulate {
            actions,
            preset,
            dt,
            current,
            out,
        } => {
            if !(dt.is_finite() && (simulate::MIN_DT..=simulate::MAX_DT).contains(&dt)) {
                return Err(InputError::new(format!(
                    "--dt: must be in [{}, {}] s (got {dt})",
                    simulate::MIN_DT,
                    simulate::MAX_DT
                )));
            }
            let preset = match preset {
                PresetArg::Paper => Preset::Paper,
                PresetArg::Prestero => Preset::Prestero,
            };
            let current = current
                .as_deref()
                .map(simulate::parse_current)
                .transpose()?
                .unwrap_or((0.0, 0.0));
            let schedule = simulate::read_schedule(&actions, dt)?;
            let plant = simulate::plant_of(preset);
            let origin = actions.display().to_string();
            match out {
                None => {
                    let stdout = std::io::stdout();
                    let mut w = std::io::BufWriter::new(stdout.lock());
                    simulate::write(&mut w, &plant, &schedule, dt, current, &origin, "stdout")
                }
                Some(path) => simulate::write_file(&path, &plant, &schedule, dt, current, &origin),
            }
        }
        Command::Rollout {
            config,
            envs,
            steps,
            seed,
            approach,
            observation,
            threads,
            set,
            write_config,
            json,
        } => {
            let overrides = Overrides {
                seed,
                approach,
                envs,
                observation: observation.map(|o| match o {
                    ObservationArg::Paper => ObservationKind::Paper,
                    ObservationArg::Extended => ObservationKind::Extended,
                }),
                sets: set,
            };
            if threads > shoal::sim::env::MAX_THREADS {
                return Err(InputError::new(format!(
                    "--threads: must be in [0, {}] (0 = one per core; got {threads})",
                    shoal::sim::env::MAX_THREADS
                )));
            }
            let cfg = Config::resolve(config.as_deref(), &overrides)?;
            if let Some(p) = write_config {
                shoal::runlog::write_atomic(&p, cfg.to_toml().as_bytes())?;
            }
            let stats = shoal::sim::rollout::run(&cfg, steps, threads)?;
            if json {
                println!("{}", serde_json::to_string(&stats).expect("json"));
            } else {
                println!("{stats}");
            }
            Ok(())
        }
        Command::Eval(o) => {
            shoal::eval::show_progress(true);
            print!("{}", eval::eval_command(&o)?);
            Ok(())
        }
        Command::Export {
            run,
            out,
            trained_on,
            format,
            parity,
        } => {
            use shoal::learn::deploy::{self, Format};
            if let Some(n) = parity.filter(|n| !(1..=1_000_000).contains(n)) {
                return Err(InputError::new(format!(
                    "--parity: must be in [1, 1000000] (got {n})"
                )));
            }
            let dev = burn::tensor::Device::flex();
            let mut p = shoal::learn::policy::load_as(&run, &dev, "--run")?;
            if let Some(d) = trained_on {
                p.meta.device = d;
            }
            match format {
                Format::Burn => shoal::learn::policy::export(&p, &out)?,
                _ => {
                    for f in deploy::write(&p, &out, format)? {
                        println!("wrote {}", f.display());
                    }
                }
            }
            if let Some(n) = parity {
                let dir = out.join("parity");
                let io = |e: std::io::Error| InputError::new(format!("{}: {e}", dir.display()));
                std::fs::create_dir_all(&dir).map_err(io)?;
                let mut index = serde_json::Map::new();
                for (r, (obs, act)) in deploy::record(&p, n, 20261216, &dev)?
                    .into_iter()
                    .enumerate()
                {
                    if act.is_empty() {
                        continue;
                    }
                    let role = shoal::config::ROLES[r];
                    let bytes =
                        |v: &[f32]| v.iter().flat_map(|x| x.to_le_bytes()).collect::<Vec<u8>>();
                    std::fs::write(dir.join(format!("{role}.obs.f32")), bytes(&obs)).map_err(io)?;
                    std::fs::write(dir.join(format!("{role}.act.f32")), bytes(&act)).map_err(io)?;
                    index.insert(
                        role.into(),
                        serde_json::json!({"rows": act.len() / 2, "obs_dim": obs.len() / (act.len() / 2)}),
                    );
                }
                std::fs::write(
                    dir.join("parity.json"),
                    serde_json::Value::Object(index).to_string(),
                )
                .map_err(io)?;
                println!("wrote {}", dir.display());
            }
            println!(
                "exported {} ({} steps, {:.0} s on {}) to {}",
                run.display(),
                p.meta.steps,
                p.meta.wall_s,
                p.meta.device,
                out.display()
            );
            Ok(())
        }
        Command::Plot { run, out } => {
            let dir = out.clone().unwrap_or_else(|| run[0].clone());
            std::fs::create_dir_all(&dir)
                .map_err(|e| InputError::new(format!("{}: {e}", dir.display())))?;
            let mut validated = Vec::new();
            for r in &run {
                let (h, rows) = shoal::runlog::metrics::read(&r.join("metrics.csv"))?;
                let fig = shoal::report::figures::training(
                    &h,
                    &rows,
                    &format!("Training: {}", r.display()),
                );
                // Several runs into one folder: one training figure each, named by the run.
                let stem = if run.len() > 1 {
                    let name = r.file_name().map_or("run".into(), |n| n.to_string_lossy());
                    dir.join(format!("training_{name}"))
                } else {
                    dir.join("training")
                };
                let files = shoal::report::plot::save(&fig, &stem).map_err(|e| {
                    InputError::new(format!("{}: cannot write: {e}", dir.display()))
                })?;
                for f in files {
                    println!("wrote {}", f.display());
                }
                let csv = r.join(shoal::runlog::rundir::VALIDATION_CSV);
                let rows = shoal::train::validate::read(&csv)?;
                if !rows.is_empty() {
                    let seed = Config::from_file(&r.join("config.toml")).map(|c| c.seed);
                    let label = match seed {
                        Ok(s) => format!("seed {s}"),
                        Err(_) => r.display().to_string(),
                    };
                    validated.push((label, rows));
                }
            }
            if !validated.is_empty() {
                let fig = shoal::report::figures::validation(
                    &validated,
                    "Validation during training against wall time",
                );
                let files =
                    shoal::report::plot::save(&fig, &dir.join("validation")).map_err(|e| {
                        InputError::new(format!("{}: cannot write: {e}", dir.display()))
                    })?;
                for f in files {
                    println!("wrote {}", f.display());
                }
            }
            Ok(())
        }
        Command::Bench {
            device,
            envs,
            secs,
            config,
            json,
            learner,
        } => bench(device, &envs, secs, config.as_deref(), json, learner),
    }
}

fn train(a: TrainArgs) -> Result<(), InputError> {
    let mut device = a.device;
    if let Some(dir) = &a.resume {
        if !dir.join("checkpoints").join("latest").exists() {
            return Err(InputError::new(format!(
                "--resume {}: no checkpoint there (expected checkpoints/latest)",
                dir.display()
            )));
        }
    }
    // A resumed run keeps its own configuration unless another is given.
    let file = a
        .config
        .clone()
        .or_else(|| a.resume.as_ref().map(|d| d.join("config.toml")));
    let overrides = Overrides {
        seed: a.seed,
        approach: a.approach,
        envs: a.envs,
        observation: a.observation.map(|o| match o {
            ObservationArg::Paper => ObservationKind::Paper,
            ObservationArg::Extended => ObservationKind::Extended,
        }),
        sets: a.set.clone(),
    };
    // The main job (no --config, no --resume) trains what its device can teach: the
    // massively parallel default (Table 3, 4096 environments) on a GPU, the CPU recipe on a CPU.
    let (base, origin) = match &file {
        Some(p) => (Config::from_file(p)?, p.display().to_string()),
        None => match shoal::gpu::device::open(device)? {
            shoal::gpu::device::Opened::Cpu => {
                // Resolved: the run need not probe for an adapter (and say so) a second time.
                device = DeviceChoice::Cpu;
                let cfg = Config::embedded_main_cpu();
                println!(
                    "main job on the CPU (no GPU adapter, or --device cpu): the CPU recipe, configs/main_cpu.toml (approach-1 recipe: {} envs, extended observation, V_d {} m/s, {:?} networks, current in {:.0} % of the episodes, {}-{} obstacles, {} min, best checkpoint on validation); on a GPU it trains configs/default.toml (Table 3, 4096 envs)",
                    cfg.envs,
                    cfg.env.desired_speed,
                    cfg.train.td3.hidden,
                    100.0 * cfg.current.fraction * cfg.current.enabled as u8 as f32,
                    cfg.obstacles.min_count(),
                    cfg.obstacles.count,
                    cfg.train.minutes
                );
                (cfg, "<embedded configs/main_cpu.toml>".to_string())
            }
            shoal::gpu::device::Opened::Wgpu(_) => {
                println!(
                    "main job on a GPU: the massively parallel default, configs/default.toml (Table 3, {} envs)",
                    Config::embedded().envs
                );
                (Config::embedded(), "<embedded default>".to_string())
            }
        },
    };
    let mut cfg = Config::resolve_over(base.clone(), &origin, &overrides)?;
    // `--envs N` keeps the recipe's update-to-data ratio: updates per batched step scale with the
    // batch, unless --set gives them.
    let ups_set = a
        .set
        .iter()
        .any(|s| s.trim_start().starts_with("train.updates_per_step"));
    if cfg.envs != base.envs && !ups_set {
        let scaled = (base.train.updates_per_step as f64 * cfg.envs as f64 / base.envs as f64)
            .round()
            .max(1.0) as u32;
        if scaled != cfg.train.updates_per_step {
            eprintln!(
                "train: --envs {} (the recipe has {}): {} updates per batched step instead of {}, the recipe's updates per transition (--set train.updates_per_step=K to choose)",
                cfg.envs, base.envs, scaled, cfg.train.updates_per_step
            );
            cfg.train.updates_per_step = scaled;
        }
    }
    if let Some(s) = a.steps {
        cfg.train.steps = s;
    }
    if let Some(m) = a.minutes {
        cfg.train.minutes = m;
        if a.steps.is_none() {
            cfg.train.steps = 1_000_000_000;
        }
    }
    cfg.validate()
        .map_err(|(k, m)| InputError::new(format!("flags: key `{k}`: {m}")))?;
    let opts = shoal::train::RunOptions {
        device,
        out_root: a.out,
        resume: a.resume,
        quiet: false,
    };
    let summary = shoal::train::run(&cfg, &opts)?;
    println!(
        "trained {} steps in {:.1} s on {}{}",
        summary.steps,
        summary.wall_s,
        summary.device,
        if summary.interrupted {
            " (interrupted, checkpoint written)"
        } else {
            ""
        }
    );
    if summary.evaluated_step != summary.steps {
        println!(
            "evaluated: the checkpoint of step {} (the best on validation; checkpoints/best)",
            summary.evaluated_step
        );
    }
    println!("{}", summary.eval);
    println!("run directory: {}", summary.run_dir.display());
    Ok(())
}

fn bench(
    device: DeviceChoice,
    envs: &[usize],
    secs: f64,
    config: Option<&std::path::Path>,
    json: bool,
    learner: bool,
) -> Result<(), InputError> {
    use shoal::gpu::device::{Opened, open};
    use shoal::learn::td3::LearnerEngine;
    if !(secs.is_finite() && secs > 0.0) {
        return Err(InputError::new(format!("--secs: must be > 0 (got {secs})")));
    }
    let max = shoal::config::MAX_ENVS as usize;
    if let Some(n) = envs.iter().find(|n| **n == 0 || **n > max) {
        return Err(InputError::new(format!(
            "--envs: each batch size must be in [1, {max}] (got {n})"
        )));
    }
    let cfg = Config::resolve(config, &Overrides::default())?;
    // `auto` means what it means everywhere: the hardware GPU if there is one, else the CPU.
    let wgpu = match open(device)? {
        Opened::Wgpu(d) => Some(Opened::Wgpu(d)),
        Opened::Cpu => None,
    };
    let mut rows = Vec::new();
    for &n in envs {
        if let Some(Opened::Wgpu(d)) = &wgpu {
            match shoal::bench::wgsl(&cfg, n, d, secs) {
                Ok(r) => rows.push(r),
                // A batch past a device limit is reported, and the other sizes still run.
                Err(e) => eprintln!("bench: {e}"),
            }
        }
        rows.push(shoal::bench::cpu(&cfg, n, 0, secs)?);
        if !json {
            eprintln!("bench: {n} envs done");
        }
    }
    let mut learners = Vec::new();
    if learner {
        let flex = burn::tensor::Device::flex();
        for batch in [256, 4096] {
            // One learner alone, then the three roles at once (rayon tasks), as training runs
            // them on the CPU path; a wgpu device queues the agents in turn, so it gets one row.
            for engine in [LearnerEngine::Cpu, LearnerEngine::Burn] {
                for agents in [1, 3] {
                    learners.push(shoal::bench::learner(
                        &cfg,
                        &flex,
                        "CPU (flex)",
                        batch,
                        agents,
                        engine,
                        secs,
                    ));
                }
            }
            if let Some(Opened::Wgpu(d)) = &wgpu {
                learners.push(shoal::bench::learner(
                    &cfg,
                    &d.device,
                    &d.name,
                    batch,
                    1,
                    LearnerEngine::Burn,
                    secs,
                ));
            }
        }
    }
    if json {
        let obj = serde_json::json!({
            "machine": machine(),
            "config": "embedded default",
            "results": rows,
            "learner": learners,
        });
        println!("{obj}");
    } else {
        println!("machine: {}", machine());
        print!("{}", shoal::bench::markdown(&rows));
        if learner {
            print!(
                "\nTD3 updates (400/300, obs 9, act 2):\n\n{}",
                shoal::bench::learner_markdown(&learners)
            );
        }
    }
    Ok(())
}

fn machine() -> String {
    let cpu = std::fs::read_to_string("/proc/cpuinfo")
        .ok()
        .and_then(|s| {
            s.lines()
                .find(|l| l.starts_with("model name"))
                .map(|l| l.split(':').nth(1).unwrap_or("").trim().to_string())
        })
        .unwrap_or_else(|| "unknown CPU".into());
    let cores = std::thread::available_parallelism().map_or(1, |n| n.get());
    format!("{cpu}, {cores} cores")
}
