//! Ctrl-C for long commands: the first press asks the run to stop at its next safe point (training
//! writes a checkpoint; an evaluation stops between decisions and the command exits with
//! `interrupted`); a second press while the first is still pending exits at once.
//!
//! One process-wide flag, set by the handler and taken by the loops, so the same semantics hold
//! for training and for the evaluation that ends it.

use std::sync::Once;
use std::sync::atomic::{AtomicBool, Ordering};

static PENDING: AtomicBool = AtomicBool::new(false);
static INSTALL: Once = Once::new();

/// Installs the handler (once per process; later calls do nothing).
pub fn install() {
    INSTALL.call_once(|| {
        // Fails only if another handler is installed; then that one decides.
        let _ = ctrlc::set_handler(|| {
            if PENDING.swap(true, Ordering::SeqCst) {
                eprintln!("\ninterrupted (second Ctrl-C): exiting now");
                std::process::exit(crate::error::INTERRUPTED_EXIT);
            }
        });
    });
}

/// Whether a press is pending (not yet taken).
pub fn pending() -> bool {
    PENDING.load(Ordering::SeqCst)
}

/// Takes the pending press, if any: the loop that acts on it calls this, so that a later press
/// counts as a new first one.
pub fn take() -> bool {
    PENDING.swap(false, Ordering::SeqCst)
}
