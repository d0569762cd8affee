//! Every shader parses and validates with naga — no adapter needed — and the WGSL `Params` struct
//! has exactly the fields, order and size of the host's `GpuParams`, so the uploaded bytes mean
//! the same on both sides.

use shoal::gpu::wgsl_env::{GPU_PARAMS_BYTES, Kernel, WORKGROUP, render};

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
