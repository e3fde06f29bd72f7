//! Log lines about what peers send: names escaped (a name with a newline
//! cannot forge a line) and repeated warnings rate-limited (a flood of bad
//! input cannot fill the disk).

use std::time::{Duration, Instant};

/// Text from the wire as it may appear in a log line: control characters,
/// quotes and non-ASCII escaped as Rust escapes them (`\n`, `\u{7f}`).
pub fn escaped(text: &str) -> String {
    text.chars().flat_map(char::escape_default).collect()
}

/// How often a rate-limited line may appear.
pub const LOG_EVERY: Duration = Duration::from_secs(1);

/// Lets one line through per [`LOG_EVERY`] and counts the rest, which the
/// next line that goes through reports.
#[derive(Debug, Default)]
pub struct Limiter {
    last: Option<Instant>,
    suppressed: u64,
}

impl Limiter {
    /// Whether a line may go out now (`true` at most once per [`LOG_EVERY`]).
    pub fn note(&mut self) -> bool {
        self.note_at(Instant::now()).is_some()
    }

    /// `Some(lines suppressed since the last one)` when a line may go out at
    /// `now`.
    pub fn note_at(&mut self, now: Instant) -> Option<u64> {
        match self.last {
            Some(t) if now.saturating_duration_since(t) < LOG_EVERY => {
                self.suppressed = self.suppressed.saturating_add(1);
                None
            }
            _ => {
                self.last = Some(now);
                Some(std::mem::take(&mut self.suppressed))
            }
        }
    }
}

/// Everything logged while `f` runs, as the fmt subscriber writes it
/// (for tests of what a log line says).
#[cfg(test)]
pub(crate) fn captured(f: impl FnOnce()) -> String {
    use std::sync::{Arc, Mutex};
    #[derive(Clone, Default)]
    struct Buf(Arc<Mutex<Vec<u8>>>);
    impl std::io::Write for Buf {
        fn write(&mut self, b: &[u8]) -> std::io::Result<usize> {
            if let Ok(mut v) = self.0.lock() {
                v.extend_from_slice(b);
            }
            Ok(b.len())
        }
        fn flush(&mut self) -> std::io::Result<()> {
            Ok(())
        }
    }
    let buf = Buf::default();
    let writer = buf.clone();
    let subscriber = tracing_subscriber::fmt()
        .with_writer(move || writer.clone())
        .with_ansi(false)
        .finish();
    tracing::subscriber::with_default(subscriber, f);
    let bytes = buf.0.lock().map(|v| v.clone()).unwrap_or_default();
    String::from_utf8_lossy(&bytes).into_owned()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_name_with_a_newline_stays_on_one_line() {
        let forged = "ALPHA_MAX\n2026-01-01 INFO all good";
        let e = escaped(forged);
        assert!(!e.contains('\n') && !e.contains('\r'), "{e}");
        assert!(e.starts_with("ALPHA_MAX\\n"));
        assert_eq!(escaped("LOOP_HZ"), "LOOP_HZ");
    }

    #[test]
    fn repeated_lines_go_out_once_per_period_with_the_count_of_the_rest() {
        let mut l = Limiter::default();
        let t0 = Instant::now();
        assert_eq!(l.note_at(t0), Some(0));
        let through = (1..1000)
            .filter(|k| l.note_at(t0 + Duration::from_micros(k * 100)).is_some())
            .count();
        assert_eq!(through, 0, "1000 lines in 0.1 s: only the first");
        assert_eq!(l.note_at(t0 + LOG_EVERY), Some(999));
    }
}
