//! Decimation on an injected clock: a stream of 1 kHz samples out at a few tens of Hz.

/// Says when the next sample is due, at most `hz` times a second on the caller's clock.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Throttle {
    period_ns: u64,
    next_ns: Option<u64>,
}

impl Throttle {
    /// At most `hz` a second; `hz` of 0 (or below) is never due.
    pub fn hz(hz: f64) -> Self {
        let period_ns = if hz > 0.0 && hz.is_finite() {
            // 1e9 / hz rounded: 50 Hz is 20 ms exactly.
            (1e9 / hz).round().max(1.0) as u64
        } else {
            u64::MAX
        };
        Self {
            period_ns,
            next_ns: None,
        }
    }

    /// The period, ns (`u64::MAX` when off).
    pub const fn period_ns(&self) -> u64 {
        self.period_ns
    }

    /// Whether a sample may go out at `now_ns`; when it may, the next is due a period later.
    /// The schedule keeps its phase (50 Hz stays 50 Hz whatever the poll jitter) but never
    /// bursts to catch up after a gap.
    pub fn due(&mut self, now_ns: u64) -> bool {
        if self.period_ns == u64::MAX {
            return false;
        }
        match self.next_ns {
            Some(next) if now_ns < next => false,
            Some(next) if now_ns - next < self.period_ns => {
                self.next_ns = Some(next + self.period_ns);
                true
            }
            _ => {
                self.next_ns = Some(now_ns.saturating_add(self.period_ns));
                true
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    const MS: u64 = 1_000_000;

    #[test]
    fn a_1khz_stream_comes_out_at_50_hz() {
        let mut t = Throttle::hz(50.0);
        let out = (0..1_000u64)
            .filter(|ms| t.due(1_000 * MS + ms * MS))
            .count();
        assert_eq!(out, 50);
    }

    #[test]
    fn jitter_keeps_the_rate_and_a_gap_does_not_burst() {
        let mut t = Throttle::hz(50.0);
        assert!(t.due(0));
        // Polled 1 ms late every time: still every 20 ms.
        assert!(!t.due(19 * MS));
        assert!(t.due(21 * MS));
        assert!(t.due(41 * MS));
        // A 1 s gap: one sample, then the rate again.
        assert!(t.due(1_041 * MS));
        assert!(!t.due(1_042 * MS));
        assert!(t.due(1_061 * MS));
    }

    #[test]
    fn zero_hz_is_off() {
        let mut t = Throttle::hz(0.0);
        assert!(!t.due(0));
        assert!(!t.due(u64::MAX));
    }
}
