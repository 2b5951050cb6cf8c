//! `relit farm cancel JOBID [--task K ...]`: scancel the job or some of its tasks. A running
//! task stops where it is: its finished frames stay (outputs are written atomically), and
//! `relit farm resubmit` renders the rest.
use std::path::Path;

use relit_server::farm::{slurm, Record};

use super::say;
use crate::exit::{CliError, CliResult};

#[derive(clap::Args)]
pub struct Args {
    /// The job id `relit farm submit` printed.
    job: String,
    /// Cancel only these tasks (from 0; repeat or comma-separate).
    #[arg(long, value_delimiter = ',')]
    task: Vec<usize>,
}

pub fn run(dir: &Path, a: Args) -> CliResult {
    let record = Record::read(dir, &a.job)?;
    let count = record.tasks()?.len();
    if let Some(bad) = a.task.iter().find(|&&k| k >= count) {
        return Err(CliError::usage(format!("--task {bad}: job {} has {count} tasks, numbered 0 to {}", record.job, count - 1)));
    }
    let targets: Vec<String> =
        if a.task.is_empty() { vec![record.job.clone()] } else { a.task.iter().map(|k| format!("{}_{k}", record.job)).collect() };
    let warning = slurm::scancel(&targets)?;
    if !warning.is_empty() {
        say(format!("relit: scancel: {warning}"));
    }
    record.note_cancelled(dir, &a.task)?;
    say(format!("relit: cancelled {}", targets.join(" ")));
    Ok(())
}
