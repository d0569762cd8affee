// shoal — WGSL twin of src/learn/noise.rs: Ornstein–Uhlenbeck exploration noise (paper eq. 24) added to
// the actors' outputs on the device. One invocation per action component. Appended to rng.wgsl.

struct OuParams {
    seed_lo: u32,
    seed_hi: u32,
    step: u32,
    n_rows: u32,
    per_row: u32,  // action components per row (vehicles × 2)
    alpha: f32,
    mu: f32,
    pad: u32,
}

@group(0) @binding(0) var<storage, read_write> ou: OuParams;
@group(0) @binding(1) var<storage, read_write> noise: array<f32>;   // n × per_row, updated in place
@group(0) @binding(2) var<storage, read_write> policy: array<f32>;  // n × per_row, actor outputs in [-1, 1]
@group(0) @binding(3) var<storage, read_write> sigma: array<f32>;   // n: per-row noise scale
@group(0) @binding(4) var<storage, read_write> done: array<f32>;    // n × 4 from the last env step
@group(0) @binding(5) var<storage, read_write> actions: array<f32>; // n × per_row, out

fn ou_step(x: f32, alpha: f32, mu: f32, sigma: f32, z: f32) -> f32 {
    return x + alpha * (mu - x) + sigma * z;
}

@compute @workgroup_size(64)
fn main(@builtin(global_invocation_id) gid: vec3<u32>) {
    let i = gid.x;
    if (i >= ou.n_rows * ou.per_row) {
        return;
    }
    let row = i / ou.per_row;
    let j = i % ou.per_row;
    // A new episode starts a new noise process (Algorithm 1, line 5).
    var x = noise[i];
    if (done[4u * row] != 0.0 || done[4u * row + 1u] != 0.0) {
        x = 0.0;
    }
    let key = Key(ou.seed_lo, ou.seed_hi, row, ou.step);
    x = ou_step(x, ou.alpha, ou.mu, sigma[row], normal(key, STREAM_EXPLORATION, j));
    noise[i] = x;
    actions[i] = clamp(policy[i] + x, -1.0, 1.0);
}
