//! The typed error at the CLI boundary: a message and the kind of failure, which sets
//! the exit code (README, "Exit codes"), so a script or a batch system can tell a bad
//! scene from an interrupted run or a full disk without reading the message.

use std::fmt;

/// What kind of failure ended a command.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Kind {
    /// A scene, sweep, flag or input file that is refused (nothing was simulated, or
    /// the input could not be read as what it claims to be).
    BadInput,
    /// Ctrl-C or SIGTERM: the outputs reached so far are kept.
    Interrupted,
    /// The simulation or a fit failed numerically (non-finite state, unstable step,
    /// a stage that cannot end, an undeterminable parameter).
    Numerical,
    /// The preparation did not reach static equilibrium and the scene did not accept
    /// that (`preparation.allow_unconverged`); the outputs are kept.
    Unprepared,
    /// Reading or writing a file failed (permissions, disk full, a locked `--out`).
    Io,
}

impl Kind {
    /// The process exit code of this kind (0 is success).
    pub fn code(self) -> u8 {
        match self {
            Kind::BadInput => 2,
            Kind::Interrupted => 3,
            Kind::Numerical => 4,
            Kind::Unprepared => 5,
            Kind::Io => 6,
        }
    }
}

/// A failed command: its kind and the message for the user.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct Failure {
    pub kind: Kind,
    pub message: String,
}

impl Failure {
    pub fn new(kind: Kind, message: impl Into<String>) -> Self {
        Failure {
            kind,
            message: message.into(),
        }
    }

    pub fn bad_input(message: impl Into<String>) -> Self {
        Self::new(Kind::BadInput, message)
    }

    pub fn io(message: impl Into<String>) -> Self {
        Self::new(Kind::Io, message)
    }

    pub fn numerical(message: impl Into<String>) -> Self {
        Self::new(Kind::Numerical, message)
    }

    /// The same failure with `context: ` in front of its message.
    pub fn context(self, context: impl fmt::Display) -> Self {
        Failure {
            kind: self.kind,
            message: format!("{context}: {}", self.message),
        }
    }
}

impl fmt::Display for Failure {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(&self.message)
    }
}

impl std::error::Error for Failure {}

/// `Result<T, String>` into a failure of one kind.
pub trait OrFail<T> {
    fn or_fail(self, kind: Kind) -> Result<T, Failure>;
}

impl<T, E: fmt::Display> OrFail<T> for Result<T, E> {
    fn or_fail(self, kind: Kind) -> Result<T, Failure> {
        self.map_err(|e| Failure::new(kind, e.to_string()))
    }
}
