//! `relit render`: one frame (`frame`), or with `--frames` a chunk of a sequence (`sequence`).
mod args;
mod frame;
mod sequence;

pub use args::Args;

use crate::exit::CliResult;

pub fn run(args: Args) -> CliResult {
    match args.frames.clone() {
        Some(frames) => sequence::run(&args, &frames),
        None => frame::run(args),
    }
}
