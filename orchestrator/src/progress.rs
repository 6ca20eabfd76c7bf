//! Run progress on stderr: an `indicatif` bar on a terminal; without one (a batch log, a
//! pipe) a plain `tracing` line every few seconds with the window, the simulated time and
//! an estimate of the time left, so a long run in a log does not look dead.

use std::io::IsTerminal;
use std::time::{Duration, Instant};

/// Seconds between plain progress lines.
pub const PLAIN_EVERY: Duration = Duration::from_secs(5);

/// How the progress of a run is shown.
pub struct Progress {
    total: u64,
    shown: Shown,
}

enum Shown {
    Nothing,
    Bar(indicatif::ProgressBar),
    Lines {
        every: Duration,
        start: Instant,
        last: Instant,
        /// The window the run resumed after (0 for a fresh run).
        first: u64,
        /// Lines written so far.
        lines: u64,
    },
}

impl Progress {
    /// Progress of a run of `total` windows of which `done` are complete; `enabled` false
    /// (`--no-progress`) shows nothing.
    pub fn new(total: u64, done: u64, enabled: bool) -> Self {
        let terminal = std::io::stderr().is_terminal();
        Self::with(total, done, enabled, terminal, PLAIN_EVERY)
    }

    /// [`Progress::new`] with the terminal test and the line interval given.
    pub fn with(total: u64, done: u64, enabled: bool, terminal: bool, every: Duration) -> Self {
        let shown = match (enabled, terminal) {
            (false, _) => Shown::Nothing,
            (true, true) => {
                let bar = indicatif::ProgressBar::new(total);
                if let Ok(style) = indicatif::ProgressStyle::with_template(
                    "{elapsed_precise} [{bar:40}] window {pos}/{len} (eta {eta})",
                ) {
                    bar.set_style(style.progress_chars("=> "));
                }
                bar.inc(done);
                Shown::Bar(bar)
            }
            (true, false) => {
                let now = Instant::now();
                Shown::Lines {
                    every,
                    start: now,
                    last: now,
                    first: done,
                    lines: 0,
                }
            }
        };
        Self { total, shown }
    }

    /// A window ended at simulated time `time` (as qoi.csv writes it, s), `window`
    /// windows of `coupling.window` into the run (adaptive windows count by their time).
    pub fn window_done(&mut self, window: u64, time: &str) {
        match &mut self.shown {
            Shown::Nothing => {}
            Shown::Bar(bar) => bar.set_position(window),
            Shown::Lines {
                every,
                start,
                last,
                first,
                lines,
            } => {
                let now = Instant::now();
                if now.duration_since(*last) < *every && window != self.total {
                    return;
                }
                *last = now;
                *lines += 1;
                let line = line(window, self.total, time, now - *start, window - *first);
                tracing::info!(target: "progress", "{line}");
            }
        }
    }

    /// The run ended (either way): removes the bar.
    pub fn finish(&self) {
        if let Shown::Bar(bar) = &self.shown {
            bar.finish_and_clear();
        }
    }
}

/// `window 12/24, t = 6e-4 s, 3.1 s elapsed, about 3 s left`: `stepped` windows took
/// `elapsed`, the rest is estimated at the same pace.
pub fn line(window: u64, total: u64, time: &str, elapsed: Duration, stepped: u64) -> String {
    let secs = elapsed.as_secs_f64();
    let left = if stepped == 0 {
        "time left unknown".to_string()
    } else {
        let rest = secs / stepped as f64 * total.saturating_sub(window) as f64;
        format!("about {} left", human(rest))
    };
    format!(
        "window {window}/{total}, t = {time} s, {} elapsed, {left}",
        human(secs)
    )
}

/// `42 s`, `3 min 20 s`, `2 h 05 min`.
fn human(secs: f64) -> String {
    let s = secs.round() as u64;
    match s {
        0..=59 => format!("{s} s"),
        60..=3599 => format!("{} min {:02} s", s / 60, s % 60),
        _ => format!("{} h {:02} min", s / 3600, (s % 3600) / 60),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_line_says_where_the_run_is_and_how_long_is_left() {
        let l = line(6, 24, "3e-4", Duration::from_secs(12), 6);
        assert_eq!(l, "window 6/24, t = 3e-4 s, 12 s elapsed, about 36 s left");
        // A restarted run estimates from the windows it stepped itself.
        let l = line(20, 24, "1e-3", Duration::from_secs(100), 4);
        assert!(
            l.ends_with("1 min 40 s elapsed, about 1 min 40 s left"),
            "{l}"
        );
        assert!(line(1, 2, "0e0", Duration::ZERO, 0).ends_with("time left unknown"));
        assert_eq!(human(7325.0), "2 h 02 min");
    }

    #[test]
    fn without_a_terminal_lines_are_spaced_and_the_last_window_always_shows() {
        let mut p = Progress::with(3, 0, true, false, Duration::from_secs(3600));
        // Within the interval nothing is due but the last window (the lines go to
        // tracing; the cross-process test of piped output reads them).
        p.window_done(1, "1e0");
        p.window_done(2, "2e0");
        p.window_done(3, "3e0");
        if let Shown::Lines { lines, .. } = &p.shown {
            assert_eq!(*lines, 1, "only the last window is due within the interval");
        } else {
            panic!("no line progress without a terminal");
        }
        p.finish();
        assert!(matches!(
            Progress::with(3, 0, false, false, PLAIN_EVERY).shown,
            Shown::Nothing
        ));
    }
}
