//! Errors for people: bad input (a config typo, a malformed scenario or action file, a missing
//! checkpoint, a non-finite state) becomes one line naming the file and key, and exit code 2; a run
//! stopped by Ctrl-C says `interrupted` and exits with 130, as shells expect of SIGINT.

use std::fmt;

/// Exit code of every input error.
pub const INPUT_ERROR_EXIT: i32 = 2;
/// Exit code of a run stopped by Ctrl-C (128 + SIGINT).
pub const INTERRUPTED_EXIT: i32 = 130;

/// An error caused by what the user gave us (or did: Ctrl-C); its message is one line, complete
/// in itself.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct InputError {
    msg: String,
    code: i32,
}

impl InputError {
    /// Wraps a one-line message (newlines are flattened).
    pub fn new(msg: impl Into<String>) -> Self {
        let msg: String = msg.into();
        InputError {
            msg: msg.replace('\n', " "),
            code: INPUT_ERROR_EXIT,
        }
    }

    /// A run stopped by Ctrl-C before it could finish (`what` says where).
    pub fn interrupted(what: impl Into<String>) -> Self {
        let what: String = what.into();
        InputError {
            msg: format!("interrupted: {}", what.replace('\n', " ")),
            code: INTERRUPTED_EXIT,
        }
    }

    /// The process exit code this error stands for.
    pub fn exit_code(&self) -> i32 {
        self.code
    }
}

impl fmt::Display for InputError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(&self.msg)
    }
}

impl std::error::Error for InputError {}
