//! A signal's rate of change on its sender's clock: between two of the sender's readings,
//! over the sender's cycles between them (`Rx::sender_cycles`), so how late a reading
//! reached the receiver does not change it.

/// The last reading a rate is taken from.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct SenderRate {
    /// The value and the sender's cycles when it was read.
    last: Option<(f64, u64)>,
}

impl SenderRate {
    /// `value`, read in the sender's cycle `cycles` of `cycle_s` s each: its rate per second
    /// since the last reading; 0 for no new reading (the same cycle, or an earlier one: a
    /// restarted sender) or a cycle of no known length.
    pub fn update(&mut self, value: f64, cycles: u64, cycle_s: f64) -> f64 {
        let rate = match self.last {
            Some((l, c)) if cycles > c && cycle_s > 0.0 => {
                (value - l) / ((cycles - c) as f64 * cycle_s)
            }
            _ => 0.0,
        };
        self.last = Some((value, cycles));
        rate
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_rate_is_over_the_senders_cycles_between_new_readings() {
        let mut r = SenderRate::default();
        assert_eq!(r.update(1.0, 5, 0.01), 0.0, "no reading before");
        // 0.6 over two 10 ms cycles: 30 per second.
        assert!((r.update(1.6, 7, 0.01) - 30.0).abs() < 1e-9);
        // The same cycle again (with another value, which no reading can have): no rate.
        assert_eq!(r.update(4.0, 7, 0.01), 0.0);
        // A cycle of no known length: no rate.
        assert_eq!(r.update(8.0, 8, 0.0), 0.0);
        // A restarted sender, its cycles from 0 again: no rate from the old reading.
        assert_eq!(r.update(12.0, 1, 0.01), 0.0);
        // And from there on, rates again.
        assert!((r.update(12.5, 2, 0.01) - 50.0).abs() < 1e-9);
    }
}
