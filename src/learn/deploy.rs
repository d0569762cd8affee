//! A policy taken out of shoal: each role's actor as an ONNX model (Gemm/Relu/Tanh, opset 13) or
//! as safetensors in PyTorch's `nn.Linear` layout (`[out, in]`), and `contract.json`, which says
//! what every observation element and action means, so a vehicle computer can run the policy with
//! the contract alone. `trainer export --format onnx|safetensors-torch` writes them;
//! `scripts/onnx_parity.sh` checks the ONNX models against shoal's own actors.
//!
//! The actors have no observation normalisation to fold in (the learners take observations as the
//! environment scales them, listed in the contract).

use std::path::{Path, PathBuf};

use burn::tensor::Device;
use serde_json::{Value, json};

use crate::config::{Approach, Config, ObsPart, ROLES, Side, role_of};
use crate::error::InputError;
use crate::gpu::launch::{host, to_device};
use crate::learn::policy::Policy;
use crate::proto::{bytes_field, int_field};
use crate::sim::vehicle::ActuatorLimits;

/// ONNX opset of the exported models.
pub const OPSET: i64 = 13;
/// ONNX IR version of the exported models (that of opset 13's releases).
pub const IR_VERSION: i64 = 7;

/// What `trainer export` writes.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Format {
    /// burn's safetensors (`[in, out]` weights) + `metadata.toml`: a shipped policy folder.
    Burn,
    /// `<role>.onnx` + `contract.json`.
    Onnx,
    /// `<role>.torch.safetensors` (`nn.Linear` layout) + `contract.json`.
    SafetensorsTorch,
}

impl std::str::FromStr for Format {
    type Err = String;
    fn from_str(s: &str) -> Result<Format, String> {
        match s {
            "burn" => Ok(Format::Burn),
            "onnx" => Ok(Format::Onnx),
            "safetensors-torch" => Ok(Format::SafetensorsTorch),
            _ => Err(format!(
                "expected burn, onnx or safetensors-torch (got `{s}`)"
            )),
        }
    }
}

/// An actor's layer sizes and parameters (`l1.weight` `[in, h0]`, `l1.bias`, …, `l3.bias`).
struct Actor {
    dims: [usize; 4],
    params: Vec<Vec<f32>>,
}

fn actor(policy: &Policy, r: usize) -> Actor {
    let params = policy.actors[r].params();
    let h = policy.meta.config.train.td3.hidden;
    let input = params[0].len() / h[0];
    Actor {
        dims: [input, h[0], h[1], params[5].len()],
        params,
    }
}

fn tensor_proto(name: &str, dims: &[usize], data: &[f32]) -> Vec<u8> {
    let mut t = Vec::new();
    for d in dims {
        int_field(1, *d as i64, &mut t);
    }
    int_field(2, 1, &mut t); // FLOAT
    bytes_field(8, name.as_bytes(), &mut t);
    let raw: Vec<u8> = data.iter().flat_map(|x| x.to_le_bytes()).collect();
    bytes_field(9, &raw, &mut t);
    t
}

fn value_info(name: &str, width: usize) -> Vec<u8> {
    let mut batch = Vec::new();
    bytes_field(2, b"N", &mut batch); // dim_param
    let mut cols = Vec::new();
    int_field(1, width as i64, &mut cols); // dim_value
    let mut shape = Vec::new();
    bytes_field(1, &batch, &mut shape);
    bytes_field(1, &cols, &mut shape);
    let mut tensor = Vec::new();
    int_field(1, 1, &mut tensor); // elem_type FLOAT
    bytes_field(2, &shape, &mut tensor);
    let mut ty = Vec::new();
    bytes_field(1, &tensor, &mut ty);
    let mut v = Vec::new();
    bytes_field(1, name.as_bytes(), &mut v);
    bytes_field(2, &ty, &mut v);
    v
}

fn node(op: &str, inputs: &[&str], output: &str) -> Vec<u8> {
    let mut n = Vec::new();
    for i in inputs {
        bytes_field(1, i.as_bytes(), &mut n);
    }
    bytes_field(2, output.as_bytes(), &mut n);
    bytes_field(3, output.as_bytes(), &mut n);
    bytes_field(4, op.as_bytes(), &mut n);
    n
}

/// The ONNX model of an actor: `obs [N, in] → Gemm → Relu → Gemm → Relu → Gemm → Tanh →
/// action [N, 2]`, weights as initialisers in the `[in, out]` layout (Gemm with `transB = 0`).
fn onnx_model(a: &Actor, role: &str) -> Vec<u8> {
    let [i, h0, h1, o] = a.dims;
    let shapes: [&[usize]; 6] = [&[i, h0], &[h0], &[h0, h1], &[h1], &[h1, o], &[o]];
    let names = crate::learn::td3::MLP_PARAMS;
    let mut g = Vec::new();
    for (op, ins, out) in [
        ("Gemm", &["obs", "l1.weight", "l1.bias"][..], "h1_pre"),
        ("Relu", &["h1_pre"][..], "h1"),
        ("Gemm", &["h1", "l2.weight", "l2.bias"][..], "h2_pre"),
        ("Relu", &["h2_pre"][..], "h2"),
        ("Gemm", &["h2", "l3.weight", "l3.bias"][..], "pre_tanh"),
        ("Tanh", &["pre_tanh"][..], "action"),
    ] {
        bytes_field(1, &node(op, ins, out), &mut g);
    }
    bytes_field(2, format!("shoal_{role}_actor").as_bytes(), &mut g);
    for ((name, shape), data) in names.iter().zip(shapes).zip(&a.params) {
        bytes_field(5, &tensor_proto(name, shape, data), &mut g);
    }
    bytes_field(11, &value_info("obs", i), &mut g);
    bytes_field(12, &value_info("action", o), &mut g);
    let mut m = Vec::new();
    int_field(1, IR_VERSION, &mut m);
    bytes_field(2, b"shoal", &mut m);
    bytes_field(3, env!("CARGO_PKG_VERSION").as_bytes(), &mut m);
    bytes_field(
        6,
        format!("shoal {role} actor: observation → normalised [thrust, rudder] in [-1, 1]; see contract.json").as_bytes(),
        &mut m,
    );
    bytes_field(7, &g, &mut m);
    let mut opset = Vec::new();
    bytes_field(1, b"", &mut opset);
    int_field(2, OPSET, &mut opset);
    bytes_field(8, &opset, &mut m);
    m
}

/// An actor as safetensors in PyTorch's layout: `lK.weight` `[out, in]` (transposed from burn's
/// `[in, out]`), `lK.bias`, F32, little-endian; `torch.nn.Linear` loads them as they are.
fn torch_safetensors(a: &Actor, role: &str) -> Vec<u8> {
    let [i, h0, h1, o] = a.dims;
    let layers = [(i, h0), (h0, h1), (h1, o)];
    let mut data: Vec<u8> = Vec::new();
    let mut header = serde_json::Map::new();
    for (k, (fan_in, fan_out)) in layers.iter().enumerate() {
        let w = &a.params[2 * k];
        let mut t = vec![0f32; w.len()];
        for r in 0..*fan_in {
            for c in 0..*fan_out {
                t[c * fan_in + r] = w[r * fan_out + c];
            }
        }
        for (name, shape, vals) in [
            (format!("l{}.weight", k + 1), vec![*fan_out, *fan_in], t),
            (
                format!("l{}.bias", k + 1),
                vec![*fan_out],
                a.params[2 * k + 1].clone(),
            ),
        ] {
            let start = data.len();
            data.extend(vals.iter().flat_map(|x| x.to_le_bytes()));
            header.insert(
                name,
                json!({"dtype": "F32", "shape": shape, "data_offsets": [start, data.len()]}),
            );
        }
    }
    header.insert(
        "__metadata__".into(),
        json!({"format": "pt", "producer": "shoal", "role": role, "layout": "torch.nn.Linear: weight [out, in]; y = tanh(l3(relu(l2(relu(l1(obs))))))"}),
    );
    let mut h = serde_json::to_vec(&Value::Object(header)).expect("json");
    while h.len() % 8 != 0 {
        h.push(b' ');
    }
    let mut out = (h.len() as u64).to_le_bytes().to_vec();
    out.extend(h);
    out.extend(data);
    out
}

/// One element of an observation vector.
#[derive(Clone, Debug, PartialEq, serde::Serialize)]
pub struct ObsElement {
    /// Name.
    pub name: String,
    /// Unit after scaling (`1` for dimensionless).
    pub unit: &'static str,
    /// How the raw quantity is scaled into the element.
    pub scaling: String,
    /// Whose data it is and how it reaches the vehicle (own navigation solution, the parent's
    /// delayed message, the sonar).
    pub source: String,
}

fn el(
    name: impl Into<String>,
    unit: &'static str,
    scaling: impl Into<String>,
    source: impl Into<String>,
) -> ObsElement {
    ObsElement {
        name: name.into(),
        unit,
        scaling: scaling.into(),
        source: source.into(),
    }
}

/// Vehicle `v`'s observation under `cfg`, element by element, in order (the CPU reference's
/// `observe`; `tests` hold the two to the same length for every approach and observation).
pub fn observation(cfg: &Config, v: usize) -> Vec<ObsElement> {
    let k = cfg.env.obstacle_slots as usize;
    let r_det = cfg.env.detection_range;
    let vd = cfg.env.desired_speed;
    let own = "own navigation solution (measured pose with navigation error; true velocities)";
    let sonar = "own sonar (true relative geometry, no navigation error), nearest obstacle first";
    let mut o = Vec::new();
    let slots_distance = |o: &mut Vec<ObsElement>| {
        for j in 0..k {
            o.push(el(
                format!("sonar_{j}_distance"),
                "1",
                format!("(d_surface − r_det) / r_det with r_det = {r_det} m, in [-1, 0]; 0 when the slot is empty"),
                sonar,
            ));
        }
    };
    let slots_bearing = |o: &mut Vec<ObsElement>| {
        for j in 0..k {
            for f in ["sin", "cos"] {
                o.push(el(
                    format!("sonar_{j}_bearing_{f}"),
                    "1",
                    format!("{f} of the obstacle centre's bearing from the heading (positive to port); 0 when empty"),
                    sonar,
                ));
            }
        }
    };
    if v == 0 {
        o.push(el(
            "target_bearing",
            "rad",
            "bearing of the target from the heading, wrapped to [-π, π), positive to port",
            own,
        ));
        o.push(el("u", "m/s", "surge speed, unscaled", own));
        o.push(el(
            "v",
            "m/s",
            "sway speed (positive to port), unscaled",
            own,
        ));
        o.push(el(
            "r",
            "rad/s",
            "yaw rate (positive counter-clockwise), unscaled",
            own,
        ));
        slots_distance(&mut o);
        if cfg.has_part(ObsPart::ObstacleBearings) {
            slots_bearing(&mut o);
        }
        if cfg.approach == Approach::LeaderSenses && cfg.has_part(ObsPart::Circumcircle) {
            let msg = "circumcircle of the leader (own solution) and the two followers (their delayed messages to the leader)";
            o.push(el(
                "circumcircle_x",
                "1",
                format!("centre's forward offset in the leader's frame / r_det ({r_det} m)"),
                msg,
            ));
            o.push(el(
                "circumcircle_y",
                "1",
                format!("centre's offset to port in the leader's frame / r_det ({r_det} m)"),
                msg,
            ));
            o.push(el(
                "circumcircle_radius",
                "1",
                format!("radius / r_det ({r_det} m)"),
                msg,
            ));
        }
        geofence(cfg, &mut o, own);
        neighbours(cfg, &mut o);
        followers(cfg, &mut o);
        own_rudder(cfg, &mut o);
        return o;
    }
    let f = &cfg.formation.followers[v - 1];
    let parent = match f.leader {
        0 => "the leader".to_string(),
        p => format!("follower {p}"),
    };
    let msg = format!(
        "{parent}'s measured state in its delayed message (delay: {})",
        if cfg.delay.enabled {
            format!(
                "truncated Rayleigh, mode {} s, max {} s",
                cfg.delay.mode, cfg.delay.max
            )
        } else {
            "none in this config".into()
        }
    );
    let side = match f.side {
        Side::Left => "+",
        Side::Right => "−",
    };
    o.push(el(
        "distance_error",
        "1",
        format!("(d − d_desired) / d_desired, d_desired = {} m", f.distance),
        format!("{msg} and {own}"),
    ));
    o.push(el("angle_error", "rad", format!("formation angle λ − λ_desired wrapped to [-π, π), λ_desired = {side}{}° (from the parent's heading, positive to port)", f.angle_deg), format!("{msg} and {own}")));
    o.push(el(
        "parent_heading",
        "rad",
        "ψ of the parent, wrapped to [-π, π), counter-clockwise from +x (east)",
        msg.clone(),
    ));
    o.push(el(
        "own_heading",
        "rad",
        "own ψ, wrapped to [-π, π), counter-clockwise from +x (east)",
        own,
    ));
    o.push(el(
        "parent_speed_error",
        "1",
        format!("(|V| − V_d) / V_d, V_d = {vd} m/s"),
        msg.clone(),
    ));
    o.push(el(
        "own_speed_error",
        "1",
        format!("(|V| − V_d) / V_d, V_d = {vd} m/s"),
        own,
    ));
    let senses = cfg.approach == Approach::AllSense;
    if senses {
        slots_distance(&mut o);
    }
    if cfg.has_part(ObsPart::OwnRates) {
        o.push(el("v", "m/s", "own sway speed, unscaled", own));
        o.push(el("r", "rad/s", "own yaw rate, unscaled", own));
    }
    if cfg.has_part(ObsPart::HeadingDifference) {
        o.push(el(
            "heading_difference",
            "rad",
            "ψ_parent − ψ wrapped to [-π, π)",
            format!("{msg} and {own}"),
        ));
    }
    if senses && cfg.has_part(ObsPart::ObstacleBearings) {
        slots_bearing(&mut o);
    }
    geofence(cfg, &mut o, own);
    neighbours(cfg, &mut o);
    if !senses && cfg.has_part(ObsPart::RelayedObstacle) {
        let r_det = cfg.env.detection_range;
        let src = "the obstacles in the leader's sonar range, relayed by the leader: true relative geometry, as for the sonar";
        o.push(el(
            "relayed_obstacle_distance",
            "1",
            format!("(d_s − r_det) / r_det, d_s the surface distance of the nearest of the leader's obstacles (r_det = {r_det} m), in [-1, 0]; 0 when none lies within r_det"),
            src,
        ));
        for f in ["sin", "cos"] {
            o.push(el(
                format!("relayed_obstacle_bearing_{f}"),
                "1",
                format!("{f} of that obstacle centre's bearing from the heading (positive to port); 0 when none"),
                src,
            ));
        }
    }
    if cfg.has_part(ObsPart::ParentRate) {
        o.push(el(
            "parent_yaw_rate",
            "rad/s",
            "the parent's yaw rate r, unscaled",
            msg,
        ));
    }
    own_rudder(cfg, &mut o);
    o
}

/// The `own_rudder` part's element, every vehicle's last.
fn own_rudder(cfg: &Config, o: &mut Vec<ObsElement>) {
    if cfg.has_part(ObsPart::OwnRudder) {
        o.push(el(
            "own_rudder",
            "1",
            format!(
                "the rudder δ_r applied at the end of the previous decision / δ_max ({}°), in [-1, 1]; 0 at an episode's first decision",
                ActuatorLimits::default().rudder_max.to_degrees().round()
            ),
            "own rudder actuator (the last commanded deflection)",
        ));
    }
}

/// The `followers` part's elements, the leader's last: each direct follower, in index order.
fn followers(cfg: &Config, o: &mut Vec<ObsElement>) {
    if !cfg.has_part(ObsPart::Followers) {
        return;
    }
    for (i, f) in cfg.formation.followers.iter().enumerate() {
        if f.leader != 0 {
            continue;
        }
        let u = i + 1;
        let src = format!(
            "own navigation solution and follower {u}'s measured position in its delayed message to the leader"
        );
        let side = match f.side {
            Side::Left => "+",
            Side::Right => "−",
        };
        o.push(el(
            format!("follower_{u}_distance_error"),
            "1",
            format!(
                "(d − d_desired) / d_desired of follower {u}, d_desired = {} m",
                f.distance
            ),
            src.clone(),
        ));
        o.push(el(
            format!("follower_{u}_angle_error"),
            "rad",
            format!("follower {u}'s formation angle λ − λ_desired wrapped to [-π, π), λ_desired = {side}{}° (from the leader's heading, positive to port)", f.angle_deg),
            src,
        ));
    }
}

/// The `neighbours` part's elements, after the geofence's.
fn neighbours(cfg: &Config, o: &mut Vec<ObsElement>) {
    if !cfg.has_part(ObsPart::Neighbours) {
        return;
    }
    let range = cfg.env.neighbour_range;
    let src = "acoustic ranging to the other vehicles: true relative positions, no delay";
    o.push(el(
        "neighbour_distance",
        "1",
        format!("(d − R) / R for the nearest other vehicle's centre distance d < R = {range} m, in [-1, 0); 0 when none is in range"),
        src,
    ));
    for f in ["sin", "cos"] {
        o.push(el(
            format!("neighbour_bearing_{f}"),
            "1",
            format!("{f} of that vehicle's bearing from the heading (positive to port); 0 when none is in range"),
            src,
        ));
    }
}

/// The `geofence` part's elements, last in every vehicle's observation.
fn geofence(cfg: &Config, o: &mut Vec<ObsElement>, own: &str) {
    if !cfg.has_part(ObsPart::Geofence) {
        return;
    }
    let (size, range) = (cfg.env.arena_size, cfg.env.geofence_range);
    o.push(el(
        "geofence_distance",
        "1",
        format!("distance to the nearest edge of the {size} m square operating area / {range} m, clipped to [0, 1]"),
        own,
    ));
    for f in ["sin", "cos"] {
        o.push(el(
            format!("geofence_bearing_{f}"),
            "1",
            format!("{f} of the bearing of that edge's nearest point from the heading (positive to port)"),
            own,
        ));
    }
}

/// What vehicle `v`'s rudder action means on the vehicle: the rudder, or for a vehicle with
/// followers under `env.leader_turn_limit` the yaw-rate command and the loop that holds it.
fn rudder_mapping(cfg: &Config, v: usize, lim: &ActuatorLimits) -> String {
    let leads = cfg
        .formation
        .followers
        .iter()
        .any(|f| f.leader as usize == v);
    if leads && cfg.env.leader_turn_limit > 0.0 {
        let (limit, opening) = if cfg.env.leader_turn_limit_near > cfg.env.leader_turn_limit {
            (
                "L".to_string(),
                format!(
                    "; L = {lo} + ({hi} − {lo}) · clamp(1 − d/{range}, 0, 1) deg/s, d the nearest obstacle's surface distance, m, from the vehicle's true position at the decision's start (env.leader_turn_limit_near, env.leader_turn_near_range)",
                    lo = cfg.env.leader_turn_limit,
                    hi = cfg.env.leader_turn_limit_near,
                    range = cfg.env.leader_turn_near_range,
                ),
            )
        } else {
            (format!("{}", cfg.env.leader_turn_limit), String::new())
        };
        format!(
            "a yaw-rate command r_cmd = −{limit} · a deg/s (positive a turns the vehicle clockwise, to starboard), held by a rate loop at every {dt} s integration step: δ_r = clamp({k} · (r − r_cmd) + {ff} · r_cmd, ±{max}°), r and r_cmd in rad/s, δ_r in rad (env.leader_turn_limit; shoal::sim::vehicle::rate_loop_rudder){opening}",
            dt = cfg.vehicle.dt,
            k = crate::sim::vehicle::RATE_LOOP_GAIN,
            ff = crate::sim::vehicle::RATE_LOOP_FEEDFORWARD,
            max = lim.rudder_max.to_degrees(),
        )
    } else {
        format!(
            "δ_r = {} · a degrees, positive turns the vehicle clockwise (to starboard)",
            lim.rudder_max.to_degrees()
        )
    }
}

/// `contract.json`: per role, the observation element by element, the action mapping, the
/// decision interval and the configuration the policy was trained with.
pub fn contract(policy: &Policy) -> Value {
    let cfg = &policy.meta.config;
    let lim = ActuatorLimits::default();
    let (mid, half) = (
        0.5 * (lim.thrust[0] + lim.thrust[1]),
        0.5 * (lim.thrust[1] - lim.thrust[0]),
    );
    let mut roles = serde_json::Map::new();
    for (r, role) in ROLES.iter().enumerate() {
        let Some(v) = (0..cfg.num_vehicles()).find(|v| role_of(cfg, *v) == r) else {
            continue;
        };
        let vehicles: Vec<usize> = (0..cfg.num_vehicles())
            .filter(|x| role_of(cfg, *x) == r)
            .collect();
        let obs = observation(cfg, v);
        let rudder = rudder_mapping(cfg, v, &lim);
        roles.insert(
            role.to_string(),
            json!({
                "vehicles": vehicles,
                "model": format!("{role}.onnx"),
                "observation_size": obs.len(),
                "observation": obs,
                "action": [
                    {"name": "thrust", "range": [-1.0, 1.0], "maps_to": format!("X_prop = {mid} + {half} · a N, in [{}, {}] N (clamped)", lim.thrust[0], lim.thrust[1])},
                    {"name": "rudder", "range": [-1.0, 1.0], "maps_to": rudder},
                ],
            }),
        );
    }
    json!({
        "format": "shoal policy contract v1",
        "producer": format!("shoal {}", env!("CARGO_PKG_VERSION")),
        "onnx": {"opset": OPSET, "ir_version": IR_VERSION, "input": "obs [N, observation_size] float32", "output": "action [N, 2] float32 in [-1, 1]", "graph": "Gemm, Relu, Gemm, Relu, Gemm, Tanh (weights [in, out], transB = 0)"},
        "safetensors_torch": "lK.weight [out, in], lK.bias [out] for K = 1..3: action = tanh(l3(relu(l2(relu(l1(obs))))))",
        "observation_normalisation": "none: the elements are scaled as listed",
        "decision_interval_s": cfg.env.decision_interval,
        "frames": "x east, y north; headings counter-clockwise from +x; body y to port",
        "approach": cfg.approach.number(),
        "roles": roles,
        "trained": {"steps": policy.meta.steps, "seed": policy.meta.seed, "device": policy.meta.device, "source": policy.meta.source},
        "config": serde_json::to_value(cfg).expect("config serialises"),
    })
}

/// Writes `policy` in `format` (ONNX or PyTorch safetensors, with `contract.json`) into `out`,
/// each file through a temporary name; returns the files.
pub fn write(policy: &Policy, out: &Path, format: Format) -> Result<Vec<PathBuf>, InputError> {
    let err = |p: &Path, e: std::io::Error| {
        InputError::new(format!("{}: cannot write: {e}", p.display()))
    };
    std::fs::create_dir_all(out).map_err(|e| err(out, e))?;
    let mut files = Vec::new();
    let mut put = |name: String, bytes: Vec<u8>| -> Result<(), InputError> {
        let fin = out.join(&name);
        crate::runlog::write_atomic(&fin, &bytes)?;
        files.push(fin);
        Ok(())
    };
    for (r, role) in ROLES.iter().enumerate() {
        let a = actor(policy, r);
        match format {
            Format::Onnx => put(format!("{role}.onnx"), onnx_model(&a, role))?,
            Format::SafetensorsTorch => put(
                format!("{role}.torch.safetensors"),
                torch_safetensors(&a, role),
            )?,
            Format::Burn => unreachable!("burn's format is policy::export"),
        }
    }
    put(
        "contract.json".into(),
        serde_json::to_vec_pretty(&contract(policy)).expect("json"),
    )?;
    Ok(files)
}

/// Observations the policy meets in its own deterministic episodes (64 at a time, seed `seed`)
/// and its actions on them, at least `n` per role: `(observations, actions)` row-major per role.
pub fn record(
    policy: &Policy,
    n: usize,
    seed: u64,
    device: &Device,
) -> Result<Vec<(Vec<f32>, Vec<f32>)>, InputError> {
    use crate::sim::env::BatchedEnv;
    let mut cfg = policy.meta.config.clone();
    cfg.seed = seed;
    let rows = 64;
    let mut env = BatchedEnv::new(&cfg, rows, 1)?;
    let p = env.params().clone();
    let mut out = vec![(Vec::new(), Vec::new()); ROLES.len()];
    let present: Vec<usize> = (0..ROLES.len())
        .filter(|r| (0..p.nveh).any(|v| role_of(&cfg, v) == *r))
        .collect();
    let mut guard = 0;
    while present.iter().any(|r| out[*r].1.len() / 2 < n) {
        guard += 1;
        if guard > 100_000 {
            return Err(InputError::new(
                "record: the episodes produced too few observations",
            ));
        }
        let obs = env.output().obs.clone();
        let mut actions = vec![0f32; rows * p.nveh * 2];
        for v in 0..p.nveh {
            let r = role_of(&cfg, v);
            let d = p.obs_dim[v];
            let x: Vec<f32> = (0..rows)
                .flat_map(|i| obs[i * p.obs_row + p.obs_offset[v]..][..d].to_vec())
                .collect();
            let a = host(policy.act(r, to_device(x.clone(), rows, d, device)));
            for i in 0..rows {
                actions[(i * p.nveh + v) * 2..][..2].copy_from_slice(&a[2 * i..2 * i + 2]);
            }
            out[r].0.extend(x);
            out[r].1.extend(a);
        }
        env.step(&actions);
    }
    Ok(out)
}

#[cfg(test)]
mod tests {
    //! The contract must list exactly as many elements as the environment observes.
    use super::*;
    use crate::config::ObservationKind;

    #[test]
    fn the_contract_lists_every_observation_element_for_both_approaches_and_every_observation_part()
    {
        for approach in [Approach::AllSense, Approach::LeaderSenses] {
            let parts = ObsPart::ALL.map(|p| Some(vec![p]));
            let kinds = [
                (ObservationKind::Paper, None),
                (ObservationKind::Extended, None),
            ]
            .into_iter()
            .chain(parts.into_iter().map(|p| (ObservationKind::Extended, p)))
            .chain([(ObservationKind::Extended, Some(vec![]))]);
            for (kind, parts) in kinds {
                let mut cfg = Config::default();
                cfg.approach = approach;
                cfg.observation = kind;
                cfg.extended_parts = parts.clone();
                for v in 0..cfg.num_vehicles() {
                    let els = observation(&cfg, v);
                    assert_eq!(
                        els.len(),
                        crate::sim::env::obs_dim(&cfg, v),
                        "{approach:?} {kind:?} {parts:?} vehicle {v}"
                    );
                    let mut names: Vec<&str> = els.iter().map(|e| e.name.as_str()).collect();
                    names.sort_unstable();
                    names.dedup();
                    assert_eq!(names.len(), els.len(), "names are unique");
                }
            }
        }
    }

    #[test]
    fn the_contract_names_the_rate_loop_for_a_turn_limited_leader_only() {
        let lim = ActuatorLimits::default();
        let mut cfg = Config::default();
        for v in 0..cfg.num_vehicles() {
            assert!(rudder_mapping(&cfg, v, &lim).starts_with("δ_r = 20 · a degrees"));
        }
        cfg.env.leader_turn_limit = 2.5;
        let leader = rudder_mapping(&cfg, 0, &lim);
        assert!(leader.contains("r_cmd = −2.5 · a deg/s"), "{leader}");
        assert!(
            leader.contains("clamp(2 · (r − r_cmd) + 0.5 · r_cmd, ±20°)"),
            "{leader}"
        );
        for v in 1..cfg.num_vehicles() {
            assert!(rudder_mapping(&cfg, v, &lim).starts_with("δ_r = 20 · a degrees"));
        }
        // The opening near obstacles is written into the leader's mapping.
        assert!(!leader.contains("leader_turn_limit_near"), "{leader}");
        cfg.env.leader_turn_limit_near = 12.0;
        cfg.env.leader_turn_near_range = 15.0;
        let open = rudder_mapping(&cfg, 0, &lim);
        assert!(
            open.contains("L = 2.5 + (12 − 2.5) · clamp(1 − d/15, 0, 1)"),
            "{open}"
        );
        assert!(open.contains("r_cmd = −L · a deg/s"), "{open}");
    }

    #[test]
    fn torch_layout_is_the_transpose_of_burns() {
        let a = Actor {
            dims: [2, 3, 1, 1],
            params: vec![
                vec![1., 2., 3., 4., 5., 6.], // [in 2, out 3]
                vec![0.; 3],
                vec![1., 2., 3.],
                vec![0.],
                vec![7.],
                vec![0.5],
            ],
        };
        let b = torch_safetensors(&a, "leader");
        let hl = u64::from_le_bytes(b[..8].try_into().unwrap()) as usize;
        let header: Value = serde_json::from_slice(&b[8..8 + hl]).unwrap();
        assert_eq!(header["l1.weight"]["shape"], json!([3, 2]));
        let off = header["l1.weight"]["data_offsets"][0].as_u64().unwrap() as usize;
        let w: Vec<f32> = b[8 + hl + off..8 + hl + off + 24]
            .chunks(4)
            .map(|c| f32::from_le_bytes(c.try_into().unwrap()))
            .collect();
        assert_eq!(
            w,
            vec![1., 4., 2., 5., 3., 6.],
            "row c of [out, in] is column c of [in, out]"
        );
    }
}
