//! What a command of the `monitor` binary ends with ([`Done`]): its text for stdout, its notes
//! for stderr and its exit code ([`Exit`]). The libraries build it; the binary only prints it,
//! so each subcommand is an args struct and one call.

use std::fmt::Write as _;

/// The exit codes of the `monitor` binary, one per kind of ending.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Exit {
    /// 0: done, every limit held.
    Success,
    /// 1: a failed run (a crashed peer, a failed write, a lockstep check that did not match).
    Failed,
    /// 2: bad input (an option, a scenario or campaign file, a file that is not a readable
    /// recording, a recording whose CRCs were zeroed after it was written).
    BadInput,
    /// 3: a limit was broken (a `--max-*` option, a fall, a safety trip).
    LimitBroken,
    /// 4: `monitor replay` of the recorded controller did not reproduce its forces.
    NotReproduced,
    /// 130: stopped by Ctrl-C or SIGTERM (everything up to the stop is kept).
    Interrupted,
}

impl Exit {
    /// The process's exit status.
    pub fn code(self) -> u8 {
        match self {
            Self::Success => 0,
            Self::Failed => 1,
            Self::BadInput => 2,
            Self::LimitBroken => 3,
            Self::NotReproduced => 4,
            Self::Interrupted => 130,
        }
    }
}

/// A finished command: what it prints and how it exits.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Done {
    /// Text for stdout, printed first.
    pub stdout: String,
    /// Lines for stderr (each printed after `monitor: `), printed after the text.
    pub stderr: Vec<String>,
    /// The exit code.
    pub exit: Exit,
}

impl Done {
    /// A success that prints `stdout`.
    pub fn ok(stdout: impl Into<String>) -> Self {
        Self {
            stdout: stdout.into(),
            stderr: Vec::new(),
            exit: Exit::Success,
        }
    }

    /// The same, ending with `exit` instead.
    #[must_use]
    pub fn exit(mut self, exit: Exit) -> Self {
        self.exit = exit;
        self
    }

    /// The same, with one more line for stderr.
    #[must_use]
    pub fn note(mut self, line: impl Into<String>) -> Self {
        self.stderr.push(line.into());
        self
    }

    /// Appends text to stdout.
    pub fn print(&mut self, text: &str) {
        self.stdout.push_str(text);
    }

    /// Appends a formatted line to stdout.
    pub fn line(&mut self, args: std::fmt::Arguments<'_>) {
        let _ = self.stdout.write_fmt(args);
        self.stdout.push('\n');
    }
}
