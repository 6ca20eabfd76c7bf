//! The length of the next window under `[coupling.adaptive]`: shrink a window that broke
//! too many bonds (or whose implicit iteration failed) and repeat it, grow after a quiet
//! stretch. Pure arithmetic on ticks; the coupling loop restores and repeats.

use serde::{Deserialize, Serialize};

use crate::config::AdaptiveTicks;

/// What evolves (a restart checkpoint holds it, so a restarted run takes the same windows).
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, Serialize, Deserialize)]
pub struct WindowLength {
    /// The length the next window tries, ticks.
    pub ticks: u64,
    /// Accepted quiet windows in a row.
    pub quiet: u32,
    /// The length to take back once no bonds are pending (`pending_window`), ticks.
    pub resume: Option<u64>,
}

/// The verdict on one attempt of a window.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Verdict {
    Accept,
    /// Repeat the window with this many ticks.
    Repeat(u64),
}

impl WindowLength {
    pub fn new(ticks_per_window: u64) -> Self {
        Self {
            ticks: ticks_per_window,
            quiet: 0,
            resume: None,
        }
    }

    /// The end tick of a window from `start` (clipped at the run's `end`).
    pub fn end_of(&self, start: u64, end: u64) -> u64 {
        start + self.ticks.min(end - start)
    }

    /// Judges an attempt of `ticks` ticks that broke `broken` bonds and left `pending`
    /// for the next window (`failed`: its implicit iteration did not converge): repeat it
    /// shorter if it may still shrink, otherwise accept it (and count quiet windows,
    /// growing after enough of them). With `pending_ticks`, a window accepted with bonds
    /// pending is followed by windows of that length until none are, then the length
    /// before them comes back.
    pub fn judge(
        &mut self,
        a: &AdaptiveTicks,
        ticks: u64,
        broken: u64,
        pending: u64,
        failed: bool,
    ) -> Verdict {
        if failed || broken > a.max_broken_bonds {
            self.quiet = 0;
            let shorter = ((ticks as f64 * a.shrink).floor() as u64).max(a.min_ticks);
            if shorter < ticks {
                self.ticks = shorter;
                return Verdict::Repeat(shorter);
            }
            return Verdict::Accept;
        }
        if let Some(short) = a.pending_ticks {
            if pending > 0 {
                self.resume.get_or_insert(self.ticks);
                self.ticks = short;
                return Verdict::Accept;
            }
            if let Some(resume) = self.resume.take() {
                self.ticks = resume;
                return Verdict::Accept;
            }
        }
        if 2 * broken <= a.max_broken_bonds {
            self.quiet += 1;
            if self.quiet >= a.quiet_windows {
                self.quiet = 0;
                self.ticks = ((self.ticks as f64 * a.grow).ceil() as u64).min(a.max_ticks);
            }
        } else {
            self.quiet = 0;
        }
        Verdict::Accept
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn settings() -> AdaptiveTicks {
        AdaptiveTicks {
            max_broken_bonds: 100,
            min_ticks: 10,
            max_ticks: 1000,
            shrink: 0.5,
            grow: 2.0,
            quiet_windows: 2,
            pending_ticks: None,
        }
    }

    #[test]
    fn a_burst_shrinks_the_window_down_to_its_minimum_and_quiet_grows_it_back() {
        let a = settings();
        let mut w = WindowLength::new(1000);
        assert_eq!(w.judge(&a, 1000, 500, 0, false), Verdict::Repeat(500));
        assert_eq!(w.judge(&a, 500, 300, 0, false), Verdict::Repeat(250));
        assert_eq!(w.judge(&a, 250, 101, 0, false), Verdict::Repeat(125));
        assert_eq!(w.judge(&a, 125, 80, 0, false), Verdict::Accept);
        assert_eq!(w.ticks, 125, "not quiet: the length stays");
        // at the minimum a window is accepted whatever it broke
        let mut w = WindowLength::new(10);
        assert_eq!(w.judge(&a, 10, 10_000, 0, false), Verdict::Accept);
        assert_eq!(w.judge(&a, 12, 10_000, 0, true), Verdict::Repeat(10));
        // two quiet windows double it, up to the maximum
        let mut w = WindowLength::new(400);
        for expected in [400, 800, 800, 1000] {
            assert_eq!(w.judge(&a, w.ticks, 0, 0, false), Verdict::Accept);
            assert_eq!(w.ticks, expected);
        }
    }

    #[test]
    fn pending_bonds_bring_short_windows_until_none_are_left_then_the_length_comes_back() {
        let a = AdaptiveTicks {
            pending_ticks: Some(20),
            ..settings()
        };
        let mut w = WindowLength::new(400);
        assert_eq!(w.judge(&a, 400, 0, 0, false), Verdict::Accept);
        assert_eq!(w.ticks, 400, "one quiet window of two");
        assert_eq!(w.judge(&a, 400, 3, 7, false), Verdict::Accept);
        assert_eq!(w.ticks, 20, "bonds pending: a short window next");
        assert_eq!(w.judge(&a, 20, 7, 5, false), Verdict::Accept);
        assert_eq!(w.ticks, 20, "still pending: short again");
        assert_eq!(w.judge(&a, 20, 5, 0, false), Verdict::Accept);
        assert_eq!(w.ticks, 400, "none pending: the length before the cascade");
        // Without `pending_ticks` the pending bonds change nothing.
        let mut w = WindowLength::new(400);
        assert_eq!(w.judge(&settings(), 400, 3, 7, false), Verdict::Accept);
        assert_eq!(w.ticks, 400);
        // A burst still shrinks and repeats a window, pending or not.
        assert_eq!(w.judge(&a, 400, 500, 9, false), Verdict::Repeat(200));
    }

    #[test]
    fn a_failed_implicit_window_is_repeated_shorter() {
        let a = settings();
        let mut w = WindowLength::new(1000);
        assert_eq!(w.judge(&a, 1000, 0, 0, true), Verdict::Repeat(500));
    }

    #[test]
    fn the_last_window_ends_at_the_run_end() {
        let w = WindowLength::new(300);
        assert_eq!(w.end_of(0, 1000), 300);
        assert_eq!(w.end_of(900, 1000), 1000);
    }
}
