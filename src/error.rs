//! Errors for people: bad input (a config typo, a malformed scenario or action file, a missing
//! checkpoint, a non-finite state) becomes one line naming the file and key, and exit code 2.

use std::fmt;

/// Exit code of every input error.
pub const INPUT_ERROR_EXIT: i32 = 2;

/// An error caused by what the user gave us; its message is one line, complete in itself.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct InputError(String);

impl InputError {
    /// Wraps a one-line message (newlines are flattened).
    pub fn new(msg: impl Into<String>) -> Self {
        let msg: String = msg.into();
        InputError(msg.replace('\n', " "))
    }
}

impl fmt::Display for InputError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(&self.0)
    }
}

impl std::error::Error for InputError {}
