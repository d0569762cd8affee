// shoal — test kernel: raw generator draws for a list of keys, to prove `draw_u32` bit-exact
// against src/sim/rng.rs. Appended to rng.wgsl.

@group(0) @binding(0) var<storage, read_write> keys: array<u32>;  // 6 words a draw: seed lo, seed hi, env, step, stream, index
@group(0) @binding(1) var<storage, read_write> draws: array<u32>; // 4 words a draw: u32, bits of uniform01, normal, uniform_range(-3, 5)

@compute @workgroup_size(64)
fn main(@builtin(global_invocation_id) gid: vec3<u32>) {
    let i = gid.x;
    if (i * 6u >= arrayLength(&keys)) {
        return;
    }
    let k = Key(keys[6u * i], keys[6u * i + 1u], keys[6u * i + 2u], keys[6u * i + 3u]);
    let stream = keys[6u * i + 4u];
    let index = keys[6u * i + 5u];
    draws[4u * i] = draw_u32(k, stream, index);
    draws[4u * i + 1u] = bitcast<u32>(uniform01(k, stream, index));
    draws[4u * i + 2u] = bitcast<u32>(normal(k, stream, index));
    draws[4u * i + 3u] = bitcast<u32>(uniform_range(k, stream, index, -3.0, 5.0));
}
