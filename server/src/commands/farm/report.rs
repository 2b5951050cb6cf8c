//! `relit farm report JOBID`: the tasks' chunk summaries added up. Frames per second are over
//! the job's span (the first task's start to the last one's end, as the summaries' clocks
//! say), which is what the farm delivered; task-seconds add every task's own time.
use std::collections::BTreeSet;
use std::path::Path;

use serde_json::{json, Value};

use relit_server::farm::Record;

use super::say;
use crate::exit::{CliError, CliResult};

#[derive(clap::Args)]
pub struct Args {
    /// The job id `relit farm submit` printed.
    job: String,
    /// One JSON object instead of lines.
    #[arg(long)]
    json: bool,
}

#[derive(Default)]
struct Totals {
    rendered: usize,
    skipped: usize,
    failed: usize,
    task_seconds: f64,
    cache_wait: f64,
    cache_read: f64,
    lighting: f64,
    output: f64,
    started: Option<f64>,
    ended: Option<f64>,
    devices: BTreeSet<String>,
    hosts: BTreeSet<String>,
}

pub fn run(dir: &Path, a: Args) -> CliResult {
    let record = Record::read(dir, &a.job)?;
    let count = record.tasks()?.len();
    let mut t = Totals::default();
    let mut without = Vec::new();
    for k in 0..count {
        let path = record.summary(k);
        let Some(v) = std::fs::read_to_string(&path).ok().and_then(|s| serde_json::from_str::<Value>(&s).ok()) else {
            without.push(k);
            continue;
        };
        let len = |key: &str| v.get(key).and_then(Value::as_array).map_or(0, Vec::len);
        let num = |key: &str| v.get(key).and_then(Value::as_f64).unwrap_or(0.0);
        let total = |key: &str| v.get("totals").and_then(|x| x.get(key)).and_then(Value::as_f64).unwrap_or(0.0);
        t.rendered += len("rendered");
        t.skipped += len("skipped");
        t.failed += usize::from(v.get("failed").is_some_and(|f| !f.is_null()));
        t.task_seconds += num("seconds");
        t.cache_wait += total("cache_wait");
        t.cache_read += total("cache_read");
        t.lighting += total("lighting");
        t.output += total("output");
        let (s, e) = (num("started"), num("ended"));
        t.started = Some(t.started.map_or(s, |x| x.min(s)));
        t.ended = Some(t.ended.map_or(e, |x| x.max(e)));
        for (key, set) in [("device", &mut t.devices), ("host", &mut t.hosts)] {
            if let Some(d) = v.get(key).and_then(Value::as_str) {
                set.insert(d.to_string());
            }
        }
    }
    if without.len() == count {
        return Err(CliError::input(format!(
            "job {}: no task has written its summary yet (the first would be {})",
            record.job,
            record.summary(0).display()
        )));
    }
    let span = t.ended.unwrap_or(0.0) - t.started.unwrap_or(0.0);
    let fps = if span > 0.0 { t.rendered as f64 / span } else { 0.0 };
    let per = |x: f64| if t.rendered == 0 { 0.0 } else { x / t.rendered as f64 };
    let list = |s: &BTreeSet<String>| s.iter().cloned().collect::<Vec<_>>().join(", ");
    if a.json {
        say(serde_json::to_string(&json!({
            "job": record.job,
            "tasks": count,
            "tasks_without_summary": without,
            "rendered": t.rendered,
            "skipped": t.skipped,
            "failed_tasks": t.failed,
            "span_seconds": span,
            "frames_per_second": fps,
            "task_seconds": t.task_seconds,
            "totals": {"cache_wait": t.cache_wait, "cache_read": t.cache_read, "lighting": t.lighting, "output": t.output},
            "per_frame": {"cache_wait": per(t.cache_wait), "cache_read": per(t.cache_read), "lighting": per(t.lighting), "output": per(t.output)},
            "devices": t.devices,
            "hosts": t.hosts,
        }))
        .map_err(CliError::failure)?);
        return Ok(());
    }
    say(format!(
        "relit: job {} \"{}\": {} frames rendered, {} skipped, {} tasks failed; {} of {count} tasks reported",
        record.job,
        record.name,
        t.rendered,
        t.skipped,
        t.failed,
        count - without.len()
    ));
    say(format!(
        "relit: span {span:.3} s ({fps:.2} frames/s), {:.3} task-seconds on {} ({})",
        t.task_seconds,
        list(&t.devices),
        list(&t.hosts)
    ));
    say(format!(
        "relit: per frame: cache wait {:.4} s (reading {:.4} s on the prefetch thread), lighting {:.4} s, output {:.4} s",
        per(t.cache_wait),
        per(t.cache_read),
        per(t.lighting),
        per(t.output)
    ));
    if !without.is_empty() {
        say(format!(
            "relit: no summary from tasks {} (not run yet, cancelled, or killed)",
            without.iter().map(usize::to_string).collect::<Vec<_>>().join(",")
        ));
    }
    Ok(())
}
