//! A set of the car's four wheels, as bitflags: where ABS acts, for one.

bitflags::bitflags! {
    /// A set of wheels (FL, FR, RL, RR).
    #[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Hash)]
    pub struct WheelSet: u8 {
        /// Front left.
        const FL = 1;
        /// Front right.
        const FR = 1 << 1;
        /// Rear left.
        const RL = 1 << 2;
        /// Rear right.
        const RR = 1 << 3;
    }
}

impl WheelSet {
    /// The wheels in index order (FL, FR, RL, RR), as the arrays of four use it.
    pub const EACH: [WheelSet; 4] = [WheelSet::FL, WheelSet::FR, WheelSet::RL, WheelSet::RR];

    /// The wheels `k` (index order) for which `f(k)` holds.
    pub fn from_fn(f: impl Fn(usize) -> bool) -> WheelSet {
        (0..4)
            .filter(|&k| f(k))
            .fold(WheelSet::empty(), |s, k| s | WheelSet::EACH[k])
    }

    /// Whether wheel `k` (index order) is in the set.
    pub fn has(self, k: usize) -> bool {
        WheelSet::EACH.get(k).is_some_and(|w| self.contains(*w))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn index_order_and_membership() {
        let s = WheelSet::from_fn(|k| k == 1 || k == 3);
        assert_eq!(s, WheelSet::FR | WheelSet::RR);
        assert_eq!(
            (0..4).map(|k| s.has(k)).collect::<Vec<_>>(),
            [false, true, false, true]
        );
        assert!(!s.has(4));
        assert!(WheelSet::from_fn(|_| false).is_empty());
        assert_eq!(WheelSet::from_fn(|_| true), WheelSet::all());
    }
}
