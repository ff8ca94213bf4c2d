//! An ECU's receiver set: the messages it reads, one [`Rx`](crate::Rx) each, declared
//! once with [`receivers!`](macro@crate::receivers); the one shape ([`crate::ecu`]) and the
//! fault memory ([`crate::uds`]) go through it.

use dbc::{Frame, Network};

use crate::health::Health;
use crate::time::Instant;

/// The inputs of one ECU. Declared with [`receivers!`](macro@crate::receivers).
pub trait ReceiverSet {
    /// Each input, in declaration order.
    fn each(&mut self, f: &mut dyn FnMut(&mut dyn Health));
    /// Each input, read only, in declaration order.
    fn each_ref(&self, f: &mut dyn FnMut(&dyn Health));
    /// Re-evaluate every input at `now`, each change logged in the one vocabulary
    /// ([`crate::health::update_all`]).
    fn update_all(&mut self, node: &'static str, now: Instant);
    /// Offer a frame from `network`; false when no input takes its ID.
    fn offer(&mut self, now: Instant, network: Network, frame: &Frame) -> bool;
    /// Frames rejected by any input (DLC, E2E, range).
    fn rejected(&self) -> u64 {
        let mut n = 0;
        self.each_ref(&mut |h| n += h.counters().rejected());
        n
    }
}

/// Declares an ECU's receiver set: a struct of one [`Rx`](crate::Rx) per message, its
/// constructor `new(start)` (every timeout runs from `start`) and its
/// [`ReceiverSet`](crate::receivers::ReceiverSet).
///
/// ```
/// runtime::receivers! {
///     /// What the MCU reads.
///     pub struct McuInputs {
///         /// The VCU's torque command.
///         pub cmd: dbc::vehicle::VcuMotorCmd,
///         /// Vehicle speed.
///         pub speed: dbc::vehicle::SnsSpeed,
///     }
/// }
/// let rx = McuInputs::new(runtime::Instant::ZERO);
/// assert!(rx.cmd.get().is_none());
/// ```
#[macro_export]
macro_rules! receivers {
    (
        $(#[$meta:meta])*
        $vis:vis struct $name:ident {
            $( $(#[$fmeta:meta])* $fvis:vis $field:ident : $ty:ty ),* $(,)?
        }
    ) => {
        $(#[$meta])*
        #[derive(Clone, Debug)]
        $vis struct $name {
            $( $(#[$fmeta])* $fvis $field: $crate::Rx<$ty>, )*
        }

        impl $name {
            /// Every input expecting its message from `start` on.
            #[allow(dead_code)]
            $vis fn new(start: $crate::Instant) -> $name {
                $name { $( $field: $crate::Rx::new(start), )* }
            }
        }

        impl $crate::receivers::ReceiverSet for $name {
            fn each(&mut self, f: &mut dyn FnMut(&mut dyn $crate::health::Health)) {
                $( f(&mut self.$field); )*
            }
            fn each_ref(&self, f: &mut dyn FnMut(&dyn $crate::health::Health)) {
                $( f(&self.$field); )*
            }
            fn update_all(&mut self, node: &'static str, now: $crate::Instant) {
                $crate::health::update_all(
                    node,
                    [$( &mut self.$field as &mut dyn $crate::health::Health, )*],
                    now,
                );
            }
            fn offer(
                &mut self,
                now: $crate::Instant,
                network: dbc::Network,
                frame: &dbc::Frame,
            ) -> bool {
                $(
                    if $crate::health::Health::info(&self.$field).network == network
                        && $crate::health::Health::offer(&mut self.$field, now, frame)
                    {
                        return true;
                    }
                )*
                let _ = (now, network, frame);
                false
            }
        }
    };
}
