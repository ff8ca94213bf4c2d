//! Worst-case bus load of each network, from its DBC.
//!
//! A classic CAN frame with `n` data bytes is at most
//! `g + 8n + 13 + floor((g + 8n - 1) / 4)` bits long, `g` = 34 for 11-bit and 54
//! for 29-bit identifiers (Davis, Burns, Bril, Lukkien: "Controller Area
//! Network (CAN) schedulability analysis: refuted, revisited and revised",
//! 2007, eq. 1 — worst-case bit stuffing, including the 3-bit interframe space).

use crate::{MessageInfo, Network};

/// Worst-case length of one frame on the wire, bits.
pub fn frame_bits_worst_case(extended: bool, dlc: u8) -> u32 {
    let g: u32 = if extended { 54 } else { 34 };
    let d = 8 * u32::from(dlc.min(8));
    g + d + 13 + (g + d - 1) / 4
}

/// Bits per second a cyclic message takes in the worst case.
pub fn message_bits_per_second(m: &MessageInfo) -> f64 {
    if !m.is_cyclic() {
        // The lockstep clock's messages run on virtual time, never at a real bitrate; a
        // diagnostic message is sent only when a tester asks.
        return 0.0;
    }
    f64::from(frame_bits_worst_case(m.extended, m.dlc)) * 1000.0 / f64::from(m.cycle_time_ms)
}

/// Worst-case load of a network as a fraction of its bitrate.
pub fn network_load(net: Network) -> f64 {
    let info = net.info();
    let bps: f64 = info
        .messages
        .iter()
        .map(|m| message_bits_per_second(m))
        .sum();
    bps / f64::from(info.bitrate)
}

/// The load bound every network must keep (40 %, the design rule of the DBCs).
pub const MAX_LOAD: f64 = 0.40;

/// A table of every network's load, one line per message and a total.
pub fn report() -> String {
    use std::fmt::Write as _;
    let mut s = String::new();
    for &net in Network::ALL {
        let info = net.info();
        let _ = writeln!(
            s,
            "network {} ({}, {} bit/s, default interface {})",
            info.name, info.file, info.bitrate, info.default_interface
        );
        let _ = writeln!(
            s,
            "  {:<22} {:>6} {:>4} {:>7} {:>5} {:>10}",
            "message", "id", "dlc", "cycle", "bits", "bit/s"
        );
        for m in info.messages {
            let _ = writeln!(
                s,
                "  {:<22} {:>6} {:>4} {:>5}ms {:>5} {:>10.0}",
                m.name,
                format!("0x{:03X}", m.id),
                m.dlc,
                m.cycle_time_ms,
                frame_bits_worst_case(m.extended, m.dlc),
                message_bits_per_second(m)
            );
        }
        let load = network_load(net);
        let _ = writeln!(
            s,
            "  worst-case load {:.1} % of {} bit/s (bound {:.0} %): {}\n",
            load * 100.0,
            info.bitrate,
            MAX_LOAD * 100.0,
            if load <= MAX_LOAD { "ok" } else { "OVER" }
        );
    }
    s
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn frame_lengths_match_the_formula() {
        // 8-byte standard frame: 34 + 64 + 13 + floor(97/4) = 135 bits.
        assert_eq!(frame_bits_worst_case(false, 8), 135);
        // 0-byte standard frame: 34 + 13 + floor(33/4) = 55.
        assert_eq!(frame_bits_worst_case(false, 0), 55);
        // 8-byte extended frame: 54 + 64 + 13 + floor(117/4) = 160.
        assert_eq!(frame_bits_worst_case(true, 8), 160);
    }

    #[test]
    fn every_network_within_bound() {
        for &n in Network::ALL {
            let l = network_load(n);
            assert!(l <= MAX_LOAD, "{}: {:.1} %", n.info().name, l * 100.0);
            assert!(l > 0.0);
        }
    }
}
