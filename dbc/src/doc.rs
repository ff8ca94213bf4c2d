//! The interface contract as Markdown, rendered from the DBCs: per ECU what it sends and
//! what it reads, every message's layout with each signal's scale, range, start value,
//! readers and meaning (value tables included), and a worked E2E example computed by the
//! code that protects every frame. `docs/interface.md` holds this text between markers
//! and a test (`tests/tests/interface_doc.rs`) keeps it equal, so the document cannot drift
//! from the DBCs.

use core::fmt::Write as _;

use crate::{e2e, ByteOrder, MessageInfo, Network, NodeId, SignalInfo, ALL_MESSAGES};

/// The three ECUs a third party may replace.
const ECUS: [NodeId; 3] = [NodeId::Vcu, NodeId::Hcu, NodeId::Mcu];

fn names(nodes: &[NodeId]) -> String {
    if nodes.is_empty() {
        "none".into()
    } else {
        nodes
            .iter()
            .map(|n| n.name())
            .collect::<Vec<_>>()
            .join(", ")
    }
}

/// A number as the DBC writes it (no trailing zeros).
fn num(x: f64) -> String {
    let s = format!("{x}");
    if s == "-0" {
        "0".into()
    } else {
        s
    }
}

fn id(m: &MessageInfo) -> String {
    if m.extended {
        format!("0x{:08X}", m.id)
    } else {
        format!("0x{:03X}", m.id)
    }
}

fn iface(net: Network) -> &'static str {
    net.info().default_interface
}

/// The application messages (neither the lockstep clock's nor the diagnostic ones), in ID
/// order per network.
fn app_messages() -> impl Iterator<Item = &'static MessageInfo> {
    Network::ALL.iter().flat_map(|n| {
        let mut ms: Vec<&'static MessageInfo> = ALL_MESSAGES
            .iter()
            .copied()
            .filter(|m| m.network == *n && m.is_cyclic())
            .collect();
        ms.sort_by_key(|m| m.id);
        ms
    })
}

fn cell(s: &str) -> String {
    s.replace('|', "\\|").replace('\n', " ")
}

fn meaning(s: &SignalInfo) -> String {
    let mut out = cell(s.comment);
    if !s.values.is_empty() {
        let table: Vec<String> = s.values.iter().map(|(v, n)| format!("{v} = {n}")).collect();
        if !out.is_empty() {
            out.push(' ');
        }
        let _ = write!(out, "Values: {}.", table.join(", "));
    }
    out
}

fn layout(s: &SignalInfo) -> String {
    let order = match s.byte_order {
        ByteOrder::LittleEndian => 1,
        ByteOrder::BigEndian => 0,
    };
    let sign = if s.signed { '-' } else { '+' };
    format!("{}\\|{}@{}{}", s.start_bit, s.len, order, sign)
}

fn start_value(s: &SignalInfo) -> String {
    if s.e2e_role.is_some() {
        return "(E2E)".into();
    }
    let phys = s.initial_raw as f64 * s.factor + s.offset;
    match s.values.iter().find(|(v, _)| *v == s.initial_raw) {
        Some((_, n)) => format!("{} ({n})", num(phys)),
        None => num(phys),
    }
}

fn period(m: &MessageInfo) -> String {
    if m.cycle_time_ms == 0 {
        "on event".into()
    } else {
        format!("{} ms", m.cycle_time_ms)
    }
}

fn ecu_tables(out: &mut String, node: NodeId, timeout_periods: u64) {
    let _ = writeln!(out, "### {}\n", node.name());
    let _ = writeln!(out, "Sends:\n");
    let _ = writeln!(
        out,
        "| message | ID | interface | DLC | period | p99 jitter at most | E2E data ID | read by |"
    );
    let _ = writeln!(out, "|---|---|---|---|---|---|---|---|");
    for m in app_messages().filter(|m| m.transmitter == node) {
        let _ = writeln!(
            out,
            "| [{name}](#{anchor}) | {id} | {iface} | {dlc} | {period} | {jitter} µs | {e2e} | {readers} |",
            name = m.name,
            anchor = m.name.to_lowercase(),
            id = id(m),
            iface = iface(m.network),
            dlc = m.dlc,
            period = period(m),
            jitter = m.jitter_p99_max_us,
            e2e = m.e2e.map_or("none".into(), |c| format!("0x{:04X}", c.data_id)),
            readers = names(m.receivers),
        );
    }
    let _ = writeln!(out, "\nReads:\n");
    let _ = writeln!(
        out,
        "| message | ID | from | period | timeout | signals it reads |"
    );
    let _ = writeln!(out, "|---|---|---|---|---|---|");
    for m in app_messages().filter(|m| m.receivers.contains(&node)) {
        let read: Vec<&str> = m
            .signals
            .iter()
            .filter(|s| s.e2e_role.is_none() && s.receivers.contains(&node))
            .map(|s| s.name)
            .collect();
        let _ = writeln!(
            out,
            "| [{name}](#{anchor}) | {id} | {from} | {period} | {timeout} ms | {read} |",
            name = m.name,
            anchor = m.name.to_lowercase(),
            id = id(m),
            from = m.transmitter.name(),
            period = period(m),
            timeout = u64::from(m.cycle_time_ms) * timeout_periods,
            read = if read.is_empty() {
                "none of its signals: only its health (CRC, counter, timeout)".to_string()
            } else {
                read.join(", ")
            },
        );
    }
    out.push('\n');
}

fn message_section(out: &mut String, m: &MessageInfo) {
    let _ = writeln!(out, "#### {}\n", m.name);
    let _ = writeln!(
        out,
        "{id} on {net} ({iface}), {dlc} bytes, {period}, sent by {tx}, read by {rx}.{e2e} {comment}\n",
        id = id(m),
        net = m.network.info().name,
        iface = iface(m.network),
        dlc = m.dlc,
        period = period(m),
        tx = m.transmitter.name(),
        rx = names(m.receivers),
        e2e = m.e2e.map_or(String::new(), |c| format!(
            " E2E Profile 11, data ID 0x{:04X}, counter jumps of up to {} accepted.",
            c.data_id, c.max_delta_counter
        )),
        comment = cell(m.comment),
    );
    let _ = writeln!(
        out,
        "| signal | bits | scale, offset | range | unit | start value | read by | meaning |"
    );
    let _ = writeln!(out, "|---|---|---|---|---|---|---|---|");
    for s in m.signals {
        let _ = writeln!(
            out,
            "| {name} | {bits} | {f}, {o} | {min} .. {max} | {unit} | {start} | {rx} | {meaning} |",
            name = s.name,
            bits = layout(s),
            f = num(s.factor),
            o = num(s.offset),
            min = num(s.min),
            max = num(s.max),
            unit = if s.unit.is_empty() { "-" } else { s.unit },
            start = start_value(s),
            rx = names(s.receivers),
            meaning = meaning(s),
        );
    }
    out.push('\n');
}

fn hex(bytes: &[u8]) -> String {
    bytes
        .iter()
        .map(|b| format!("{b:02X}"))
        .collect::<Vec<_>>()
        .join(" ")
}

fn e2e_example(out: &mut String) {
    let Some(m) = app_messages().find(|m| m.name == "VCU_BrakeCmd") else {
        return;
    };
    let Some(cfg) = m.e2e else {
        return;
    };
    let n = usize::from(m.dlc);
    let mut data = m.initial_payload();
    let counter = 3u8;
    data[1] = (data[1] & 0xF0) | counter;
    let [lo, hi] = cfg.data_id.to_le_bytes();
    let crc = e2e::crc_p11(cfg.data_id, &data[..n]);
    let mut framed = data;
    framed[0] = crc;
    let _ = writeln!(
        out,
        "A worked example: `{name}` ({id}, data ID 0x{did:04X}) with every signal at its start \
         value and the counter at {counter}:\n",
        name = m.name,
        id = id(m),
        did = cfg.data_id,
    );
    let _ = writeln!(out, "- payload before the CRC: `{}`", hex(&data[..n]));
    let _ = writeln!(
        out,
        "- bytes the CRC runs over: data ID low, high, then bytes 1..{}: `{}`",
        n - 1,
        hex(&[&[lo, hi][..], &data[1..n]].concat())
    );
    let _ = writeln!(
        out,
        "- CRC-8, polynomial 0x1D, start value 0x00, no final XOR: **0x{crc:02X}**"
    );
    let _ = writeln!(
        out,
        "- the frame: `{:03X}#{}`\n",
        m.id,
        hex(&framed[..n]).replace(' ', "")
    );
    let _ = writeln!(
        out,
        "(The plain CRC-8 SAE J1850, start 0xFF and final XOR 0xFF, gives 0x{:02X} here: not this.)\n",
        e2e::crc8_sae_j1850(&[&[lo, hi][..], &data[1..n]].concat())
    );
}

/// The generated part of `docs/interface.md`; an input times out after
/// `timeout_periods` cycle times without an accepted frame (the receivers' rule,
/// `runtime::health::TIMEOUT_PERIODS`).
pub fn interface_tables(timeout_periods: u64) -> String {
    let mut out = String::new();
    let _ = writeln!(out, "## What each ECU sends and reads\n");
    for node in ECUS {
        ecu_tables(&mut out, node, timeout_periods);
    }
    let _ = writeln!(out, "## End to end protection, worked\n");
    e2e_example(&mut out);
    let _ = writeln!(out, "## Every message\n");
    for net in Network::ALL {
        let info = net.info();
        let _ = writeln!(
            out,
            "### {} network ({}, {} kbit/s, `dbc/{}`)\n",
            info.name,
            info.default_interface,
            info.bitrate / 1000,
            info.file
        );
        for m in app_messages().filter(|m| m.network == *net) {
            message_section(&mut out, m);
        }
    }
    out
}
