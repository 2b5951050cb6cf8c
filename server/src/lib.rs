//! relit_server: everything between the GPU runtime (relit-compute), the engine (relit-engine)
//! and the user (docs/architecture.md). The command-line tool (src/main.rs) and the service are
//! built on it.
//!
//! - `session` and `shadows`: a lighting session, the scheduler plus ray-traced shadows computed
//!   off the frame path, progressively, with superseded work dropped.
//! - `service`: `relit serve`, the relighting service (listener, connections, requests, limits).
//! - `sequence` and `output`: farm chunks of frames and the files they write; `jobs`: those
//!   chunks as journaled jobs of the service; `farm`: sequences as Slurm array jobs (the
//!   `relit farm` commands', and the service's jobs with `--farm slurm`).
//! - `manipulate`: direct manipulation and picking; `diff`: image comparison (idiff, FLIP).
//! - `sandbox`, `in_use`, `images`, `heap`, `numbers`: what the others share (paths under the
//!   root, files being read, rig images, returning memory, numbers in messages).

mod cache_data;
pub mod diff;
pub mod farm;
pub mod gltf_lights;
pub mod heap;
pub mod images;
pub mod in_use;
pub mod jobs;
pub mod light_kernel;
pub mod light_shaders;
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
