//! relit's session layer: what a lighting session holds beyond the GPU scheduler. Today that is
//! shadows: masks ray-traced from the scene geometry off the frame path, progressively, with
//! superseded work dropped (`shadows`), and a session that applies them to the scheduler frame
//! by frame and says, per light, what state its shadow is in (`session`). The service and the
//! command-line tool (src/main.rs) are built on it.

mod cache_data;
pub mod diff;
pub mod heap;
pub mod images;
pub mod in_use;
pub mod jobs;
pub mod manipulate;
pub mod numbers;
pub mod output;
pub mod sandbox;
pub mod sequence;
pub mod service;
pub mod session;
pub mod shadows;

pub use cache_data::cache_data;

/// Errors of the session layer: the engine's (files, geometry) and the GPU runtime's.
#[derive(Debug, thiserror::Error)]
pub enum Error {
    #[error(transparent)]
    Engine(#[from] relit_engine::Error),
    #[error("GPU: {0}")]
    Gpu(#[from] relit_compute::Error),
    #[error("{0}")]
    Session(String),
    /// An image that cannot be read (missing, unreadable, not PNG or OpenEXR); names the file.
    #[error("{0}")]
    Image(String),
    /// A rig refused (a file, a frame of an animated rig, a job's rig); names light and field.
    #[error("{0}")]
    Rig(String),
}

pub type Result<T> = std::result::Result<T, Error>;
