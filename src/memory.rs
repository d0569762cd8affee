//! Memory a run needs, estimated from its configuration before anything is allocated and compared
//! with what the machine has, so a configuration that cannot fit is one input error naming its
//! largest key (and the bytes needed and available), never an allocation abort part-way in.
//!
//! The estimates are upper bounds of the host memory the CPU path holds, made by the parts that
//! hold it: the environment rows (`sim::env::memory_need`), the three agents' replay rings and
//! networks (`train::budget`). A wgpu device's own limits are checked where its buffers are made
//! (`gpu::wgsl_env`).

use crate::error::InputError;

/// Environment variable that caps the memory this process may plan for, bytes (for sharing a
/// machine, and for the tests); without it, what the OS reports as available.
pub const LIMIT_VAR: &str = "SHOAL_MEMORY_LIMIT_BYTES";

/// One part of a run's memory.
#[derive(Clone, Debug, PartialEq)]
pub struct Need {
    /// The config key that sizes it.
    pub key: &'static str,
    /// What it is, for the message.
    pub what: &'static str,
    /// Bytes.
    pub bytes: f64,
}

/// Bytes this process may plan for: [`LIMIT_VAR`] if set (anything but a number of bytes there is
/// an error), else the smaller of the OS's available memory and the cgroup's remaining limit;
/// `None` where neither can be read.
pub fn available() -> Result<Option<f64>, InputError> {
    if let Some(v) = std::env::var_os(LIMIT_VAR) {
        let text = v.to_string_lossy();
        return match text.trim().parse::<f64>() {
            Ok(x) if x.is_finite() && x >= 0.0 => Ok(Some(x)),
            _ => Err(InputError::new(format!(
                "{LIMIT_VAR}: expected a number of bytes (got `{}`)",
                text.escape_debug()
            ))),
        };
    }
    let meminfo = std::fs::read_to_string("/proc/meminfo").ok().and_then(|s| {
        s.lines()
            .find(|l| l.starts_with("MemAvailable:"))
            .and_then(|l| l.split_whitespace().nth(1))
            .and_then(|kb| kb.parse::<f64>().ok())
            .map(|kb| kb * 1024.0)
    });
    let read = |p: &str| {
        std::fs::read_to_string(p)
            .ok()
            .and_then(|s| s.trim().parse::<f64>().ok())
    };
    let cgroup = read("/sys/fs/cgroup/memory.max")
        .map(|max| max - read("/sys/fs/cgroup/memory.current").unwrap_or(0.0));
    Ok(match (meminfo, cgroup) {
        (Some(a), Some(b)) => Some(a.min(b)),
        (a, b) => a.or(b),
    })
}

/// Bytes in a unit people read (GB/MB/kB, decimal).
pub fn human(bytes: f64) -> String {
    if bytes >= 1e9 {
        format!("{:.1} GB", bytes / 1e9)
    } else if bytes >= 1e6 {
        format!("{:.1} MB", bytes / 1e6)
    } else {
        format!("{:.0} kB", bytes / 1e3)
    }
}

/// Checks that `needs` fit in `available` bytes (unknown: no check); the error names the largest
/// part's key, every part, the total and what is available.
pub fn check(needs: &[Need], available: Option<f64>, origin: &str) -> Result<(), InputError> {
    let Some(avail) = available else {
        return Ok(());
    };
    let total: f64 = needs.iter().map(|n| n.bytes).sum();
    if total <= avail {
        return Ok(());
    }
    let largest = needs
        .iter()
        .max_by(|a, b| a.bytes.total_cmp(&b.bytes))
        .expect("at least one need");
    let parts: Vec<String> = needs
        .iter()
        .map(|n| format!("{} {}", n.what, human(n.bytes)))
        .collect();
    Err(InputError::new(format!(
        "{origin}: key `{}`: this run needs {} bytes ({}: {}) but {} bytes ({}) are available; make `{}` smaller",
        largest.key,
        total.round() as u64,
        human(total),
        parts.join(", "),
        avail.round() as u64,
        human(avail),
        largest.key
    )))
}

#[cfg(test)]
mod tests {
    //! The check must name the part that dominates, with both byte counts, on one line.
    use super::*;

    #[test]
    fn the_error_names_the_largest_part_with_the_bytes_needed_and_available() {
        let needs = [
            Need {
                key: "a.small",
                what: "small",
                bytes: 1e6,
            },
            Need {
                key: "b.large",
                what: "large",
                bytes: 30e9,
            },
        ];
        let e = check(&needs, Some(24e9), "c.toml").unwrap_err().to_string();
        assert!(e.starts_with("c.toml: key `b.large`"), "{e}");
        assert!(
            e.contains("30001000000 bytes") && e.contains("24000000000 bytes (24.0 GB)"),
            "{e}"
        );
        assert!(!e.contains('\n'));
        assert!(check(&needs, Some(31e9), "c.toml").is_ok());
        assert!(
            check(&needs, None, "c.toml").is_ok(),
            "unknown availability: no check"
        );
    }
}
