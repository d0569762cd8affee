//! The batched environment on a wgpu device: the WGSL twin of [`crate::sim::env`], with state,
//! observations, rewards and flags in burn tensors, and the kernels launched through burn's compute
//! client so learners on the same device read transitions with no host copy.
//!
//! Kernels: `shaders/params.wgsl` + `rng.wgsl` + `common.wgsl` + `env.wgsl`, joined by
//! [`crate::gpu::kernels::render`] with one of two entry-point bodies (reset or step). One invocation handles one
//! formation: all RK4 substeps of a decision run in one dispatch.
//!
//! Per-row state is one flat `f32` slice of [`Layout::stride`] values (vehicles, navigation
//! errors, the history ring, scalars, obstacles, running returns); integers (ring head, episode
//! step) are stored as exact `f32`. Outputs are fresh buffers every step, all `f32`:
//! `done` holds `[terminated, truncated, events, episode_length]` per row.

use burn::backend::wgpu::CubeTensor;
use burn::tensor::{Device, Tensor, TensorData};
use bytemuck::{Pod, Zeroable};

use crate::config::{Config, MAX_VEHICLES};
use crate::error::InputError;
use crate::gpu::kernels::{Kernel, WORKGROUP};
use crate::gpu::launch::{bytes, empty, host, launch, primitive, tensor};
use crate::sim::env::{EnvParams, RowState, StepOutput};
use crate::sim::reward::NUM_TERMS;
use crate::sim::vehicle::Coefficients;

/// Offsets within one row's state slice, in `f32`s.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Layout {
    /// Vehicle states, `nveh × 6`.
    pub off_veh: usize,
    /// Navigation errors, `nveh × 3`.
    pub off_nav: usize,
    /// History ring, `ring_len × nveh × 6`.
    pub off_ring: usize,
    /// `[head, t, target x, target y, current speed, current direction, current on]`.
    pub off_misc: usize,
    /// Obstacles, `count × 3`.
    pub off_obst: usize,
    /// Running episode returns, `nveh`; each vehicle's previous rudder command follows them
    /// (`nveh` more, at `off_ret + nveh`: the kernel derives that offset).
    pub off_ret: usize,
    /// Total per row.
    pub stride: usize,
}

impl Layout {
    /// The layout for these parameters.
    pub fn new(p: &EnvParams) -> Self {
        let nveh = p.nveh;
        let off_veh = 0;
        let off_nav = off_veh + nveh * 6;
        let off_ring = off_nav + nveh * 3;
        let off_misc = off_ring + p.ring_len * nveh * 6;
        let off_obst = off_misc + 7;
        let off_ret = off_obst + p.cfg.obstacles.count as usize * 3;
        Layout {
            off_veh,
            off_nav,
            off_ring,
            off_misc,
            off_obst,
            off_ret,
            stride: off_ret + 2 * nveh,
        }
    }

    /// Writes a row into its state slice.
    pub fn pack(&self, row: &RowState, out: &mut [f32]) {
        for (v, s) in row.veh.iter().enumerate() {
            out[self.off_veh + 6 * v..self.off_veh + 6 * v + 6].copy_from_slice(s);
            out[self.off_nav + 3 * v..self.off_nav + 3 * v + 3].copy_from_slice(&row.nav[v]);
        }
        for (i, s) in row.ring.iter().enumerate() {
            out[self.off_ring + 6 * i..self.off_ring + 6 * i + 6].copy_from_slice(s);
        }
        let m = self.off_misc;
        out[m..m + 7].copy_from_slice(&[
            row.head as f32,
            row.t as f32,
            row.target[0],
            row.target[1],
            row.current[0],
            row.current[1],
            row.current[2],
        ]);
        for (j, o) in row.obstacles.iter().enumerate() {
            out[self.off_obst + 3 * j..self.off_obst + 3 * j + 3].copy_from_slice(o);
        }
        let n = row.ep_return.len();
        out[self.off_ret..self.off_ret + n].copy_from_slice(&row.ep_return);
        out[self.off_ret + n..self.off_ret + 2 * n].copy_from_slice(&row.prev_rudder);
    }

    /// Reads a row from its state slice (`template` gives the shapes).
    pub fn unpack(&self, data: &[f32], template: &RowState) -> RowState {
        let mut row = template.clone();
        for v in 0..row.veh.len() {
            row.veh[v].copy_from_slice(&data[self.off_veh + 6 * v..self.off_veh + 6 * v + 6]);
            row.nav[v].copy_from_slice(&data[self.off_nav + 3 * v..self.off_nav + 3 * v + 3]);
        }
        for i in 0..row.ring.len() {
            row.ring[i].copy_from_slice(&data[self.off_ring + 6 * i..self.off_ring + 6 * i + 6]);
        }
        let m = &data[self.off_misc..self.off_misc + 7];
        row.head = m[0] as usize;
        row.t = m[1] as u32;
        row.target = [m[2], m[3]];
        row.current = [m[4], m[5], m[6]];
        for j in 0..row.obstacles.len() {
            row.obstacles[j]
                .copy_from_slice(&data[self.off_obst + 3 * j..self.off_obst + 3 * j + 3]);
        }
        let n = row.ep_return.len();
        row.ep_return
            .copy_from_slice(&data[self.off_ret..self.off_ret + n]);
        row.prev_rudder
            .copy_from_slice(&data[self.off_ret + n..self.off_ret + 2 * n]);
        row
    }
}

/// The static parameters as the kernels see them. Twin: `Params` in `shaders/params.wgsl` (same
/// fields in the same order; checked with naga in `tests/wgsl_validate.rs`).
#[repr(C)]
#[derive(Clone, Copy, Debug, Pod, Zeroable)]
#[allow(missing_docs)]
pub struct GpuParams {
    pub coef: Coefficients,
    pub m_inv: [f32; 12],
    pub thrust_min: f32,
    pub thrust_max: f32,
    pub rudder_max: f32,
    pub dt: f32,
    pub seed_lo: u32,
    pub seed_hi: u32,
    pub nveh: u32,
    pub substeps: u32,
    pub ring_len: u32,
    pub max_steps: u32,
    pub slots: u32,
    pub nobs: u32,
    pub approach: u32,
    /// Bits of the extended observation's parts (`Config::obs_parts`; 0: the paper observation).
    pub extended: u32,
    pub collision_ends: u32,
    pub randomize_start: u32,
    pub on_path: u32,
    pub current_enabled: u32,
    pub delay_enabled: u32,
    pub nav_enabled: u32,
    pub arena: f32,
    pub target_radius: f32,
    pub shell: f32,
    pub r_det: f32,
    pub v_desired: f32,
    pub jitter: f32,
    pub start_heading: f32,
    pub obst_rmin: f32,
    pub obst_rmax: f32,
    pub path_lateral: f32,
    pub clearance: f32,
    pub d_safe: f32,
    pub w: [f32; 12],
    pub cur_speed_min: f32,
    pub cur_speed_max: f32,
    pub cur_dir_min: f32,
    pub cur_dir_max: f32,
    pub cur_phi: f32,
    pub cur_speed_sigma: f32,
    pub cur_dir_sigma: f32,
    pub delay_mode: f32,
    pub delay_fmax: f32,
    pub nav_phi: f32,
    pub nav_sigma_xy: f32,
    pub nav_sigma_psi: f32,
    pub off_veh: u32,
    pub off_nav: u32,
    pub off_ring: u32,
    pub off_misc: u32,
    pub off_obst: u32,
    pub off_ret: u32,
    pub stride: u32,
    pub obs_row: u32,
    pub parent: [u32; MAX_VEHICLES],
    pub desired_dist: [f32; MAX_VEHICLES],
    pub desired_angle: [f32; MAX_VEHICLES],
    pub obs_dim: [u32; MAX_VEHICLES],
    pub obs_offset: [u32; MAX_VEHICLES],
    pub start_x: [f32; MAX_VEHICLES],
    pub start_y: [f32; MAX_VEHICLES],
    pub obstacles_active: u32,
    pub nobs_min: u32,
    pub cluster_fraction: f32,
    pub cluster_gap_min: f32,
    pub cluster_gap_max: f32,
    pub cur_fraction: f32,
    pub formation_share: f32,
    pub d_safe_auv: f32,
    pub failure_share: f32,
    pub geofence_range: f32,
    pub neighbour_range: f32,
    pub displaced_fraction: f32,
    pub displaced_jitter: f32,
    pub clear_water_gain: f32,
    pub d_safe_leader: f32,
    pub angle_bonus: f32,
    /// Radians.
    pub angle_bonus_width: f32,
    pub slot_speed: f32,
    pub slot_v_lo: f32,
    pub slot_v_hi: f32,
    /// Rad/s; 0: the rudder action is the rudder.
    pub turn_limit: [f32; MAX_VEHICLES],
    /// Rad/s with an obstacle's surface at the vehicle; 0: the limit does not open.
    pub turn_near: [f32; MAX_VEHICLES],
    /// M of surface distance at which the limit starts to open.
    pub turn_near_range: f32,
}

/// Size of `GpuParams` in bytes (also the WGSL struct's size, checked by the naga test).
pub const GPU_PARAMS_BYTES: usize = std::mem::size_of::<GpuParams>();
const _: () =
    assert!(GPU_PARAMS_BYTES == 4 * (22 + 12 + 4 + 16 + 12 + 12 + 12 + 8 + 9 * MAX_VEHICLES + 21));

impl GpuParams {
    /// Packs the parameters; derived values (radians, φ = exp(−Δt/T), the delay law's mass) are
    /// computed here with the same expressions as the CPU reference, so both see the same `f32`s.
    pub fn new(p: &EnvParams, l: &Layout) -> Self {
        let cfg: &Config = &p.cfg;
        let mut g = GpuParams::zeroed();
        g.coef = p.plant.c;
        g.m_inv[..9].copy_from_slice(&p.plant.m_inv);
        g.thrust_min = p.limits.thrust[0];
        g.thrust_max = p.limits.thrust[1];
        g.rudder_max = p.limits.rudder_max;
        g.dt = cfg.vehicle.dt;
        g.seed_lo = cfg.seed as u32;
        g.seed_hi = (cfg.seed >> 32) as u32;
        g.nveh = p.nveh as u32;
        g.substeps = p.substeps;
        g.ring_len = p.ring_len as u32;
        g.max_steps = cfg.env.max_steps;
        g.slots = cfg.env.obstacle_slots;
        g.nobs = cfg.obstacles.count;
        g.approach = cfg.approach.number() as u32;
        g.extended = cfg.obs_parts();
        g.collision_ends = cfg.env.collision_ends_episode as u32;
        g.randomize_start = cfg.env.randomize_start as u32;
        g.on_path = cfg.obstacles.on_path;
        g.current_enabled = cfg.current.enabled as u32;
        g.delay_enabled = cfg.delay.enabled as u32;
        g.nav_enabled = cfg.nav_error.enabled as u32;
        g.arena = cfg.env.arena_size;
        g.target_radius = cfg.env.target_radius;
        g.shell = cfg.env.shell_radius;
        g.r_det = cfg.env.detection_range;
        g.v_desired = cfg.env.desired_speed;
        g.jitter = cfg.env.start_jitter;
        g.start_heading =
            crate::sim::geometry::wrap_pi(cfg.formation.start_heading_deg.to_radians());
        g.obst_rmin = cfg.obstacles.radius_min;
        g.obst_rmax = cfg.obstacles.radius_max;
        g.path_lateral = cfg.obstacles.path_lateral;
        g.clearance = cfg.obstacles.clearance;
        g.d_safe = cfg.reward.d_safe;
        g.formation_share = cfg.reward.formation_share;
        g.d_safe_auv = cfg.reward.auv_margin();
        g.failure_share = cfg.reward.failure_share;
        g.geofence_range = cfg.env.geofence_range;
        g.neighbour_range = cfg.env.neighbour_range;
        g.displaced_fraction = cfg.env.displaced_fraction;
        g.displaced_jitter = cfg.env.displaced_jitter;
        g.clear_water_gain = cfg.reward.clear_water_gain;
        g.d_safe_leader = cfg.reward.leader_margin();
        g.angle_bonus = cfg.reward.angle_bonus;
        g.angle_bonus_width = cfg.reward.angle_bonus_width_deg.to_radians();
        g.slot_speed = cfg.reward.slot_speed;
        [g.slot_v_lo, g.slot_v_hi] = p.slot_speeds;
        g.turn_limit[..p.nveh].copy_from_slice(&p.turn_limit);
        g.turn_near[..p.nveh].copy_from_slice(&p.turn_near);
        g.turn_near_range = p.turn_near_range;
        g.w[..NUM_TERMS].copy_from_slice(&cfg.reward.weights());
        let c = &cfg.current;
        g.cur_speed_min = c.speed_range[0];
        g.cur_speed_max = c.speed_range[1];
        g.cur_dir_min = c.direction_range_deg[0].to_radians();
        g.cur_dir_max = c.direction_range_deg[1].to_radians();
        g.cur_phi = p.cur_phi;
        g.cur_speed_sigma = c.speed_sigma;
        g.cur_dir_sigma = c.direction_sigma_deg.to_radians();
        let d = &cfg.delay;
        g.delay_mode = d.mode;
        g.delay_fmax = p.delay_fmax;
        let ne = &cfg.nav_error;
        g.nav_phi = p.nav_phi;
        g.nav_sigma_xy = ne.sigma_xy;
        g.nav_sigma_psi = ne.sigma_psi_deg.to_radians();
        g.off_veh = l.off_veh as u32;
        g.off_nav = l.off_nav as u32;
        g.off_ring = l.off_ring as u32;
        g.off_misc = l.off_misc as u32;
        g.off_obst = l.off_obst as u32;
        g.off_ret = l.off_ret as u32;
        g.stride = l.stride as u32;
        g.obs_row = p.obs_row as u32;
        g.obstacles_active = p.obstacles_active as u32;
        g.nobs_min = cfg.obstacles.min_count();
        g.cluster_fraction = cfg.obstacles.cluster_fraction;
        g.cluster_gap_min = cfg.obstacles.cluster_gap[0];
        g.cluster_gap_max = cfg.obstacles.cluster_gap[1];
        g.cur_fraction = cfg.current.fraction;
        g.start_x[0] = cfg.formation.leader_start[0];
        g.start_y[0] = cfg.formation.leader_start[1];
        for v in 0..p.nveh {
            g.parent[v] = p.parent[v] as u32;
            g.desired_dist[v] = p.desired_dist[v];
            g.desired_angle[v] = p.desired_angle[v];
            g.obs_dim[v] = p.obs_dim[v] as u32;
            g.obs_offset[v] = p.obs_offset[v] as u32;
            if v > 0 {
                g.start_x[v] = cfg.formation.followers[v - 1].start[0];
                g.start_y[v] = cfg.formation.followers[v - 1].start[1];
            }
        }
        g
    }
}

/// One step's outputs, on the device (`f32` tensors, row-major, see the module doc).
#[derive(Clone, Debug)]
pub struct DeviceOutput {
    /// `n × obs_row`.
    pub obs: Tensor<1>,
    /// `n × obs_row`.
    pub final_obs: Tensor<1>,
    /// `n × nveh`.
    pub reward: Tensor<1>,
    /// `n × nveh × NUM_TERMS`.
    pub terms: Tensor<1>,
    /// `n × 4`: terminated, truncated, events, episode length.
    pub done: Tensor<1>,
    /// `n × nveh`.
    pub episode_return: Tensor<1>,
}

/// How each row's episode stood after a step, on the host.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct Flags {
    /// Ended by target, collision (if configured) or leaving the arena.
    pub terminated: Vec<bool>,
    /// Ended by the time limit only.
    pub truncated: Vec<bool>,
    /// `sim::env::event` bits.
    pub events: Vec<u32>,
    /// Length in decisions of an episode that ended (0 where none ended).
    pub episode_length: Vec<u32>,
}

/// N formations on a wgpu device.
pub struct WgslEnv {
    params: EnvParams,
    layout: Layout,
    n: usize,
    state: CubeTensor,
    gpu_params: CubeTensor,
    out: Option<DeviceOutput>,
    step: u32,
    template: RowState,
}

impl WgslEnv {
    /// `n` formations under `cfg` on `device` (a wgpu device), reset with step key 0.
    /// `max_binding` is the device's largest storage binding in bytes: a batch that needs more in
    /// one buffer is refused with a message saying what to change.
    pub fn new(
        cfg: &Config,
        n: usize,
        device: &Device,
        max_binding: u64,
    ) -> Result<Self, InputError> {
        let params = EnvParams::new(cfg)?;
        let layout = Layout::new(&params);
        let largest = [
            ("state", layout.stride),
            ("obs", params.obs_row),
            ("terms", params.nveh * NUM_TERMS),
        ]
        .into_iter()
        .max_by_key(|(_, per_row)| *per_row)
        .unwrap();
        let need = (n * largest.1 * 4) as u64;
        if need > max_binding {
            let fit = max_binding / (largest.1 as u64 * 4);
            return Err(InputError::new(format!(
                "--envs {n}: the `{}` buffer needs {:.1} MiB in one storage binding but the device allows {:.1} MiB (max_storage_buffer_binding_size); use --envs {fit} or fewer",
                largest.0,
                need as f64 / 1048576.0,
                max_binding as f64 / 1048576.0
            )));
        }
        let state = primitive(Tensor::<1>::zeros([n * layout.stride], device));
        let g = GpuParams::new(&params, &layout);
        let gpu_params = bytes(&state, bytemuck::bytes_of(&g));
        let template = RowState {
            veh: vec![[0.0; 6]; params.nveh],
            nav: vec![[0.0; 3]; params.nveh],
            ring: vec![[0.0; 6]; params.ring_len * params.nveh],
            head: 0,
            target: [0.0; 2],
            obstacles: vec![[0.0; 3]; cfg.obstacles.count as usize],
            current: [0.0; 3],
            t: 0,
            ep_return: vec![0.0; params.nveh],
            prev_rudder: vec![0.0; params.nveh],
        };
        let mut env = WgslEnv {
            params,
            layout,
            n,
            state,
            gpu_params,
            out: None,
            step: 0,
            template,
        };
        env.reset_all();
        Ok(env)
    }

    /// Static parameters (shared with the CPU reference).
    pub fn params(&self) -> &EnvParams {
        &self.params
    }

    /// Number of rows.
    pub fn len(&self) -> usize {
        self.n
    }

    /// Whether the batch has no rows.
    pub fn is_empty(&self) -> bool {
        self.n == 0
    }

    /// The state layout.
    pub fn layout(&self) -> &Layout {
        &self.layout
    }

    /// Turns obstacles on or off for episodes that start from now on (re-uploads the parameters).
    pub fn set_obstacles_active(&mut self, on: bool) {
        self.params.obstacles_active = on;
        self.upload_params();
    }

    /// Sets `reward.formation_share` from the next decision on (re-uploads the parameters).
    pub fn set_formation_share(&mut self, share: f32) {
        self.params.cfg.reward.formation_share = share;
        self.upload_params();
    }

    /// Sets `reward.slot_speed` from the next decision on (re-uploads the parameters).
    pub fn set_slot_speed(&mut self, gain: f32) {
        self.params.cfg.reward.slot_speed = gain;
        self.upload_params();
    }

    fn upload_params(&mut self) {
        let g = GpuParams::new(&self.params, &self.layout);
        self.gpu_params = bytes(&self.state, bytemuck::bytes_of(&g));
    }

    /// Resets every row with step key 0.
    pub fn reset_all(&mut self) {
        self.step = 0;
        let actions = primitive(Tensor::<1>::zeros(
            [self.n * self.params.nveh * 2],
            &self.device(),
        ));
        self.out = Some(self.launch(Kernel::Reset, &actions));
    }

    /// One decision of every row; `actions` is a flat `n × nveh × 2` tensor on this device.
    pub fn step(&mut self, actions: Tensor<1>) -> &DeviceOutput {
        assert_eq!(
            actions.dims()[0],
            self.n * self.params.nveh * 2,
            "actions must be n × nveh × 2"
        );
        self.step += 1;
        let a = burn::backend::wgpu::into_contiguous(primitive(actions));
        self.out = Some(self.launch(Kernel::Step, &a));
        self.out.as_ref().unwrap()
    }

    /// Uploads host actions and steps (tests and benchmarks).
    pub fn step_host(&mut self, actions: &[f32]) -> &DeviceOutput {
        let t = Tensor::<1>::from_data(
            TensorData::new(actions.to_vec(), [actions.len()]),
            &self.device(),
        );
        self.step(t)
    }

    /// Steps taken since the last reset (the key of the next step's draws is this + 1).
    pub fn step_count(&self) -> u32 {
        self.step
    }

    /// The outputs of the last step or reset.
    pub fn output(&self) -> &DeviceOutput {
        self.out.as_ref().expect("reset at construction")
    }

    /// The device.
    pub fn device(&self) -> Device {
        tensor(self.state.clone()).device()
    }

    fn launch(&self, kernel: Kernel, actions: &CubeTensor) -> DeviceOutput {
        let s = &self.state;
        let (n, p) = (self.n, &self.params);
        let obs = empty(s, n * p.obs_row);
        let final_obs = empty(s, n * p.obs_row);
        let reward = empty(s, n * p.nveh);
        let terms = empty(s, n * p.nveh * NUM_TERMS);
        let done = empty(s, n * 4);
        let episode_return = empty(s, n * p.nveh);
        let stepinfo = bytes(s, bytemuck::cast_slice(&[self.step, n as u32, 0, 0]));
        launch(
            kernel,
            WORKGROUP,
            n,
            &[
                &self.gpu_params,
                &stepinfo,
                s,
                actions,
                &obs,
                &final_obs,
                &reward,
                &terms,
                &done,
                &episode_return,
            ],
        );
        DeviceOutput {
            obs: tensor(obs),
            final_obs: tensor(final_obs),
            reward: tensor(reward),
            terms: tensor(terms),
            done: tensor(done),
            episode_return: tensor(episode_return),
        }
    }

    /// Copies the last outputs to the host in the CPU reference's format.
    pub fn read_output(&self) -> StepOutput {
        let o = self.output();
        let flags = self.read_flags();
        StepOutput {
            obs: host(o.obs.clone()),
            final_obs: host(o.final_obs.clone()),
            reward: host(o.reward.clone()),
            terms: host(o.terms.clone()),
            terminated: flags.terminated,
            truncated: flags.truncated,
            events: flags.events,
            episode_return: host(o.episode_return.clone()),
            episode_length: flags.episode_length,
        }
    }

    /// The last step's flags read back and decoded (the one place that knows the `done` layout:
    /// `[terminated, truncated, events, episode length]` per row, all `f32`).
    pub fn read_flags(&self) -> Flags {
        let done = host(self.output().done.clone());
        Flags {
            terminated: done.chunks(4).map(|d| d[0] != 0.0).collect(),
            truncated: done.chunks(4).map(|d| d[1] != 0.0).collect(),
            events: done.chunks(4).map(|d| d[2] as u32).collect(),
            episode_length: done.chunks(4).map(|d| d[3] as u32).collect(),
        }
    }

    /// Copies every row's state to the host.
    pub fn read_rows(&self) -> Vec<RowState> {
        let data = host(tensor(self.state.clone()));
        data.chunks(self.layout.stride)
            .map(|c| self.layout.unpack(c, &self.template))
            .collect()
    }

    /// Replaces every row's state (tests resynchronise the CPU reference and the kernel with it).
    pub fn write_rows(&mut self, rows: &[RowState]) {
        assert_eq!(rows.len(), self.n);
        let mut data = vec![0.0f32; self.n * self.layout.stride];
        for (row, chunk) in rows.iter().zip(data.chunks_mut(self.layout.stride)) {
            self.layout.pack(row, chunk);
        }
        self.state = primitive(Tensor::<1>::from_data(
            TensorData::new(data, [self.n * self.layout.stride]),
            &self.device(),
        ));
    }

    /// Blocks until the device has finished all queued work (for timing).
    pub fn sync(&self) {
        let _ = host(self.output().done.clone().slice([0..1]));
    }
}

/// Runs the probe kernel on `device`: for each key `[seed lo, seed hi, env, step, stream, index]`
/// returns `[draw_u32, uniform01 bits, normal bits, uniform_range(-3, 5) bits]`.
pub fn probe_draws(device: &Device, keys: &[[u32; 6]]) -> Vec<[u32; 4]> {
    let like = primitive(Tensor::<1>::zeros([1], device));
    let key_buf = bytes(&like, bytemuck::cast_slice(keys));
    let n = keys.len();
    let out = empty(&like, 4 * n);
    launch(Kernel::Probe, 64, n, &[&key_buf, &out]);
    let data = tensor(out).into_data();
    let words: &[u32] = bytemuck::cast_slice(data.as_bytes());
    words.chunks(4).map(|w| [w[0], w[1], w[2], w[3]]).collect()
}
