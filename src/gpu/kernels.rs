//! The WGSL kernels: their sources (`shaders/`, beside this file), the constants they share with
//! the CPU reference (generated from the Rust definitions), and how burn's compute client sees
//! them.

use burn::backend::wgpu::{KernelSource, SourceTemplate};
use burn::cubecl::prelude::KernelId;

/// `shaders/params.wgsl`.
pub const PARAMS_WGSL: &str = include_str!("shaders/params.wgsl");
/// `shaders/rng.wgsl`.
pub const RNG_WGSL: &str = include_str!("shaders/rng.wgsl");
/// `shaders/common.wgsl`.
pub const COMMON_WGSL: &str = include_str!("shaders/common.wgsl");
/// `shaders/env.wgsl`.
pub const ENV_WGSL: &str = include_str!("shaders/env.wgsl");

/// `shaders/ou_noise.wgsl`.
pub const OU_WGSL: &str = include_str!("shaders/ou_noise.wgsl");
/// `shaders/probe.wgsl` (test kernel: raw generator draws).
pub const PROBE_WGSL: &str = include_str!("shaders/probe.wgsl");

/// Invocations per workgroup (≤ 256 for portability, see DESIGN.md).
pub const WORKGROUP: u32 = 64;

/// Which entry point a kernel runs.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub enum Kernel {
    /// Reset every row with the step key in `stepinfo[0]`; write `obs` and `final_obs`.
    Reset,
    /// One decision of every row with same-step auto-reset.
    Step,
    /// Test kernel: generator draws for a list of keys (`probe_draws`).
    Probe,
    /// Ornstein–Uhlenbeck exploration noise on actions (`crate::learn::noise::OuDevice`).
    OuNoise,
}

/// The complete WGSL text of a kernel (what runs, and what the naga test validates): the
/// constants shared with the CPU reference ([`shared_constants`]), then the shader files.
pub fn render(kernel: Kernel, wg: u32) -> String {
    let shared = shared_constants();
    let body = match kernel {
        Kernel::Reset => "reset_row(key);\n    observe(key, false);\n    observe(key, true);",
        Kernel::Step => "step_row(key);",
        Kernel::Probe => return format!("{shared}\n{RNG_WGSL}\n{PROBE_WGSL}"),
        Kernel::OuNoise => return format!("{shared}\n{RNG_WGSL}\n{OU_WGSL}"),
    };
    format!("{shared}\n{PARAMS_WGSL}\n{RNG_WGSL}\n{COMMON_WGSL}\n{ENV_WGSL}")
        .replace("{{ wg }}", &wg.to_string())
        .replace("{{ kernel }}", body)
}

/// The constants the CPU reference and the kernels must agree on, as WGSL `const` lines written
/// from their Rust definitions, so the two sides cannot drift: event bits, reward-term indices,
/// generator streams and draw sub-ranges, the fixed array bounds, and the collinearity threshold.
pub fn shared_constants() -> String {
    use crate::sim::env::{OBSTACLE_TRIES, event, reset_index};
    use crate::sim::reward::{NUM_TERMS, TERMS};
    use crate::sim::rng::{PAIR_BIT, Stream};
    let mut c: Vec<(String, u32)> = vec![
        ("MAX_VEHICLES".into(), crate::config::MAX_VEHICLES as u32),
        ("MAX_SLOTS".into(), crate::config::MAX_SLOTS as u32),
        ("OBSTACLE_TRIES".into(), OBSTACLE_TRIES),
        ("NUM_TERMS".into(), NUM_TERMS as u32),
        ("PAIR_BIT".into(), PAIR_BIT),
    ];
    for (i, t) in TERMS.iter().enumerate() {
        c.push((format!("T_{}", t.to_uppercase()), i as u32));
    }
    for (name, bit) in [
        ("REACHED", event::REACHED),
        ("OBSTACLE_COLLISION", event::OBSTACLE_COLLISION),
        ("AUV_COLLISION", event::AUV_COLLISION),
        ("LEFT_ARENA", event::LEFT_ARENA),
        ("TIME_LIMIT", event::TIME_LIMIT),
        ("NONFINITE", event::NONFINITE),
    ] {
        c.push((format!("EV_{name}"), bit));
    }
    for (name, v) in [
        ("TARGET", reset_index::TARGET),
        ("START", reset_index::START),
        ("OBSTACLE", reset_index::OBSTACLE),
        ("CURRENT", reset_index::CURRENT),
        ("NAV", reset_index::NAV),
        ("LAYOUT", reset_index::LAYOUT),
        ("DISPLACED", reset_index::DISPLACED),
    ] {
        c.push((format!("RI_{name}"), v));
    }
    for (name, s) in [
        ("RESET", Stream::Reset),
        ("CURRENT", Stream::Current),
        ("DELAY", Stream::Delay),
        ("NAV", Stream::NavError),
        ("EXPLORATION", Stream::Exploration),
    ] {
        c.push((format!("STREAM_{name}"), s as u32));
    }
    let mut out =
        String::from("// Generated from the Rust definitions (gpu::kernels::shared_constants).\n");
    for (name, v) in c {
        out.push_str(&format!("const {name}: u32 = {v}u;\n"));
    }
    // `{:?}` writes the shortest decimal that reads back to the same f32.
    for (name, v) in [
        ("COLLINEAR_SIN", crate::sim::geometry::COLLINEAR_SIN),
        ("RATE_LOOP_GAIN", crate::sim::vehicle::RATE_LOOP_GAIN),
        (
            "RATE_LOOP_FEEDFORWARD",
            crate::sim::vehicle::RATE_LOOP_FEEDFORWARD,
        ),
    ] {
        out.push_str(&format!("const {name}: f32 = {v:?};\n"));
    }
    out
}

/// A kernel of ours as burn's compute client launches it.
pub(crate) struct EnvKernel {
    pub(crate) kernel: Kernel,
    pub(crate) wg: u32,
}

impl KernelSource for EnvKernel {
    fn source(&self) -> SourceTemplate {
        SourceTemplate::new(render(self.kernel, self.wg))
    }

    fn id(&self) -> KernelId {
        KernelId::new::<Self>().info((self.kernel, self.wg))
    }

    fn lang(&self) -> &'static str {
        "wgsl"
    }
}
