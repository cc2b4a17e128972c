//! Aggregated logging of traffic the world refuses (malformed, wrong-version, or not from the
//! agent whose key it came on): a flood of it must not fill the disk through `events.log`.
//!
//! Per event text, the first occurrence is written at once (a single bad message stays
//! visible where it happened) and then at most one line per second of wall time, with
//! `count=N` messages since the last line. [`DropLog::flush`] writes what is pending at the end
//! of the run. The exact totals are the world's counters in `summary.toml`.

use std::time::{Duration, Instant};

use crate::outputs::EventLog;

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
    pub fn add(&mut self, log: &mut EventLog, t: f64, text: &str, n: u64) {
        if n == 0 {
            return;
        }
        let now = Instant::now();
        match self.entries.iter_mut().find(|e| e.text == text) {
            Some(e) => {
                e.pending += n;
                if now.duration_since(e.last) >= PERIOD {
                    log.write(t, &format!("{} count={}", e.text, e.pending));
                    e.pending = 0;
                    e.last = now;
                }
            }
            None => {
                log.write(t, &format!("{text} count={n}"));
                self.entries.push(Entry {
                    text: text.to_string(),
                    last: now,
                    pending: 0,
                });
            }
        }
    }

    /// Write every pending count (the end of the run).
    pub fn flush(&mut self, log: &mut EventLog, t: f64) {
        for e in &mut self.entries {
            if e.pending > 0 {
                log.write(t, &format!("{} count={}", e.text, e.pending));
                e.pending = 0;
                e.last = Instant::now();
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn lines(path: &std::path::Path) -> Vec<String> {
        std::fs::read_to_string(path)
            .unwrap()
            .lines()
            .map(|l| {
                l.split_once(' ')
                    .unwrap()
                    .1
                    .split_once(' ')
                    .unwrap()
                    .1
                    .to_string()
            })
            .collect()
    }

    /// A burst of 100 000 refused messages is two lines, and the counts add up exactly.
    #[test]
    fn a_flood_is_two_lines_with_exact_counts() {
        let path = std::env::temp_dir().join(format!("droplog-{}.log", std::process::id()));
        let mut log = EventLog::create(&path).unwrap();
        let mut d = DropLog::default();
        for _ in 0..100_000 {
            d.add(&mut log, 1.0, "message_dropped cmd_malformed", 1);
        }
        d.add(&mut log, 1.0, "command_rejected uav3 not_from_agent", 7);
        d.flush(&mut log, 2.0);
        log.flush();
        let l = lines(&path);
        let _ = std::fs::remove_file(&path);
        assert_eq!(
            l,
            vec![
                "message_dropped cmd_malformed count=1",
                "command_rejected uav3 not_from_agent count=7",
                "message_dropped cmd_malformed count=99999",
            ]
        );
    }
}
