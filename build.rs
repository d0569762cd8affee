//! Records where the binary came from, for run provenance (`summary.json`, a policy's
//! `metadata.toml`): the git commit of the source tree and whether it had uncommitted changes.
//! Outside a git checkout (a crate tarball) both read `unknown`.

use std::path::Path;
use std::process::Command;

fn git(args: &[&str]) -> Option<String> {
    let out = Command::new("git").args(args).output().ok()?;
    out.status
        .success()
        .then(|| String::from_utf8_lossy(&out.stdout).trim().to_string())
}

fn main() {
    // Rerun when the sources or the checkout's state change (only paths that exist: a missing
    // one would rerun this script on every build).
    for p in [
        "src",
        "configs",
        "scenarios",
        "Cargo.toml",
        ".git/HEAD",
        ".git/index",
    ] {
        if Path::new(p).exists() {
            println!("cargo:rerun-if-changed={p}");
        }
    }
    let commit = git(&["rev-parse", "HEAD"]).unwrap_or_else(|| "unknown".into());
    let dirty = match git(&["status", "--porcelain", "--untracked-files=no"]) {
        Some(s) => (!s.is_empty()).to_string(),
        None => "unknown".into(),
    };
    println!("cargo:rustc-env=SHOAL_GIT_COMMIT={commit}");
    println!("cargo:rustc-env=SHOAL_GIT_DIRTY={dirty}");
}
