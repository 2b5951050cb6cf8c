//! A progress bar on stderr when it is a terminal; silent otherwise (logs and CI stay clean).
use std::io::{IsTerminal, Write};
use std::time::Instant;

pub struct ProgressBar {
    label: String,
    enabled: bool,
    start: Instant,
    last_percent: Option<u64>,
}

impl ProgressBar {
    pub fn new(label: &str, quiet: bool) -> Self {
        ProgressBar {
            label: label.to_string(),
            enabled: !quiet && std::io::stderr().is_terminal(),
            start: Instant::now(),
            last_percent: None,
        }
    }

    pub fn update(&mut self, done: u64, total: u64) {
        if !self.enabled || total == 0 {
            return;
        }
        let percent = done * 100 / total;
        if self.last_percent == Some(percent) {
            return;
        }
        self.last_percent = Some(percent);
        const WIDTH: u64 = 40;
        let filled = (done * WIDTH / total) as usize;
        let bar = format!("{}{}", "#".repeat(filled), " ".repeat(WIDTH as usize - filled));
        let mut err = std::io::stderr().lock();
        let _ = write!(err, "\r{} [{bar}] {percent:3}%  {:.1}s", self.label, self.start.elapsed().as_secs_f64());
        if done >= total {
            let _ = writeln!(err);
        }
        let _ = err.flush();
    }
}
