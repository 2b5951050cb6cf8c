//! `relit render`'s arguments, shared by the single frame and the sequence chunk.
use std::path::{Path, PathBuf};

use relit_server::output::OutputKind;

use crate::exit::{CliError, CliResult};

#[derive(clap::Args)]
pub struct Args {
    /// The lighting cache (OpenEXR).
    #[arg(long)]
    pub cache: PathBuf,
    /// The rig (JSON, docs/rig.md).
    #[arg(long)]
    pub rig: PathBuf,
    /// Output: .png (RGBA8, sRGB) or .exr (linear float RGBA).
    #[arg(long)]
    pub out: PathBuf,
    /// Also write each light's contribution as an EXR layer named after the light ("light
    /// groups" for compositing). Needs an .exr output.
    #[arg(long)]
    pub light_aovs: bool,
    /// Exposure in stops.
    #[arg(long, default_value_t = 0.0, allow_negative_numbers = true)]
    pub exposure: f32,
    /// Write half floats instead of floats (EXR output).
    #[arg(long)]
    pub half: bool,
    /// Channel mapping for caches from other renderers.
    #[arg(long)]
    pub mapping: Option<String>,
    /// Geometry for ray-traced shadows (`demo` or a glTF file), for caches whose scene is
    /// unknown or moved; default: the scene recorded in the cache.
    #[arg(long)]
    pub shadow_geometry: Option<String>,
    /// Render without ray-traced shadows (shadowed lights are then unoccluded).
    #[arg(long)]
    pub no_shadows: bool,
    /// Render a sequence: frames in the farm syntax (`1001-1100x2`, `1,5,10-20`; see
    /// docs/sequences.md). `#` or `@` in --cache and --out stand for the zero-padded frame
    /// number (one digit each), and the rig may be animated.
    #[arg(long, allow_hyphen_values = true)]
    pub frames: Option<String>,
    /// With --frames: skip frames whose output already exists (resume a killed chunk).
    #[arg(long)]
    pub skip_existing: bool,
    /// Render one farm task's frames: this frame list (the --frames syntax) split into runs
    /// of --chunk frames, of which --task picks one (from 0, as SLURM_ARRAY_TASK_ID counts).
    #[arg(long, allow_hyphen_values = true)]
    pub chunk_of: Option<String>,
    /// With --chunk-of: frames per task.
    #[arg(long)]
    pub chunk: Option<usize>,
    /// With --chunk-of: the task (0 for the first --chunk frames).
    #[arg(long)]
    pub task: Option<usize>,
    /// Sequences: where to write the chunk's JSON summary (frames, seconds, device, cache
    /// wait, lighting and output time), or `off`; default beside the outputs, named after
    /// --out with the chunk's first and last frame (out/shot.1001-1010.relit.json).
    #[arg(long)]
    pub summary: Option<PathBuf>,
    /// Sequences: the rig's images and light shaders resolve under this folder, as a
    /// service's jobs resolve them under its root (nothing outside it), instead of beside the
    /// rig file. `relit serve --farm slurm` gives its tasks the server's root.
    #[arg(long, value_name = "DIR")]
    pub assets_root: Option<PathBuf>,
}

pub fn output_kind(path: &Path) -> CliResult<OutputKind> {
    OutputKind::of(path).ok_or_else(|| CliError::usage(format!("--out {}: expected a .png or .exr file", path.display())))
}
