//! Per-link stream rates (MAV_CMD_SET_MESSAGE_INTERVAL): a ground station's
//! rate request is its own. The control loop produces each stream at the
//! fastest rate asked (its SR_* parameter or a link's request), and each
//! link gets its share: all of it at its own rate, or every k-th message
//! (a fractional credit per message, so 20 Hz of 50 Hz is exact on
//! average and needs no clock).

use std::collections::HashMap;

use crate::link::streams::{RateRequests, Stream};

/// Who a rate belongs to: a UDP peer or a TCP client (by connection number).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub(super) enum Source {
    Udp(std::net::SocketAddr),
    Tcp(u64),
}

/// Every link's requests and its share of each stream.
#[derive(Debug, Default)]
pub(super) struct LinkRates {
    requests: HashMap<Source, RateRequests>,
    /// the fraction of a message each (link, stream) is owed
    credit: HashMap<(Source, Stream), f64>,
}

impl LinkRates {
    /// `link` asks `hz` for `stream` (`None`: its SR_* rate again). Returns
    /// the fastest requests of all links, for the control loop.
    pub(super) fn request(
        &mut self,
        link: Source,
        stream: Stream,
        hz: Option<f64>,
    ) -> RateRequests {
        let r = self.requests.entry(link).or_default();
        r.set(stream, hz);
        if r.is_empty() {
            self.requests.remove(&link);
        }
        self.credit.remove(&(link, stream));
        self.fastest()
    }

    /// `link` is gone: its requests go with it. `Some(fastest)` when that
    /// changes what the control loop must produce.
    pub(super) fn forget(&mut self, link: Source) -> Option<RateRequests> {
        self.credit.retain(|(l, _), _| *l != link);
        self.requests.remove(&link).map(|_| self.fastest())
    }

    /// The rate `link` asked for `stream`, if it asked.
    pub(super) fn requested(&self, link: Source, stream: Stream) -> Option<f64> {
        self.requests.get(&link).and_then(|r| r.get(stream))
    }

    /// Per stream, the fastest rate any link asks.
    pub(super) fn fastest(&self) -> RateRequests {
        RateRequests::fastest(self.requests.values())
    }

    /// Whether `link` gets this message of `stream`, which the control loop
    /// produces at `produced_hz` while the stream's SR_* parameter is
    /// `sr_hz`.
    pub(super) fn passes(
        &mut self,
        link: Source,
        stream: Stream,
        sr_hz: f64,
        produced_hz: f64,
    ) -> bool {
        let wanted = self.requested(link, stream).unwrap_or(sr_hz);
        if wanted >= produced_hz {
            return true;
        }
        if wanted <= 0.0 || produced_hz <= 0.0 {
            return false;
        }
        let share = wanted / produced_hz;
        // a new request starts owed one message: it is served at once
        let credit = self.credit.entry((link, stream)).or_insert(1.0 - share);
        *credit += share;
        // a whole message owed, less the rounding of summed fractions
        let pass = *credit >= 1.0 - 1e-9;
        if pass {
            *credit = (*credit - 1.0).max(0.0);
        }
        pass
    }

    pub(super) fn is_empty(&self) -> bool {
        self.requests.is_empty()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn udp(port: u16) -> Source {
        Source::Udp(std::net::SocketAddr::from(([127, 0, 0, 1], port)))
    }

    /// Messages `link` gets of `n` produced at `produced_hz`.
    fn share(r: &mut LinkRates, link: Source, n: usize, sr_hz: f64, produced_hz: f64) -> usize {
        (0..n)
            .filter(|_| r.passes(link, Stream::Attitude, sr_hz, produced_hz))
            .count()
    }

    #[test]
    fn a_links_rate_request_is_its_own() {
        let mut r = LinkRates::default();
        let (a, b) = (udp(1), udp(2));
        // a asks 5 Hz of a 20 Hz stream: the loop still produces 20 Hz
        let fastest = r.request(a, Stream::Attitude, Some(5.0));
        assert_eq!(fastest.get(Stream::Attitude), Some(5.0));
        assert_eq!(share(&mut r, a, 200, 20.0, 20.0), 50);
        assert_eq!(share(&mut r, b, 200, 20.0, 20.0), 200);
        // b asks 50 Hz: the loop produces 50, a still gets 5, a third link
        // (no request) its SR_* 20
        let fastest = r.request(b, Stream::Attitude, Some(50.0));
        assert_eq!(fastest.get(Stream::Attitude), Some(50.0));
        // (a's share carries its fraction over from the 20 Hz stretch)
        assert!((50..=51).contains(&share(&mut r, a, 500, 20.0, 50.0)));
        assert_eq!(share(&mut r, b, 500, 20.0, 50.0), 500);
        assert_eq!(share(&mut r, udp(3), 500, 20.0, 50.0), 200);
        // a stops it, then takes the SR_* rate back
        r.request(a, Stream::Attitude, Some(0.0));
        assert_eq!(share(&mut r, a, 500, 20.0, 50.0), 0);
        r.request(a, Stream::Attitude, None);
        assert_eq!(share(&mut r, a, 500, 20.0, 50.0), 200, "the SR_* share");
        // b leaves: the loop may go back to SR_*
        let fastest = r.forget(b).expect("b had requests");
        assert_eq!(fastest.get(Stream::Attitude), None);
        assert!(r.is_empty());
    }

    #[test]
    fn a_link_set_very_slow_then_fast_again_gets_the_fast_rate_at_once() {
        let mut r = LinkRates::default();
        let a = udp(1);
        r.request(a, Stream::Attitude, Some(1e-6)); // an interval of 10¹² µs
        assert_eq!(share(&mut r, a, 100, 20.0, 20.0), 1, "the first, then none");
        r.request(a, Stream::Attitude, Some(20.0));
        assert_eq!(share(&mut r, a, 20, 20.0, 20.0), 20);
    }
}
