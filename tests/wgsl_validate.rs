//! Every shader parses and validates with naga — no adapter needed — the WGSL `Params` struct
//! has exactly the fields, order and size of the host's `GpuParams`, so the uploaded bytes mean
//! the same on both sides, and the constants both sides use are the Rust ones, defined once.

use shoal::gpu::kernels::{Kernel, WORKGROUP, render, shared_constants};
use shoal::gpu::wgsl_env::GPU_PARAMS_BYTES;

fn module(kernel: Kernel) -> naga::Module {
    let text = render(kernel, WORKGROUP);
    naga::front::wgsl::parse_str(&text)
        .unwrap_or_else(|e| panic!("{kernel:?}: {}", e.emit_to_string(&text)))
}

#[test]
fn every_kernel_parses_and_validates() {
    for kernel in [Kernel::Reset, Kernel::Step, Kernel::Probe, Kernel::OuNoise] {
        let m = module(kernel);
        naga::valid::Validator::new(
            naga::valid::ValidationFlags::all(),
            naga::valid::Capabilities::default(),
        )
        .validate(&m)
        .unwrap_or_else(|e| panic!("{kernel:?}: {e:?}"));
        assert!(
            m.entry_points.iter().any(|e| e.name == "main"),
            "burn launches the entry point `main`"
        );
    }
}

#[test]
fn wgsl_params_match_gpu_params_field_for_field() {
    let m = module(Kernel::Step);
    let (handle, ty) = m
        .types
        .iter()
        .find(|(_, t)| t.name.as_deref() == Some("Params"))
        .expect("struct Params");
    let mut layouter = naga::proc::Layouter::default();
    layouter.update(m.to_ctx()).unwrap();
    assert_eq!(
        layouter[handle].size as usize, GPU_PARAMS_BYTES,
        "WGSL Params size vs size_of::<GpuParams>()"
    );
    let naga::TypeInner::Struct { members, .. } = &ty.inner else {
        panic!("Params is a struct")
    };
    let wgsl: Vec<String> = members.iter().map(|mb| mb.name.clone().unwrap()).collect();
    // The host struct's field names, in order, read from its source.
    let src = include_str!("../src/gpu/wgsl_env.rs");
    let body = src
        .split("pub struct GpuParams {")
        .nth(1)
        .unwrap()
        .split("\n}")
        .next()
        .unwrap();
    let host: Vec<String> = body
        .lines()
        .filter_map(|l| {
            l.trim()
                .strip_prefix("pub ")
                .and_then(|l| l.split(':').next())
                .map(str::to_string)
        })
        .collect();
    assert_eq!(
        wgsl, host,
        "field order of Params (WGSL) and GpuParams (Rust)"
    );
    // No padding anywhere: each member starts where the previous one ended.
    let mut end = 0;
    for mb in members {
        assert_eq!(
            mb.offset,
            end,
            "padding before `{}`",
            mb.name.as_deref().unwrap()
        );
        end += layouter[mb.ty].size;
    }
}

/// The constants the kernels share with the CPU reference come from the Rust definitions (one
/// place), with the Rust values, and no shader file defines them again.
#[test]
fn shared_constants_are_the_rust_values_and_defined_only_once() {
    use shoal::sim::env::{OBSTACLE_TRIES, event};
    use shoal::sim::reward::{TERMS, term};
    use shoal::sim::rng::Stream;
    let m = module(Kernel::Step);
    let value = |name: &str| -> u32 {
        let (_, c) = m
            .constants
            .iter()
            .find(|(_, c)| c.name.as_deref() == Some(name))
            .unwrap_or_else(|| panic!("const {name} in the step kernel"));
        match &m.global_expressions[c.init] {
            naga::Expression::Literal(naga::Literal::U32(v)) => *v,
            other => panic!("{name}: {other:?}"),
        }
    };
    assert_eq!(value("MAX_VEHICLES") as usize, shoal::config::MAX_VEHICLES);
    assert_eq!(value("MAX_SLOTS") as usize, shoal::config::MAX_SLOTS);
    assert_eq!(value("OBSTACLE_TRIES"), OBSTACLE_TRIES);
    assert_eq!(value("NUM_TERMS") as usize, TERMS.len());
    assert_eq!(value("T_RUDDER_CHANGE") as usize, term::RUDDER_CHANGE);
    assert_eq!(value("T_SPEED") as usize, term::SPEED);
    assert_eq!(value("EV_NONFINITE"), event::NONFINITE);
    assert_eq!(value("EV_TIME_LIMIT"), event::TIME_LIMIT);
    assert_eq!(value("STREAM_EXPLORATION"), Stream::Exploration as u32);
    assert_eq!(value("STREAM_NAV"), Stream::NavError as u32);
    // Each generated name appears once in the generated block and in no shader file.
    let generated = shared_constants();
    for line in generated.lines().filter(|l| l.starts_with("const ")) {
        let name = line[6..].split(':').next().unwrap();
        for (file, text) in [
            ("params", shoal::gpu::kernels::PARAMS_WGSL),
            ("rng", shoal::gpu::kernels::RNG_WGSL),
            ("common", shoal::gpu::kernels::COMMON_WGSL),
            ("env", shoal::gpu::kernels::ENV_WGSL),
            ("ou_noise", shoal::gpu::kernels::OU_WGSL),
            ("probe", shoal::gpu::kernels::PROBE_WGSL),
        ] {
            assert!(
                !text.contains(&format!("const {name}:")),
                "{file}.wgsl defines {name} again"
            );
        }
    }
}
