//! The node time a log line is written at.
//!
//! A driver (memory bus, lockstep, real-time loop) sets it before it hands a node a frame
//! or polls it; the log formatter (canio) prints it on every line as `t=…s`. A
//! thread-local cell: setting it costs a store, not a span, and nodes on other threads
//! (a sweep's) keep their own.

use core::cell::Cell;

use crate::time::Instant;

thread_local! {
    static NOW: Cell<Option<Instant>> = const { Cell::new(None) };
    static SHUTDOWN: Cell<bool> = const { Cell::new(false) };
}

/// From now on this thread's lines are about its shutdown (the run is over, or a stop
/// was asked for): the formatter marks them, so that what a node says while the others
/// stop is not read as a fault of the run.
pub fn set_shutdown() {
    SHUTDOWN.with(|c| c.set(true));
}

/// True once [`set_shutdown`] was called on this thread.
pub fn shutdown() -> bool {
    SHUTDOWN.with(Cell::get)
}

/// The node time of what this thread does next.
pub fn set(now: Instant) {
    NOW.with(|c| c.set(Some(now)));
}

/// This thread's node time, if a driver set one.
pub fn get() -> Option<Instant> {
    NOW.with(Cell::get)
}

/// Forget this thread's node time (outside any node's work).
pub fn clear() {
    NOW.with(|c| c.set(None));
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn set_get_clear() {
        clear();
        assert_eq!(get(), None);
        set(Instant::from_micros(2_010_000));
        assert_eq!(get(), Some(Instant::from_micros(2_010_000)));
        clear();
        assert_eq!(get(), None);
    }
}
