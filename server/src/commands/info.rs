//! `relit info CACHE`: what a cache holds.
use std::path::PathBuf;

use relit_engine::Cache;

use crate::exit::CliResult;

#[derive(clap::Args)]
pub struct Args {
    /// The cache (OpenEXR).
    pub cache: PathBuf,
    /// Channel mapping for caches from other renderers: a preset (generic, cycles) or a .map file.
    #[arg(long)]
    pub mapping: Option<String>,
}

pub fn run(args: Args) -> CliResult {
    let mut cache = Cache::read(&args.cache, args.mapping.as_deref())?;
    print!("{}", cache.describe(&args.cache));
    Ok(())
}
