// shoal — WGSL twin of src/sim/env.rs: one invocation steps (or resets) one formation.
// Appended to params.wgsl + common.wgsl by the host (`kernels::render`), which fills in the
// workgroup size and the entry point's body (reset or step).
// Bindings follow the argument order of `WgslEnv::launch` (src/gpu/wgsl_env.rs); all read_write
// (burn's pooled buffers conflict with read-only bindings).
// Twins: reset_row, place_obstacles, fill_history, measured, step_row, is_terminal, check_events,
// gauss_markov_step, update_disturbances, reward_terms, total_reward, delay_substeps, sense, observe.
// Without a twin (row layout plumbing, or a Rust closure): load_row, store_row, obstacle, ring_at,
// ring_get, ring_put, ring_ago (`ago`), clear_of (`clear`), push, push_bearings, is_finite
// (`f32::is_finite`), row_key.
// Generated constants (gpu::kernels::shared_constants): EV_*, RI_*, OBSTACLE_TRIES, MAX_VEHICLES.

@group(0) @binding(0) var<storage, read_write> params: Params;
@group(0) @binding(1) var<storage, read_write> stepinfo: array<u32>;   // [step k, n_rows, 0, 0]
@group(0) @binding(2) var<storage, read_write> state: array<f32>;      // n × params.stride
@group(0) @binding(3) var<storage, read_write> actions: array<f32>;    // n × nveh × 2
@group(0) @binding(4) var<storage, read_write> obs: array<f32>;        // n × obs_row
@group(0) @binding(5) var<storage, read_write> final_obs: array<f32>;  // n × obs_row
@group(0) @binding(6) var<storage, read_write> reward: array<f32>;     // n × nveh
@group(0) @binding(7) var<storage, read_write> terms_out: array<f32>;  // n × nveh × NUM_TERMS
@group(0) @binding(8) var<storage, read_write> done: array<f32>;       // n × 4: terminated, truncated, events, length
@group(0) @binding(9) var<storage, read_write> ep_ret_out: array<f32>; // n × nveh

// The row being worked on (RowState's scalar and per-vehicle parts; ring, obstacles, returns and
// the previous rudder commands stay in `state`).
var<private> base: u32;
var<private> row_env: u32;
var<private> veh: array<State6, 16>;
var<private> nav: array<array<f32, 3>, 16>;
var<private> head: u32;
var<private> t: u32;
var<private> tgt: vec2<f32>;
var<private> current: vec3<f32>;
var<private> terms: array<f32, 11>;
var<private> slot_scaled: array<f32, 8>;
var<private> slot_bearing: array<f32, 8>;
var<private> slot_filled: array<bool, 8>;

fn load_row(env: u32) {
    row_env = env;
    base = env * params.stride;
    for (var v = 0u; v < params.nveh; v++) {
        for (var i = 0u; i < 6u; i++) {
            veh[v].s[i] = state[base + params.off_veh + v * 6u + i];
        }
        for (var i = 0u; i < 3u; i++) {
            nav[v][i] = state[base + params.off_nav + v * 3u + i];
        }
    }
    let m = base + params.off_misc;
    head = u32(state[m]);
    t = u32(state[m + 1u]);
    tgt = vec2<f32>(state[m + 2u], state[m + 3u]);
    current = vec3<f32>(state[m + 4u], state[m + 5u], state[m + 6u]);
}

fn store_row() {
    for (var v = 0u; v < params.nveh; v++) {
        for (var i = 0u; i < 6u; i++) {
            state[base + params.off_veh + v * 6u + i] = veh[v].s[i];
        }
        for (var i = 0u; i < 3u; i++) {
            state[base + params.off_nav + v * 3u + i] = nav[v][i];
        }
    }
    let m = base + params.off_misc;
    state[m] = f32(head);
    state[m + 1u] = f32(t);
    state[m + 2u] = tgt.x;
    state[m + 3u] = tgt.y;
    state[m + 4u] = current.x;
    state[m + 5u] = current.y;
    state[m + 6u] = current.z;
}

fn obstacle(j: u32) -> vec3<f32> {
    let o = base + params.off_obst + 3u * j;
    return vec3<f32>(state[o], state[o + 1u], state[o + 2u]);
}

fn ring_at(slot: u32, v: u32, i: u32) -> f32 {
    return state[base + params.off_ring + (slot * params.nveh + v) * 6u + i];
}

fn ring_get(slot: u32, v: u32) -> State6 {
    var out: State6;
    for (var i = 0u; i < 6u; i++) {
        out.s[i] = ring_at(slot, v, i);
    }
    return out;
}

fn measured(v: u32) -> State6 {
    var out = veh[v];
    out.s[0] = veh[v].s[0] + nav[v][0];
    out.s[1] = veh[v].s[1] + nav[v][1];
    out.s[2] = veh[v].s[2] + nav[v][2];
    return out;
}

fn ring_put(slot: u32, v: u32, m: State6) {
    for (var i = 0u; i < 6u; i++) {
        state[base + params.off_ring + (slot * params.nveh + v) * 6u + i] = m.s[i];
    }
}

fn fill_history() {
    head = 0u;
    for (var slot = 0u; slot < params.ring_len; slot++) {
        for (var v = 0u; v < params.nveh; v++) {
            ring_put(slot, v, measured(v));
        }
    }
}

fn place_obstacles(key: Key) {
    let lx = veh[0].s[0];
    let ly = veh[0].s[1];
    let tx = tgt.x;
    let ty = tgt.y;
    let len = max(sqrt((tx - lx) * (tx - lx) + (ty - ly) * (ty - ly)), 1e-3);
    let ex = (tx - lx) / len;
    let ey = (ty - ly) / len;
    let size = params.arena;
    let lo = params.nobs_min;
    var count = params.nobs;
    if (lo < params.nobs) {
        let span = f32(params.nobs - lo + 1u);
        count = lo + min(u32(uniform01(key, STREAM_RESET, RI_LAYOUT) * span), params.nobs - lo);
    }
    for (var j = 0u; j < params.nobs; j++) {
        var placed = vec3<f32>(0.0, 0.0, 0.0);
        // No tries while obstacles are off, or past this episode's count: those stay absent.
        let tries = select(0u, OBSTACLE_TRIES, params.obstacles_active != 0u && j < count);
        // Beside the previous obstacle, if it was placed.
        var prev = vec3<f32>(0.0, 0.0, 0.0);
        if (j > 0u) {
            prev = obstacle(j - 1u);
        }
        var cluster = false;
        if (j >= params.on_path && prev.z > 0.0) {
            cluster = uniform01(key, STREAM_RESET, RI_LAYOUT + 1u + j) < params.cluster_fraction;
        }
        for (var tr = 0u; tr < tries; tr++) {
            let i = RI_OBSTACLE + (j * OBSTACLE_TRIES + tr) * 4u;
            let r = uniform_range(key, STREAM_RESET, i, params.obst_rmin, params.obst_rmax);
            var x: f32;
            var y: f32;
            if (cluster) {
                let a = uniform_range(key, STREAM_RESET, i + 1u, -PI, PI);
                let d = prev.z + r + uniform_range(key, STREAM_RESET, i + 2u, params.cluster_gap_min, params.cluster_gap_max);
                x = prev.x + d * cos(a);
                y = prev.y + d * sin(a);
            } else if (j < params.on_path) {
                let along = uniform_range(key, STREAM_RESET, i + 1u, 0.25, 0.85) * len;
                let lat = uniform_range(key, STREAM_RESET, i + 2u, -params.path_lateral, params.path_lateral);
                x = lx + ex * along - ey * lat;
                y = ly + ey * along + ex * lat;
            } else {
                x = uniform_range(key, STREAM_RESET, i + 1u, r, size - r);
                y = uniform_range(key, STREAM_RESET, i + 2u, r, size - r);
            }
            // Clustered ones stay inside the arena as the uniform ones do.
            let inside = x >= r && x <= size - r && y >= r && y <= size - r;
            var ok = (!cluster || inside) && clear_of(x, y, r, tx, ty, params.target_radius);
            for (var v = 0u; v < params.nveh; v++) {
                ok = ok && clear_of(x, y, r, veh[v].s[0], veh[v].s[1], params.shell);
            }
            if (ok) {
                placed = vec3<f32>(x, y, r);
                break;
            }
        }
        let o = base + params.off_obst + 3u * j;
        state[o] = placed.x;
        state[o + 1u] = placed.y;
        state[o + 2u] = placed.z;
    }
}

// The `clear` closure of place_obstacles.
fn clear_of(x: f32, y: f32, r: f32, px: f32, py: f32, margin: f32) -> bool {
    let d = sqrt((x - px) * (x - px) + (y - py) * (y - py));
    return d >= r + margin + params.clearance;
}

fn reset_row(key: Key) {
    let size = params.arena;
    let perim = 4.0 * size * uniform01(key, STREAM_RESET, RI_TARGET);
    let side = min(floor(perim / size), 3.0);
    let along = perim - side * size;
    let sd = u32(side);
    if (sd == 0u) {
        tgt = vec2<f32>(along, 0.0);
    } else if (sd == 1u) {
        tgt = vec2<f32>(size, along);
    } else if (sd == 2u) {
        tgt = vec2<f32>(size - along, size);
    } else {
        tgt = vec2<f32>(0.0, size - along);
    }
    if (params.randomize_start != 0u) {
        let lo = 0.4 * size;
        let hi = 0.6 * size;
        let lx = uniform_range(key, STREAM_RESET, RI_START, lo, hi);
        let ly = uniform_range(key, STREAM_RESET, RI_START + 1u, lo, hi);
        let heading = uniform_range(key, STREAM_RESET, RI_START + 2u, -PI, PI);
        veh[0].s = array<f32, 6>(lx, ly, heading, 0.0, 0.0, 0.0);
        var j = params.jitter;
        if (uniform01(key, STREAM_RESET, RI_DISPLACED) < params.displaced_fraction) {
            j = params.displaced_jitter;
        }
        for (var v = 1u; v < params.nveh; v++) {
            let par = veh[params.parent[v]];
            let bearing = heading + params.desired_angle[v];
            let jx = uniform_range(key, STREAM_RESET, RI_START + 2u * v + 1u, -j, j);
            let jy = uniform_range(key, STREAM_RESET, RI_START + 2u * v + 2u, -j, j);
            let x = par.s[0] + params.desired_dist[v] * cos(bearing) + jx;
            let y = par.s[1] + params.desired_dist[v] * sin(bearing) + jy;
            veh[v].s = array<f32, 6>(x, y, heading, 0.0, 0.0, 0.0);
        }
    } else {
        for (var v = 0u; v < params.nveh; v++) {
            veh[v].s = array<f32, 6>(params.start_x[v], params.start_y[v], params.start_heading, 0.0, 0.0, 0.0);
        }
    }
    place_obstacles(key);
    var has_current = false;
    if (params.current_enabled != 0u) {
        has_current = uniform01(key, STREAM_RESET, RI_CURRENT + 2u) < params.cur_fraction;
    }
    if (has_current) {
        current = vec3<f32>(
            uniform_range(key, STREAM_RESET, RI_CURRENT, params.cur_speed_min, params.cur_speed_max),
            uniform_range(key, STREAM_RESET, RI_CURRENT + 1u, params.cur_dir_min, params.cur_dir_max),
            1.0,
        );
    } else {
        current = vec3<f32>(0.0, 0.0, 0.0);
    }
    for (var v = 0u; v < params.nveh; v++) {
        if (params.nav_enabled != 0u) {
            let i = RI_NAV + 3u * v;
            nav[v][0] = params.nav_sigma_xy * normal(key, STREAM_RESET, i);
            nav[v][1] = params.nav_sigma_xy * normal(key, STREAM_RESET, i + 1u);
            nav[v][2] = params.nav_sigma_psi * normal(key, STREAM_RESET, i + 2u);
        } else {
            nav[v] = array<f32, 3>(0.0, 0.0, 0.0);
        }
    }
    fill_history();
    t = 0u;
    for (var v = 0u; v < params.nveh; v++) {
        state[base + params.off_ret + v] = 0.0;
        state[prev_rudder_at(v)] = 0.0;
    }
}

// RowState::prev_rudder: the `nveh` values after the returns (Layout in wgsl_env.rs).
fn prev_rudder_at(v: u32) -> u32 {
    return base + params.off_ret + params.nveh + v;
}

fn is_terminal(events: u32) -> bool {
    let always = EV_REACHED | EV_LEFT_ARENA | EV_NONFINITE;
    let collision = EV_OBSTACLE_COLLISION | EV_AUV_COLLISION;
    return (events & always) != 0u || (params.collision_ends != 0u && (events & collision) != 0u);
}

fn is_finite(x: f32) -> bool {
    // Exponent bits all ones = inf or NaN (WGSL has no isFinite and may assume NaN never occurs).
    return (bitcast<u32>(x) & 0x7f800000u) != 0x7f800000u;
}

// Returns (event bits, failed-vehicle mask).
fn check_events() -> vec2<u32> {
    var ev = 0u;
    var failed = 0u;
    let l = veh[0];
    let dx = tgt.x - l.s[0];
    let dy = tgt.y - l.s[1];
    if (dx * dx + dy * dy <= params.target_radius * params.target_radius) {
        ev = ev | EV_REACHED;
    }
    for (var v = 0u; v < params.nveh; v++) {
        let s = veh[v];
        var finite = true;
        for (var i = 0u; i < 6u; i++) {
            finite = finite && is_finite(s.s[i]);
        }
        if (!finite) {
            ev = ev | EV_NONFINITE;
            failed = failed | (1u << v);
        }
        for (var j = 0u; j < params.nobs; j++) {
            let o = obstacle(j);
            if (o.z > 0.0) {
                let ox = o.x - s.s[0];
                let oy = o.y - s.s[1];
                let reach = o.z + params.shell;
                if (ox * ox + oy * oy < reach * reach) {
                    ev = ev | EV_OBSTACLE_COLLISION;
                    failed = failed | (1u << v);
                }
            }
        }
        for (var w = v + 1u; w < params.nveh; w++) {
            let q = veh[w];
            let ax = q.s[0] - s.s[0];
            let ay = q.s[1] - s.s[1];
            let reach = 2.0 * params.shell;
            if (ax * ax + ay * ay < reach * reach) {
                ev = ev | EV_AUV_COLLISION;
                failed = failed | (1u << v) | (1u << w);
            }
        }
        if (s.s[0] < 0.0 || s.s[0] > params.arena || s.s[1] < 0.0 || s.s[1] > params.arena) {
            ev = ev | EV_LEFT_ARENA;
            failed = failed | (1u << v);
        }
    }
    return vec2<u32>(ev, failed);
}

fn gauss_markov_step(x: f32, mean: f32, phi: f32, sigma: f32, z: f32) -> f32 {
    return mean + phi * (x - mean) + sigma * sqrt(1.0 - phi * phi) * z;
}

fn update_disturbances(key: Key) {
    if (current.z != 0.0) {
        let phi = params.cur_phi;
        let s0 = params.cur_speed_min;
        let s1 = params.cur_speed_max;
        let d0 = params.cur_dir_min;
        let d1 = params.cur_dir_max;
        let zs = normal(key, STREAM_CURRENT, 0u);
        let zd = normal(key, STREAM_CURRENT, 1u);
        current.x = clamp(gauss_markov_step(current.x, 0.5 * (s0 + s1), phi, params.cur_speed_sigma, zs), s0, s1);
        current.y = clamp(gauss_markov_step(current.y, 0.5 * (d0 + d1), phi, params.cur_dir_sigma, zd), d0, d1);
    }
    if (params.nav_enabled != 0u) {
        let phi = params.nav_phi;
        let sig = array<f32, 3>(params.nav_sigma_xy, params.nav_sigma_xy, params.nav_sigma_psi);
        for (var v = 0u; v < params.nveh; v++) {
            for (var a = 0u; a < 3u; a++) {
                let z = normal(key, STREAM_NAV, 3u * v + a);
                nav[v][a] = gauss_markov_step(nav[v][a], 0.0, phi, sig[a], z);
            }
        }
    }
}

// Whether no active obstacle's surface is within r_det of (x, y). Twin: `clear_water`.
fn clear_water(x: f32, y: f32) -> bool {
    for (var j = 0u; j < params.nobs; j++) {
        let o = obstacle(j);
        if (o.z > 0.0 && sqrt((o.x - x) * (o.x - x) + (o.y - y) * (o.y - y)) - o.z <= params.r_det) {
            return false;
        }
    }
    return true;
}

// The clear-water bearing bonus b * max(0, 1 - |e| / w) for the angle term ta = -|e|.
// Twin: `angle_bonus`.
fn angle_bonus(ta: f32) -> f32 {
    if (params.angle_bonus > 0.0) {
        return params.angle_bonus * max(1.0 + ta / params.angle_bonus_width, 0.0);
    }
    return 0.0;
}

fn reward_terms(v: u32, input: vec2<f32>, events: u32, failed: u32) {
    for (var k = 0u; k < NUM_TERMS; k++) {
        terms[k] = 0.0;
    }
    var d_safe = params.d_safe;
    if (v == 0u) {
        d_safe = params.d_safe_leader;
    }
    let s = veh[v];
    if (v == 0u) {
        let los = atan2(tgt.y - s.s[1], tgt.x - s.s[0]);
        terms[T_TARGET] = -abs(wrap_pi(los - s.s[2]));
        let vd = params.v_desired;
        terms[T_SPEED] = -abs((sqrt(s.s[3] * s.s[3] + s.s[4] * s.s[4]) - vd) / vd);
        if ((events & EV_REACHED) != 0u) {
            terms[T_GOAL] = 1.0;
        }
    } else {
        let par = veh[params.parent[v]];
        let f = formation_terms(par.s[0], par.s[1], par.s[2], s.s[0], s.s[1], params.desired_dist[v], params.desired_angle[v]);
        var gain = 1.0;
        var bonus = 0.0;
        if (clear_water(s.s[0], s.s[1])) {
            gain = 1.0 + params.clear_water_gain;
            bonus = angle_bonus(f.y);
        }
        terms[T_DISTANCE] = gain * f.x;
        terms[T_ANGLE] = gain * f.y + bonus;
    }
    let share = params.formation_share;
    if (share > 0.0) {
        var sd = 0.0;
        var sa = 0.0;
        var n = 0u;
        for (var w = 1u; w < params.nveh; w++) {
            if (params.parent[w] == v) {
                let q = veh[w];
                let f = formation_terms(s.s[0], s.s[1], s.s[2], q.s[0], q.s[1], params.desired_dist[w], params.desired_angle[w]);
                sd += f.x;
                sa += f.y;
                n += 1u;
            }
        }
        if (n > 0u) {
            terms[T_DISTANCE] += share * (sd / f32(n));
            terms[T_ANGLE] += share * (sa / f32(n));
        }
    }
    let slot_gain = params.slot_speed;
    if (slot_gain > 0.0) {
        var ex = 0.0;
        var n = 0u;
        for (var w = 1u; w < params.nveh; w++) {
            if (params.parent[w] == v) {
                ex += slot_speed_excess(s.s[2], s.s[3], s.s[4], s.s[5], params.desired_dist[w], params.desired_angle[w], current.x, current.y, params.slot_v_lo, params.slot_v_hi);
                n += 1u;
            }
        }
        if (n > 0u) {
            terms[T_SPEED] -= slot_gain * ex / (f32(n) * params.v_desired);
        }
    }
    var oa = 0.0;
    if (params.approach == 1u) {
        for (var j = 0u; j < params.nobs; j++) {
            let o = obstacle(j);
            if (o.z > 0.0) {
                let d = sqrt((o.x - s.s[0]) * (o.x - s.s[0]) + (o.y - s.s[1]) * (o.y - s.s[1]));
                if (d - o.z <= params.r_det) {
                    oa += avoid_penalty(d, params.shell + d_safe + o.z);
                }
            }
        }
    } else if (v == 0u) {
        let c = circumcircle(vec2<f32>(s.s[0], s.s[1]), vec2<f32>(veh[1].s[0], veh[1].s[1]), vec2<f32>(veh[2].s[0], veh[2].s[1]));
        for (var j = 0u; j < params.nobs; j++) {
            let o = obstacle(j);
            if (o.z > 0.0) {
                let d_lo = sqrt((o.x - s.s[0]) * (o.x - s.s[0]) + (o.y - s.s[1]) * (o.y - s.s[1]));
                if (d_lo - o.z <= params.r_det) {
                    let d_co = sqrt((o.x - c.x) * (o.x - c.x) + (o.y - c.y) * (o.y - c.y));
                    oa += avoid_penalty(d_co, c.z + d_safe + o.z);
                }
            }
        }
    }
    terms[T_OBSTACLE] = oa;
    var ca = 0.0;
    for (var w = 0u; w < params.nveh; w++) {
        if (w != v) {
            let q = veh[w];
            let d = sqrt((q.s[0] - s.s[0]) * (q.s[0] - s.s[0]) + (q.s[1] - s.s[1]) * (q.s[1] - s.s[1]));
            ca += avoid_penalty(d, 2.0 * (params.shell + params.d_safe_auv));
        }
    }
    terms[T_COLLISION_AVOID] = ca;
    terms[T_THRUST] = -abs(input.x) / params.thrust_max;
    terms[T_RUDDER] = -abs(input.y) / params.rudder_max;
    terms[T_RUDDER_CHANGE] = rudder_change(input.y, state[prev_rudder_at(v)], params.rudder_max);
    if ((failed & (1u << v)) != 0u) {
        terms[T_FAILURE] = -1.0;
    } else if (failed != 0u) {
        var leads = false;
        for (var w = 1u; w < params.nveh; w++) {
            if (params.parent[w] == v) {
                leads = true;
            }
        }
        if (leads) {
            terms[T_FAILURE] = -params.failure_share;
        }
    }
}

fn total_reward() -> f32 {
    var s = 0.0;
    for (var k = 0u; k < NUM_TERMS; k++) {
        s += params.w[k] * terms[k];
    }
    return s;
}

fn delay_substeps(key: Key, link: u32) -> u32 {
    if (params.delay_enabled == 0u) {
        return 0u;
    }
    let sigma = params.delay_mode;
    let f_max = params.delay_fmax;
    let u = uniform01(key, STREAM_DELAY, link);
    let tau = sigma * sqrt(-2.0 * log(1.0 - u * f_max));
    return min(u32(floor(tau / params.dt + 0.5)), params.ring_len - 1u);
}

fn sense(x: f32, y: f32, psi: f32) {
    let k = params.slots;
    var dist: array<f32, 8>;
    for (var i = 0u; i < MAX_SLOTS; i++) {
        slot_scaled[i] = 0.0;
        slot_bearing[i] = 0.0;
        slot_filled[i] = false;
        dist[i] = 3.0e38;
    }
    for (var j = 0u; j < params.nobs; j++) {
        let o = obstacle(j);
        if (o.z <= 0.0) {
            continue;
        }
        let dx = o.x - x;
        let dy = o.y - y;
        let surface = max(sqrt(dx * dx + dy * dy) - o.z, 0.0);
        if (surface > params.r_det) {
            continue;
        }
        var jj = k;
        while (jj > 0u && surface < dist[jj - 1u]) {
            jj -= 1u;
        }
        if (jj >= k) {
            continue;
        }
        var i = k - 1u;
        while (i > jj) {
            dist[i] = dist[i - 1u];
            slot_scaled[i] = slot_scaled[i - 1u];
            slot_bearing[i] = slot_bearing[i - 1u];
            slot_filled[i] = slot_filled[i - 1u];
            i -= 1u;
        }
        dist[jj] = surface;
        slot_scaled[jj] = (surface - params.r_det) / params.r_det;
        slot_bearing[jj] = relative_bearing(x, y, psi, o.x, o.y);
        slot_filled[jj] = true;
    }
}

var<private> obs_cursor: u32;
var<private> obs_final: bool;

fn push(x: f32) {
    if (obs_final) {
        final_obs[obs_cursor] = x;
    } else {
        obs[obs_cursor] = x;
    }
    obs_cursor += 1u;
}

fn ring_ago(v: u32, lag: u32) -> State6 {
    return ring_get((head + params.ring_len - lag) % params.ring_len, v);
}

fn push_bearings(k: u32) {
    for (var i = 0u; i < k; i++) {
        push(select(0.0, sin(slot_bearing[i]), slot_filled[i]));
        push(select(0.0, cos(slot_bearing[i]), slot_filled[i]));
    }
}

fn observe(key: Key, to_final: bool) {
    obs_final = to_final;
    let nveh = params.nveh;
    let k = params.slots;
    // Bits of the extended observation's parts (ObsPart::bit): 1 obstacle bearings, 2 own rates,
    // 4 heading difference, 8 circumcircle, 16 geofence, 32 neighbours, 64 relayed obstacle (approach
    // 2's followers), 128 the parent's yaw rate (followers), 256 the direct followers' errors
    // (the leader), 512 the own previous rudder (every vehicle); 0 = the paper observation.
    let parts = params.extended;
    let bearings = (parts & 1u) != 0u;
    let vd = params.v_desired;
    let r_det = params.r_det;
    for (var v = 0u; v < nveh; v++) {
        obs_cursor = row_env * params.obs_row + params.obs_offset[v];
        let me = ring_get(head, v);
        let truth = veh[v];
        let senses = v == 0u || params.approach == 1u;
        if (senses) {
            sense(truth.s[0], truth.s[1], truth.s[2]);
        }
        // The parent's yaw rate from its message (the parent-rate part, last).
        var parent_r = 0.0;
        if (v == 0u) {
            push(relative_bearing(me.s[0], me.s[1], me.s[2], tgt.x, tgt.y));
            push(me.s[3]);
            push(me.s[4]);
            push(me.s[5]);
            for (var i = 0u; i < k; i++) {
                push(slot_scaled[i]);
            }
            if (bearings) {
                push_bearings(k);
            }
            if (params.approach == 2u && (parts & 8u) != 0u) {
                let f1 = ring_ago(1u, delay_substeps(key, nveh + 1u));
                let f2 = ring_ago(2u, delay_substeps(key, nveh + 2u));
                let c = circumcircle(vec2<f32>(me.s[0], me.s[1]), vec2<f32>(f1.s[0], f1.s[1]), vec2<f32>(f2.s[0], f2.s[1]));
                let dx = c.x - me.s[0];
                let dy = c.y - me.s[1];
                let sp = sin(me.s[2]);
                let cp = cos(me.s[2]);
                push((cp * dx + sp * dy) / r_det);
                push((-sp * dx + cp * dy) / r_det);
                push(c.z / r_det);
            }
        } else {
            let lead = ring_ago(params.parent[v], delay_substeps(key, v));
            parent_r = lead.s[5];
            let g = formation_geometry(lead.s[0], lead.s[1], lead.s[2], me.s[0], me.s[1]);
            push((g.x - params.desired_dist[v]) / params.desired_dist[v]);
            push(wrap_pi(g.y - params.desired_angle[v]));
            push(wrap_pi(lead.s[2]));
            push(wrap_pi(me.s[2]));
            push((sqrt(lead.s[3] * lead.s[3] + lead.s[4] * lead.s[4]) - vd) / vd);
            push((sqrt(me.s[3] * me.s[3] + me.s[4] * me.s[4]) - vd) / vd);
            if (senses) {
                for (var i = 0u; i < k; i++) {
                    push(slot_scaled[i]);
                }
            }
            if ((parts & 2u) != 0u) {
                push(me.s[4]);
                push(me.s[5]);
            }
            if ((parts & 4u) != 0u) {
                push(wrap_pi(lead.s[2] - me.s[2]));
            }
            if (senses && bearings) {
                push_bearings(k);
            }
        }
        if ((parts & 16u) != 0u) {
            let g = geofence(params.arena, params.geofence_range, me.s[0], me.s[1], me.s[2]);
            push(g.x);
            push(g.y);
            push(g.z);
        }
        if ((parts & 32u) != 0u) {
            let n = nearest_vehicle(v, params.neighbour_range);
            push(n.x);
            push(n.y);
            push(n.z);
        }
        if (!senses && (parts & 64u) != 0u) {
            let q = relayed_obstacle(v);
            push(q.x);
            push(q.y);
            push(q.z);
        }
        if (v > 0u && (parts & 128u) != 0u) {
            push(parent_r);
        }
        // The leader: each direct follower's eq. 9 errors, from its delayed message to it.
        if (v == 0u && (parts & 256u) != 0u) {
            for (var u = 1u; u < nveh; u++) {
                if (params.parent[u] == 0u) {
                    let f = ring_ago(u, delay_substeps(key, nveh + u));
                    let g = formation_geometry(me.s[0], me.s[1], me.s[2], f.s[0], f.s[1]);
                    push((g.x - params.desired_dist[u]) / params.desired_dist[u]);
                    push(wrap_pi(g.y - params.desired_angle[u]));
                }
            }
        }
        // Every vehicle: the previous decision's last rudder over the rudder's range (own-rudder part, last).
        if ((parts & 512u) != 0u) {
            push(state[prev_rudder_at(v)] / params.rudder_max);
        }
    }
}

// The obstacle the leader relays to follower v: among those whose surface lies within r_det of
// the leader, the one whose surface is nearest to v, as v's sonar slot ((d_s - r_det)/r_det,
// sin b, cos b); zeros when none lies within r_det of v; ties to the lower index (true states).
// Twin: `sim::env::relayed_obstacle`.
fn relayed_obstacle(v: u32) -> vec3<f32> {
    let r_det = params.r_det;
    var best = 3.0e38;
    var out = vec3<f32>(0.0, 0.0, 0.0);
    for (var j = 0u; j < params.nobs; j++) {
        let o = obstacle(j);
        if (o.z <= 0.0) {
            continue;
        }
        let lx = o.x - veh[0].s[0];
        let ly = o.y - veh[0].s[1];
        if (max(sqrt(lx * lx + ly * ly) - o.z, 0.0) > r_det) {
            continue;
        }
        let dx = o.x - veh[v].s[0];
        let dy = o.y - veh[v].s[1];
        let surface = max(sqrt(dx * dx + dy * dy) - o.z, 0.0);
        if (surface <= r_det && surface < best) {
            best = surface;
            let b = relative_bearing(veh[v].s[0], veh[v].s[1], veh[v].s[2], o.x, o.y);
            out = vec3<f32>((surface - r_det) / r_det, sin(b), cos(b));
        }
    }
    return out;
}

// The nearest other vehicle seen from vehicle v (true states): ((d - range)/range, sin b, cos b),
// zeros when none is closer than range; ties to the lower index. Twin: `sim::env::nearest_vehicle`.
fn nearest_vehicle(v: u32, range: f32) -> vec3<f32> {
    var best = range;
    var found = false;
    var angle = 0.0;
    for (var u = 0u; u < params.nveh; u++) {
        if (u != v) {
            let dx = veh[u].s[0] - veh[v].s[0];
            let dy = veh[u].s[1] - veh[v].s[1];
            let d = sqrt(dx * dx + dy * dy);
            if (d < best) {
                best = d;
                angle = atan2(dy, dx);
                found = true;
            }
        }
    }
    if (!found) {
        return vec3<f32>(0.0, 0.0, 0.0);
    }
    let b = wrap_pi(angle - veh[v].s[2]);
    return vec3<f32>((best - range) / range, sin(b), cos(b));
}

// Vehicle v's turn limit: opened linearly towards turn_near as the nearest active obstacle's
// surface comes within turn_near_range of its true position. Twin: `EnvParams::limit_at`.
fn limit_at(v: u32) -> f32 {
    let limit = params.turn_limit[v];
    let near = params.turn_near[v];
    if (near <= limit) {
        return limit;
    }
    let x = veh[v].s[0];
    let y = veh[v].s[1];
    var gap = 3.0e38;
    for (var j = 0u; j < params.nobs; j++) {
        let o = obstacle(j);
        if (o.z > 0.0) {
            gap = min(gap, sqrt((o.x - x) * (o.x - x) + (o.y - y) * (o.y - y)) - o.z);
        }
    }
    let w = clamp(1.0 - gap / params.turn_near_range, 0.0, 1.0);
    return limit + (near - limit) * w;
}

fn command(v: u32, a_thrust: f32, a_rudder: f32) -> vec2<f32> {
    let xd = action_to_inputs(a_thrust, a_rudder);
    let limit = limit_at(v);
    if (limit > 0.0) {
        return vec2<f32>(xd.x, -limit * clamp(a_rudder, -1.0, 1.0));
    }
    return xd;
}

fn rudder_for(v: u32, c: f32) -> f32 {
    if (params.turn_limit[v] > 0.0) {
        return rate_loop_rudder(c, veh[v].s[5], params.rudder_max);
    }
    return c;
}

fn step_row(key: Key) {
    let nveh = params.nveh;
    let dt = params.dt;
    let ab = row_env * nveh * 2u;
    // Thrust and rudder commands; `inputs` holds the rudder applied last.
    var commands: array<vec2<f32>, 16>;
    var inputs: array<vec2<f32>, 16>;
    for (var v = 0u; v < nveh; v++) {
        commands[v] = command(v, actions[ab + 2u * v], actions[ab + 2u * v + 1u]);
        inputs[v] = commands[v];
    }
    let vc = current.x;
    let bc = current.y;
    var events = 0u;
    var failed = 0u;
    for (var sub = 0u; sub < params.substeps; sub++) {
        for (var v = 0u; v < nveh; v++) {
            inputs[v].y = rudder_for(v, commands[v].y);
            veh[v] = rk4_step(veh[v], inputs[v].x, inputs[v].y, vc, bc, dt);
        }
        head = (head + 1u) % params.ring_len;
        for (var v = 0u; v < nveh; v++) {
            ring_put(head, v, measured(v));
        }
        let e = check_events();
        events = events | e.x;
        failed = failed | e.y;
        if (is_terminal(events)) {
            break;
        }
    }
    for (var v = 0u; v < nveh; v++) {
        veh[v].s[2] = wrap_pi(veh[v].s[2]);
    }
    t += 1u;
    update_disturbances(key);

    for (var v = 0u; v < nveh; v++) {
        reward_terms(v, inputs[v], events, failed);
        let r = total_reward();
        reward[row_env * nveh + v] = r;
        for (var k = 0u; k < NUM_TERMS; k++) {
            terms_out[(row_env * nveh + v) * NUM_TERMS + k] = terms[k];
        }
        state[base + params.off_ret + v] += r;
    }
    for (var v = 0u; v < nveh; v++) {
        state[prev_rudder_at(v)] = inputs[v].y;
    }

    let terminated = is_terminal(events);
    let truncated = !terminated && t >= params.max_steps;
    if (truncated) {
        events = events | EV_TIME_LIMIT;
    }
    observe(key, true);
    var len = 0u;
    if (terminated || truncated) {
        for (var v = 0u; v < nveh; v++) {
            ep_ret_out[row_env * nveh + v] = state[base + params.off_ret + v];
        }
        len = t;
        reset_row(key);
        observe(key, false);
    } else {
        for (var v = 0u; v < nveh; v++) {
            ep_ret_out[row_env * nveh + v] = 0.0;
        }
        let o = row_env * params.obs_row;
        for (var i = 0u; i < params.obs_row; i++) {
            obs[o + i] = final_obs[o + i];
        }
    }
    let d = row_env * 4u;
    done[d] = select(0.0, 1.0, terminated);
    done[d + 1u] = select(0.0, 1.0, truncated);
    done[d + 2u] = f32(events);
    done[d + 3u] = f32(len);
}

fn row_key(env: u32) -> Key {
    return Key(params.seed_lo, params.seed_hi, env, stepinfo[0]);
}

@compute @workgroup_size({{ wg }})
fn main(@builtin(global_invocation_id) gid: vec3<u32>) {
    let env = gid.x;
    if (env >= stepinfo[1]) {
        return;
    }
    // Every binding must be statically used, or the pipeline layout drops it and burn's argument
    // list no longer matches (the reset body touches neither actions nor the step outputs).
    _ = actions[0];
    _ = reward[0];
    _ = terms_out[0];
    _ = done[0];
    _ = ep_ret_out[0];
    load_row(env);
    let key = row_key(env);
    {{ kernel }}
    store_row();
}
