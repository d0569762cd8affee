//! Choosing where the environment (and later the learners) run: `--device auto|gpu|software|cpu`.
//!
//! - `gpu`: a hardware wgpu adapter (discrete, else integrated).
//! - `software`: a CPU wgpu adapter such as Mesa's lavapipe — how CI proves the WGSL path.
//! - `cpu`: the CPU reference environment, the hand-written CPU learner (`learn::td3::cpu`) and burn's
//!   `flex` backend for the replay ring and acting tensors.
//! - `auto`: `gpu` when a hardware adapter exists, else `cpu`, saying so in one line.
//!
//! burn registers one runtime per adapter kind per process, so opened devices are cached.

use std::collections::HashMap;
use std::sync::{Mutex, OnceLock};

use burn::tensor::{Device, DeviceKind};

use crate::error::InputError;

/// What the user asked for.
#[derive(
    Clone, Copy, Debug, Default, PartialEq, Eq, Hash, serde::Serialize, serde::Deserialize,
)]
#[serde(rename_all = "lowercase")]
pub enum DeviceChoice {
    /// Hardware GPU if present, else the CPU path.
    #[default]
    Auto,
    /// A hardware wgpu adapter.
    Gpu,
    /// A CPU wgpu adapter (lavapipe).
    Software,
    /// The CPU reference.
    Cpu,
}

impl std::str::FromStr for DeviceChoice {
    type Err = InputError;
    fn from_str(s: &str) -> Result<Self, InputError> {
        match s {
            "auto" => Ok(DeviceChoice::Auto),
            "gpu" => Ok(DeviceChoice::Gpu),
            "software" => Ok(DeviceChoice::Software),
            "cpu" => Ok(DeviceChoice::Cpu),
            _ => Err(InputError::new(format!(
                "--device: expected auto, gpu, software or cpu (got `{s}`)"
            ))),
        }
    }
}

/// An opened wgpu device.
#[derive(Clone, Debug)]
pub struct WgpuDevice {
    /// The burn device (environment kernels and learners share it).
    pub device: Device,
    /// Adapter name as the driver reports it.
    pub name: String,
    /// Whether it is a CPU (software) adapter.
    pub software: bool,
    /// Largest storage-buffer binding, bytes.
    pub max_binding: u64,
}

/// Where a run executes.
#[derive(Clone, Debug)]
pub enum Opened {
    /// On a wgpu device.
    Wgpu(WgpuDevice),
    /// On the CPU reference.
    Cpu,
}

impl Opened {
    /// One line for logs and benchmark tables.
    pub fn describe(&self) -> String {
        match self {
            Opened::Wgpu(d) => format!(
                "{} ({})",
                d.name,
                if d.software {
                    "software wgpu adapter"
                } else {
                    "wgpu GPU"
                }
            ),
            Opened::Cpu => "CPU reference".to_string(),
        }
    }
}

fn cache() -> &'static Mutex<HashMap<String, Result<WgpuDevice, String>>> {
    static CACHE: OnceLock<Mutex<HashMap<String, Result<WgpuDevice, String>>>> = OnceLock::new();
    CACHE.get_or_init(|| Mutex::new(HashMap::new()))
}

/// Opens (once per process) the wgpu adapter of `kind`.
fn open_kind(kind: DeviceKind) -> Result<WgpuDevice, String> {
    let key = format!("{kind:?}");
    let mut c = cache().lock().unwrap();
    if let Some(r) = c.get(&key) {
        return r.clone();
    }
    // Mesa prints a warning without it.
    if std::env::var_os("XDG_RUNTIME_DIR").is_none() {
        // SAFETY: called before any other thread reads the environment for this variable.
        unsafe { std::env::set_var("XDG_RUNTIME_DIR", "/tmp") };
    }
    let r = std::panic::catch_unwind(|| Device::wgpu_options().device_kind(kind).init_with_setup())
        .map_err(|_| "the wgpu runtime panicked while opening the adapter".to_string())
        .and_then(|r| r.map_err(|e| e.to_string()))
        .map(|(device, setup)| {
            let info = setup.adapter.get_info();
            WgpuDevice {
                device,
                name: info.name.clone(),
                software: info.device_type == burn::backend::wgpu::wgpu::DeviceType::Cpu,
                max_binding: setup.device.limits().max_storage_buffer_binding_size as u64,
            }
        });
    c.insert(key, r.clone());
    r
}

/// Opens the device the user asked for, or says in one line why it cannot.
pub fn open(choice: DeviceChoice) -> Result<Opened, InputError> {
    match choice {
        DeviceChoice::Cpu => Ok(Opened::Cpu),
        DeviceChoice::Software => match open_kind(DeviceKind::Cpu) {
            Ok(d) if d.software => Ok(Opened::Wgpu(d)),
            Ok(d) => Err(InputError::new(format!("--device software: the CPU adapter slot holds `{}`, which is not a software adapter", d.name))),
            Err(e) => Err(InputError::new(format!(
                "--device software: no software wgpu adapter ({e}); install Mesa's lavapipe (apt-get install mesa-vulkan-drivers) or use --device cpu"
            ))),
        },
        DeviceChoice::Gpu => hardware().map(Opened::Wgpu).map_err(|e| {
            InputError::new(format!("--device gpu: no hardware wgpu adapter ({e}); use --device software or --device cpu"))
        }),
        DeviceChoice::Auto => match hardware() {
            Ok(d) => Ok(Opened::Wgpu(d)),
            Err(_) => {
                eprintln!("device: no hardware GPU adapter found, using the CPU path (--device cpu)");
                Ok(Opened::Cpu)
            }
        },
    }
}

fn hardware() -> Result<WgpuDevice, String> {
    let mut last = String::new();
    for kind in [DeviceKind::DiscreteGpu(0), DeviceKind::IntegratedGpu(0)] {
        match open_kind(kind) {
            Ok(d) if !d.software => return Ok(d),
            Ok(d) => last = format!("only the software adapter `{}`", d.name),
            Err(e) => last = e,
        }
    }
    Err(last)
}

/// For GPU tests: the adapter to test on — the software one, or the hardware GPU when
/// `SHOAL_TEST_DEVICE=gpu` (the lent-GPU check, `scripts/device_check.sh`). Without one the test
/// prints a loud skip and returns `None`, unless `SHOAL_REQUIRE_GPU_TESTS=1`, where it fails.
pub fn test_adapter(test: &str) -> Option<WgpuDevice> {
    let choice = match std::env::var("SHOAL_TEST_DEVICE").as_deref() {
        Ok("gpu") => DeviceChoice::Gpu,
        _ => DeviceChoice::Software,
    };
    match open(choice) {
        Ok(Opened::Wgpu(d)) => Some(d),
        Ok(Opened::Cpu) => unreachable!("only auto falls back to the CPU"),
        Err(e) => {
            if std::env::var("SHOAL_REQUIRE_GPU_TESTS").is_ok_and(|v| v == "1") {
                panic!("{test}: SHOAL_REQUIRE_GPU_TESTS=1 but {e}");
            }
            eprintln!("SKIPPED {test}: {e}");
            None
        }
    }
}
