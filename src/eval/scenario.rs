//! Evaluation scenarios: fixed start poses, target and obstacles, optional current, delay and
//! navigation error (a TOML file of `[[scenario]]` tables, README "Scenario files"), and the named
//! registry that reproduces the paper's section 5 (`scenarios/paper.toml`, embedded).
//!
//! A scenario poses every episode of its batch the same way; episodes then differ only through
//! the disturbances' random draws (current, delay, navigation error), keyed by the scenario seed.

use serde::{Deserialize, Serialize};

use crate::config::{Config, FormationConfig};
use crate::error::InputError;
use crate::sim::env::BatchedEnv;
use crate::sim::geometry::wrap_pi;

/// The embedded registry.
pub const REGISTRY: &str = include_str!("../../scenarios/paper.toml");
/// The five-vehicle formation a scenario can ask for (`five_vehicles = true`).
const FIVE_VEHICLES: &str = include_str!("../../configs/five_vehicles.toml");

/// The five-vehicle tree of `configs/five_vehicles.toml` (F1 leads F3, F2 leads F4).
pub fn five_vehicle_formation() -> FormationConfig {
    #[derive(Deserialize)]
    struct F {
        formation: FormationConfig,
    }
    let f: F = toml::from_str(FIVE_VEHICLES).expect("embedded five-vehicle formation");
    f.formation
}

/// A constant-mean current with optional Gauss–Markov variation.
#[derive(Clone, Debug, Serialize, Deserialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct CurrentSpec {
    /// Mean speed, m/s.
    pub speed: f32,
    /// Direction the water flows toward, degrees counter-clockwise from +x.
    pub direction_deg: f32,
    /// Stationary standard deviation of the speed, m/s (0 = constant).
    #[serde(default)]
    pub speed_variation: f32,
    /// Stationary standard deviation of the direction, degrees (0 = constant).
    #[serde(default)]
    pub direction_variation_deg: f32,
}

/// One scenario.
#[derive(Clone, Debug, Serialize, Deserialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct Scenario {
    /// Unique name.
    pub name: String,
    /// What it shows.
    #[serde(default)]
    pub description: String,
    /// Groups it belongs to (`fig9`, `fig11`, ...); `--scenario fig11` runs the whole group.
    #[serde(default)]
    pub tags: Vec<String>,
    /// Episodes (default: `--episodes`).
    pub episodes: Option<u32>,
    /// Seed of the disturbances' draws (default: `--seed`).
    pub seed: Option<u64>,
    /// Leader start `[x, y, heading_deg]` (default: the config's formation start).
    pub leader: Option<[f32; 3]>,
    /// Follower starts `[x, y, heading_deg]`, one per follower (default: the config's starts,
    /// or the desired slots when only `leader` is given).
    pub followers: Option<Vec<[f32; 3]>>,
    /// Target `[x, y]`.
    pub target: [f32; 2],
    /// Obstacles `[x, y, radius]` (default: none).
    #[serde(default)]
    pub obstacles: Vec<[f32; 3]>,
    /// Ocean current (default: none).
    pub current: Option<CurrentSpec>,
    /// Communication delay with the config's Rayleigh law (default: off).
    #[serde(default)]
    pub delay: bool,
    /// Navigation error with the config's Gauss–Markov law (default: off).
    #[serde(default)]
    pub nav_error: bool,
    /// Use the five-vehicle formation of `configs/five_vehicles.toml` (default: false).
    #[serde(default)]
    pub five_vehicles: bool,
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct File {
    scenario: Vec<Scenario>,
}

/// A scenario with every optional field present: the shape a scenario file is checked against.
fn schema() -> toml::Table {
    let example = Scenario {
        name: "x".into(),
        description: String::new(),
        tags: vec!["t".into()],
        episodes: Some(1),
        seed: Some(1),
        leader: Some([0.0; 3]),
        followers: Some(vec![[0.0; 3]]),
        target: [0.0; 2],
        obstacles: vec![[0.0; 3]],
        current: Some(CurrentSpec {
            speed: 0.0,
            direction_deg: 0.0,
            speed_variation: 0.0,
            direction_variation_deg: 0.0,
        }),
        delay: false,
        nav_error: false,
        five_vehicles: false,
    };
    let item = toml::Value::try_from(example).expect("a scenario serialises");
    let mut t = toml::Table::new();
    t.insert("scenario".into(), toml::Value::Array(vec![item]));
    t
}

/// Variable-length lists of a scenario file (everything else of array shape has a fixed length).
const LISTS: [&str; 4] = [
    "scenario",
    "scenario[].tags",
    "scenario[].followers",
    "scenario[].obstacles",
];

/// Parses a scenario file's text; `origin` names it in errors. Every scenario's own fields are
/// checked here (names, counts, finite numbers, the current); what depends on the configuration
/// (the arena, the formation) is checked by [`Scenario::config`].
pub fn parse(text: &str, origin: &str) -> Result<Vec<Scenario>, InputError> {
    let text = crate::config::strip_bom(text);
    let value: toml::Table = text
        .parse()
        .map_err(|e: toml::de::Error| crate::config::toml_error(origin, text, &e))?;
    crate::config::check_shape(&value, &schema(), origin, &LISTS)?;
    let f: File = toml::from_str(text).map_err(|e| crate::config::toml_error(origin, text, &e))?;
    if f.scenario.is_empty() {
        return Err(InputError::new(format!("{origin}: no [[scenario]] tables")));
    }
    for (i, s) in f.scenario.iter().enumerate() {
        if s.name.trim().is_empty() {
            return Err(InputError::new(format!(
                "{origin}: scenario {} (counting from 0): key `name`: must not be empty",
                i
            )));
        }
        if f.scenario[..i].iter().any(|o| o.name == s.name) {
            return Err(InputError::new(format!(
                "{origin}: scenario `{}` is defined twice",
                s.name
            )));
        }
        s.check_fields().map_err(|(key, msg)| {
            InputError::new(format!(
                "{origin}: scenario `{}`: key `{key}`: {msg}",
                s.name
            ))
        })?;
    }
    Ok(f.scenario)
}

/// Reads a scenario file.
pub fn read(path: &std::path::Path) -> Result<Vec<Scenario>, InputError> {
    let origin = path.display().to_string();
    let text = std::fs::read_to_string(path)
        .map_err(|e| InputError::new(format!("{origin}: cannot read scenario file: {e}")))?;
    parse(&text, &origin)
}

/// The registry's scenarios.
pub fn registry() -> Vec<Scenario> {
    parse(REGISTRY, "<embedded scenarios/paper.toml>").expect("embedded registry parses")
}

/// Registry scenarios named `name` or tagged with it (`all` = every one).
pub fn named(name: &str) -> Result<Vec<Scenario>, InputError> {
    let reg = registry();
    let hits: Vec<Scenario> = reg
        .iter()
        .filter(|s| name == "all" || s.name == name || s.tags.iter().any(|t| t == name))
        .cloned()
        .collect();
    if hits.is_empty() {
        let mut names: Vec<String> = reg.iter().map(|s| s.name.clone()).collect();
        let mut tags: Vec<String> = reg.iter().flat_map(|s| s.tags.clone()).collect();
        tags.sort();
        tags.dedup();
        names.extend(tags);
        return Err(InputError::new(format!(
            "--scenario {name}: no such scenario or group (known: all, {})",
            names.join(", ")
        )));
    }
    Ok(hits)
}

impl Scenario {
    /// Checks what the scenario says on its own, before any configuration: `Err((key, message))`
    /// with the key as the file writes it and values as written.
    fn check_fields(&self) -> Result<(), (String, String)> {
        use crate::config::{MAX_EPISODES, range, show};
        if let Some(e) = self.episodes {
            range("episodes", e as f64, 1.0, MAX_EPISODES as f64)?;
        }
        let finite = |key: String, what: &str, x: f32| {
            if x.is_finite() {
                Ok(())
            } else {
                Err((key, format!("{what} is not a finite number (got {x})")))
            }
        };
        let pose = |key: String, p: &[f32; 3]| {
            finite(key.clone(), "x", p[0])?;
            finite(key.clone(), "y", p[1])?;
            finite(key, "the heading", p[2])
        };
        if let Some(l) = &self.leader {
            pose("leader".into(), l)?;
        }
        for (i, f) in self.followers.iter().flatten().enumerate() {
            pose(format!("followers[{i}]"), f)?;
        }
        finite("target".into(), "x", self.target[0])?;
        finite("target".into(), "y", self.target[1])?;
        for (j, o) in self.obstacles.iter().enumerate() {
            let key = format!("obstacles[{j}]");
            finite(key.clone(), "x", o[0])?;
            finite(key.clone(), "y", o[1])?;
            finite(key.clone(), "the radius", o[2])?;
            if o[2] <= 0.0 {
                return Err((key, format!("radius must be > 0 (got {})", o[2])));
            }
        }
        if let Some(c) = &self.current {
            range("current.speed", c.speed as f64, 0.0, 3.0)?;
            range(
                "current.speed_variation",
                c.speed_variation as f64,
                0.0,
                3.0,
            )?;
            range(
                "current.direction_deg",
                c.direction_deg as f64,
                -360.0,
                360.0,
            )?;
            range(
                "current.direction_variation_deg",
                c.direction_variation_deg as f64,
                0.0,
                90.0,
            )?;
            // The process is bounded to mean ± 2σ (`config`): those bounds must be valid too.
            let top = c.speed + (2.0 * c.speed_variation).min(c.speed);
            if top > 3.0 {
                return Err((
                    "current.speed_variation".into(),
                    format!(
                        "with current.speed = {}, a variation of {} lets the speed reach {} m/s (at most 3)",
                        show(c.speed as f64),
                        show(c.speed_variation as f64),
                        show(top as f64)
                    ),
                ));
            }
            if c.direction_deg - 2.0 * c.direction_variation_deg < -360.0 {
                return Err((
                    "current.direction_variation_deg".into(),
                    format!(
                        "current.direction_deg − 2 × this must be at least −360 (got {} and {})",
                        show(c.direction_deg as f64),
                        show(c.direction_variation_deg as f64)
                    ),
                ));
            }
        }
        Ok(())
    }

    /// The configuration its episodes run under: `base` with this scenario's obstacles count,
    /// disturbances and formation.
    pub fn config(&self, base: &Config, origin: &str) -> Result<Config, InputError> {
        self.check_fields().map_err(|(k, m)| {
            InputError::new(format!(
                "{origin}: scenario `{}`: key `{k}`: {m}",
                self.name
            ))
        })?;
        let mut cfg = base.clone();
        if self.five_vehicles {
            cfg.formation = five_vehicle_formation();
        }
        cfg.obstacles.count = self.obstacles.len() as u32;
        cfg.obstacles.count_min = None;
        cfg.obstacles.cluster_fraction = 0.0;
        cfg.obstacles.on_path = 0;
        cfg.env.randomize_start = false;
        if let Some(c) = &self.current {
            cfg.current.enabled = true;
            cfg.current.fraction = 1.0;
            // The process reverts to the middle of its bounds: centre them on the mean, ±2σ.
            let lo = (c.speed - 2.0 * c.speed_variation).max(0.0);
            cfg.current.speed_range = [lo, 2.0 * c.speed - lo];
            cfg.current.direction_range_deg = [
                c.direction_deg - 2.0 * c.direction_variation_deg,
                c.direction_deg + 2.0 * c.direction_variation_deg,
            ];
            cfg.current.speed_sigma = c.speed_variation;
            cfg.current.direction_sigma_deg = c.direction_variation_deg;
        }
        cfg.delay.enabled |= self.delay;
        cfg.nav_error.enabled |= self.nav_error;
        let err = |key: &str, msg: String| {
            InputError::new(format!(
                "{origin}: scenario `{}`: key `{key}`: {msg}",
                self.name
            ))
        };
        cfg.validate().map_err(|(k, m)| err(&k, m))?;
        // Impossible scenarios.
        let size = cfg.env.arena_size;
        let inside = |x: f32, y: f32| (0.0..=size).contains(&x) && (0.0..=size).contains(&y);
        if !inside(self.target[0], self.target[1]) {
            return Err(err(
                "target",
                format!(
                    "({}, {}) is outside the {size} m arena",
                    self.target[0], self.target[1]
                ),
            ));
        }
        let poses = self.poses(&cfg);
        if let Some(f) = &self.followers {
            if f.len() != cfg.num_vehicles() - 1 {
                return Err(err(
                    "followers",
                    format!(
                        "{} start poses for {} followers",
                        f.len(),
                        cfg.num_vehicles() - 1
                    ),
                ));
            }
        }
        let who = |v: usize| {
            if v == 0 {
                "the leader".to_string()
            } else {
                format!("follower {v}")
            }
        };
        let key_of = |v: usize| {
            if v == 0 {
                "leader".to_string()
            } else {
                format!("followers[{}]", v - 1)
            }
        };
        for (v, s) in poses.iter().enumerate() {
            let key = key_of(v);
            if !s.iter().all(|x| x.is_finite()) {
                return Err(err(&key, "the start pose is not finite".into()));
            }
            if !inside(s[0], s[1]) {
                return Err(err(
                    &key,
                    format!("start ({}, {}) is outside the {size} m arena", s[0], s[1]),
                ));
            }
            // Two shells that overlap at the start collide before the first decision.
            let reach = 2.0 * cfg.env.shell_radius;
            for (u, o) in poses[..v].iter().enumerate() {
                let d = ((s[0] - o[0]).powi(2) + (s[1] - o[1]).powi(2)).sqrt();
                if d < reach {
                    return Err(err(
                        &key,
                        format!(
                            "{} starts {d} m from {}, on top of it (AUV shells need {reach} m)",
                            who(v),
                            who(u)
                        ),
                    ));
                }
            }
        }
        let l = poses[0];
        let to_target = ((self.target[0] - l[0]).powi(2) + (self.target[1] - l[1]).powi(2)).sqrt();
        if to_target <= cfg.env.target_radius {
            return Err(err(
                "target",
                format!(
                    "({}, {}) is within the {} m target radius of the leader's start: the episode would end before it begins",
                    self.target[0], self.target[1], cfg.env.target_radius
                ),
            ));
        }
        for (j, o) in self.obstacles.iter().enumerate() {
            let key = format!("obstacles[{j}]");
            // Distance from the centre to the arena square: an obstacle wholly outside it can
            // never be met.
            let gap_x = (-o[0]).max(o[0] - size).max(0.0);
            let gap_y = (-o[1]).max(o[1] - size).max(0.0);
            if (gap_x * gap_x + gap_y * gap_y).sqrt() >= o[2] {
                return Err(err(
                    &key,
                    format!(
                        "obstacle at ({}, {}) r {} lies wholly outside the {size} m arena",
                        o[0], o[1], o[2]
                    ),
                ));
            }
            for (v, s) in poses.iter().enumerate() {
                let d = ((s[0] - o[0]).powi(2) + (s[1] - o[1]).powi(2)).sqrt();
                if d < o[2] + cfg.env.shell_radius {
                    return Err(err(
                        &key,
                        format!(
                            "obstacle at ({}, {}) r {} covers the start of {}",
                            o[0],
                            o[1],
                            o[2],
                            who(v)
                        ),
                    ));
                }
            }
            let d = ((self.target[0] - o[0]).powi(2) + (self.target[1] - o[1]).powi(2)).sqrt();
            if d < o[2] + cfg.env.target_radius {
                return Err(err(&key, "obstacle covers the target".into()));
            }
        }
        Ok(cfg)
    }

    /// Start poses `[x, y, ψ rad]` of every vehicle under `cfg`.
    pub fn poses(&self, cfg: &Config) -> Vec<[f32; 3]> {
        let f = &cfg.formation;
        let n = cfg.num_vehicles();
        let deg = |s: [f32; 3]| [s[0], s[1], wrap_pi(s[2].to_radians())];
        let leader = self.leader.map(deg).unwrap_or([
            f.leader_start[0],
            f.leader_start[1],
            wrap_pi(f.start_heading_deg.to_radians()),
        ]);
        let mut poses = vec![leader];
        for v in 1..n {
            let fc = &f.followers[v - 1];
            let pose = match (&self.followers, self.leader) {
                (Some(list), _) => list.get(v - 1).copied().map(deg).unwrap_or(leader),
                (None, Some(_)) => {
                    // At the desired slot behind its leader.
                    let par: [f32; 3] = poses[fc.leader as usize];
                    let side = match fc.side {
                        crate::config::Side::Left => 1.0,
                        crate::config::Side::Right => -1.0,
                    };
                    let b = par[2] + side * fc.angle_deg.to_radians();
                    [
                        par[0] + fc.distance * b.cos(),
                        par[1] + fc.distance * b.sin(),
                        par[2],
                    ]
                }
                (None, None) => [fc.start[0], fc.start[1], leader[2]],
            };
            poses.push(pose);
        }
        poses
    }

    /// Poses every row of `env` (built from [`Scenario::config`]) as this scenario's start.
    pub fn apply(&self, env: &mut BatchedEnv) {
        let cfg = env.params().cfg.clone();
        let poses = self.poses(&cfg);
        for row in env.rows_mut() {
            for (v, s) in poses.iter().enumerate() {
                row.veh[v] = [s[0], s[1], s[2], 0.0, 0.0, 0.0];
            }
            row.target = self.target;
            row.obstacles.clone_from(&self.obstacles);
        }
        env.refresh_obs();
    }

    /// Whether any random draw acts on its episodes (current, delay, navigation error).
    pub fn disturbed(&self, cfg: &Config) -> bool {
        self.current.is_some()
            || self.delay
            || self.nav_error
            || cfg.current.enabled
            || cfg.delay.enabled
            || cfg.nav_error.enabled
    }

    /// Episodes to run: its own `episodes`, else the command line's for a disturbed scenario,
    /// else one (without disturbances every episode of a scenario is the same).
    pub fn episodes_or(&self, default: usize, cfg: &Config) -> usize {
        match self.episodes {
            Some(e) => e as usize,
            None if self.disturbed(cfg) => default,
            None => 1,
        }
    }
}
