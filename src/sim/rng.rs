//! Counter-based random numbers keyed by `(seed, env, step, stream, index)`.
//!
//! Nothing in the environment keeps generator state: every draw is a pure function of its key, so a
//! WGSL twin (`shaders/rng.wgsl`, same function names) reproduces every `u32` bit for bit, rows of a
//! batch can be stepped in any order or on any number of threads, and a checkpoint needs no
//! generator state beyond the step counter.
//!
//! The mixer is Chris Wellons' `lowbias32` integer hash (two multiply–xorshift rounds), applied once
//! per key word (seed low, seed high, env, step, stream, index). Only wrapping `u32` multiplies, xors and shifts are used, all of which WGSL defines
//! identically. Floats are made from the top 24 bits, so `uniform` is exact in `f32` on both sides;
//! the Gaussian (Box–Muller) goes through `ln`/`cos`, which WGSL does not promise to round like Rust,
//! so only the integer draws are bit-exact across devices (see `docs/MODEL.md`).

/// What a draw is for. Each stream is an independent sequence; `index` enumerates draws within one
/// `(env, step, stream)`.
#[repr(u32)]
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Stream {
    /// Episode reset: target, obstacles, randomised start poses, initial disturbance states.
    Reset = 1,
    /// Ocean-current Gauss–Markov increments.
    Current = 2,
    /// Communication-delay draws (one per follower link per decision).
    Delay = 3,
    /// Navigation-error Markov increments.
    NavError = 4,
    /// Ornstein–Uhlenbeck exploration noise on actions.
    Exploration = 5,
    /// Actions of the random policy used by `trainer rollout` and the benchmarks.
    RandomPolicy = 6,
    /// Learner randomness: target-policy smoothing noise and replay sample indices, keyed
    /// `(seed, agent, update)` so that training does not depend on thread scheduling.
    Learner = 7,
}

/// One round of the `lowbias32` hash. Twin: `mix32` in `shaders/rng.wgsl`.
#[inline]
pub fn mix32(mut x: u32) -> u32 {
    x ^= x >> 16;
    x = x.wrapping_mul(0x7feb_352d);
    x ^= x >> 15;
    x = x.wrapping_mul(0x846c_a68b);
    x ^= x >> 16;
    x
}

/// The generator key of one draw. `seed` is split into two words so all 64 bits matter.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Key {
    /// Low 32 bits of the run seed.
    pub seed_lo: u32,
    /// High 32 bits of the run seed.
    pub seed_hi: u32,
    /// Environment row.
    pub env: u32,
    /// Batched step counter (0 for the initial reset, `k` during the `k`-th step).
    pub step: u32,
}

impl Key {
    /// Key for `env` at `step` under a 64-bit `seed`.
    pub fn new(seed: u64, env: u32, step: u32) -> Self {
        Key {
            seed_lo: seed as u32,
            seed_hi: (seed >> 32) as u32,
            env,
            step,
        }
    }
}

/// The `index`-th raw draw of `stream` under `key`. Twin: `draw_u32` in `shaders/rng.wgsl`.
#[inline]
pub fn draw_u32(key: Key, stream: Stream, index: u32) -> u32 {
    let mut h = mix32(key.seed_lo ^ 0x9e37_79b9);
    h = mix32(h ^ key.seed_hi);
    h = mix32(h ^ key.env);
    h = mix32(h ^ key.step);
    h = mix32(h ^ stream as u32);
    mix32(h ^ index)
}

/// Uniform in `[0, 1)` with 24-bit resolution (exact in `f32`). Twin: `uniform01`.
#[inline]
pub fn uniform01(key: Key, stream: Stream, index: u32) -> f32 {
    (draw_u32(key, stream, index) >> 8) as f32 * (1.0 / 16_777_216.0)
}

/// Uniform in `(0, 1]`, safe under `ln`. Twin: `uniform01_open`.
#[inline]
pub fn uniform01_open(key: Key, stream: Stream, index: u32) -> f32 {
    ((draw_u32(key, stream, index) >> 8) + 1) as f32 * (1.0 / 16_777_216.0)
}

/// Uniform in `[lo, hi)`. Twin: `uniform_range`.
#[inline]
pub fn uniform_range(key: Key, stream: Stream, index: u32, lo: f32, hi: f32) -> f32 {
    lo + (hi - lo) * uniform01(key, stream, index)
}

/// High bit of the index: set on the second uniform of a Box–Muller pair, so callers keep their
/// own indices below 2³¹ and a `normal(i)` never reuses a `uniform01(j)`.
pub const PAIR_BIT: u32 = 1 << 31;

/// Standard normal by Box–Muller from draws `index` and `index | PAIR_BIT`. Twin: `normal`.
#[inline]
pub fn normal(key: Key, stream: Stream, index: u32) -> f32 {
    let u1 = uniform01_open(key, stream, index);
    let u2 = uniform01(key, stream, index | PAIR_BIT);
    (-2.0 * u1.ln()).sqrt() * (std::f32::consts::TAU * u2).cos()
}

#[cfg(test)]
mod tests {
    //! The generator must be a pure function of its key, spread its output evenly, and not correlate
    //! neighbouring keys (env rows, steps, streams) — the properties the batched env relies on.
    use super::*;

    #[test]
    fn same_key_same_draw_and_neighbouring_keys_differ() {
        let k = Key::new(7, 3, 11);
        assert_eq!(draw_u32(k, Stream::Reset, 0), draw_u32(k, Stream::Reset, 0));
        let base = draw_u32(k, Stream::Reset, 0);
        assert_ne!(base, draw_u32(Key::new(8, 3, 11), Stream::Reset, 0));
        assert_ne!(
            base,
            draw_u32(Key::new(7 + (1 << 32), 3, 11), Stream::Reset, 0)
        );
        assert_ne!(base, draw_u32(Key::new(7, 4, 11), Stream::Reset, 0));
        assert_ne!(base, draw_u32(Key::new(7, 3, 12), Stream::Reset, 0));
        assert_ne!(base, draw_u32(k, Stream::Current, 0));
        assert_ne!(base, draw_u32(k, Stream::Reset, 1));
    }

    #[test]
    fn uniform_mean_and_variance_match_the_law() {
        let n = 200_000u32;
        let (mut s, mut s2) = (0.0f64, 0.0f64);
        for i in 0..n {
            let u = uniform01(Key::new(1, i % 97, i / 97), Stream::Delay, 0) as f64;
            assert!((0.0..1.0).contains(&u));
            s += u;
            s2 += u * u;
        }
        let mean = s / n as f64;
        let var = s2 / n as f64 - mean * mean;
        // 5 standard errors of the mean (sd 0.289 / sqrt(n) ≈ 6.5e-4).
        assert!((mean - 0.5).abs() < 3.3e-3, "mean {mean}");
        assert!((var - 1.0 / 12.0).abs() < 2e-3, "var {var}");
    }

    #[test]
    fn normal_has_zero_mean_unit_variance_and_no_lag_correlation() {
        let n = 100_000u32;
        let xs: Vec<f64> = (0..n)
            .map(|i| normal(Key::new(42, 0, i), Stream::Exploration, 0) as f64)
            .collect();
        let mean = xs.iter().sum::<f64>() / n as f64;
        let var = xs.iter().map(|x| (x - mean).powi(2)).sum::<f64>() / n as f64;
        let lag1 = xs
            .windows(2)
            .map(|w| (w[0] - mean) * (w[1] - mean))
            .sum::<f64>()
            / n as f64;
        assert!(mean.abs() < 0.02, "mean {mean}");
        assert!((var - 1.0).abs() < 0.03, "var {var}");
        assert!(lag1.abs() < 0.02, "lag-1 autocovariance {lag1}");
    }

    #[test]
    fn mix32_matches_known_answers_of_lowbias32() {
        // Known answers from an independent Python implementation of lowbias32.
        assert_eq!(mix32(0), 0);
        assert_eq!(mix32(1), 0x6889_90c0);
        assert_eq!(mix32(2), 0xd113_2181);
        assert_eq!(mix32(0xdead_beef), 0xe628_c683);
    }
}
