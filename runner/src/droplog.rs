//! Aggregated logging of traffic the world refuses (malformed, wrong-version, or not from the
//! agent whose key it came on): a flood of it must not fill the disk through `events.log`.
//!
//! Per event text, the first occurrence is written at once (a single bad message stays
//! visible where it happened) and then at most one line per second of wall time, with
//! `count=N` messages since the last line. [`DropLog::flush`] writes what is pending at the end
//! of the run. The exact totals are the world's counters in `summary.toml`. The lines go
//! through the run's one event path ([`Sink::event`]), so the recording shows them too.

use std::time::{Duration, Instant};

use skein_world::outputs::wall_ms;

use crate::tick::Sink;

/// Lines per event text at most this often.
const PERIOD: Duration = Duration::from_secs(1);

struct Entry {
    text: String,
    last: Instant,
    pending: u64,
}

#[derive(Default)]
pub struct DropLog {
    entries: Vec<Entry>,
}

impl DropLog {
    /// `n` more messages refused for `text` (e.g. `message_dropped cmd_malformed`).
    pub fn add(&mut self, sink: &mut dyn Sink, t: f64, text: &str, n: u64) {
        if n == 0 {
            return;
        }
        let now = Instant::now();
        match self.entries.iter_mut().find(|e| e.text == text) {
            Some(e) => {
                e.pending += n;
                if now.duration_since(e.last) >= PERIOD {
                    sink.event(t, wall_ms(), &format!("{} count={}", e.text, e.pending));
                    e.pending = 0;
                    e.last = now;
                }
            }
            None => {
                sink.event(t, wall_ms(), &format!("{text} count={n}"));
                self.entries.push(Entry {
                    text: text.to_string(),
                    last: now,
                    pending: 0,
                });
            }
        }
    }

    /// Write every pending count (the end of the run).
    pub fn flush(&mut self, sink: &mut dyn Sink, t: f64) {
        for e in &mut self.entries {
            if e.pending > 0 {
                sink.event(t, wall_ms(), &format!("{} count={}", e.text, e.pending));
                e.pending = 0;
                e.last = Instant::now();
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use skein_world::WorldCore;

    /// The event lines, as a run's sink receives them.
    #[derive(Default)]
    struct Lines(Vec<String>);

    impl Sink for Lines {
        fn record(&mut self, _: &mut WorldCore) {}
        fn event(&mut self, _: f64, _: u128, text: &str) {
            self.0.push(text.to_string());
        }
    }

    /// A burst of 100 000 refused messages is two lines, and the counts add up exactly.
    #[test]
    fn a_flood_is_two_lines_with_exact_counts() {
        let mut log = Lines::default();
        let mut d = DropLog::default();
        for _ in 0..100_000 {
            d.add(&mut log, 1.0, "message_dropped cmd_malformed", 1);
        }
        d.add(&mut log, 1.0, "command_rejected uav3 not_from_agent", 7);
        d.flush(&mut log, 2.0);
        assert_eq!(
            log.0,
            vec![
                "message_dropped cmd_malformed count=1",
                "command_rejected uav3 not_from_agent count=7",
                "message_dropped cmd_malformed count=99999",
            ]
        );
    }
}
