// shoal — WGSL twin of src/sim/rng.rs: the counter-based generator, bit-exact on the integer draws.
// Stand-alone (no bindings), so every kernel can include it.
// Generated constants (gpu::kernels::shared_constants): PAIR_BIT, STREAM_*.

const PI: f32 = 3.14159265358979323846;
const TAU: f32 = 6.28318530717958647692;

struct Key {
    seed_lo: u32,
    seed_hi: u32,
    env: u32,
    step: u32,
}

fn mix32(x0: u32) -> u32 {
    var x = x0;
    x = x ^ (x >> 16u);
    x = x * 0x7feb352du;
    x = x ^ (x >> 15u);
    x = x * 0x846ca68bu;
    x = x ^ (x >> 16u);
    return x;
}

fn draw_u32(key: Key, stream: u32, index: u32) -> u32 {
    var h = mix32(key.seed_lo ^ 0x9e3779b9u);
    h = mix32(h ^ key.seed_hi);
    h = mix32(h ^ key.env);
    h = mix32(h ^ key.step);
    h = mix32(h ^ stream);
    return mix32(h ^ index);
}

fn uniform01(key: Key, stream: u32, index: u32) -> f32 {
    return f32(draw_u32(key, stream, index) >> 8u) * (1.0 / 16777216.0);
}

fn uniform01_open(key: Key, stream: u32, index: u32) -> f32 {
    return f32((draw_u32(key, stream, index) >> 8u) + 1u) * (1.0 / 16777216.0);
}

fn uniform_range(key: Key, stream: u32, index: u32, lo: f32, hi: f32) -> f32 {
    return lo + (hi - lo) * uniform01(key, stream, index);
}

fn normal(key: Key, stream: u32, index: u32) -> f32 {
    let u1 = uniform01_open(key, stream, index);
    let u2 = uniform01(key, stream, index | PAIR_BIT);
    return sqrt(-2.0 * log(u1)) * cos(TAU * u2);
}

