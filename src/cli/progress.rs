//! A one-line progress display on stderr, shown only when stderr is a terminal.

use std::io::IsTerminal;
use std::time::Instant;

/// Progress of a long run: percentage, elapsed time and an estimate of the time left.
pub struct Progress {
    label: String,
    unit: String,
    terminal: bool,
    start: Instant,
    last: Option<Instant>,
}

impl Progress {
    /// A display for `label`.
    pub fn new(label: &str) -> Self {
        Self::counting(label, "steps")
    }

    /// A display for `label` that counts `unit` ("designs") instead of steps.
    pub fn counting(label: &str, unit: &str) -> Self {
        Self {
            label: label.to_string(),
            unit: unit.to_string(),
            terminal: std::io::stderr().is_terminal(),
            start: Instant::now(),
            last: None,
        }
    }

    /// Shows `done` of `total` (at most five times a second, and always at the end).
    pub fn update(&mut self, done: u64, total: u64) {
        if !self.terminal || total == 0 {
            return;
        }
        let now = Instant::now();
        if done < total
            && self
                .last
                .is_some_and(|t| now.duration_since(t).as_secs_f64() < 0.2)
        {
            return;
        }
        self.last = Some(now);
        let f = done as f64 / total as f64;
        let el = now.duration_since(self.start).as_secs_f64();
        let eta = if f > 0.0 { el / f - el } else { 0.0 };
        eprint!(
            "\r{}: {:5.1} % ({done}/{total} {}), {:.1} s elapsed, ~{:.0} s left   ",
            self.label,
            100.0 * f,
            self.unit,
            el,
            eta
        );
        if done >= total {
            eprintln!();
        }
    }
}

/// Runs `work` with a progress display counting `unit` and, should the user interrupt it, `kept`
/// said on stderr (what the run keeps and how to go on); the notes of its report, through
/// `notes`, are logged once it ends.
pub fn resumable<R, E>(
    (label, unit): (&str, &str),
    kept: String,
    work: impl FnOnce(&mut dyn FnMut(u64, u64)) -> Result<R, E>,
    notes: impl Fn(&R) -> &[String],
) -> Result<R, E> {
    magswarm::output::cleanup::set_interrupt_note(Some(kept));
    let mut progress = Progress::counting(label, unit);
    let r = work(&mut |d, t| progress.update(d, t));
    magswarm::output::cleanup::set_interrupt_note(None);
    let r = r?;
    for n in notes(&r) {
        log::info!("{n}");
    }
    Ok(r)
}
