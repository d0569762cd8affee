// shoal — WGSL twins of src/sim/vehicle.rs, src/sim/geometry.rs and src/sim/reward.rs (needs rng.wgsl for the
// constants and params.wgsl + a `params` binding). Every function has a Rust twin of the same name
// and keeps its order of operations; the host joins the files (`kernels::render`).
// Generated constants (gpu::kernels::shared_constants): MAX_SLOTS, NUM_TERMS, T_*, COLLINEAR_SIN,
// RATE_LOOP_GAIN, RATE_LOOP_FEEDFORWARD.

// ── vehicle.rs ───────────────────────────────────────────────────────────────────────────────
struct State6 {
    s: array<f32, 6>,
}

fn action_to_inputs(a_thrust: f32, a_rudder: f32) -> vec2<f32> {
    let at = clamp(a_thrust, -1.0, 1.0);
    let ar = clamp(a_rudder, -1.0, 1.0);
    let mid = 0.5 * (params.thrust_min + params.thrust_max);
    let half = 0.5 * (params.thrust_max - params.thrust_min);
    return vec2<f32>(mid + half * at, params.rudder_max * ar);
}

fn rate_loop_rudder(r_cmd: f32, r: f32, rudder_max: f32) -> f32 {
    return clamp(RATE_LOOP_GAIN * (r - r_cmd) + RATE_LOOP_FEEDFORWARD * r_cmd, -rudder_max, rudder_max);
}

fn derivs(st: State6, x_prop: f32, delta_r: f32, vc: f32, beta_c: f32) -> State6 {
    let c = params.coef;
    let psi = st.s[2];
    let u = st.s[3];
    let v = st.s[4];
    let r = st.s[5];
    let sp = sin(psi);
    let cp = cos(psi);
    let rel = beta_c - psi;
    let ur = u - vc * cos(rel);
    let vr = v - vc * sin(rel);
    let fu = c.m * (vr * r + c.x_g * r * r) + c.x_uu * abs(ur) * ur + c.x_vr * vr * r + c.x_rr * r * r + x_prop;
    let fv = -c.m * (ur * r - c.y_g * r * r)
        + c.y_vv * abs(vr) * vr
        + c.y_rr * abs(r) * r
        + c.y_ur * abs(ur) * r
        + c.y_uv * abs(ur) * vr
        + c.y_uud * ur * ur * delta_r;
    let fr = -c.m * (c.x_g * ur * r + c.y_g * vr * r)
        + c.n_vv * abs(vr) * vr
        + c.n_rr * abs(r) * r
        + c.n_ur * abs(ur) * r
        + c.n_uv * abs(ur) * vr
        + c.n_uud * ur * ur * delta_r;
    let mi = params.m_inv;
    var out: State6;
    out.s[0] = cp * u - sp * v;
    out.s[1] = sp * u + cp * v;
    out.s[2] = r;
    out.s[3] = mi[0] * fu + mi[1] * fv + mi[2] * fr;
    out.s[4] = mi[3] * fu + mi[4] * fv + mi[5] * fr;
    out.s[5] = mi[6] * fu + mi[7] * fv + mi[8] * fr;
    return out;
}

fn add_scaled(st: State6, k: State6, h: f32) -> State6 {
    var out = st;
    for (var i = 0u; i < 6u; i++) {
        out.s[i] = st.s[i] + h * k.s[i];
    }
    return out;
}

fn rk4_step(st: State6, x_prop: f32, delta_r: f32, vc: f32, beta_c: f32, dt: f32) -> State6 {
    let k1 = derivs(st, x_prop, delta_r, vc, beta_c);
    let s2 = add_scaled(st, k1, 0.5 * dt);
    let k2 = derivs(s2, x_prop, delta_r, vc, beta_c);
    let s3 = add_scaled(st, k2, 0.5 * dt);
    let k3 = derivs(s3, x_prop, delta_r, vc, beta_c);
    let s4 = add_scaled(st, k3, dt);
    let k4 = derivs(s4, x_prop, delta_r, vc, beta_c);
    var out = st;
    for (var i = 0u; i < 6u; i++) {
        out.s[i] = st.s[i] + dt / 6.0 * (k1.s[i] + 2.0 * k2.s[i] + 2.0 * k3.s[i] + k4.s[i]);
    }
    return out;
}

// ── geometry.rs ──────────────────────────────────────────────────────────────────────────────

fn wrap_pi(a: f32) -> f32 {
    return a - TAU * floor((a + PI) / TAU);
}

fn relative_bearing(x: f32, y: f32, psi: f32, px: f32, py: f32) -> f32 {
    return wrap_pi(atan2(py - y, px - x) - psi);
}

// The nearest arena edge: (clamp(d, 0, range) / range, sin β, cos β); ties to west, east, south,
// north in that order. Twin: `sim::env::geofence`.
fn geofence(size: f32, range: f32, x: f32, y: f32, psi: f32) -> vec3<f32> {
    var d = x;
    var dir = PI;
    if (size - x < d) {
        d = size - x;
        dir = 0.0;
    }
    if (y < d) {
        d = y;
        dir = -0.5 * PI;
    }
    if (size - y < d) {
        d = size - y;
        dir = 0.5 * PI;
    }
    let b = wrap_pi(dir - psi);
    return vec3<f32>(clamp(d, 0.0, range) / range, sin(b), cos(b));
}

// Returns (d_FL, λ_FL).
fn formation_geometry(lx: f32, ly: f32, lpsi: f32, fx: f32, fy: f32) -> vec2<f32> {
    let dx = fx - lx;
    let dy = fy - ly;
    return vec2<f32>(sqrt(dx * dx + dy * dy), relative_bearing(lx, ly, lpsi, fx, fy));
}

// Circle as (x, y, r).
fn longest_side_circle(a: vec2<f32>, b: vec2<f32>, c: vec2<f32>) -> vec3<f32> {
    let ab = (a.x - b.x) * (a.x - b.x) + (a.y - b.y) * (a.y - b.y);
    let bc = (b.x - c.x) * (b.x - c.x) + (b.y - c.y) * (b.y - c.y);
    let ca = (c.x - a.x) * (c.x - a.x) + (c.y - a.y) * (c.y - a.y);
    var p = c;
    var q = a;
    var l2 = ca;
    if (ab >= bc && ab >= ca) {
        p = a;
        q = b;
        l2 = ab;
    } else if (bc >= ca) {
        p = b;
        q = c;
        l2 = bc;
    }
    return vec3<f32>(0.5 * (p.x + q.x), 0.5 * (p.y + q.y), 0.5 * sqrt(l2));
}

fn circumcircle(a: vec2<f32>, b: vec2<f32>, c: vec2<f32>) -> vec3<f32> {
    let bx = b.x - a.x;
    let by = b.y - a.y;
    let cx = c.x - a.x;
    let cy = c.y - a.y;
    let b2 = bx * bx + by * by;
    let c2 = cx * cx + cy * cy;
    let d = 2.0 * (bx * cy - by * cx);
    if (abs(d) <= 2.0 * COLLINEAR_SIN * sqrt(b2 * c2) || b2 == 0.0 || c2 == 0.0) {
        return longest_side_circle(a, b, c);
    }
    let ux = (cy * b2 - by * c2) / d;
    let uy = (bx * c2 - cx * b2) / d;
    return vec3<f32>(a.x + ux, a.y + uy, sqrt(ux * ux + uy * uy));
}

// ── reward.rs ────────────────────────────────────────────────────────────────────────────────

fn rudder_change(delta: f32, delta_prev: f32, delta_max: f32) -> f32 {
    return -abs(delta - delta_prev) / (2.0 * delta_max);
}

fn formation_terms(lx: f32, ly: f32, lpsi: f32, fx: f32, fy: f32, d_des: f32, a_des: f32) -> vec2<f32> {
    let g = formation_geometry(lx, ly, lpsi, fx, fy);
    return vec2<f32>(-abs((g.x - d_des) / d_des), -abs(wrap_pi(g.y - a_des)));
}

// The slot's speed through the water for a vehicle heading `psi` with body velocity (u, v, r).
fn slot_speed(psi: f32, u: f32, v: f32, r: f32, d_des: f32, a_des: f32, vc: f32, bc: f32) -> f32 {
    let sp = sin(psi);
    let cp = cos(psi);
    let sa = sin(psi + a_des);
    let ca = cos(psi + a_des);
    let wx = cp * u - sp * v - r * d_des * sa - vc * cos(bc);
    let wy = sp * u + cp * v + r * d_des * ca - vc * sin(bc);
    return sqrt(wx * wx + wy * wy);
}

fn slot_speed_excess(psi: f32, u: f32, v: f32, r: f32, d_des: f32, a_des: f32, vc: f32, bc: f32, lo: f32, hi: f32) -> f32 {
    let w = slot_speed(psi, u, v, r, d_des, a_des, vc, bc);
    return max(max(w - hi, lo - w), 0.0);
}

fn avoid_penalty(d: f32, d_avoid: f32) -> f32 {
    if (d > d_avoid) {
        return 0.0;
    }
    return -abs(d_avoid - d);
}
