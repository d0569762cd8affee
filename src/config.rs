//! The run configuration: one `Config` with every default in its `impl Default` (each documented
//! with its unit), loaded from TOML with `#[serde(default, deny_unknown_fields)]`, validated into
//! errors that name the file, the key and the allowed range.
//!
//! `configs/default.toml` is tested equal to `Config::default()`; [`EMBEDDED_DEFAULT`] is that file,
//! compiled in, so the binary runs with no file at all.

use std::path::Path;

use serde::{Deserialize, Serialize};

use crate::error::InputError;

/// `configs/default.toml`, compiled in.
pub const EMBEDDED_DEFAULT: &str = include_str!("../configs/default.toml");

/// `configs/main_cpu.toml`, compiled in: what the main job trains when its device is the CPU.
pub const EMBEDDED_MAIN_CPU: &str = include_str!("../configs/main_cpu.toml");

/// Upper bound on vehicles in one formation (the WGSL kernels use fixed-size arrays).
pub const MAX_VEHICLES: usize = 16;
/// Upper bound on obstacles per episode.
pub const MAX_OBSTACLES: usize = 64;
/// Upper bound on `envs` (and `trainer bench --envs`).
pub const MAX_ENVS: u32 = 1 << 20;
/// Upper bound on `train.replay_size`, rows per agent; what fits is checked against the memory
/// available (`crate::memory`).
pub const MAX_REPLAY: u64 = 100_000_000;
/// Upper bound on each of `train.td3.hidden`.
pub const MAX_HIDDEN: usize = 4096;
/// Upper bound on `train.td3.batch_size`.
pub const MAX_BATCH: usize = 65_536;
/// Upper bound on episodes of one evaluation (`--episodes`, a scenario's `episodes`,
/// `train.eval_episodes`).
pub const MAX_EPISODES: u32 = 1_000_000;

/// The three learner roles, in agent order.
pub const ROLES: [&str; 3] = ["leader", "left", "right"];

/// The role (agent index) of vehicle `v`.
pub fn role_of(cfg: &Config, v: usize) -> usize {
    match v {
        0 => 0,
        _ => match cfg.formation.followers[v - 1].side {
            Side::Left => 1,
            Side::Right => 2,
        },
    }
}

/// Upper bound on sonar slots (a fixed array in the WGSL twin).
pub const MAX_SLOTS: usize = 8;

/// Names of the reward terms, in the order of the `terms` arrays (the `reward/<name>` metrics).
pub const TERMS: [&str; NUM_TERMS] = [
    "target",
    "obstacle",
    "collision_avoid",
    "thrust",
    "rudder",
    "distance",
    "angle",
    "goal",
    "failure",
    "speed",
    "rudder_change",
];
/// Number of reward terms.
pub const NUM_TERMS: usize = 11;

/// Weights of the reward terms and the safety margin (the paper gives no values; see MODEL.md).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct RewardConfig {
    /// `w_A`, weight of the leader's heading-to-target term `−|λ_LG − ψ_L|` (eq. 11), 1/rad (default: 1.0)
    pub w_target: f32,
    /// `w_OA`, weight of the obstacle term (eq. 12 or 13), 1/m (default: 0.2)
    pub w_obstacle: f32,
    /// `w_CA`, weight of the AUV–AUV term (eq. 14), 1/m (default: 0.2)
    pub w_collision_avoid: f32,
    /// `w_E1`, weight of `−|X_prop| / X_max` (eq. 15) (default: 0.05)
    pub w_thrust: f32,
    /// `w_E2`, weight of `−|δ_r| / δ_max` (eq. 15) (default: 0.05)
    pub w_rudder: f32,
    /// `w_Fd`, weight of the follower's scaled distance error (eq. 17) (default: 1.0)
    pub w_distance: f32,
    /// `w_FA`, weight of the follower's angle error (eq. 18), 1/rad (default: 1.0)
    pub w_angle: f32,
    /// Bonus to the leader on reaching the target (not in the paper) (default: 50.0)
    pub w_goal: f32,
    /// Penalty to a vehicle that collides or leaves the arena (not in the paper) (default: 50.0)
    pub w_failure: f32,
    /// `d_safe`, the safety margin beyond the shell (eqs 12–14), m (default: 5.0)
    pub d_safe: f32,
    /// Weight of the leader's speed term `−|V_L − V_d| / V_d` (not in the paper: without it the
    /// leader may outrun its followers, which cannot then keep formation) (default: 0.5)
    pub w_speed: f32,
    /// Weight of `−|δ_r(t) − δ_r(t−1)| / (2 δ_max)`, the change of the rudder command since the
    /// vehicle's previous decision (0 at an episode's first, from a centred rudder); not in the
    /// paper, against rudder chatter (MODEL.md) (default: 0.0)
    pub w_rudder_change: f32,
    /// Share of its direct followers' formation error a vehicle with followers also receives: its
    /// `distance` and `angle` terms add `formation_share` × the mean of those followers' terms
    /// (the leader's are otherwise 0). Not in the paper: eq. 16 leaves the leader's course, which
    /// sets the followers' bearing errors, free of the formation (MODEL.md) (default: 0.0)
    pub formation_share: f32,
    /// Gain of a follower's formation terms in clear water: while no obstacle's surface is within
    /// the detection range `r_det` of the follower, its own `distance` and `angle` terms (eqs
    /// 17–18) are multiplied by `1 + clear_water_gain`. Not in the paper: it asks for a tight
    /// formation where nothing forces a follower off its slot and leaves the weights of eqs 17–18
    /// unchanged near obstacles, where a follower must be free to steer round them (MODEL.md)
    /// (default: 0.0)
    pub clear_water_gain: f32,
    /// Bonus for a follower's bearing on its slot in clear water: while no obstacle's surface is
    /// within `r_det` of the follower (as for `clear_water_gain`), its `angle` term (eq. 18)
    /// gains `angle_bonus · max(0, 1 − |λ − λ_d| / angle_bonus_width_deg)`, in the term's own
    /// units (rad; the weighted reward gains `w_angle` times it). Not in the paper: a positive
    /// tent that sharpens eq. 18 within a few degrees of the slot and adds nothing farther away,
    /// so a follower far off its slot sees the paper's reward (MODEL.md) (default: 0.0)
    pub angle_bonus: f32,
    /// Half-width of the `angle_bonus` tent, degrees (default: 5.0)
    pub angle_bonus_width_deg: f32,
    /// Share of another vehicle's failure a vehicle with followers receives: when some vehicle
    /// of the formation collides or leaves the arena, every vehicle that leads followers (the
    /// leader; F1 and F2 in the five-vehicle tree) and did not fail itself gets `−failure_share`
    /// in its `failure` term (a vehicle that failed gets −1 as always). Not in the paper, whose
    /// eq. 16 leaves approach 2's leader — the only vehicle that senses the obstacles — free of
    /// its blind followers' collisions (MODEL.md) (default: 0.0)
    pub failure_share: f32,
    /// Gain of the slot-speed excess in the speed term of a vehicle with followers: each direct
    /// follower's slot (`d_desired` at `λ_desired` from the vehicle's heading) moves with the
    /// vehicle's velocity plus its yaw rate times the slot's offset, and a follower that holds it
    /// must fly that velocity less the current through the water; where that speed leaves the
    /// follower's steady speed range (the straight-line speeds at the ends of the thrust range,
    /// 1.36–2.83 m/s for the paper's REMUS), the vehicle's `speed` term gains `−slot_speed ×`
    /// the mean excess over its direct followers `/ V_d`. Not in the paper: a turn tighter or
    /// faster than the formation can follow costs the vehicle that makes it, not only its
    /// followers (MODEL.md) (default: 0.0)
    pub slot_speed: f32,
    /// The safety margin of the AUV–AUV term alone (eq. 14), m: its radius becomes
    /// `2 (r_A + d_safe_auv)`, the obstacles' terms keep `d_safe`. Not in the paper, which has one
    /// `d_safe` for both: a shorter AUV–AUV radius with a heavier `w_collision_avoid` pushes apart
    /// only vehicles about to touch, not a formation closing up (MODEL.md) (default: `d_safe`)
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub d_safe_auv: Option<f32>,
    /// The leader's safety margin in its obstacle term (eq. 12 in approach 1, eq. 13 in approach
    /// 2), m: its radius becomes `r_A + d_safe_leader + r_ob` (approach 2: `r_cir + …`), every
    /// other vehicle's keeps `d_safe`. Not in the paper: approach 1's leader passes an obstacle
    /// with room for itself only, so a follower 12.5 m beside its track must leave its slot to
    /// pass; a margin that adds the formation's half-width keeps the slots clear (MODEL.md)
    /// (default: `d_safe`)
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub d_safe_leader: Option<f32>,
}

impl Default for RewardConfig {
    fn default() -> Self {
        RewardConfig {
            w_target: 1.0,
            w_obstacle: 0.2,
            w_collision_avoid: 0.2,
            w_thrust: 0.05,
            w_rudder: 0.05,
            w_distance: 1.0,
            w_angle: 1.0,
            w_goal: 50.0,
            w_failure: 50.0,
            d_safe: 5.0,
            w_speed: 0.5,
            w_rudder_change: 0.0,
            formation_share: 0.0,
            clear_water_gain: 0.0,
            angle_bonus: 0.0,
            angle_bonus_width_deg: 5.0,
            failure_share: 0.0,
            slot_speed: 0.0,
            d_safe_auv: None,
            d_safe_leader: None,
        }
    }
}

impl RewardConfig {
    /// The leader's obstacle margin: `d_safe_leader`, else `d_safe`.
    pub fn leader_margin(&self) -> f32 {
        self.d_safe_leader.unwrap_or(self.d_safe)
    }

    /// The AUV–AUV term's safety margin: `d_safe_auv`, else `d_safe`.
    pub fn auv_margin(&self) -> f32 {
        self.d_safe_auv.unwrap_or(self.d_safe)
    }

    /// The weights in [`TERMS`] order.
    pub fn weights(&self) -> [f32; NUM_TERMS] {
        [
            self.w_target,
            self.w_obstacle,
            self.w_collision_avoid,
            self.w_thrust,
            self.w_rudder,
            self.w_distance,
            self.w_angle,
            self.w_goal,
            self.w_failure,
            self.w_speed,
            self.w_rudder_change,
        ]
    }
}

/// Named coefficient sets.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Preset {
    /// Table 2 exactly, plus `Y_ṙ = 1.93` (absent from Table 2; the value of the paper's source).
    Paper,
    /// Table 2 with Prestero's cross-flow drag `Y_v|v| = −1310 kg/m` (Table 2's −1.31 looks like a
    /// unit slip of this value).
    Prestero,
}

impl Preset {
    /// Lower-case name as used on the command line and in config files.
    pub fn name(self) -> &'static str {
        match self {
            Preset::Paper => "paper",
            Preset::Prestero => "prestero",
        }
    }
}

/// The paper's two obstacle-avoidance approaches, written `1` and `2` in config files, on the
/// command line and in outputs.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub enum Approach {
    /// Approach 1 (§5.2): every AUV senses obstacles and learns to avoid them (eq. 12).
    AllSense,
    /// Approach 2 (§5.3): only the leader senses; its reward keeps the formation's circumcircle
    /// clear of obstacles (eq. 13).
    LeaderSenses,
}

impl Approach {
    /// Its number in the paper.
    pub fn number(self) -> u8 {
        match self {
            Approach::AllSense => 1,
            Approach::LeaderSenses => 2,
        }
    }

    /// The approach numbered `n`; the error says what is allowed.
    pub fn from_number(n: i64) -> Result<Approach, String> {
        match n {
            1 => Ok(Approach::AllSense),
            2 => Ok(Approach::LeaderSenses),
            _ => Err(format!("must be in [1, 2] (got {n})")),
        }
    }
}

impl std::fmt::Display for Approach {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(f, "{}", self.number())
    }
}

impl std::str::FromStr for Approach {
    type Err = String;
    fn from_str(s: &str) -> Result<Approach, String> {
        let n: i64 = s
            .trim()
            .parse()
            .map_err(|_| format!("must be 1 or 2 (got `{s}`)"))?;
        Approach::from_number(n)
    }
}

impl Serialize for Approach {
    fn serialize<S: serde::Serializer>(&self, s: S) -> Result<S::Ok, S::Error> {
        s.serialize_u8(self.number())
    }
}

impl<'de> Deserialize<'de> for Approach {
    fn deserialize<D: serde::Deserializer<'de>>(d: D) -> Result<Approach, D::Error> {
        struct V;
        impl serde::de::Visitor<'_> for V {
            type Value = Approach;
            fn expecting(&self, f: &mut std::fmt::Formatter) -> std::fmt::Result {
                f.write_str("the approach, 1 or 2")
            }
            fn visit_i64<E: serde::de::Error>(self, n: i64) -> Result<Approach, E> {
                Approach::from_number(n).map_err(E::custom)
            }
            fn visit_u64<E: serde::de::Error>(self, n: u64) -> Result<Approach, E> {
                Approach::from_number(n.min(i64::MAX as u64) as i64).map_err(E::custom)
            }
        }
        d.deserialize_i64(V)
    }
}

/// Which observation the agents get.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum ObservationKind {
    /// Eqs 8 and 9 exactly.
    Paper,
    /// Eqs 8–9 plus each sonar slot's bearing (sin, cos), the follower's own sway and yaw rate and
    /// heading difference, and in approach 2 the formation circumcircle in the leader's frame.
    Extended,
}

/// One group of the extended observation's additions (MODEL.md, "Observations"); `extended_parts`
/// picks which of them `observation = "extended"` adds, to measure what each is worth.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum ObsPart {
    /// Each sensing vehicle's sonar slots' bearings (sin, cos) beside their scaled distances.
    ObstacleBearings,
    /// Each follower's own sway speed and yaw rate.
    OwnRates,
    /// Each follower's heading difference `wrap(ψ_parent − ψ)`.
    HeadingDifference,
    /// Approach 2's leader: the formation's circumcircle in the leader's frame.
    Circumcircle,
    /// Every vehicle: the nearest edge of the arena (the operating area's geofence) from its
    /// measured pose — the distance scaled by `env.geofence_range` and clipped to 1, and the edge's
    /// bearing (sin, cos). Not among the default parts: name it in `extended_parts`.
    Geofence,
    /// Every vehicle: the nearest other vehicle within `env.neighbour_range` (acoustic ranging:
    /// true relative position) — the distance scaled as a sonar slot, `(d − R)/R ∈ [-1, 0]`,
    /// 0 when none is in range, and its bearing (sin, cos), 0 when none. Not among the
    /// default parts: name it in `extended_parts`.
    Neighbours,
    /// Approach 2's followers: the obstacle nearest to the follower among those inside the
    /// leader's sonar range, relayed by the leader (true relative geometry, as for the sonar) —
    /// `(d_surface − r_det)/r_det ∈ [-1, 0]` and its centre's bearing (sin, cos), zeros when none
    /// of the leader's obstacles lies within `r_det` of the follower. Adds nothing in approach 1
    /// (every follower senses). Not among the default parts: name it in `extended_parts`.
    RelayedObstacle,
    /// Every follower: its parent's yaw rate `r` (rad/s, unscaled, as `own_rates`) from the same
    /// delayed message that carries the parent's heading and speed — the turn the follower's slot
    /// is about to swing through. Not among the default parts: name it in `extended_parts`.
    ParentRate,
    /// The leader: each of its direct followers' formation errors as that follower's eq. 9
    /// gives them, `(d − d_desired)/d_desired` and `wrap(λ − λ_desired)`, from the leader's own
    /// measured pose and the follower's delayed message, followers in index order — what
    /// `reward.formation_share` pays the leader for. Followers add nothing (so a follower that
    /// leads others in a deeper tree keeps its role's observation). Not among the default parts:
    /// name it in `extended_parts`.
    Followers,
    /// Every vehicle: the rudder it applied last in its previous decision, `δ_r / δ_max` in
    /// [-1, 1] (0 at an episode's first decision) — the `δ_r(t−1)` of `reward.w_rudder_change`,
    /// which the policy cannot see otherwise; for a turn-limited vehicle its rate loop's last
    /// rudder. Always last. Not among the default parts: name it in `extended_parts`.
    OwnRudder,
}

impl ObsPart {
    /// The parts `observation = "extended"` holds when `extended_parts` is not given.
    pub const DEFAULT: [ObsPart; 4] = [
        ObsPart::ObstacleBearings,
        ObsPart::OwnRates,
        ObsPart::HeadingDifference,
        ObsPart::Circumcircle,
    ];

    /// Every part, in the order the observation holds them.
    pub const ALL: [ObsPart; 10] = [
        ObsPart::ObstacleBearings,
        ObsPart::OwnRates,
        ObsPart::HeadingDifference,
        ObsPart::Circumcircle,
        ObsPart::Geofence,
        ObsPart::Neighbours,
        ObsPart::RelayedObstacle,
        ObsPart::ParentRate,
        ObsPart::Followers,
        ObsPart::OwnRudder,
    ];

    /// Its bit in [`Config::obs_parts`] (the WGSL kernel's `params.extended`).
    pub fn bit(self) -> u32 {
        match self {
            ObsPart::ObstacleBearings => 1,
            ObsPart::OwnRates => 2,
            ObsPart::HeadingDifference => 4,
            ObsPart::Circumcircle => 8,
            ObsPart::Geofence => 16,
            ObsPart::Neighbours => 32,
            ObsPart::RelayedObstacle => 64,
            ObsPart::ParentRate => 128,
            ObsPart::Followers => 256,
            ObsPart::OwnRudder => 512,
        }
    }
}

/// What breaks the ties of validation success among the qualified checkpoints within
/// `train.validate_success_margin` of the best (`train::validate`).
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum TieBreak {
    /// The formation angle RMS of `train.validate_clear_episodes` clear-water episodes (no ties
    /// broken while that is 0).
    #[default]
    ClearAngle,
    /// The formation angle RMS of the validation episodes themselves (no extra episodes).
    Angle,
}

/// Which of a learner's actors acts when the policy is evaluated, validated and exported.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum EvalActor {
    /// TD3's target actor: the Polyak average (`td3.tau` per actor update) of the online one.
    #[default]
    Target,
    /// The online actor, the one that explores.
    Online,
}

impl EvalActor {
    /// Its checkpoint file (`actor_target.bpk`, `actor.bpk`).
    pub fn file(self) -> &'static str {
        match self {
            EvalActor::Target => "actor_target.bpk",
            EvalActor::Online => "actor.bpk",
        }
    }
}

/// Which side of its leader a follower flies on.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Side {
    /// Port; desired formation angle is `+angle_deg` (counter-clockwise from the leader's heading).
    Left,
    /// Starboard; desired formation angle is `−angle_deg`.
    Right,
}

/// The whole configuration of a run.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct Config {
    /// Run seed: every random draw is keyed by it (default: 0)
    pub seed: u64,
    /// Obstacle-avoidance approach of the paper, 1 or 2 (default: 1)
    pub approach: Approach,
    /// Observation variant, `paper` or `extended` (default: "paper")
    pub observation: ObservationKind,
    /// With `observation = "extended"`: which of its additions it holds, any of
    /// `obstacle_bearings`, `own_rates`, `heading_difference`, `circumcircle`, `geofence`,
    /// `neighbours`, `relayed_obstacle`, `parent_rate`, `followers`, `own_rudder` (default: the first four)
    #[serde(skip_serializing_if = "Option::is_none")]
    pub extended_parts: Option<Vec<ObsPart>>,
    /// Number of formations stepped together (default: 4096)
    pub envs: u32,
    /// Vehicle model.
    pub vehicle: VehicleConfig,
    /// Arena, episode and sensing.
    pub env: EnvConfig,
    /// Random obstacle placement.
    pub obstacles: ObstacleConfig,
    /// The formation tree and its start poses.
    pub formation: FormationConfig,
    /// Reward weights.
    pub reward: RewardConfig,
    /// Ocean current (§5.4).
    pub current: CurrentConfig,
    /// Communication delay (§5.5).
    pub delay: DelayConfig,
    /// Navigation error (§5.5).
    pub nav_error: NavErrorConfig,
    /// Training (`trainer train`).
    pub train: TrainConfig,
}

impl Default for Config {
    fn default() -> Self {
        Config {
            seed: 0,
            approach: Approach::AllSense,
            observation: ObservationKind::Paper,
            extended_parts: None,
            envs: 4096,
            vehicle: VehicleConfig::default(),
            env: EnvConfig::default(),
            obstacles: ObstacleConfig::default(),
            formation: FormationConfig::default(),
            reward: RewardConfig::default(),
            current: CurrentConfig::default(),
            delay: DelayConfig::default(),
            nav_error: NavErrorConfig::default(),
            train: TrainConfig::default(),
        }
    }
}

/// Training loop settings; the defaults are the paper's Table 3 (`configs/parallel.toml` is the
/// massively parallel preset).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct TrainConfig {
    /// Batched environment steps to train for (default: 20000)
    pub steps: u64,
    /// Wall-clock limit in minutes, 0 = none (default: 0.0)
    pub minutes: f64,
    /// Transitions per agent collected with uniformly random actions before learning (default: 10000)
    pub learning_starts: u64,
    /// Updates of every agent per batched environment step (default: 1)
    pub updates_per_step: u32,
    /// Replay capacity per agent, transitions (default: 1000000)
    pub replay_size: u64,
    /// OU mean reversion α_OU (default: 0.15)
    pub ou_alpha: f32,
    /// OU mean μ_OU (default: 0.0)
    pub ou_mu: f32,
    /// OU scale σ_OU of the first environment row ("exploration variance 0.1") (default: 0.1)
    pub ou_sigma: f32,
    /// OU scale of the last row; rows in between are spaced evenly (per-environment noise scales);
    /// equal to `ou_sigma` for one scale (default: 0.1)
    pub ou_sigma_max: f32,
    /// Steps between metric rows and progress lines (default: 100)
    pub log_every: u64,
    /// Steps between checkpoints (default: 5000)
    pub checkpoint_every: u64,
    /// Episodes of the deterministic policy evaluated at the end (default: 256)
    pub eval_episodes: u32,
    /// Episodes of the deterministic validation at every checkpoint (validation seed: run seed +
    /// 500 009), logged in `validation.csv`; `checkpoints/best` names the best checkpoint, which
    /// the final evaluation, `trainer eval` and `trainer export` of the run use; 0 = none
    /// (default: 0)
    pub validate_episodes: u32,
    /// A checkpoint counts as best only with a validation formation distance RMS within this, m
    /// (success alone would pick followers that never form up; `train::validate`) (default: 3.0)
    pub validate_max_dist_rmse: f32,
    /// Episodes in clear water (no obstacles, current, delay or navigation error; starts and
    /// targets by the run's own law, as `trainer eval --set obstacles.count=0 …` runs them) of
    /// the deterministic validation at every checkpoint, on the validation seed; their formation
    /// angle RMS (`clear_angle_rmse_deg` in `validation.csv`) breaks the ties of validation
    /// success: among the qualified checkpoints within `validate_success_margin` of the best
    /// success, the lowest clear-water angle is best (`train::validate`, MODEL.md); 0 = the rule
    /// on success alone (default: 0)
    pub validate_clear_episodes: u32,
    /// How far below the best validation success (a rate, 0.01 = one point) a checkpoint still
    /// counts as tied, where `validate_tie_break` breaks ties (default: 0.01)
    pub validate_success_margin: f32,
    /// What breaks the ties within `validate_success_margin`: "clear_angle" (the clear-water
    /// episodes' angle; only with `validate_clear_episodes > 0`) or "angle" (the validation
    /// episodes' own formation angle RMS; not in the paper, MODEL.md) (default: "clear_angle")
    pub validate_tie_break: TieBreak,
    /// Which actor the validation, the final evaluation, `trainer eval`/`export` of the run and
    /// `Policy.load` use: "target" (the Polyak-averaged one; steadier, RESULTS) or "online"
    /// (default: "target")
    pub eval_actor: EvalActor,
    /// Curriculum (paper §5.3): episodes have no obstacles until this batched step (default: 0)
    pub obstacles_from_step: u64,
    /// A ramp of `reward.formation_share` over batched steps `[from, to]`: 0 before `from`,
    /// rising linearly (in steps of 1 % of the ramp) to the configured share at `to`, the share
    /// itself after; `[0, 0]` = the share throughout. Not in the paper: a leader paid for its
    /// followers' formation from the first step learns its own task late (RESULTS.md, "The
    /// followers' share, ramped") (default: [0, 0])
    pub formation_share_ramp: [u64; 2],
    /// A ramp of `reward.slot_speed` over batched steps `[from, to]`, as `formation_share_ramp`
    /// ramps the share; `[0, 0]` = the gain throughout. Not in the paper: charged from the first
    /// step, while exploration noise turns the leader at random, the leader learns to fly at its
    /// slowest (RESULTS.md, "The slot's speed") (default: [0, 0])
    pub slot_speed_ramp: [u64; 2],
    /// Environments (the first ones) driven by the classical baseline instead of the policy, so
    /// the replay holds demonstrations throughout; CPU path only; not in the paper (default: 0)
    pub guide_envs: u32,
    /// Treat subnormal floats as zero on the CPU learner's threads (x86-64 FTZ/DAZ, AArch64 FZ;
    /// `learn::subnormal`): on Intel cores each operation on one costs a microcode assist, and
    /// C51 critics' far-atom probabilities and Adam's second moments fall there; false = IEEE
    /// subnormals (default: true)
    pub flush_subnormals: bool,
    /// The learner's hyper-parameters.
    pub td3: Td3Config,
}

impl Default for TrainConfig {
    fn default() -> Self {
        TrainConfig {
            steps: 20_000,
            minutes: 0.0,
            learning_starts: 10_000,
            updates_per_step: 1,
            replay_size: 1_000_000,
            ou_alpha: 0.15,
            ou_mu: 0.0,
            ou_sigma: 0.1,
            ou_sigma_max: 0.1,
            log_every: 100,
            checkpoint_every: 5000,
            eval_episodes: 256,
            validate_episodes: 0,
            validate_max_dist_rmse: 3.0,
            validate_clear_episodes: 0,
            validate_success_margin: 0.01,
            validate_tie_break: TieBreak::ClearAngle,
            eval_actor: EvalActor::Target,
            obstacles_from_step: 0,
            formation_share_ramp: [0, 0],
            slot_speed_ramp: [0, 0],
            guide_envs: 0,
            flush_subnormals: true,
            td3: Td3Config::default(),
        }
    }
}

/// Hyper-parameters of one learner (Table 3 defaults).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct Td3Config {
    /// Hidden layer widths (default: [400, 300])
    pub hidden: [usize; 2],
    /// Actor learning rate (default: 1e-3)
    pub actor_lr: f64,
    /// Critic learning rate (default: 1e-4)
    pub critic_lr: f64,
    /// Discount γ (default: 0.99)
    pub gamma: f32,
    /// Polyak factor τ of the target update (default: 0.005)
    pub tau: f32,
    /// Critic updates per actor and target update (default: 2)
    pub policy_delay: u32,
    /// Standard deviation of the target-policy smoothing noise (default: 0.2)
    pub target_noise: f32,
    /// Clip of the target-policy smoothing noise (default: 0.5)
    pub noise_clip: f32,
    /// Mini-batch size (default: 256)
    pub batch_size: usize,
    /// Weight of a behaviour-cloning term on demonstration rows in the actor loss, TD3+BC style
    /// (the Q term is then normalised by its mean magnitude); 0 = plain TD3 (default: 0.0)
    pub bc_weight: f32,
    /// Steps summed into each replayed return before bootstrapping (`learn::nstep`); 1 = the
    /// one-step TD3 of the paper (default: 1)
    pub n_step: u32,
    /// Layer normalisation (no learned gain or bias) after each hidden linear layer of the
    /// critics, before the ReLU; the actor is unchanged (default: false)
    pub critic_layer_norm: bool,
    /// Standardise each observation element by its mean and standard deviation over the warm-up
    /// transitions, measured when learning begins and then fixed; folded into the deployed actor
    /// (`learn::obs_norm`; MODEL.md) (default: false)
    pub obs_norm: bool,
    /// Atoms of a distributional (C51) critic: each critic outputs a categorical distribution of
    /// the return over this many evenly spaced values in `[critic_v_min, critic_v_max]`, trained
    /// by cross-entropy against the projected target distribution (`learn::td3::dist`; MODEL.md);
    /// 0 = the paper's scalar critics (default: 0)
    pub critic_atoms: u32,
    /// Smallest return on the distributional critics' support; targets below it count as it (default: -300.0)
    pub critic_v_min: f32,
    /// Largest return on the distributional critics' support (default: 50.0)
    pub critic_v_max: f32,
}

impl Default for Td3Config {
    fn default() -> Self {
        Td3Config {
            hidden: [400, 300],
            actor_lr: 1e-3,
            critic_lr: 1e-4,
            gamma: 0.99,
            tau: 0.005,
            policy_delay: 2,
            target_noise: 0.2,
            noise_clip: 0.5,
            batch_size: 256,
            bc_weight: 0.0,
            n_step: 1,
            critic_layer_norm: false,
            obs_norm: false,
            critic_atoms: 0,
            critic_v_min: -300.0,
            critic_v_max: 50.0,
        }
    }
}

/// Vehicle model and integration.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct VehicleConfig {
    /// Coefficient set, `paper` (Table 2 + Y_ṙ = 1.93) or `prestero` (Y_v|v| = −1310) (default: "paper")
    pub preset: Preset,
    /// RK4 integration step, s (default: 0.1)
    pub dt: f32,
    /// Centre of gravity ahead of the centre of buoyancy, m (default: 0.0)
    pub x_g: f32,
    /// Centre of gravity to starboard of the centre of buoyancy, m (default: 0.0)
    pub y_g: f32,
}

impl Default for VehicleConfig {
    fn default() -> Self {
        VehicleConfig {
            preset: Preset::Paper,
            dt: 0.1,
            x_g: 0.0,
            y_g: 0.0,
        }
    }
}

/// Arena, episode timing, sensing and termination.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct EnvConfig {
    /// Time between decisions, s; a whole number of integration steps (default: 0.5)
    pub decision_interval: f32,
    /// Decisions per episode before truncation (default: 800, i.e. 400 s)
    pub max_steps: u32,
    /// Side of the square arena, m (default: 500.0)
    pub arena_size: f32,
    /// Radius of the target circle, m (default: 3.0)
    pub target_radius: f32,
    /// Radius of each AUV's collision shell, m (default: 0.5)
    pub shell_radius: f32,
    /// Sonar detection range `r_det`, m of surface distance (default: 40.0)
    pub detection_range: f32,
    /// Obstacle slots in the observation, nearest first (default: 3)
    pub obstacle_slots: u32,
    /// Whether a collision ends the episode (default: true)
    pub collision_ends_episode: bool,
    /// Desired formation speed `V_d`, m/s (default: 1.5)
    pub desired_speed: f32,
    /// Randomise start poses each episode instead of the configured ones (default: false)
    pub randomize_start: bool,
    /// With `randomize_start`: each follower starts within ± this of its slot on both axes, m (default: 5.0)
    pub start_jitter: f32,
    /// With `randomize_start`: the share of episodes whose followers start within
    /// ± `displaced_jitter` of their slots instead of ± `start_jitter` (default: 0.0)
    pub displaced_fraction: f32,
    /// With `displaced_fraction`: the displaced followers' start box, ± m on both axes (default: 40.0)
    pub displaced_jitter: f32,
    /// With the extended part `geofence`: the distance to the arena's edge at which its reading
    /// saturates, m (default: 100.0)
    pub geofence_range: f32,
    /// With the extended part `neighbours`: the range within which a vehicle senses the nearest
    /// other vehicle, m of centre distance (default: 20.0)
    pub neighbour_range: f32,
    /// The fastest turn of a vehicle with followers (the leader; F1 and F2 in the five-vehicle
    /// tree), deg/s; 0 = none. With a limit, that vehicle's rudder action becomes a yaw-rate
    /// command, `r_cmd = −a_δ · leader_turn_limit` (positive still turns it clockwise), which a
    /// fixed yaw-rate loop turns into rudder at every integration step
    /// (`vehicle::rate_loop_rudder`). Not in the paper: a follower on the outer slot of a leader
    /// flying 2 m/s must outrun the REMUS's 2.83 m/s in any turn faster than about 2.9°/s, so a
    /// formation can only hold its angle through turns its slowest follower can fly (MODEL.md,
    /// "The leader's turn limit") (default: 0.0)
    pub leader_turn_limit: f32,
    /// With `leader_turn_limit`: the limit, deg/s, with an obstacle's surface at the vehicle; it
    /// opens linearly from `leader_turn_limit` as the nearest obstacle's surface comes within
    /// `leader_turn_near_range`. 0 = no opening; else at least `leader_turn_limit` (MODEL.md, "The
    /// turn limit opened near obstacles") (default: 0.0)
    pub leader_turn_limit_near: f32,
    /// With `leader_turn_limit_near`: the obstacle surface distance, m, at which the limit starts
    /// to open; at most `detection_range`, so the vehicle's sonar sees what opens it (default: 20.0)
    pub leader_turn_near_range: f32,
}

impl Default for EnvConfig {
    fn default() -> Self {
        EnvConfig {
            decision_interval: 0.5,
            max_steps: 800,
            arena_size: 500.0,
            target_radius: 3.0,
            shell_radius: 0.5,
            detection_range: 40.0,
            obstacle_slots: 3,
            collision_ends_episode: true,
            desired_speed: 1.5,
            randomize_start: false,
            start_jitter: 5.0,
            displaced_fraction: 0.0,
            displaced_jitter: 40.0,
            geofence_range: 100.0,
            neighbour_range: 20.0,
            leader_turn_limit: 0.0,
            leader_turn_limit_near: 0.0,
            leader_turn_near_range: 20.0,
        }
    }
}

/// Random obstacles, drawn anew each episode.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct ObstacleConfig {
    /// Obstacles per episode (default: 6)
    pub count: u32,
    /// Smallest obstacle radius, m (default: 14.0)
    pub radius_min: f32,
    /// Largest obstacle radius, m (default: 14.0)
    pub radius_max: f32,
    /// How many of them lie near the straight line from the leader's start to the target (default: 2)
    pub on_path: u32,
    /// Largest sideways offset of an on-path obstacle from that line, m (default: 30.0)
    pub path_lateral: f32,
    /// Free water kept between an obstacle's surface and every start position and the target, m (default: 10.0)
    pub clearance: f32,
    /// Fewest obstacles per episode: each episode draws its count uniformly from
    /// `[count_min, count]`; the on-path ones are placed first (default: count)
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub count_min: Option<u32>,
    /// Chance that an off-path obstacle is placed beside the one before it (a cluster, with a gap
    /// of `cluster_gap` between their surfaces) instead of anywhere in the arena (default: 0.0)
    pub cluster_fraction: f32,
    /// Bounds `[min, max]` of the water between the surfaces of clustered obstacles, m (default: [4.0, 20.0])
    pub cluster_gap: [f32; 2],
}

impl ObstacleConfig {
    /// The fewest obstacles an episode has (`count_min`, else `count`).
    pub fn min_count(&self) -> u32 {
        self.count_min.unwrap_or(self.count)
    }
}

impl Default for ObstacleConfig {
    fn default() -> Self {
        ObstacleConfig {
            count: 6,
            radius_min: 14.0,
            radius_max: 14.0,
            on_path: 2,
            path_lateral: 30.0,
            clearance: 10.0,
            count_min: None,
            cluster_fraction: 0.0,
            cluster_gap: [4.0, 20.0],
        }
    }
}

/// The formation tree: the leader (vehicle 0) and followers 1..n, each following an earlier vehicle.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct FormationConfig {
    /// Leader start position `[x, y]`, m (default: [250.0, 250.0])
    pub leader_start: [f32; 2],
    /// Common start heading, degrees counter-clockwise from +x; 90 = +y, which puts the paper's F1
    /// left and F2 right of the leader (default: 90.0)
    pub start_heading_deg: f32,
    /// The followers, vehicle 1 first (default: the paper's F1 left and F2 right of the leader)
    pub followers: Vec<FollowerConfig>,
}

impl Default for FormationConfig {
    fn default() -> Self {
        FormationConfig {
            leader_start: [250.0, 250.0],
            start_heading_deg: 90.0,
            followers: vec![
                FollowerConfig::default(),
                FollowerConfig {
                    side: Side::Right,
                    start: [280.0, 220.0],
                    ..FollowerConfig::default()
                },
            ],
        }
    }
}

/// One follower of the formation tree.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct FollowerConfig {
    /// Index of the vehicle it follows: 0 = the leader, i = follower i (must be earlier) (default: 0)
    pub leader: u32,
    /// `left` (port) or `right` (starboard) of its leader (default: "left")
    pub side: Side,
    /// Desired distance to its leader `d_desired`, m (default: 25.0)
    pub distance: f32,
    /// Magnitude of the desired formation angle `λ_desired`, degrees from the leader's heading (default: 150.0)
    pub angle_deg: f32,
    /// Start position `[x, y]`, m (default: [220.0, 220.0])
    pub start: [f32; 2],
}

impl Default for FollowerConfig {
    fn default() -> Self {
        FollowerConfig {
            leader: 0,
            side: Side::Left,
            distance: 25.0,
            angle_deg: 150.0,
            start: [220.0, 220.0],
        }
    }
}

impl FollowerConfig {
    /// Signed desired formation angle, rad (positive to the left).
    pub fn desired_angle(&self) -> f32 {
        let a = self.angle_deg.to_radians();
        match self.side {
            Side::Left => a,
            Side::Right => -a,
        }
    }
}

/// Ocean current: speed and direction each a bounded first-order Gauss–Markov process.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct CurrentConfig {
    /// Whether the current acts (default: false; the paper trains without it)
    pub enabled: bool,
    /// Speed bounds `[min, max]`, m/s (default: [0.0, 0.3])
    pub speed_range: [f32; 2],
    /// Direction bounds `[min, max]` the current flows toward, degrees counter-clockwise from +x;
    /// the default is the paper's 80–140° read as Fossen's β_c, clockwise from north (MODEL.md)
    /// (default: [-50.0, 10.0])
    pub direction_range_deg: [f32; 2],
    /// Correlation time of both processes, s (default: 60.0)
    pub time_constant: f32,
    /// Stationary standard deviation of the speed before clamping, m/s (default: 0.05)
    pub speed_sigma: f32,
    /// Stationary standard deviation of the direction before clamping, degrees (default: 10.0)
    pub direction_sigma_deg: f32,
    /// With `enabled`: the share of episodes that have a current, each episode drawn at its reset;
    /// the others are still water (default: 1.0)
    pub fraction: f32,
}

impl Default for CurrentConfig {
    fn default() -> Self {
        CurrentConfig {
            enabled: false,
            speed_range: [0.0, 0.3],
            direction_range_deg: [-50.0, 10.0],
            time_constant: 60.0,
            speed_sigma: 0.05,
            direction_sigma_deg: 10.0,
            fraction: 1.0,
        }
    }
}

/// Communication delay on every leader → follower link (and follower → leader in approach 2).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct DelayConfig {
    /// Whether messages are delayed (default: false)
    pub enabled: bool,
    /// Mode of the Rayleigh law of the delay, s (default: 0.1)
    pub mode: f32,
    /// Truncation of the law; also the depth of the state history, s (default: 1.2)
    pub max: f32,
}

impl Default for DelayConfig {
    fn default() -> Self {
        DelayConfig {
            enabled: false,
            mode: 0.1,
            max: 1.2,
        }
    }
}

/// Navigation error on the measured x, y and ψ (first-order Gauss–Markov).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct NavErrorConfig {
    /// Whether measurements carry the error (default: false)
    pub enabled: bool,
    /// Stationary standard deviation of the x and y errors, m (default: 1.0)
    pub sigma_xy: f32,
    /// Stationary standard deviation of the heading error, degrees (default: 2.0)
    pub sigma_psi_deg: f32,
    /// Correlation time, s (default: 20.0)
    pub time_constant: f32,
}

impl Default for NavErrorConfig {
    fn default() -> Self {
        NavErrorConfig {
            enabled: false,
            sigma_xy: 1.0,
            sigma_psi_deg: 2.0,
            time_constant: 20.0,
        }
    }
}

impl Config {
    /// Parses TOML text; `origin` names the source in error messages.
    pub fn from_toml(text: &str, origin: &str) -> Result<Config, InputError> {
        let cfg = Config::from_toml_unchecked(text, origin)?;
        cfg.validate()
            .map_err(|(key, msg)| InputError::new(format!("{origin}: key `{key}`: {msg}")))?;
        Ok(cfg)
    }

    /// Parses TOML text with every key's shape and type checked, but not the ranges and the
    /// relations between keys ([`Config::validate`]): the step of [`Config::with_sets`] that
    /// applies one override of several.
    fn from_toml_unchecked(text: &str, origin: &str) -> Result<Config, InputError> {
        let text = strip_bom(text);
        let value: toml::Table = text
            .parse()
            .map_err(|e: toml::de::Error| toml_error(origin, text, &e))?;
        // Every key, the optional ones (absent by default) included.
        let mut example = Config::default();
        example.obstacles.count_min = Some(0);
        example.reward.d_safe_auv = Some(0.0);
        example.reward.d_safe_leader = Some(0.0);
        example.extended_parts = Some(vec![ObsPart::OwnRates]);
        let schema = match toml::Value::try_from(example).expect("default config serialises") {
            toml::Value::Table(t) => t,
            _ => unreachable!("a struct serialises to a table"),
        };
        check_shape(
            &value,
            &schema,
            origin,
            &["formation.followers", "extended_parts"],
        )?;
        toml::from_str(text).map_err(|e| toml_error(origin, text, &e))
    }

    /// Reads and parses a config file.
    pub fn from_file(path: &Path) -> Result<Config, InputError> {
        let origin = path.display().to_string();
        let text = std::fs::read_to_string(path)
            .map_err(|e| InputError::new(format!("{origin}: cannot read config file: {e}")))?;
        Config::from_toml(&text, &origin)
    }

    /// The embedded default configuration.
    pub fn embedded() -> Config {
        Config::from_toml(EMBEDDED_DEFAULT, "<embedded configs/default.toml>")
            .expect("embedded default is valid")
    }

    /// `configs/main_cpu.toml` as compiled in: the main job's recipe on the CPU.
    pub fn embedded_main_cpu() -> Config {
        Config::from_toml(EMBEDDED_MAIN_CPU, "<embedded configs/main_cpu.toml>")
            .expect("embedded CPU recipe is valid")
    }

    /// Checks every value against its allowed range; `Err((key, message))` names the first offender.
    pub fn validate(&self) -> Result<(), (String, String)> {
        let e = &self.env;
        let v = &self.vehicle;
        let o = &self.obstacles;
        let f = &self.formation;
        let r = &self.reward;
        let nveh = f.followers.len() + 1;
        range("envs", self.envs as f64, 1.0, MAX_ENVS as f64)?;
        if self.extended_parts.is_some() && self.observation != ObservationKind::Extended {
            return Err((
                "extended_parts".into(),
                "applies only with observation = \"extended\" (the paper observation has no parts to pick)".into(),
            ));
        }
        range("vehicle.dt", v.dt as f64, 1e-3, 1.0)?;
        range("vehicle.x_g", v.x_g as f64, -0.5, 0.5)?;
        range("vehicle.y_g", v.y_g as f64, -0.5, 0.5)?;
        range(
            "env.decision_interval",
            e.decision_interval as f64,
            v.dt as f64,
            10.0,
        )?;
        let ratio = e.decision_interval / v.dt;
        if (ratio - ratio.round()).abs() > 1e-3 {
            return Err((
                "env.decision_interval".into(),
                format!(
                    "must be a whole multiple of vehicle.dt = {} s (got {} s)",
                    v.dt, e.decision_interval
                ),
            ));
        }
        range("env.max_steps", e.max_steps as f64, 1.0, 1e7)?;
        range("env.arena_size", e.arena_size as f64, 10.0, 1e5)?;
        range(
            "env.target_radius",
            e.target_radius as f64,
            0.1,
            e.arena_size as f64 / 4.0,
        )?;
        range("env.shell_radius", e.shell_radius as f64, 0.01, 10.0)?;
        range(
            "env.detection_range",
            e.detection_range as f64,
            1.0,
            e.arena_size as f64,
        )?;
        range(
            "env.obstacle_slots",
            e.obstacle_slots as f64,
            1.0,
            MAX_SLOTS as f64,
        )?;
        range("env.desired_speed", e.desired_speed as f64, 0.1, 3.0)?;
        range(
            "env.geofence_range",
            e.geofence_range as f64,
            1.0,
            e.arena_size as f64,
        )?;
        range(
            "env.neighbour_range",
            e.neighbour_range as f64,
            1.0,
            e.arena_size as f64,
        )?;
        range("env.start_jitter", e.start_jitter as f64, 0.0, 50.0)?;
        range(
            "env.leader_turn_limit",
            e.leader_turn_limit as f64,
            0.0,
            30.0,
        )?;
        range(
            "env.leader_turn_limit_near",
            e.leader_turn_limit_near as f64,
            0.0,
            30.0,
        )?;
        if e.leader_turn_limit_near > 0.0 && e.leader_turn_limit_near < e.leader_turn_limit {
            return Err((
                "env.leader_turn_limit_near".into(),
                format!(
                    "{} deg/s is below env.leader_turn_limit ({} deg/s): the limit near an obstacle only opens",
                    e.leader_turn_limit_near, e.leader_turn_limit
                ),
            ));
        }
        if e.leader_turn_limit_near > 0.0 && e.leader_turn_limit <= 0.0 {
            return Err((
                "env.leader_turn_limit_near".into(),
                "needs env.leader_turn_limit above 0: it opens that limit".into(),
            ));
        }
        range(
            "env.leader_turn_near_range",
            e.leader_turn_near_range as f64,
            0.5,
            e.detection_range as f64,
        )?;
        range(
            "env.displaced_fraction",
            e.displaced_fraction as f64,
            0.0,
            1.0,
        )?;
        range(
            "env.displaced_jitter",
            e.displaced_jitter as f64,
            0.0,
            100.0,
        )?;
        range("obstacles.count", o.count as f64, 0.0, MAX_OBSTACLES as f64)?;
        range(
            "obstacles.radius_min",
            o.radius_min as f64,
            0.1,
            e.arena_size as f64 / 4.0,
        )?;
        range(
            "obstacles.radius_max",
            o.radius_max as f64,
            o.radius_min as f64,
            e.arena_size as f64 / 4.0,
        )?;
        range("obstacles.on_path", o.on_path as f64, 0.0, o.count as f64)?;
        if let Some(m) = o.count_min {
            range("obstacles.count_min", m as f64, 0.0, o.count as f64)?;
        }
        range(
            "obstacles.cluster_fraction",
            o.cluster_fraction as f64,
            0.0,
            1.0,
        )?;
        range(
            "obstacles.cluster_gap[0]",
            o.cluster_gap[0] as f64,
            0.0,
            e.arena_size as f64,
        )?;
        range(
            "obstacles.cluster_gap[1]",
            o.cluster_gap[1] as f64,
            o.cluster_gap[0] as f64,
            e.arena_size as f64,
        )?;
        range(
            "obstacles.path_lateral",
            o.path_lateral as f64,
            0.0,
            e.arena_size as f64,
        )?;
        range(
            "obstacles.clearance",
            o.clearance as f64,
            0.0,
            e.arena_size as f64,
        )?;
        range(
            "formation.followers (count)",
            f.followers.len() as f64,
            1.0,
            MAX_VEHICLES as f64 - 1.0,
        )?;
        if self.approach == Approach::LeaderSenses && nveh < 3 {
            return Err((
                "approach".into(),
                "approach 2 needs at least two followers (its circumcircle)".into(),
            ));
        }
        let a = e.arena_size as f64;
        in_arena("formation.leader_start", f.leader_start, a)?;
        range(
            "formation.start_heading_deg",
            f.start_heading_deg as f64,
            -360.0,
            360.0,
        )?;
        for (i, fc) in f.followers.iter().enumerate() {
            let k = format!("formation.followers[{i}]");
            range(&format!("{k}.leader"), fc.leader as f64, 0.0, i as f64)?;
            range(
                &format!("{k}.distance"),
                fc.distance as f64,
                2.0 * e.shell_radius as f64,
                a / 2.0,
            )?;
            range(&format!("{k}.angle_deg"), fc.angle_deg as f64, 0.0, 180.0)?;
            in_arena(&format!("{k}.start"), fc.start, a)?;
        }
        for (name, w) in TERMS.iter().zip(r.weights()) {
            range(&format!("reward.w_{name}"), w as f64, 0.0, 1e6)?;
        }
        range("reward.d_safe", r.d_safe as f64, 0.0, 100.0)?;
        if let Some(m) = r.d_safe_auv {
            range("reward.d_safe_auv", m as f64, 0.0, 100.0)?;
        }
        if let Some(m) = r.d_safe_leader {
            range("reward.d_safe_leader", m as f64, 0.0, 100.0)?;
        }
        range(
            "reward.formation_share",
            r.formation_share as f64,
            0.0,
            10.0,
        )?;
        range("reward.slot_speed", r.slot_speed as f64, 0.0, 100.0)?;
        range(
            "reward.clear_water_gain",
            r.clear_water_gain as f64,
            0.0,
            10.0,
        )?;
        range("reward.angle_bonus", r.angle_bonus as f64, 0.0, 10.0)?;
        range(
            "reward.angle_bonus_width_deg",
            r.angle_bonus_width_deg as f64,
            0.1,
            90.0,
        )?;
        range("reward.failure_share", r.failure_share as f64, 0.0, 1.0)?;
        let c = &self.current;
        range("current.speed_range[0]", c.speed_range[0] as f64, 0.0, 3.0)?;
        range(
            "current.speed_range[1]",
            c.speed_range[1] as f64,
            c.speed_range[0] as f64,
            3.0,
        )?;
        range(
            "current.direction_range_deg[0]",
            c.direction_range_deg[0] as f64,
            -360.0,
            360.0,
        )?;
        range(
            "current.direction_range_deg[1]",
            c.direction_range_deg[1] as f64,
            c.direction_range_deg[0] as f64,
            c.direction_range_deg[0] as f64 + 360.0,
        )?;
        range("current.time_constant", c.time_constant as f64, 1e-3, 1e6)?;
        range("current.fraction", c.fraction as f64, 0.0, 1.0)?;
        range("current.speed_sigma", c.speed_sigma as f64, 0.0, 3.0)?;
        range(
            "current.direction_sigma_deg",
            c.direction_sigma_deg as f64,
            0.0,
            360.0,
        )?;
        let d = &self.delay;
        range("delay.mode", d.mode as f64, 1e-3, 10.0)?;
        range("delay.max", d.max as f64, d.mode as f64, 10.0)?;
        let n = &self.nav_error;
        range("nav_error.sigma_xy", n.sigma_xy as f64, 0.0, 100.0)?;
        range("nav_error.sigma_psi_deg", n.sigma_psi_deg as f64, 0.0, 90.0)?;
        range("nav_error.time_constant", n.time_constant as f64, 1e-3, 1e6)?;
        let t = &self.train;
        range("train.steps", t.steps as f64, 1.0, 1e12)?;
        range("train.minutes", t.minutes, 0.0, 1e6)?;
        range("train.learning_starts", t.learning_starts as f64, 0.0, 1e12)?;
        range(
            "train.updates_per_step",
            t.updates_per_step as f64,
            0.0,
            1000.0,
        )?;
        // Each step pushes `envs` rows per vehicle of a role into that role's ring.
        let per_role = [Side::Left, Side::Right]
            .map(|side| f.followers.iter().filter(|x| x.side == side).count())
            .into_iter()
            .max()
            .unwrap_or(1)
            .max(1);
        range(
            "train.replay_size",
            t.replay_size as f64,
            self.envs as f64 * per_role as f64,
            MAX_REPLAY as f64,
        )?;
        range("train.ou_alpha", t.ou_alpha as f64, 0.0, 1.0)?;
        range("train.ou_mu", t.ou_mu as f64, -1.0, 1.0)?;
        range("train.ou_sigma", t.ou_sigma as f64, 0.0, 10.0)?;
        range(
            "train.ou_sigma_max",
            t.ou_sigma_max as f64,
            t.ou_sigma as f64,
            10.0,
        )?;
        range("train.log_every", t.log_every as f64, 1.0, 1e12)?;
        range(
            "train.checkpoint_every",
            t.checkpoint_every as f64,
            1.0,
            1e12,
        )?;
        range(
            "train.eval_episodes",
            t.eval_episodes as f64,
            0.0,
            MAX_EPISODES as f64,
        )?;
        range(
            "train.validate_episodes",
            t.validate_episodes as f64,
            0.0,
            MAX_EPISODES as f64,
        )?;
        range(
            "train.validate_max_dist_rmse",
            t.validate_max_dist_rmse as f64,
            0.0,
            1e4,
        )?;
        range(
            "train.validate_clear_episodes",
            t.validate_clear_episodes as f64,
            0.0,
            MAX_EPISODES as f64,
        )?;
        range(
            "train.validate_success_margin",
            t.validate_success_margin as f64,
            0.0,
            1.0,
        )?;
        range(
            "train.obstacles_from_step",
            t.obstacles_from_step as f64,
            0.0,
            1e12,
        )?;
        range(
            "train.formation_share_ramp[0]",
            t.formation_share_ramp[0] as f64,
            0.0,
            1e12,
        )?;
        range(
            "train.formation_share_ramp[1]",
            t.formation_share_ramp[1] as f64,
            t.formation_share_ramp[0] as f64,
            1e12,
        )?;
        range(
            "train.slot_speed_ramp[0]",
            t.slot_speed_ramp[0] as f64,
            0.0,
            1e12,
        )?;
        range(
            "train.slot_speed_ramp[1]",
            t.slot_speed_ramp[1] as f64,
            t.slot_speed_ramp[0] as f64,
            1e12,
        )?;
        range(
            "train.guide_envs",
            t.guide_envs as f64,
            0.0,
            (self.envs as f64 - 1.0).max(0.0),
        )?;
        let l = &t.td3;
        range(
            "train.td3.hidden[0]",
            l.hidden[0] as f64,
            1.0,
            MAX_HIDDEN as f64,
        )?;
        range(
            "train.td3.hidden[1]",
            l.hidden[1] as f64,
            1.0,
            MAX_HIDDEN as f64,
        )?;
        range("train.td3.actor_lr", l.actor_lr, 1e-8, 1.0)?;
        range("train.td3.critic_lr", l.critic_lr, 1e-8, 1.0)?;
        range("train.td3.gamma", l.gamma as f64, 0.0, 1.0)?;
        range("train.td3.n_step", l.n_step as f64, 1.0, 16.0)?;
        if l.critic_atoms == 1 {
            return Err((
                "train.td3.critic_atoms".into(),
                "must be 0 (scalar critics) or at least 2 (got 1)".into(),
            ));
        }
        range("train.td3.critic_atoms", l.critic_atoms as f64, 0.0, 1001.0)?;
        range("train.td3.critic_v_min", l.critic_v_min as f64, -1e6, 1e6)?;
        range("train.td3.critic_v_max", l.critic_v_max as f64, -1e6, 1e6)?;
        if l.critic_v_max <= l.critic_v_min {
            return Err((
                "train.td3.critic_v_max".into(),
                format!(
                    "must exceed train.td3.critic_v_min = {} (got {})",
                    l.critic_v_min, l.critic_v_max
                ),
            ));
        }
        range("train.td3.tau", l.tau as f64, 0.0, 1.0)?;
        range("train.td3.bc_weight", l.bc_weight as f64, 0.0, 1e6)?;
        range("train.td3.policy_delay", l.policy_delay as f64, 1.0, 1000.0)?;
        range("train.td3.target_noise", l.target_noise as f64, 0.0, 10.0)?;
        range("train.td3.noise_clip", l.noise_clip as f64, 0.0, 10.0)?;
        range(
            "train.td3.batch_size",
            l.batch_size as f64,
            1.0,
            MAX_BATCH as f64,
        )?;
        if l.batch_size as u64 > t.replay_size {
            // Sampling would draw the same few rows again and again.
            return Err((
                "train.td3.batch_size".into(),
                format!(
                    "must not exceed train.replay_size = {} (got {})",
                    t.replay_size, l.batch_size
                ),
            ));
        }
        Ok(())
    }

    /// The extended observation's parts as [`ObsPart::bit`]s: 0 for the paper observation, the
    /// default parts' bits for `extended` unless `extended_parts` names others.
    pub fn obs_parts(&self) -> u32 {
        match self.observation {
            ObservationKind::Paper => 0,
            ObservationKind::Extended => self
                .extended_parts
                .as_deref()
                .unwrap_or(&ObsPart::DEFAULT)
                .iter()
                .fold(0, |m, p| m | p.bit()),
        }
    }

    /// Turns a training config into the random episodes every recipe is measured on (`trainer
    /// eval`, `examples/failure_anatomy`): the standard obstacle layout (six of 14 m, two on the
    /// path) and no displaced starts, whatever variety the recipe trained on.
    pub fn to_standard_episodes(&mut self) {
        self.obstacles = ObstacleConfig::default();
        self.env.displaced_fraction = 0.0;
    }

    /// The clear-water episodes of `train.validate_clear_episodes`: the standard episodes with no
    /// obstacle, current, delay or navigation error (what `trainer eval --set obstacles.count=0
    /// --set obstacles.count_min=0 --set obstacles.on_path=0` runs).
    pub fn to_clear_water_episodes(&mut self) {
        self.to_standard_episodes();
        self.obstacles.count = 0;
        self.obstacles.count_min = Some(0);
        self.obstacles.on_path = 0;
        self.current.enabled = false;
        self.delay.enabled = false;
        self.nav_error.enabled = false;
    }

    /// Whether the observation holds `part`.
    pub fn has_part(&self, part: ObsPart) -> bool {
        self.obs_parts() & part.bit() != 0
    }

    /// Number of vehicles (leader + followers).
    pub fn num_vehicles(&self) -> usize {
        self.formation.followers.len() + 1
    }
}

/// Command-line values that override the config file (`None` = keep the file's value).
#[derive(Clone, Debug, Default)]
pub struct Overrides {
    /// `--seed`
    pub seed: Option<u64>,
    /// `--approach`
    pub approach: Option<Approach>,
    /// `--envs`
    pub envs: Option<u32>,
    /// `--observation`
    pub observation: Option<ObservationKind>,
    /// `--set key.path=value`, in order (after the other flags).
    pub sets: Vec<String>,
}

impl Config {
    /// Merges defaults < config file < flags into the configuration a run uses, and validates it.
    pub fn resolve(file: Option<&Path>, o: &Overrides) -> Result<Config, InputError> {
        let cfg = match file {
            Some(p) => Config::from_file(p)?,
            None => Config::embedded(),
        };
        let origin = file.map_or("<embedded default>".to_string(), |p| {
            p.display().to_string()
        });
        Config::resolve_over(cfg, &origin, o)
    }

    /// [`Config::resolve`] over the configuration `cfg` read from `origin` (named in errors).
    pub fn resolve_over(
        mut cfg: Config,
        origin: &str,
        o: &Overrides,
    ) -> Result<Config, InputError> {
        if let Some(v) = o.seed {
            cfg.seed = v;
        }
        if let Some(v) = o.approach {
            cfg.approach = v;
        }
        if let Some(v) = o.envs {
            cfg.envs = v;
        }
        if let Some(v) = o.observation {
            cfg.observation = v;
        }
        let cfg = cfg.with_sets(&o.sets)?;
        cfg.validate().map_err(|(key, msg)| {
            InputError::new(format!("{origin} + flags: key `{key}`: {msg}"))
        })?;
        Ok(cfg)
    }

    /// The configuration as TOML (for the run directory).
    pub fn to_toml(&self) -> String {
        toml::to_string(self).expect("config serialises")
    }

    /// This configuration with `--set key.path=value` overrides applied in order, each checked
    /// like a key of a config file (known key, type), and the result validated once they are all
    /// applied (ranges, and relations between keys, so that `--set train.ou_sigma=0.2 --set
    /// train.ou_sigma_max=0.2` works in either order). The value is TOML (`0.2`, `true`,
    /// `[64, 64]`, `"paper"`); a bare word is taken as a string (`--set observation=extended`).
    pub fn with_sets(&self, sets: &[String]) -> Result<Config, InputError> {
        let mut cfg = self.clone();
        for set in sets {
            let origin = format!("--set {set}");
            let Some((key, raw)) = set.split_once('=') else {
                return Err(InputError::new(format!(
                    "{origin}: expected key.path=value (e.g. --set env.max_steps=400)"
                )));
            };
            let (key, raw) = (key.trim(), raw.trim());
            let value = match format!("v = {raw}").parse::<toml::Table>() {
                Ok(mut t) => t.remove("v").expect("parsed"),
                Err(_) => toml::Value::String(raw.to_string()),
            };
            let mut table: toml::Table = cfg.to_toml().parse().expect("a config re-parses");
            let parts: Vec<&str> = key.split('.').collect();
            if parts.iter().any(|p| p.is_empty()) {
                return Err(InputError::new(format!(
                    "{origin}: `{key}` is not a key path"
                )));
            }
            let mut at = &mut table;
            for p in &parts[..parts.len() - 1] {
                at = match at
                    .entry(p.to_string())
                    .or_insert_with(|| toml::Value::Table(Default::default()))
                {
                    toml::Value::Table(t) => t,
                    _ => {
                        return Err(InputError::new(format!(
                            "{origin}: key `{key}`: `{p}` is not a table"
                        )));
                    }
                };
            }
            at.insert(parts[parts.len() - 1].to_string(), value);
            let text = toml::to_string(&table).expect("a table serialises");
            cfg = Config::from_toml_unchecked(&text, &origin).map_err(|e| {
                // Errors found by the TOML reader point at a line of the synthetic text: name the
                // flag instead.
                let msg = e.to_string();
                match msg.strip_prefix(&origin).and_then(|m| m.strip_prefix(':')) {
                    Some(rest) => {
                        let rest =
                            rest.trim_start_matches(|c: char| c.is_ascii_digit() || c == ':');
                        InputError::new(format!("{origin}:{rest}"))
                    }
                    None => e,
                }
            })?;
        }
        if !sets.is_empty() {
            cfg.validate().map_err(|(key, msg)| {
                // Name the flag that set the key, else every flag (the key kept its file value
                // and another flag's value conflicts with it).
                let own = sets
                    .iter()
                    .rev()
                    .find(|s| s.split_once('=').is_some_and(|(k, _)| k.trim() == key));
                let flags = match own {
                    Some(s) => format!("--set {s}"),
                    None => sets
                        .iter()
                        .map(|s| format!("--set {s}"))
                        .collect::<Vec<_>>()
                        .join(" "),
                };
                InputError::new(format!("{flags}: key `{key}`: {msg}"))
            })?;
        }
        Ok(cfg)
    }
}

/// Both coordinates of `p` (key `key[0]`, `key[1]`) in `[0, size]`.
fn in_arena(key: &str, p: [f32; 2], size: f64) -> Result<(), (String, String)> {
    for (i, x) in p.iter().enumerate() {
        range(&format!("{key}[{i}]"), *x as f64, 0.0, size)?;
    }
    Ok(())
}

pub(crate) fn range(key: &str, value: f64, lo: f64, hi: f64) -> Result<(), (String, String)> {
    if value.is_finite() && value >= lo && value <= hi {
        Ok(())
    } else if value.is_nan() || value.is_infinite() {
        Err((
            key.to_string(),
            format!("is not a finite number (got {value})"),
        ))
    } else {
        Err((
            key.to_string(),
            format!(
                "must be in [{}, {}] (got {})",
                show(lo),
                show(hi),
                show(value)
            ),
        ))
    }
}

/// A number as the user wrote it: values that are exactly an `f32` (every `f32` key, widened to
/// `f64` for the range check) print with `f32`'s shortest form, so `0.1` reads `0.1`, not
/// `0.10000000149011612`.
pub(crate) fn show(x: f64) -> String {
    if (x as f32) as f64 == x {
        format!("{}", x as f32)
    } else {
        format!("{x}")
    }
}

/// Text without a leading UTF-8 byte-order mark (editors on Windows write one).
pub(crate) fn strip_bom(text: &str) -> &str {
    text.strip_prefix('\u{feff}').unwrap_or(text)
}

/// Checks a parsed TOML table against `schema` (a serialised example of the same type) before
/// serde reads it: a key the schema lacks, a table given as anything else (`td3 = []` would
/// otherwise fall back to the defaults, or be read by position), and a fixed-size array of the
/// wrong length (serde reads the first elements of a longer one and drops the rest). `lists` are
/// the dotted paths of the variable-length lists (`[]` stands for any index), whose items are
/// checked against the schema's first item. Errors name the full dotted key.
pub(crate) fn check_shape(
    value: &toml::Table,
    schema: &toml::Table,
    origin: &str,
    lists: &[&str],
) -> Result<(), InputError> {
    Shape { origin, lists }.value(
        &toml::Value::Table(value.clone()),
        &toml::Value::Table(schema.clone()),
        "",
        "",
    )
}

/// The file being checked (for messages) and its variable-length lists.
struct Shape<'a> {
    origin: &'a str,
    lists: &'a [&'a str],
}

impl Shape<'_> {
    fn value(
        &self,
        v: &toml::Value,
        s: &toml::Value,
        path: &str,
        pattern: &str,
    ) -> Result<(), InputError> {
        let origin = self.origin;
        match (v, s) {
            (toml::Value::Table(t), toml::Value::Table(st)) => {
                for (k, v) in t {
                    let join = |p: &str| {
                        if p.is_empty() {
                            k.clone()
                        } else {
                            format!("{p}.{k}")
                        }
                    };
                    let Some(s) = st.get(k) else {
                        let mut known: Vec<&str> = st.keys().map(String::as_str).collect();
                        known.sort_unstable();
                        return Err(InputError::new(format!(
                            "{origin}: unknown key `{}` (expected one of: {})",
                            join(path),
                            known.join(", ")
                        )));
                    };
                    self.value(v, s, &join(path), &join(pattern))?;
                }
                Ok(())
            }
            (other, toml::Value::Table(_)) => Err(InputError::new(format!(
                "{origin}: key `{path}`: expected a table, got {} `{other}`",
                other.type_str()
            ))),
            (toml::Value::Array(items), toml::Value::Array(sitems)) => {
                if self.lists.contains(&pattern) {
                    if let Some(item_schema) = sitems.first() {
                        for (i, item) in items.iter().enumerate() {
                            self.value(
                                item,
                                item_schema,
                                &format!("{path}[{i}]"),
                                &format!("{pattern}[]"),
                            )?;
                        }
                    }
                    Ok(())
                } else if items.len() != sitems.len() {
                    Err(InputError::new(format!(
                        "{origin}: key `{path}`: invalid length {}, expected an array of {} values",
                        items.len(),
                        sitems.len()
                    )))
                } else {
                    for (i, (item, is)) in items.iter().zip(sitems).enumerate() {
                        self.value(item, is, &format!("{path}[{i}]"), pattern)?;
                    }
                    Ok(())
                }
            }
            (toml::Value::Table(_) | toml::Value::Array(_), scalar) => {
                Err(InputError::new(format!(
                    "{origin}: key `{path}`: expected {} {}, got {} {} `{v}`",
                    article(scalar.type_str()),
                    scalar.type_str(),
                    article(v.type_str()),
                    v.type_str(),
                )))
            }
            (scalar, toml::Value::Array(_)) => Err(InputError::new(format!(
                "{origin}: key `{path}`: expected an array, got {} `{scalar}`",
                scalar.type_str()
            ))),
            // Scalars of another scalar type: serde checks those, with the line number (an integer
            // where a float goes is fine).
            _ => Ok(()),
        }
    }
}

fn article(type_str: &str) -> &'static str {
    if type_str.starts_with(['a', 'e', 'i', 'o', 'u']) {
        "an"
    } else {
        "a"
    }
}

/// Turns a TOML error into one line: file, line, dotted key where it can be found, message.
pub(crate) fn toml_error(origin: &str, text: &str, e: &toml::de::Error) -> InputError {
    let msg = e
        .message()
        .lines()
        .next()
        .unwrap_or("invalid TOML")
        .to_string();
    let Some(span) = e.span() else {
        return InputError::new(format!("{origin}: {msg}"));
    };
    let line_no = text[..span.start.min(text.len())].matches('\n').count();
    let lines: Vec<&str> = text.lines().collect();
    let key = lines
        .get(line_no)
        .and_then(|l| l.split_once('='))
        .map(|(k, _)| k.trim().to_string());
    let table = lines[..line_no.min(lines.len())]
        .iter()
        .rev()
        .find_map(|l| {
            let l = l.trim();
            l.starts_with('[')
                .then(|| l.trim_matches(|c| c == '[' || c == ']').trim().to_string())
        });
    let dotted = match (table, key) {
        (Some(t), Some(k)) => format!(" key `{t}.{k}`:"),
        (None, Some(k)) => format!(" key `{k}`:"),
        _ => String::new(),
    };
    InputError::new(format!("{origin}:{}:{dotted} {msg}", line_no + 1))
}

#[cfg(test)]
mod tests {
    //! The embedded default and `impl Default` must agree, and bad files must be rejected with the
    //! offending key named.
    use super::*;

    /// The error line `text` gives as file `origin`.
    fn error_of(text: &str, origin: &str) -> String {
        Config::from_toml(text, origin).unwrap_err().to_string()
    }

    #[test]
    fn embedded_default_equals_impl_default() {
        assert_eq!(Config::embedded(), Config::default());
    }

    #[test]
    fn the_embedded_cpu_recipe_is_the_file_and_validates_with_a_time_budget() {
        let cpu = Config::embedded_main_cpu();
        assert_eq!(
            cpu,
            Config::from_file(Path::new("configs/main_cpu.toml")).unwrap()
        );
        assert!(cpu.validate().is_ok());
        assert!(cpu.train.minutes > 0.0 && cpu.train.minutes <= 30.0);
        assert!(cpu.train.validate_episodes > 0);
    }

    #[test]
    fn unknown_key_is_named_with_its_table() {
        let err = error_of("[env]\nmax_step = 10\n", "x.toml");
        assert!(
            err.contains("x.toml") && err.contains("`env.max_step`"),
            "{err}"
        );
        let err = error_of("[[formation.followers]]\nsidee = \"left\"\n", "y.toml");
        assert!(err.contains("`formation.followers[0].sidee`"), "{err}");
    }

    #[test]
    fn wrong_type_names_line_and_key() {
        let err = error_of("seed = 1\n[env]\nmax_steps = \"many\"\n", "z.toml");
        assert!(
            err.starts_with("z.toml:3:") && err.contains("`env.max_steps`"),
            "{err}"
        );
    }

    #[test]
    fn out_of_range_value_names_key_and_range() {
        let err = error_of("approach = 3\n", "a.toml");
        assert!(
            err.contains("`approach`") && err.contains("[1, 2]") && err.contains("got 3"),
            "{err}"
        );
        let err = error_of("[env]\ndecision_interval = 0.25\n", "a.toml");
        assert!(
            err.contains("env.decision_interval") && err.contains("whole multiple"),
            "{err}"
        );
        let err = error_of(
            "[[formation.followers]]\nleader = 1\n[[formation.followers]]\nleader = 0\n",
            "t.toml",
        );
        assert!(
            err.contains("formation.followers[0].leader"),
            "a follower may not lead itself: {err}"
        );
    }

    #[test]
    fn every_shipped_config_loads() {
        let dir = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("configs");
        let mut n = 0;
        for entry in std::fs::read_dir(dir).unwrap() {
            let path = entry.unwrap().path();
            if path.extension().is_some_and(|e| e == "toml") {
                Config::from_file(&path).unwrap_or_else(|e| panic!("{e}"));
                n += 1;
            }
        }
        assert!(
            n >= 5,
            "default, approach1, approach2, smoke, five_vehicles: found {n}"
        );
    }

    #[test]
    fn partial_file_keeps_other_defaults() {
        let cfg = Config::from_toml("approach = 2\n[env]\nmax_steps = 100\n", "p.toml").unwrap();
        assert_eq!(cfg.approach, Approach::LeaderSenses);
        assert_eq!(cfg.env.max_steps, 100);
        assert_eq!(cfg.env.arena_size, EnvConfig::default().arena_size);
        assert_eq!(cfg.formation, FormationConfig::default());
    }
}
