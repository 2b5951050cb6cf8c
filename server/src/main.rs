//! `relit`: the relighting tool. Subcommands live in `commands/`, one file each.
use std::process::ExitCode;

use clap::{Parser, Subcommand};

mod commands;
mod exit;
mod image_out;
mod logging;
mod progress;
mod scene_data;

#[derive(Parser)]
#[command(name = "relit", version = concat!(env!("CARGO_PKG_VERSION"), " (git ", env!("RELIT_GIT_REV"), ")"), about = "Lpics-style relighting: bake lighting caches, relight them on the GPU")]
struct Cli {
    /// Log lines on stderr as logfmt (default) or JSON; RELIT_LOG sets the levels.
    #[arg(long, global = true, value_enum, default_value_t)]
    log_format: logging::LogFormat,
    #[command(subcommand)]
    command: Command,
}

#[derive(Subcommand)]
enum Command {
    /// Bake a lighting cache from a scene (Embree primary rays, layered materials).
    Bake(commands::bake::Args),
    /// Print a cache's resolution, channels, camera and value ranges.
    Info(commands::info::Args),
    /// Write a PNG of one cache channel, through the GPU display kernel.
    Preview(commands::preview::Args),
    /// Render one frame of a rig over a cache (PNG or EXR, optional per-light layers).
    Render(commands::render::Args),
    /// Serve relighting sessions over TCP (proto/README.md).
    Serve(commands::serve::Args),
    /// The main job on the built-in demo: bake it, write its cache and a diffuse preview.
    Demo(commands::demo::Args),
    /// Compare two images (PNG or EXR) as OpenImageIO 3.2's idiff does, optionally with FLIP.
    /// Exit codes are idiff's: 0 pass, 1 warning, 2 failure, 4 file error.
    Diff(commands::diff::Args),
    /// Rig files from other sources: `relit rig from-gltf SCENE --out rig.json`.
    Rig(commands::rig::Args),
    /// Sequences on a Slurm cluster: submit, status, resubmit, cancel, report (docs/farm.md).
    Farm(commands::farm::Args),
}

fn main() -> ExitCode {
    // idiff's single-dash options (`relit diff -fail 0.05`) become double-dash ones first.
    let cli = Cli::parse_from(commands::diff::idiff_aliases(std::env::args_os().collect()));
    if let Err(e) = logging::init(cli.log_format) {
        eprintln!("relit: error: {e}");
        return ExitCode::from(2);
    }
    if let Err(e) = relit_server::light_kernel::from_env() {
        eprintln!("relit: error: {e}");
        return ExitCode::from(2);
    }
    let result = match cli.command {
        Command::Bake(a) => commands::bake::run(a),
        Command::Info(a) => commands::info::run(a),
        Command::Preview(a) => commands::preview::run(a),
        Command::Demo(a) => commands::demo::run(a),
        Command::Render(a) => commands::render::run(a),
        Command::Serve(a) => commands::serve::run_cmd(a),
        Command::Rig(a) => commands::rig::run(a),
        Command::Farm(a) => commands::farm::run(a),
        // diff exits with idiff's codes, not the tool's (commands/diff.rs, docs/diff.md).
        Command::Diff(a) => return commands::diff::run(a),
    };
    match result {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("relit: error: {}", e.message);
            ExitCode::from(e.code as u8)
        }
    }
}
