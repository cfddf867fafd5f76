//! Progress of long work: a bar on a terminal, and a plain line every few
//! seconds elsewhere (a CI log, `nohup`), where a bar would print nothing.
#![allow(clippy::print_stderr)]

use indicatif::{ProgressBar, ProgressStyle};
use std::io::IsTerminal;
use std::sync::Mutex;
use std::time::{Duration, Instant};

/// How often the plain line is printed.
const PLAIN_EVERY: Duration = Duration::from_secs(10);

/// A progress display over `len` units.
pub struct Progress {
    bar: ProgressBar,
    plain: Option<Mutex<Instant>>,
    unit: &'static str,
    len: u64,
    started: Instant,
}

impl Progress {
    /// A display of `len` `unit`s; `quiet` shows nothing.
    pub fn new(len: u64, unit: &'static str, quiet: bool) -> Self {
        let terminal = std::io::stderr().is_terminal();
        let bar = if quiet || !terminal { ProgressBar::hidden() } else { ProgressBar::new(len) };
        bar.set_style(
            ProgressStyle::with_template(&format!(
                "{{elapsed_precise}} [{{bar:30}}] {{pos}}/{{len}} {unit} (eta {{eta}}) {{msg}}"
            ))
            .expect("valid template")
            .progress_chars("=> "),
        );
        let plain = (!quiet && !terminal).then(|| Mutex::new(Instant::now()));
        Self { bar, plain, unit, len, started: Instant::now() }
    }

    /// Sets the position and the message.
    pub fn update(&self, pos: u64, msg: &str) {
        self.bar.set_position(pos);
        self.bar.set_message(msg.to_owned());
        if let Some(last) = &self.plain {
            let mut last = last.lock().unwrap_or_else(|e| e.into_inner());
            if last.elapsed() >= PLAIN_EVERY || pos >= self.len {
                *last = Instant::now();
                let s = self.started.elapsed().as_secs();
                eprintln!(
                    "[{:02}:{:02}:{:02}] {pos}/{} {}: {msg}",
                    s / 3600,
                    s / 60 % 60,
                    s % 60,
                    self.len,
                    self.unit
                );
            }
        }
    }

    /// Sets only the message.
    pub fn message(&self, msg: &str) {
        self.update(self.bar.position(), msg);
    }

    /// Moves one unit on.
    pub fn inc(&self) {
        self.bar.inc(1);
    }

    /// Clears the bar.
    pub fn finish(&self) {
        self.bar.finish_and_clear();
    }
}
