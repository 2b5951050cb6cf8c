//! `relit render`: one frame (`frame`), or with `--frames` (or a farm task's `--chunk-of`) a
//! chunk of a sequence (`sequence`).
mod args;
mod frame;
mod sequence;

pub use args::{output_kind, Args};

use relit_server::sequence::frames::parse_frames;
use relit_server::sequence::tasks::chunk_of;

use crate::exit::{CliError, CliResult};

pub fn run(args: Args) -> CliResult {
    match (args.frames.clone(), args.chunk_of.clone()) {
        (Some(_), Some(_)) => Err(CliError::usage("--frames and --chunk-of: give one (--chunk-of picks a farm task's frames)")),
        (Some(spec), None) => {
            if args.chunk.is_some() || args.task.is_some() {
                return Err(CliError::usage("--chunk and --task go with --chunk-of, not --frames"));
            }
            let frames = parse_frames(&spec).map_err(|e| CliError::usage(format!("--frames {spec}: {e}")))?;
            sequence::run(&args, frames)
        }
        (None, Some(spec)) => {
            let (Some(chunk), Some(task)) = (args.chunk, args.task) else {
                return Err(CliError::usage(format!("--chunk-of {spec}: needs --chunk N (frames per task) and --task K (from 0)")));
            };
            let frames = chunk_of(&spec, chunk, task).map_err(CliError::usage)?;
            sequence::run(&args, frames)
        }
        (None, None) => {
            if args.chunk.is_some() || args.task.is_some() || args.summary.is_some() || args.assets_root.is_some() {
                return Err(CliError::usage("--chunk, --task, --summary and --assets-root render sequences: give --chunk-of or --frames"));
            }
            frame::run(args)
        }
    }
}
