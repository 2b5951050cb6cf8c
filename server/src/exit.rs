//! Errors of the command-line tool and their exit codes, which farm managers and scripts
//! can rely on: 0 success, 2 bad arguments (clap uses 2 as well), 3 bad or missing input
//! (files), 4 failure while working (GPU, internal). `relit diff` is the exception: it exits
//! with OpenImageIO idiff's codes instead (commands/diff.rs).
use std::fmt::Display;

#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Code {
    Usage = 2,
    Input = 3,
    Failure = 4,
}

#[derive(Debug)]
pub struct CliError {
    pub code: Code,
    pub message: String,
}

pub type CliResult<T = ()> = Result<T, CliError>;

impl CliError {
    pub fn usage(m: impl Display) -> Self {
        CliError { code: Code::Usage, message: m.to_string() }
    }
    pub fn input(m: impl Display) -> Self {
        CliError { code: Code::Input, message: m.to_string() }
    }
    pub fn failure(m: impl Display) -> Self {
        CliError { code: Code::Failure, message: m.to_string() }
    }
}

impl From<relit_engine::Error> for CliError {
    fn from(e: relit_engine::Error) -> Self {
        use relit_engine::Error as E;
        match e {
            E::InvalidArgument(m) => CliError::usage(m),
            E::Io(m) | E::Format(m) => CliError::input(m),
            E::Internal(m) => CliError::failure(m),
        }
    }
}

impl From<relit_compute::Error> for CliError {
    fn from(e: relit_compute::Error) -> Self {
        match e {
            // The rig's light shader loops without end: the input is at fault, not the device.
            relit_compute::Error::ShaderLoopLimit { .. } => CliError::input(e),
            e => CliError::failure(format!("GPU: {e}")),
        }
    }
}

impl From<relit_server::Error> for CliError {
    fn from(e: relit_server::Error) -> Self {
        match e {
            relit_server::Error::Engine(e) => e.into(),
            relit_server::Error::Gpu(e) => e.into(),
            relit_server::Error::Session(m) => CliError::failure(m),
            relit_server::Error::Image(m) | relit_server::Error::Rig(m) => CliError::input(m),
        }
    }
}

impl From<relit_server::farm::FarmError> for CliError {
    fn from(e: relit_server::farm::FarmError) -> Self {
        use relit_server::farm::FarmError as E;
        match e {
            E::Usage(m) => CliError::usage(m),
            E::Input(m) => CliError::input(m),
            E::Failure(m) => CliError::failure(m),
        }
    }
}
