//! Writing the Rust code of the networks.

use std::collections::{BTreeMap, BTreeSet};
use std::fmt::{self, Write as _};

use crate::load::be_index;
use crate::model::{Message, Network, SecOc, Signal};
use crate::names::{camel, esc, f64_lit, field_name, snake, variant};

pub(crate) fn generate(nets: &[Network]) -> Result<String, fmt::Error> {
    let mut o = String::new();
    node_ids(&mut o, nets)?;
    networks(&mut o, nets)?;
    lookups_by_name(&mut o, nets)?;
    shared_values(&mut o, nets)?;
    for n in nets {
        gen_network(&mut o, n)?;
    }
    Ok(o)
}

/// `NodeId`: every node any network's DBC names.
fn node_ids(o: &mut String, nets: &[Network]) -> fmt::Result {
    let all_nodes: BTreeSet<String> = nets
        .iter()
        .flat_map(|n| n.nodes.iter().map(|(n, _)| n.clone()))
        .collect();
    let mut node_comment = BTreeMap::new();
    for n in nets {
        for (name, c) in &n.nodes {
            node_comment
                .entry(name.clone())
                .or_insert_with(|| c.clone());
        }
    }

    writeln!(o, "/// Every node that any network's DBC names (`BU_`).")?;
    writeln!(
        o,
        "#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, PartialOrd, Ord)]\npub enum NodeId {{"
    )?;
    for n in &all_nodes {
        writeln!(o, "    /// {}\n    {},", esc(&node_comment[n]), camel(n))?;
    }
    writeln!(o, "}}\nimpl NodeId {{\n    /// Every node, in name order.\n    pub const ALL: &'static [NodeId] = &[{}];", all_nodes.iter().map(|n| format!("NodeId::{}", camel(n))).collect::<Vec<_>>().join(", "))?;
    writeln!(o, "    /// The node's name as the DBC spells it.\n    pub const fn name(self) -> &'static str {{\n        match self {{")?;
    for n in &all_nodes {
        writeln!(o, "            NodeId::{} => \"{}\",", camel(n), n)?;
    }
    writeln!(o, "        }}\n    }}\n}}\n")?;
    Ok(())
}

/// `Network`: one per DBC, its description and its messages by identifier.
fn networks(o: &mut String, nets: &[Network]) -> fmt::Result {
    writeln!(o, "/// The CAN networks, one per DBC file.\n#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, PartialOrd, Ord)]\npub enum Network {{")?;
    for n in nets {
        writeln!(
            o,
            "    /// `{}`: {}\n    {},",
            n.file,
            esc(&n.comment),
            camel(&n.name)
        )?;
    }
    writeln!(o, "}}\nimpl Network {{\n    /// Every network.\n    pub const ALL: &'static [Network] = &[{}];", nets.iter().map(|n| format!("Network::{}", camel(&n.name))).collect::<Vec<_>>().join(", "))?;
    writeln!(o, "    /// The network's description from its DBC.\n    pub const fn info(self) -> &'static NetworkInfo {{\n        match self {{")?;
    for n in nets {
        writeln!(
            o,
            "            Network::{} => &{}::NETWORK,",
            camel(&n.name),
            n.name
        )?;
    }
    writeln!(o, "        }}\n    }}")?;
    writeln!(o, "    /// The message of this network with identifier `raw` (29-bit when `extended`): a match\n    /// the compiler turns into a table, as every frame of every node asks.\n    pub fn message(self, raw: u32, extended: bool) -> Option<&'static MessageInfo> {{\n        match (self, extended, raw) {{")?;
    for n in nets {
        for m in &n.messages {
            writeln!(
                o,
                "            (Network::{}, {}, 0x{:X}) => Some(&{}::{}::INFO),",
                camel(&n.name),
                m.extended,
                m.id,
                n.name,
                snake(&m.name)
            )?;
        }
    }
    writeln!(o, "            _ => None,\n        }}\n    }}\n}}\n")?;
    Ok(())
}

/// `ALL_MESSAGES`, and encoding and decoding by a message's name.
fn lookups_by_name(o: &mut String, nets: &[Network]) -> fmt::Result {
    writeln!(
        o,
        "/// Every message of every network.\npub static ALL_MESSAGES: &[&MessageInfo] = &["
    )?;
    for n in nets {
        for m in &n.messages {
            writeln!(o, "    &{}::{}::INFO,", n.name, snake(&m.name))?;
        }
    }
    writeln!(o, "];\n")?;

    writeln!(o, "/// Encode a message by name from physical values looked up by signal name (enums by raw value),\n/// through its typed struct. `None` for an unknown name. E2E fields stay zero.")?;
    writeln!(o, "pub fn encode_values(name: &str, get: &mut dyn FnMut(&'static str) -> f64) -> Option<Result<Payload, EncodeError>> {{\n    match name {{")?;
    for n in nets {
        for m in &n.messages {
            writeln!(
                o,
                "        \"{}\" => Some({}::{}::from_values(get).and_then(|m| m.encode())),",
                m.name,
                n.name,
                camel(&m.name)
            )?;
        }
    }
    writeln!(o, "        _ => None,\n    }}\n}}\n")?;
    writeln!(o, "/// Decode a message by name through its typed struct into (signal, physical value) pairs\n/// (enums as raw values, E2E fields left out). `None` for an unknown name.")?;
    writeln!(o, "pub fn decode_values(name: &str, data: &[u8]) -> Option<Result<Vec<(&'static str, f64)>, DecodeError>> {{\n    match name {{")?;
    for n in nets {
        for m in &n.messages {
            writeln!(o, "        \"{}\" => Some(<{}::{} as CanMessage>::decode(data).map(|m| m.values().to_vec())),", m.name, n.name, camel(&m.name))?;
        }
    }
    writeln!(o, "        _ => None,\n    }}\n}}\n")?;
    Ok(())
}

pub(crate) fn gen_network(o: &mut String, n: &Network) -> fmt::Result {
    let net = camel(&n.name);
    writeln!(o, "/// Messages of `{}`: {}\n#[allow(clippy::all, clippy::pedantic, clippy::unreadable_literal)]\npub mod {} {{", n.file, esc(&n.comment), n.name)?;
    writeln!(o, "    use super::*;")?;
    let msg_list = n
        .messages
        .iter()
        .map(|m| format!("&{}::INFO", snake(&m.name)))
        .collect::<Vec<_>>()
        .join(", ");
    writeln!(
        o,
        "    /// This network.\n    pub static NETWORK: NetworkInfo = NetworkInfo {{ network: Network::{net}, name: \"{}\", file: \"{}\", bitrate: {}, default_interface: \"{}\", messages: &[{msg_list}] }};",
        n.name, n.file, n.bitrate, n.default_interface
    )
    ?;
    for m in &n.messages {
        gen_message(o, n, m)?;
        writeln!(o, "    pub use {}::{};", snake(&m.name), camel(&m.name))?;
    }
    writeln!(o, "}}\n")?;
    Ok(())
}

/// One message's module: its enums, ranges, metadata, struct and codec.
pub(crate) fn gen_message(o: &mut String, n: &Network, m: &Message) -> fmt::Result {
    let modname = snake(&m.name);
    writeln!(
        o,
        "    /// `{}` (0x{:X}): {}\n    pub mod {modname} {{\n        use super::*;",
        m.name,
        m.id,
        esc(&m.comment)
    )?;

    enums(o, m)?;
    ranges(o, m)?;
    metadata(o, n, m)?;
    message_struct(o, m)?;
    default_impl(o, m)?;
    by_name(o, m)?;
    wheels_and_saturation(o, m)?;
    codec(o, m)?;
    writeln!(o, "    }}")?;
    Ok(())
}

/// An enum per value table of `m`'s signals; a signal whose table is a shared
/// `VAL_TABLE_` takes that enum, under the signal's name.
fn enums(o: &mut String, m: &Message) -> fmt::Result {
    for s in m
        .signals
        .iter()
        .filter(|s| !s.values.is_empty() && s.e2e_role.is_none())
    {
        let en = camel(&s.name);
        match &s.table {
            Some(t) => {
                writeln!(
                    o,
                    "        /// Values of `{}`: {} (the DBC's value table `{t}`)\n        pub use crate::values::{t} as {en};",
                    s.name,
                    esc(&s.comment)
                )
                ?;
            }
            None => value_enum(
                o,
                "        ",
                &en,
                &format!("Values of `{}`: {}", s.name, esc(&s.comment)),
                &s.values,
            )?,
        }
    }
    Ok(())
}

/// An enum of a value table: `name`, its doc line, its (raw, text) entries; each line
/// starts with `ind`.
fn value_enum(
    o: &mut String,
    ind: &str,
    name: &str,
    doc: &str,
    values: &[(i64, String)],
) -> fmt::Result {
    writeln!(o, "{ind}/// {doc}\n{ind}#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]\n{ind}pub enum {name} {{")?;
    for (v, d) in values {
        writeln!(
            o,
            "{ind}    /// `{v}` \"{}\"\n{ind}    {} = {v},",
            esc(d),
            variant(d)
        )?;
    }
    writeln!(o, "{ind}}}\n{ind}impl {name} {{")?;
    writeln!(o, "{ind}    /// The variant for a raw value, if the DBC defines one.\n{ind}    #[inline]\n{ind}    pub const fn from_raw(raw: i64) -> Option<Self> {{\n{ind}        match raw {{")?;
    for (v, d) in values {
        writeln!(o, "{ind}            {v} => Some(Self::{}),", variant(d))?;
    }
    writeln!(
        o,
        "{ind}            _ => None,\n{ind}        }}\n{ind}    }}"
    )?;
    writeln!(o, "{ind}    /// The raw value.\n{ind}    #[inline]\n{ind}    pub const fn raw(self) -> i64 {{ self as i64 }}")?;
    writeln!(o, "{ind}    /// The DBC's text for this value.\n{ind}    pub const fn label(self) -> &'static str {{\n{ind}        match self {{")?;
    for (_, d) in values {
        writeln!(
            o,
            "{ind}            Self::{} => \"{}\",",
            variant(d),
            esc(d)
        )?;
    }
    writeln!(o, "{ind}        }}\n{ind}    }}")?;
    // A flag: raw 1 is the set state.
    if let [(0, off), (1, on)] = values {
        let (off, on) = (variant(off), variant(on));
        writeln!(o, "{ind}    /// `{on}` (raw 1) for `true`, `{off}` (raw 0) for `false`.\n{ind}    #[inline]\n{ind}    pub const fn from_bool(set: bool) -> Self {{ if set {{ Self::{on} }} else {{ Self::{off} }} }}")?;
        writeln!(o, "{ind}    /// Whether this is `{on}` (raw 1).\n{ind}    #[inline]\n{ind}    pub const fn is_set(self) -> bool {{ matches!(self, Self::{on}) }}")?;
    }
    writeln!(o, "{ind}}}")?;
    Ok(())
}

/// The shared value tables (`VAL_TABLE_`) of every network, once each.
fn shared_values(o: &mut String, nets: &[Network]) -> fmt::Result {
    writeln!(o, "/// The DBCs' shared value tables (`VAL_TABLE_`): every signal whose `VAL_` entries are\n/// exactly a table's takes its enum (re-exported under the signal's name in its message's module).\npub mod values {{")?;
    let mut done: Vec<&str> = Vec::new();
    for n in nets {
        for (name, values) in &n.tables {
            if done.contains(&name.as_str()) {
                continue;
            }
            done.push(name);
            value_enum(
                o,
                "    ",
                name,
                &format!("Value table `{name}` ({}).", n.file),
                values,
            )?;
        }
    }
    writeln!(o, "}}\n")?;
    Ok(())
}

/// The physical signals' ranges, as constants the nodes clamp with.
fn ranges(o: &mut String, m: &Message) -> fmt::Result {
    for s in m
        .signals
        .iter()
        .filter(|s| s.values.is_empty() && s.e2e_role.is_none())
    {
        let c = field_name(s).to_uppercase();
        writeln!(
            o,
            "        /// `{}`'s smallest value, its DBC `[min|..]`{}.\n        pub const {c}_MIN: f64 = {};\n        /// `{}`'s largest value, its DBC `[..|max]`{}.\n        pub const {c}_MAX: f64 = {};",
            s.name,
            if s.unit.is_empty() { String::new() } else { format!(", {}", esc(&s.unit)) },
            f64_lit(s.min),
            s.name,
            if s.unit.is_empty() { String::new() } else { format!(", {}", esc(&s.unit)) },
            f64_lit(s.max),
        )
        ?;
    }
    Ok(())
}

/// `SIGNALS` and `INFO`: the message's description as data.
fn metadata(o: &mut String, n: &Network, m: &Message) -> fmt::Result {
    let net = camel(&n.name);
    writeln!(o, "        /// Signals of the message, in DBC order.\n        pub static SIGNALS: &[SignalInfo] = &[")?;
    for s in &m.signals {
        let (rlo, rhi) = s.raw_range();
        let vals = s
            .values
            .iter()
            .map(|(v, d)| format!("({v}, \"{}\")", esc(d)))
            .collect::<Vec<_>>()
            .join(", ");
        let rx = s
            .receivers
            .iter()
            .map(|r| format!("NodeId::{}", camel(r)))
            .collect::<Vec<_>>()
            .join(", ");
        writeln!(
            o,
            "            SignalInfo {{ name: \"{}\", start_bit: {}, len: {}, byte_order: ByteOrder::{}, signed: {}, factor: {}, offset: {}, min: {}, max: {}, raw_min: {rlo}, raw_max: {rhi}, unit: \"{}\", initial_raw: {}, comment: \"{}\", values: &[{vals}], receivers: &[{rx}], e2e_role: {} }},",
            s.name,
            s.start,
            s.len,
            if s.big_endian { "BigEndian" } else { "LittleEndian" },
            s.signed,
            f64_lit(s.factor),
            f64_lit(s.offset),
            f64_lit(s.min),
            f64_lit(s.max),
            esc(&s.unit),
            s.initial_raw,
            esc(&s.comment),
            match s.e2e_role {
                Some("crc") => "Some(E2eRole::Crc)",
                Some(_) => "Some(E2eRole::Counter)",
                None => "None",
            }
        )
        ?;
    }
    writeln!(o, "        ];")?;
    let e2e = match m.e2e {
        Some((id, d)) => format!("Some(E2eConfig {{ data_id: {id}, max_delta_counter: {d} }})"),
        None => "None".into(),
    };
    let diag = match m.diag {
        Some(role) => format!("Some(DiagRole::{role})"),
        None => "None".into(),
    };
    let secoc = match &m.secoc {
        Some(SecOc::Auth { of, data_id }) => format!(
            "Some(SecOc::Auth {{ of: &[{}], data_id: {data_id} }})",
            of.iter().map(u32::to_string).collect::<Vec<_>>().join(", ")
        ),
        Some(SecOc::Sync { data_id }) => format!("Some(SecOc::Sync {{ data_id: {data_id} }})"),
        None => "None".into(),
    };
    let receivers: BTreeSet<&String> = m.signals.iter().flat_map(|s| s.receivers.iter()).collect();
    let rx = receivers
        .iter()
        .map(|r| format!("NodeId::{}", camel(r)))
        .collect::<Vec<_>>()
        .join(", ");
    writeln!(
        o,
        "        /// Description of `{}`.\n        pub static INFO: MessageInfo = MessageInfo {{ name: \"{}\", id: {}, extended: {}, dlc: {}, cycle_time_ms: {}, jitter_p99_max_us: {}, lockstep_only: {}, diag: {diag}, secoc: {secoc}, network: Network::{net}, transmitter: NodeId::{}, receivers: &[{rx}], e2e: {e2e}, comment: \"{}\", signals: SIGNALS }};",
        m.name, m.name, m.id, m.extended, m.dlc, m.cycle_ms, m.jitter_us, m.lockstep_only, camel(&m.transmitter), esc(&m.comment)
    )
    ?;
    Ok(())
}

/// The typed struct of physical values.
fn message_struct(o: &mut String, m: &Message) -> fmt::Result {
    let ty = camel(&m.name);
    writeln!(o, "        /// {}\n        ///\n        /// Physical values; the E2E counter and CRC are not fields, the E2E layer writes them.\n        #[derive(Clone, Copy, Debug, PartialEq)]\n        pub struct {ty} {{", esc(&m.comment))?;
    for s in m.signals.iter().filter(|s| s.e2e_role.is_none()) {
        let fty = if s.values.is_empty() {
            "f64".to_string()
        } else {
            camel(&s.name)
        };
        writeln!(
            o,
            "            /// {} [{}..{}] {}, factor {}, offset {}.\n            pub {}: {fty},",
            esc(&s.comment),
            s.min,
            s.max,
            if s.unit.is_empty() {
                "(no unit)".into()
            } else {
                esc(&s.unit)
            },
            s.factor,
            s.offset,
            field_name(s)
        )?;
    }
    writeln!(o, "        }}")?;
    Ok(())
}

/// `Default` from each signal's `GenSigStartValue`.
fn default_impl(o: &mut String, m: &Message) -> fmt::Result {
    let ty = camel(&m.name);
    writeln!(o, "        impl Default for {ty} {{\n            /// Values from each signal's `GenSigStartValue` (raw 0 where none is set).\n            fn default() -> Self {{\n                Self {{")?;
    for s in m.signals.iter().filter(|s| s.e2e_role.is_none()) {
        if s.values.is_empty() {
            writeln!(
                o,
                "                    {}: {}_f64 * {} + {},",
                field_name(s),
                s.initial_raw,
                f64_lit(s.factor),
                f64_lit(s.offset)
            )?;
        } else {
            // The loader refuses a start value without a VAL_ entry.
            let d = s
                .values
                .iter()
                .find(|(v, _)| *v == s.initial_raw)
                .map(|(_, d)| variant(d))
                .ok_or(fmt::Error)?;
            writeln!(
                o,
                "                    {}: {}::{d},",
                field_name(s),
                camel(&s.name)
            )?;
        }
    }
    writeln!(o, "                }}\n            }}\n        }}")?;
    Ok(())
}

/// Building from and listing (signal name, value) pairs.
fn by_name(o: &mut String, m: &Message) -> fmt::Result {
    let ty = camel(&m.name);
    let fields: Vec<&Signal> = m.signals.iter().filter(|s| s.e2e_role.is_none()).collect();
    writeln!(o, "        impl {ty} {{")?;
    writeln!(o, "            /// Build from physical values by signal name (enums by raw value). E2E signals are not asked for.\n            pub fn from_values(get: &mut dyn FnMut(&'static str) -> f64) -> Result<Self, EncodeError> {{")?;
    writeln!(o, "                Ok(Self {{")?;
    for s in &fields {
        if s.values.is_empty() {
            writeln!(
                o,
                "                    {}: get(\"{}\"),",
                field_name(s),
                s.name
            )?;
        } else {
            writeln!(o, "                    {}: {{ let v = get(\"{}\"); {}::from_raw(v as i64).filter(|_| v.fract() == 0.0).ok_or(EncodeError::OutOfRange {{ message: \"{}\", signal: \"{}\", value: v, min: {}, max: {} }})? }},", field_name(s), s.name, camel(&s.name), m.name, s.name, f64_lit(s.min), f64_lit(s.max))?;
        }
    }
    writeln!(o, "                }})\n            }}")?;
    writeln!(o, "            /// (signal, physical value) pairs, enums as raw values, E2E signals left out.\n            pub fn values(&self) -> [(&'static str, f64); {}] {{\n                [", fields.len())?;
    for s in &fields {
        if s.values.is_empty() {
            writeln!(
                o,
                "                    (\"{}\", self.{}),",
                s.name,
                field_name(s)
            )?;
        } else {
            writeln!(
                o,
                "                    (\"{}\", self.{}.raw() as f64),",
                s.name,
                field_name(s)
            )?;
        }
    }
    writeln!(o, "                ]\n            }}\n        }}")?;
    Ok(())
}

/// The wheel suffixes, in the index order of `Wheels` (FL, FR, RL, RR).
const WHEELS: [&str; 4] = ["FL", "FR", "RL", "RR"];

/// The per-wheel groups of `m`: a base name with all four of `BaseFL` .. `BaseRR`, of
/// one type (the same unit, or the same shared value table), as (base, the four signals).
fn wheel_groups(m: &Message) -> Vec<(String, [&Signal; 4])> {
    let mut out = Vec::new();
    for s in m.signals.iter().filter(|s| s.e2e_role.is_none()) {
        let Some(base) = s.name.strip_suffix(WHEELS[0]) else {
            continue;
        };
        let find = |w: &str| {
            m.signals
                .iter()
                .find(|x| x.e2e_role.is_none() && x.name == format!("{base}{w}"))
        };
        let (Some(fr), Some(rl), Some(rr)) = (find(WHEELS[1]), find(WHEELS[2]), find(WHEELS[3]))
        else {
            continue;
        };
        let four = [s, fr, rl, rr];
        let same = four.iter().all(|x| {
            x.values.is_empty() == s.values.is_empty()
                && x.unit == s.unit
                && (s.values.is_empty() || (s.table.is_some() && x.table == s.table))
        });
        if same {
            out.push((base.to_string(), four));
        }
    }
    out
}

/// Per-wheel access (`Wheels<T>` to and from the four signals of a group) and
/// `saturating` (every physical field within its DBC range).
fn wheels_and_saturation(o: &mut String, m: &Message) -> fmt::Result {
    let ty = camel(&m.name);
    let physical: Vec<&Signal> = m
        .signals
        .iter()
        .filter(|s| s.e2e_role.is_none() && s.values.is_empty())
        .collect();
    let groups = wheel_groups(m);
    if groups.is_empty() && physical.is_empty() {
        return Ok(());
    }
    writeln!(o, "        impl {ty} {{")?;
    for (base, four) in &groups {
        let s = four[0];
        let (name, t) = if s.values.is_empty() {
            (
                format!(
                    "{}_per_wheel{}",
                    snake(base),
                    crate::names::unit_suffix(&s.unit).unwrap_or("")
                ),
                "f64".to_string(),
            )
        } else {
            (format!("{}_per_wheel", snake(base)), camel(&s.name))
        };
        let fields: Vec<String> = four
            .iter()
            .map(|x| format!("self.{}", field_name(x)))
            .collect();
        writeln!(o, "            /// `{base}FL` .. `{base}RR` as wheels (FL, FR, RL, RR).\n            #[inline]\n            pub const fn {name}(&self) -> Wheels<{t}> {{ [{}] }}", fields.join(", "))?;
        writeln!(o, "            /// Set `{base}FL` .. `{base}RR` from wheels (FL, FR, RL, RR).\n            #[inline]\n            pub fn set_{name}(&mut self, w: Wheels<{t}>) {{ [{}] = w; }}", fields.join(", "))?;
    }
    if !physical.is_empty() {
        writeln!(o, "            /// Every physical field within its DBC `[min|max]` (NaN stays NaN, which `encode` refuses).\n            #[must_use]\n            pub fn saturating(self) -> Self {{\n                Self {{")?;
        for s in &physical {
            let f = field_name(s);
            let c = f.to_uppercase();
            writeln!(
                o,
                "                    {f}: self.{f}.clamp({c}_MIN, {c}_MAX),"
            )?;
        }
        writeln!(
            o,
            "                    ..self\n                }}\n            }}"
        )?;
    }
    writeln!(o, "        }}")?;
    Ok(())
}

/// Where a signal's raw bits sit: in the little-endian (`le`) or the big-endian (`be`)
/// reading of the payload as a `u64`, the shift of its lowest bit, and its mask.
fn placement(s: &Signal) -> (&'static str, u64, u64) {
    let (word, shift) = if s.big_endian {
        ("be", be_index(s.start) + 1 - s.len)
    } else {
        ("le", s.start)
    };
    let mask = if s.len == 64 {
        u64::MAX
    } else {
        (1u64 << s.len) - 1
    };
    (word, shift, mask)
}

/// The `CanMessage` impl: decode and encode.
fn codec(o: &mut String, m: &Message) -> fmt::Result {
    let ty = camel(&m.name);
    let has_be = m
        .signals
        .iter()
        .any(|s| s.big_endian && s.e2e_role.is_none());
    let has_le = m
        .signals
        .iter()
        .any(|s| !s.big_endian && s.e2e_role.is_none());
    writeln!(o, "        impl CanMessage for {ty} {{\n            const INFO: &'static MessageInfo = &INFO;")?;
    decode(o, m, has_le, has_be)?;
    encode(o, m, has_le, has_be)?;
    Ok(())
}

/// `CanMessage::decode`: length, raw fields, range and value-table checks.
fn decode(o: &mut String, m: &Message, has_le: bool, has_be: bool) -> fmt::Result {
    writeln!(
        o,
        "            #[inline]\n            fn decode(data: &[u8]) -> Result<Self, DecodeError> {{"
    )?;
    writeln!(o, "                if data.len() != {} {{ return Err(DecodeError::WrongLength {{ message: \"{}\", expected: {}, got: data.len() }}); }}", m.dlc, m.name, m.dlc)?;
    writeln!(
        o,
        "                let mut b = [0u8; 8];\n                b[..{}].copy_from_slice(data);",
        m.dlc
    )?;
    if has_le {
        writeln!(o, "                let le = u64::from_le_bytes(b);")?;
    }
    if has_be {
        writeln!(o, "                let be = u64::from_be_bytes(b);")?;
    }
    for s in m.signals.iter().filter(|s| s.e2e_role.is_none()) {
        let (src, shift, mask) = placement(s);
        let fname = field_name(s);
        if s.signed {
            writeln!(o, "                let r_{fname} = (((({src} >> {shift}) & 0x{mask:X}) as i64) << {sh}) >> {sh};", sh = 64 - s.len)?;
        } else {
            writeln!(
                o,
                "                let r_{fname} = (({src} >> {shift}) & 0x{mask:X}) as i64;"
            )?;
        }
        if s.values.is_empty() {
            let (rlo, rhi) = s.raw_range();
            let (blo, bhi) = s.raw_bounds();
            let mut conds = Vec::new();
            if rlo > blo {
                conds.push(format!("r_{fname} < {rlo}"));
            }
            if rhi < bhi {
                conds.push(format!("r_{fname} > {rhi}"));
            }
            if !conds.is_empty() {
                writeln!(o, "                if {} {{ return Err(DecodeError::OutOfRange {{ message: \"{}\", signal: \"{}\", raw: r_{fname} }}); }}", conds.join(" || "), m.name, s.name)?;
            }
        } else {
            writeln!(o, "                let Some(v_{fname}) = {}::from_raw(r_{fname}) else {{ return Err(DecodeError::UnknownValue {{ message: \"{}\", signal: \"{}\", raw: r_{fname} }}); }};", camel(&s.name), m.name, s.name)?;
        }
    }
    writeln!(o, "                Ok(Self {{")?;
    for s in m.signals.iter().filter(|s| s.e2e_role.is_none()) {
        let fname = field_name(s);
        if s.values.is_empty() {
            writeln!(
                o,
                "                    {fname}: r_{fname} as f64 * {} + {},",
                f64_lit(s.factor),
                f64_lit(s.offset)
            )?;
        } else {
            writeln!(o, "                    {fname}: v_{fname},")?;
        }
    }
    writeln!(o, "                }})\n            }}")?;
    Ok(())
}

/// `CanMessage::encode`: raw values into the payload; closes the impl.
fn encode(o: &mut String, m: &Message, has_le: bool, has_be: bool) -> fmt::Result {
    writeln!(
        o,
        "            #[inline]\n            fn encode(&self) -> Result<Payload, EncodeError> {{"
    )?;
    if has_le {
        writeln!(o, "                let mut le = 0u64;")?;
    }
    if has_be {
        writeln!(o, "                let mut be = 0u64;")?;
    }
    for s in m.signals.iter().filter(|s| s.e2e_role.is_none()) {
        let fname = field_name(s);
        let (dst, shift, mask) = placement(s);
        if s.values.is_empty() {
            writeln!(
                o,
                "                let r_{fname} = phys_to_raw(self.{fname}, {}, {}, {}, {}, \"{}\", \"{}\")?;",
                f64_lit(s.factor),
                f64_lit(s.offset),
                f64_lit(s.min),
                f64_lit(s.max),
                m.name,
                s.name
            )
            ?;
        } else {
            writeln!(o, "                let r_{fname} = self.{fname}.raw();")?;
        }
        writeln!(
            o,
            "                {dst} |= ((r_{fname} as u64) & 0x{mask:X}) << {shift};"
        )?;
    }
    let expr = match (has_le, has_be) {
        (true, true) => "(le | be.swap_bytes()).to_le_bytes()",
        (true, false) => "le.to_le_bytes()",
        (false, true) => "be.to_be_bytes()",
        (false, false) => "[0u8; 8]",
    };
    writeln!(
        o,
        "                Ok(Payload::new({expr}, {}))\n            }}\n        }}",
        m.dlc
    )?;
    Ok(())
}
