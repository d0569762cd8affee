//! `trainer eval` and what it stands on: metric definitions and intervals, scenario files and the
//! paper's registry (bad and impossible scenarios are one-line errors), the classical baseline
//! flying real episodes, policies surviving export and load bit for bit, the five-vehicle tree on
//! three-role policies, and figures that are valid PNG and SVG with labelled axes.

use std::path::{Path, PathBuf};

use burn::tensor::{Device, Tensor, TensorData};
use shoal::config::Config;
use shoal::config::Td3Config;
use shoal::eval::scenario::{self, Scenario};
use shoal::eval::{Controller, EpisodeRecord, Request, metrics, run, wilson};
use shoal::learn::policy::{Policy, PolicyMeta, export, load, role_dims};
use shoal::learn::td3::Mlp;
use shoal::sim::env::event;

mod common;
use common::{TempDir, assert_input_error, first_run, stderr, trainer};

fn rec(events: u32, length: u32, path: f64, form: (f64, f64, u64)) -> EpisodeRecord {
    EpisodeRecord {
        events,
        length,
        returns: vec![(0, -1.0), (1, -2.0), (2, -3.0)],
        path_m: path,
        effort: (2.0, 4),
        rudder_change: (30.0, 4),
        formation: form,
    }
}

#[test]
fn metrics_follow_their_documented_definitions() {
    let recs = vec![
        rec(event::REACHED, 200, 100.0, (4.0, 4.0, 4)),
        rec(event::REACHED, 400, 300.0, (0.0, 0.0, 4)),
        // Reached, but a follower hit an obstacle on the way: not a success.
        rec(
            event::REACHED | event::OBSTACLE_COLLISION,
            100,
            50.0,
            (0.0, 0.0, 0),
        ),
        rec(event::AUV_COLLISION, 50, 20.0, (0.0, 0.0, 0)),
        rec(event::TIME_LIMIT, 800, 400.0, (0.0, 0.0, 0)),
    ];
    let m = metrics(&recs, 0.5);
    assert_eq!(m.episodes, 5);
    assert!((m.success_rate.value - 0.4).abs() < 1e-12);
    assert!((m.collision_rate.value - 0.4).abs() < 1e-12);
    assert!((m.obstacle_collision_rate.value - 0.2).abs() < 1e-12);
    assert!((m.auv_collision_rate.value - 0.2).abs() < 1e-12);
    assert!((m.timeout_rate.value - 0.2).abs() < 1e-12);
    // Time and path over successful episodes only: (100 + 200) s / 2, (100 + 300) m / 2.
    assert!((m.mean_time_to_target_s.value - 150.0).abs() < 1e-9);
    assert!((m.mean_path_length_m.value - 200.0).abs() < 1e-9);
    // Pooled RMS over the 8 post-form-up decisions: sqrt(4 / 8) m.
    assert!((m.formation_dist_rmse_m.value - 0.5f64.sqrt()).abs() < 1e-9);
    assert!((m.mean_control_effort.value - 0.5).abs() < 1e-12);
    // 30° of rudder travel over 4 decisions of 0.5 s: 7.5° per decision, 15 °/s.
    assert!((m.mean_rudder_rate_deg_s.value - 15.0).abs() < 1e-9);
    assert_eq!(m.mean_return, [-1.0, -2.0, -3.0]);
    for (lo, hi, x) in [
        (
            m.success_rate.ci95[0],
            m.success_rate.ci95[1],
            m.success_rate.value,
        ),
        (
            m.formation_dist_rmse_m.ci95[0],
            m.formation_dist_rmse_m.ci95[1],
            m.formation_dist_rmse_m.value,
        ),
    ] {
        assert!(lo <= x && x <= hi, "{lo} <= {x} <= {hi}");
    }
}

#[test]
fn wilson_intervals_cover_the_rate_and_shrink_with_episodes() {
    let a = wilson(0, 20);
    assert_eq!(a[0], 0.0);
    assert!(a[1] > 0.1 && a[1] < 0.2, "{a:?}");
    let small = wilson(50, 100);
    let big = wilson(5000, 10000);
    assert!(small[0] < 0.5 && small[1] > 0.5);
    assert!(big[1] - big[0] < 0.2 * (small[1] - small[0]));
    // Known value: 95 % Wilson interval of 8/10 is [0.490, 0.943].
    let w = wilson(8, 10);
    assert!(
        (w[0] - 0.4902).abs() < 1e-3 && (w[1] - 0.9433).abs() < 1e-3,
        "{w:?}"
    );
}

#[test]
fn the_registry_reproduces_the_papers_figures_and_every_scenario_is_possible() {
    let reg = scenario::registry();
    let base = Config::default();
    for s in &reg {
        s.config(&base, "registry")
            .unwrap_or_else(|e| panic!("{}: {e}", s.name));
    }
    for (group, n) in [
        ("fig9", 2),
        ("fig10", 2),
        ("fig11", 4),
        ("fig15", 2),
        ("fig17", 2),
        ("fig19", 1),
        ("five_vehicles", 2),
    ] {
        assert_eq!(scenario::named(group).unwrap().len(), n, "{group}");
    }
    // Fig 11's scenario 4: two obstacles closer together than the formation is wide.
    let s4 = &scenario::named("obstacles_4").unwrap()[0];
    let (a, b) = (s4.obstacles[0], s4.obstacles[1]);
    let gap = ((a[0] - b[0]).powi(2) + (a[1] - b[1]).powi(2)).sqrt() - a[2] - b[2];
    let width = 2.0 * 25.0 * (150f32.to_radians()).sin();
    assert!(gap < width, "gap {gap} m, formation {width} m");
    let e = scenario::named("fig99").unwrap_err().to_string();
    assert!(e.contains("fig11") && e.contains("free_q1"), "{e}");
}

#[test]
fn scenario_files_reject_unknown_keys_and_impossible_scenes() {
    let dir = TempDir::new("eval-scen");
    let w = |name: &str, text: &str| {
        let p = dir.join(name);
        std::fs::write(&p, text).unwrap();
        p.display().to_string()
    };
    let typo = w(
        "typo.toml",
        "[[scenario]]\nname = \"a\"\ntarget = [250.0, 450.0]\nobstacle = [[1.0, 2.0, 3.0]]\n",
    );
    let o = trainer(&["eval", "--baseline", "--scenarios", &typo]);
    assert_input_error(
        &o,
        &[
            "typo.toml",
            "obstacle",
            "unknown key `scenario[0].obstacle`",
        ],
    );
    let on_start = w(
        "on_start.toml",
        "[[scenario]]\nname = \"blocked\"\ntarget = [250.0, 450.0]\nobstacles = [[250.0, 255.0, 8.0]]\n",
    );
    let o = trainer(&["eval", "--baseline", "--scenarios", &on_start]);
    assert_input_error(&o, &["on_start.toml", "blocked", "obstacles[0]", "leader"]);
    let outside = w(
        "outside.toml",
        "[[scenario]]\nname = \"far\"\ntarget = [250.0, 650.0]\n",
    );
    let o = trainer(&["eval", "--baseline", "--scenarios", &outside]);
    assert_input_error(&o, &["outside.toml", "far", "target", "outside"]);
    let o = trainer(&["eval", "--baseline", "--scenario", "nope"]);
    assert_input_error(&o, &["--scenario nope", "fig11"]);
    let o = trainer(&["eval", "--policy", dir.to_str().unwrap()]);
    assert_input_error(&o, &["not a policy folder"]);
}

#[test]
fn baseline_flies_obstacle_free_scenarios_to_the_target_in_formation() {
    let cfg = Config::default();
    for name in ["free_q1", "free_q2", "obstacles_2"] {
        let s = &scenario::named(name).unwrap()[0];
        let req = Request {
            cfg: &cfg,
            episodes: 1,
            seed: 1,
            scenario: Some(s),
            record: 1,
            wgsl: None,
        };
        let (recs, traces) = run(&req, &mut Controller::Baseline).unwrap();
        let m = metrics(&recs, 0.5);
        assert_eq!(
            m.success_rate.value, 1.0,
            "{name}: events {:#x}",
            recs[0].events
        );
        assert!(m.formation_dist_rmse_m.value < 3.0, "{name}: {m}");
        // The trace starts where the scenario says and ends near the target.
        let tr = &traces[0];
        assert_eq!(tr.veh[0][0][0], 250.0);
        let last = tr.veh.last().unwrap()[0];
        let d = ((last[0] - s.target[0]).powi(2) + (last[1] - s.target[1]).powi(2)).sqrt();
        assert!(d < 6.0, "{name}: ended {d} m from the target");
    }
}

#[test]
fn baseline_beats_doing_nothing_on_random_episodes() {
    // Random targets on the arena edge, six obstacles, two on the path (the training distribution).
    let cfg = Config::default();
    let req = Request {
        cfg: &cfg,
        episodes: 256,
        seed: 7,
        scenario: None,
        record: 0,
        wgsl: None,
    };
    let (recs, _) = run(&req, &mut Controller::Baseline).unwrap();
    let m = metrics(&recs, 0.5);
    assert!(m.success_rate.value > 0.6, "{m}");
    assert!(m.obstacle_collision_rate.value < 0.1, "{m}");
}

/// The baseline keeps the margin its gains were tuned with: a recipe that widens the reward's
/// `d_safe` (as approach 2's shipped one does) leaves its actions unchanged, and its own
/// `Gains::margin` still moves them.
#[test]
fn baseline_keeps_its_own_margin_whatever_the_rewards_d_safe() {
    use shoal::eval::baseline::Baseline;
    use shoal::sim::env::BatchedEnv;
    let mut cfg = Config::default();
    cfg.approach = shoal::config::Approach::LeaderSenses;
    // Actions over 150 decisions of 32 episodes, the baseline flying them, `margin` its own.
    let fly = |cfg: &Config, margin: f32| {
        let mut env = BatchedEnv::new(cfg, 32, 1).unwrap();
        let mut b = Baseline::new(32, cfg.num_vehicles());
        b.gains.margin = margin;
        let mut all = Vec::new();
        for _ in 0..150 {
            let a = b.act(&env);
            env.step(&a);
            all.extend(a);
        }
        all
    };
    let tuned = fly(&cfg, 5.0);
    let mut wide = cfg.clone();
    wide.reward.d_safe = 10.0;
    assert_eq!(fly(&wide, 5.0), tuned);
    assert_ne!(fly(&cfg, 10.0), tuned);
}

fn random_policy(cfg: &Config, device: &Device) -> Policy {
    let dims = role_dims(cfg);
    Policy {
        actors: dims
            .iter()
            .map(|d| Mlp::new(*d, 2, cfg.train.td3.hidden, device))
            .collect(),
        meta: PolicyMeta {
            steps: 7,
            wall_s: 1.5,
            device: "test".into(),
            seed: 3,
            source: "tests/evaluation.rs".into(),
            provenance: None,
            config: cfg.clone(),
        },
        dir: PathBuf::from("memory"),
    }
}

#[test]
fn exported_policies_load_back_and_act_identically() {
    let device = Device::flex();
    let mut cfg = Config::default();
    cfg.train.td3 = Td3Config {
        hidden: [32, 16],
        ..Td3Config::default()
    };
    let p = random_policy(&cfg, &device);
    let dir = TempDir::new("eval-export");
    export(&p, &dir).unwrap();
    for f in [
        "leader.safetensors",
        "left.safetensors",
        "right.safetensors",
        "metadata.toml",
    ] {
        assert!(dir.join(f).exists(), "{f}");
    }
    let q = load(&dir, &device).unwrap();
    assert_eq!(q.meta, p.meta);
    let dims = role_dims(&cfg);
    for r in 0..3 {
        let x: Vec<f32> = (0..5 * dims[r]).map(|i| (i as f32 * 0.37).sin()).collect();
        let t = || Tensor::<2>::from_data(TensorData::new(x.clone(), [5, dims[r]]), &device);
        let a = p.act(r, t()).into_data().try_to_vec::<f32>().unwrap();
        let b = q.act(r, t()).into_data().try_to_vec::<f32>().unwrap();
        assert_eq!(a, b, "role {r}");
    }
    // A truncated actor file is one clear error naming it.
    std::fs::write(dir.join("left.safetensors"), b"not a safetensors file").unwrap();
    let e = load(&dir, &device).err().expect("must fail").to_string();
    assert!(e.contains("left.safetensors"), "{e}");
}

#[test]
fn five_vehicles_fly_on_the_three_role_policies() {
    let device = Device::flex();
    let cfg = Config::default();
    let p = random_policy(&cfg, &device);
    let s = &scenario::named("five_free").unwrap()[0];
    let req = Request {
        cfg: &cfg,
        episodes: 2,
        seed: 1,
        scenario: Some(s),
        record: 1,
        wgsl: None,
    };
    let (recs, traces) = run(&req, &mut Controller::Policy(&p, device)).unwrap();
    let roles: Vec<usize> = recs[0].returns.iter().map(|r| r.0).collect();
    assert_eq!(
        roles,
        vec![0, 1, 2, 1, 2],
        "F3 uses the left policy, F4 the right"
    );
    assert_eq!(traces[0].veh[0].len(), 5);
    assert_eq!(traces[0].formation_error[0].len(), 4);
}

#[test]
fn eval_json_is_one_object_with_the_documented_names() {
    let o = trainer(&["eval", "--baseline", "--episodes", "32", "--json"]);
    assert!(o.status.success(), "{}", stderr(&o));
    let out = String::from_utf8(o.stdout).unwrap();
    assert_eq!(out.trim_end().lines().count(), 1, "{out}");
    let v: serde_json::Value = serde_json::from_str(&out).unwrap();
    for k in [
        "success_rate",
        "collision_rate",
        "obstacle_collision_rate",
        "auv_collision_rate",
        "timeout_rate",
        "formation_dist_rmse_m",
        "formation_angle_rmse_deg",
        "mean_time_to_target_s",
        "mean_path_length_m",
        "mean_control_effort",
        "mean_rudder_rate_deg_s",
        "episodes",
        "success_rate_ci95",
    ] {
        assert!(v.get(k).is_some(), "{k} missing: {out}");
    }
    assert_eq!(v["episodes"], 32);
}

fn png_size(bytes: &[u8]) -> (u32, u32) {
    assert_eq!(&bytes[..8], b"\x89PNG\r\n\x1a\n");
    assert_eq!(&bytes[12..16], b"IHDR");
    let be = |i: usize| u32::from_be_bytes(bytes[i..i + 4].try_into().unwrap());
    (be(16), be(20))
}

/// Every chunk's CRC, and the image data inflating to `h` filtered rows of `w` RGB pixels.
fn check_png(bytes: &[u8]) -> Vec<u8> {
    let (w, h) = png_size(bytes);
    let mut i = 8;
    let mut idat = Vec::new();
    while i < bytes.len() {
        let len = u32::from_be_bytes(bytes[i..i + 4].try_into().unwrap()) as usize;
        let body = &bytes[i + 4..i + 8 + len];
        let crc = u32::from_be_bytes(bytes[i + 8 + len..i + 12 + len].try_into().unwrap());
        assert_eq!(shoal::report::plot::crc32(body), crc, "chunk CRC");
        if &body[..4] == b"IDAT" {
            idat.extend_from_slice(&body[4..]);
        }
        i += 12 + len;
    }
    let raw = miniz_oxide::inflate::decompress_to_vec_zlib(&idat).expect("zlib");
    assert_eq!(raw.len(), (h * (1 + 3 * w)) as usize);
    raw
}

#[test]
fn eval_plots_write_labelled_png_and_svg_figures() {
    let dir = TempDir::new("eval-plots");
    let o = trainer(&[
        "eval",
        "--baseline",
        "--scenario",
        "delay_nav",
        "--episodes",
        "4",
        "--plots",
        dir.to_str().unwrap(),
    ]);
    assert!(o.status.success(), "{}", stderr(&o));
    for kind in ["trajectory", "states", "nav_error"] {
        let stem: &Path = &dir.join(format!("delay_nav_baseline_{kind}"));
        let png = std::fs::read(stem.with_extension("png")).unwrap();
        let raw = check_png(&png);
        let dark = raw.iter().filter(|b| **b < 100).count();
        assert!(dark > 1000, "{kind}: the image is nearly blank");
        let svg = std::fs::read_to_string(stem.with_extension("svg")).unwrap();
        assert!(svg.starts_with("<svg") && svg.trim_end().ends_with("</svg>"));
        for label in [">L", ">F1", ">F2", "time, s"] {
            assert!(svg.contains(label), "{kind}: `{label}` missing");
        }
    }
    let svg = std::fs::read_to_string(dir.join("delay_nav_baseline_trajectory.svg")).unwrap();
    assert!(
        svg.contains("x (east), m") && svg.contains("stroke-dasharray"),
        "nominal dashed"
    );
    let csv = std::fs::read_to_string(dir.join("delay_nav_baseline_trace.csv")).unwrap();
    assert!(csv.starts_with("t,L_x,L_y"));
}

#[test]
fn scenario_poses_every_row_and_keeps_its_obstacles() {
    let cfg = Config::default();
    let s = Scenario {
        leader: Some([100.0, 100.0, 0.0]),
        obstacles: vec![[200.0, 100.0, 10.0]],
        ..scenario::named("free_q1").unwrap()[0].clone()
    };
    let scfg = s.config(&cfg, "test").unwrap();
    let mut env = shoal::sim::env::BatchedEnv::new(&scfg, 3, 1).unwrap();
    s.apply(&mut env);
    for row in env.rows() {
        assert_eq!(row.veh[0][..3], [100.0, 100.0, 0.0]);
        // Followers at their slots: 25 m at ±150° from the leader's heading.
        let f1 = row.veh[1];
        let d = ((f1[0] - 100.0).powi(2) + (f1[1] - 100.0).powi(2)).sqrt();
        assert!((d - 25.0).abs() < 1e-3 && f1[1] > 100.0, "F1 {f1:?}");
        assert_eq!(row.obstacles, vec![[200.0, 100.0, 10.0]]);
        assert_eq!(row.target, s.target);
    }
}

#[test]
fn a_run_exports_to_a_policy_folder_that_eval_and_plot_accept() {
    let dir = TempDir::new("eval-flow");
    let cfg = dir.join("tiny.toml");
    std::fs::write(
        &cfg,
        "envs = 4\nobservation = \"extended\"\n[env]\nmax_steps = 40\n[train]\nsteps = 60\nlearning_starts = 100\nlog_every = 20\neval_episodes = 4\n[train.td3]\nhidden = [16, 16]\nbatch_size = 32\n",
    )
    .unwrap();
    let runs = dir.join("runs");
    let o = trainer(&[
        "train",
        "--config",
        cfg.to_str().unwrap(),
        "--device",
        "cpu",
        "--out",
        runs.to_str().unwrap(),
    ]);
    assert!(o.status.success(), "{}", stderr(&o));
    let run_dir = first_run(&runs);
    let summary: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(run_dir.join("summary.json")).unwrap())
            .unwrap();
    assert_eq!(summary["steps"], 60);
    let pol = dir.join("policy");
    let o = trainer(&[
        "export",
        "--run",
        run_dir.to_str().unwrap(),
        "--out",
        pol.to_str().unwrap(),
    ]);
    assert!(o.status.success(), "{}", stderr(&o));
    let meta = std::fs::read_to_string(pol.join("metadata.toml")).unwrap();
    assert!(
        meta.contains("steps = 60") && meta.contains("[config]"),
        "{meta}"
    );
    let curve = std::fs::read_to_string(pol.join("metrics.csv")).unwrap();
    assert_eq!(
        curve.lines().count(),
        1 + 3,
        "header + rows at steps 20, 40, 60"
    );
    // The exported folder and the run directory evaluate to the same numbers.
    let eval = |p: &Path| {
        let o = trainer(&[
            "eval",
            "--policy",
            p.to_str().unwrap(),
            "--episodes",
            "8",
            "--current",
            "--json",
        ]);
        assert!(o.status.success(), "{}", stderr(&o));
        let v: serde_json::Value = serde_json::from_slice(&o.stdout).unwrap();
        assert_eq!(v["disturbances"]["current"], true);
        v["success_rate"].clone()
    };
    assert_eq!(eval(&pol), eval(&run_dir));
    let o = trainer(&["plot", "--run", run_dir.to_str().unwrap()]);
    assert!(o.status.success(), "{}", stderr(&o));
    check_png(&std::fs::read(run_dir.join("training.png")).unwrap());
    let svg = std::fs::read_to_string(run_dir.join("training.svg")).unwrap();
    assert!(svg.contains("Episodic return, F1 (left)") && svg.contains("running mean"));
    // A policy trained for approach 1 asked to run approach 2 is an input error.
    let o = trainer(&["eval", "--policy", pol.to_str().unwrap(), "--approach", "2"]);
    assert_input_error(&o, &["approach 1"]);
    let o = trainer(&["eval", "--policy", pol.to_str().unwrap(), "--baseline"]);
    assert_input_error(&o, &["--policy and --baseline"]);
    let o = trainer(&["plot", "--run", dir.to_str().unwrap()]);
    assert_input_error(&o, &["metrics.csv"]);
}

/// Both shipped policies load and fly: approach 1 measured 98.5 % over 1 000 episodes and
/// approach 2 84.0 % (docs/RESULTS.md); 128 episodes leave room for chance.
#[test]
fn the_shipped_policies_load_and_fly_the_formation() {
    for (approach, bar) in [(1u8, 0.85), (2, 0.7)] {
        shipped_policy_flies(approach, bar);
    }
}

fn shipped_policy_flies(approach: u8, bar: f64) {
    let approach = shoal::config::Approach::from_number(approach as i64).unwrap();
    let dir = shoal::learn::policy::shipped_dir(approach);
    let device = Device::flex();
    let p = load(&dir, &device).unwrap();
    assert_eq!(p.meta.config.approach, approach);
    assert!(
        p.meta.steps > 0 && p.meta.wall_s > 0.0,
        "{:?}",
        p.meta.steps
    );
    let req = Request {
        cfg: &p.meta.config,
        episodes: 128,
        seed: 99,
        scenario: None,
        record: 0,
        wgsl: None,
    };
    let (recs, _) = run(&req, &mut Controller::Policy(&p, device)).unwrap();
    let m = metrics(&recs, 0.5);
    assert!(m.success_rate.value > bar, "approach {approach}: {m}");
    assert!(
        m.formation_dist_rmse_m.value < 8.0,
        "approach {approach}: {m}"
    );
}

#[test]
fn a_scenario_current_is_centred_on_its_mean_and_switches_the_disturbances_on() {
    let cfg = Config::default();
    let s = &scenario::named("current_1").unwrap()[0];
    let c = s.config(&cfg, "registry").unwrap();
    assert!(c.current.enabled && !c.delay.enabled);
    // The Gauss–Markov process reverts to the middle of its bounds: that must be the mean.
    let mid = 0.5 * (c.current.speed_range[0] + c.current.speed_range[1]);
    assert!((mid - 0.2).abs() < 1e-6, "{:?}", c.current.speed_range);
    let dmid = 0.5 * (c.current.direction_range_deg[0] + c.current.direction_range_deg[1]);
    // The paper's 120° clockwise from north: −30° counter-clockwise from east (MODEL.md).
    assert!(
        (dmid - (-30.0)).abs() < 1e-4,
        "{:?}",
        c.current.direction_range_deg
    );
    let d = &scenario::named("delay_nav").unwrap()[0];
    let c = d.config(&cfg, "registry").unwrap();
    assert!(c.delay.enabled && c.nav_error.enabled && !c.current.enabled);
    // Without disturbances a scenario runs once; with them, as many episodes as asked.
    let free = &scenario::named("free_q1").unwrap()[0];
    assert_eq!(free.episodes_or(500, &cfg), 1);
    let mut noisy = cfg.clone();
    noisy.nav_error.enabled = true;
    assert_eq!(free.episodes_or(500, &noisy), 500);
    assert_eq!(d.episodes_or(500, &cfg), 100, "its own `episodes`");
}

#[test]
fn shipped_recipes_are_the_configs_the_shipped_policies_were_trained_with() {
    let root = Path::new(env!("CARGO_MANIFEST_DIR"));
    for a in [1, 2] {
        let recipe =
            Config::from_file(&root.join(format!("configs/shipped_approach{a}.toml"))).unwrap();
        let mut trained =
            shoal::learn::policy::read_meta(&root.join(format!("policies/approach{a}")))
                .unwrap()
                .config;
        // What the command line sets (approach 1 is one stage of the main job's CPU recipe,
        // current included), and the evaluation after training, which the policy never sees
        // (approach 1, shipped 2026-12-18, trained with `train.eval_episodes = 0` and was
        // evaluated by scripts/main_job_results.sh).
        trained.seed = recipe.seed;
        trained.train.eval_episodes = recipe.train.eval_episodes;
        trained.train.steps = recipe.train.steps;
        trained.train.minutes = recipe.train.minutes;
        assert_eq!(recipe, trained, "configs/shipped_approach{a}.toml");
    }
}

#[test]
fn export_writes_onnx_and_torch_layout_actors_with_a_contract_matching_the_observation() {
    let dir = TempDir::new("eval-deploy");
    let root = std::path::Path::new(env!("CARGO_MANIFEST_DIR"));
    let policy = root.join("policies/approach2");
    for format in ["onnx", "safetensors-torch"] {
        let out = dir.join(format);
        let o = trainer(&[
            "export",
            "--run",
            policy.to_str().unwrap(),
            "--out",
            out.to_str().unwrap(),
            "--format",
            format,
        ]);
        assert!(o.status.success(), "{}", stderr(&o));
        let contract: serde_json::Value =
            serde_json::from_str(&std::fs::read_to_string(out.join("contract.json")).unwrap())
                .unwrap();
        let cfg = shoal::learn::policy::read_meta(&policy).unwrap().config;
        for (r, role) in shoal::config::ROLES.iter().enumerate() {
            let v = (0..cfg.num_vehicles())
                .find(|v| shoal::config::role_of(&cfg, *v) == r)
                .unwrap();
            let c = &contract["roles"][role];
            assert_eq!(
                c["observation_size"],
                shoal::sim::env::obs_dim(&cfg, v) as u64
            );
            assert_eq!(
                c["observation"].as_array().unwrap().len(),
                shoal::sim::env::obs_dim(&cfg, v)
            );
            let file = if format == "onnx" {
                format!("{role}.onnx")
            } else {
                format!("{role}.torch.safetensors")
            };
            let bytes = std::fs::read(out.join(&file)).unwrap();
            if format == "onnx" {
                // The graph names its ops and the opset is in the model (ONNX's protobuf).
                for op in [&b"Gemm"[..], b"Relu", b"Tanh"] {
                    assert!(bytes.windows(op.len()).any(|w| w == op), "{file}");
                }
            } else {
                let hl = u64::from_le_bytes(bytes[..8].try_into().unwrap()) as usize;
                let h: serde_json::Value = serde_json::from_slice(&bytes[8..8 + hl]).unwrap();
                assert_eq!(
                    h["l1.weight"]["shape"][1],
                    shoal::sim::env::obs_dim(&cfg, v) as u64
                );
            }
        }
    }
    let o = trainer(&[
        "export",
        "--run",
        policy.to_str().unwrap(),
        "--out",
        "/tmp/x",
        "--format",
        "tflite",
    ]);
    assert_input_error(&o, &["--format", "onnx"]);
    // A bad --parity is refused before anything is written.
    let untouched = dir.join("untouched");
    let o = trainer(&[
        "export",
        "--run",
        policy.to_str().unwrap(),
        "--out",
        untouched.to_str().unwrap(),
        "--format",
        "onnx",
        "--parity",
        "0",
    ]);
    assert_input_error(&o, &["--parity", "[1, 1000000]"]);
    assert!(!untouched.exists(), "nothing written");
}

#[test]
fn eval_animate_writes_a_gif_per_scenario() {
    let dir = TempDir::new("eval-animate");
    let o = trainer(&[
        "eval",
        "--baseline",
        "--scenario",
        "fig10",
        "--animate",
        dir.to_str().unwrap(),
    ]);
    assert!(o.status.success(), "{}", stderr(&o));
    let names: Vec<String> = shoal::eval::scenario::named("fig10")
        .unwrap()
        .iter()
        .map(|s| format!("{}_baseline.gif", s.name))
        .collect();
    for n in &names {
        let bytes = std::fs::read(dir.join(n)).unwrap_or_else(|e| panic!("{n}: {e}"));
        assert_eq!(&bytes[..6], b"GIF89a", "{n}");
        let page = std::fs::read_to_string(dir.join(n.replace(".gif", ".html"))).unwrap();
        assert!(
            page.starts_with("<!doctype html>") && page.contains("const S = {"),
            "{n}"
        );
    }
    assert_eq!(
        std::fs::read_dir(dir.path()).unwrap().count(),
        2 * names.len(),
        "a GIF and a page per scenario"
    );
}

/// The HTML replay in a real headless browser (Debian's chromium): the page's script runs, jumps
/// to the time in the URL and draws it, and a screenshot comes out. Without chromium it prints
/// SKIPPED and passes, unless `SHOAL_REQUIRE_BROWSER_TESTS=1` (CI installs chromium and sets it).
#[test]
fn the_html_replay_draws_in_a_headless_browser() {
    let chromium = ["/usr/bin/chromium", "/usr/bin/chromium-browser"]
        .into_iter()
        .find(|p| std::path::Path::new(p).exists());
    let Some(chromium) = chromium else {
        assert!(
            std::env::var_os("SHOAL_REQUIRE_BROWSER_TESTS").is_none(),
            "SHOAL_REQUIRE_BROWSER_TESTS is set but no chromium is installed"
        );
        eprintln!("SKIPPED the_html_replay_draws_in_a_headless_browser: no chromium");
        return;
    };
    let dir = TempDir::new("eval-html");
    let o = trainer(&[
        "eval",
        "--baseline",
        "--scenario",
        "free_q1",
        "--animate",
        dir.to_str().unwrap(),
    ]);
    assert!(o.status.success(), "{}", stderr(&o));
    let page = dir.join("free_q1_baseline.html");
    let url = format!("file://{}#t=20", page.display());
    let browser = |extra: &[&str]| {
        let profile = dir.join(format!("profile{}", extra.len()));
        std::process::Command::new(chromium)
            .args(["--headless", "--no-sandbox", "--disable-gpu"])
            .arg(format!("--user-data-dir={}", profile.display()))
            .args(extra)
            .arg(&url)
            .output()
            .unwrap()
    };
    let dom = browser(&["--virtual-time-budget=3000", "--dump-dom"]);
    let dom = String::from_utf8_lossy(&dom.stdout);
    let status = dom
        .split("<div id=\"status\">")
        .nth(1)
        .and_then(|s| s.split('<').next())
        .unwrap_or_default();
    assert!(
        status.starts_with("drew frame 40 of "),
        "status: {status:?}"
    );
    let shot = dir.join("replay.png");
    let o = browser(&[
        "--window-size=700,760",
        &format!("--screenshot={}", shot.display()),
    ]);
    let png = std::fs::read(&shot).unwrap_or_else(|e| {
        panic!(
            "no screenshot ({e}): {}",
            String::from_utf8_lossy(&o.stderr)
        )
    });
    assert_eq!(&png[1..4], b"PNG");
    assert!(
        png.len() > 5000,
        "a blank page is smaller: {} bytes",
        png.len()
    );
}
