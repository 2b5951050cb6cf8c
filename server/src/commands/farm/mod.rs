//! `relit farm`: sequences on a Slurm cluster (docs/farm.md). `submit` writes an sbatch array
//! script (one array task per chunk, each `relit render --chunk-of ... --task
//! $SLURM_ARRAY_TASK_ID --skip-existing`) and submits it; `status`, `resubmit`, `cancel` and
//! `report` work from the job id. The records, the script, Slurm's clients and the tasks'
//! states are relit_server::farm's, which `relit serve --farm slurm` shares.
mod cancel;
mod report;
mod status;
mod submit;

use std::path::PathBuf;

use crate::exit::CliResult;

#[derive(clap::Args)]
pub struct Args {
    /// Where job records, scripts and task logs are kept, on storage the farm's nodes share
    /// (the tasks write their logs there); default ~/.relit/farm.
    #[arg(long, global = true, env = "RELIT_FARM_DIR")]
    pub farm_dir: Option<PathBuf>,
    #[command(subcommand)]
    pub command: Command,
}

#[derive(clap::Subcommand)]
pub enum Command {
    /// Submit a sequence as a Slurm array job, one task per chunk; prints the job id.
    Submit(Box<submit::Args>),
    /// Each task's state and frames done, failed tasks with their error and log, and the
    /// job's progress. Exit 4 when a task failed.
    Status(status::Args),
    /// Submit again only the frames of ended tasks whose outputs are missing; prints the new
    /// job id.
    Resubmit(submit::ResubmitArgs),
    /// Cancel a job, or some of its tasks.
    Cancel(cancel::Args),
    /// Add up the tasks' chunk summaries: frames, seconds, devices, cache wait, lighting and
    /// output time, frames per second over the job's span.
    Report(report::Args),
}

pub fn run(args: Args) -> CliResult {
    let dir = args.farm_dir.unwrap_or_else(relit_server::farm::default_dir);
    let result = match args.command {
        Command::Submit(a) => submit::run(&dir, *a),
        Command::Status(a) => status::run(&dir, a),
        Command::Resubmit(a) => submit::resubmit(&dir, a),
        Command::Cancel(a) => cancel::run(&dir, a),
        Command::Report(a) => report::run(&dir, a),
    };
    // Farm managers and wranglers' scripts look for this prefix (as `relit render` prints it).
    if let Err(e) = &result {
        say(format!("ERROR : {}", e.message));
    }
    result
}

/// A line on stdout, flushed at once.
fn say(line: impl AsRef<str>) {
    use std::io::Write;
    let mut o = std::io::stdout().lock();
    let _ = writeln!(o, "{}", line.as_ref());
    let _ = o.flush();
}
