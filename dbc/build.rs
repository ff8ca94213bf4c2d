//! Generates the typed codec from the DBC files in this folder.
//!
//! The DBC files are the one source of truth for IDs, layouts, scales, cycle
//! times and transmitters. This script parses them with `can-dbc`, checks the
//! rules the project holds them to (see `check_*`), and writes
//! `$OUT_DIR/generated.rs`: one module per network with a typed struct per
//! message, an enum per value table, and a static metadata table.
//!
//! A rule broken in a DBC stops the build with a message naming the file, the
//! message and the signal.

use std::collections::{BTreeMap, BTreeSet};
use std::fmt::Write as _;
use std::path::{Path, PathBuf};

use can_dbc::{
    AttributeValue, ByteOrder, Dbc, MessageId, MultiplexIndicator, NumericValue, ValueType,
};

/// Tolerance cantools applies to range checks: `|factor| * 1e-6`.
const RANGE_TOLERANCE: f64 = 1e-6;

fn main() {
    let dir =
        PathBuf::from(std::env::var("CARGO_MANIFEST_DIR").expect("cargo sets CARGO_MANIFEST_DIR"));
    let mut files: Vec<PathBuf> = std::fs::read_dir(&dir)
        .expect("read dbc folder")
        .filter_map(|e| e.ok().map(|e| e.path()))
        .filter(|p| p.extension().is_some_and(|x| x == "dbc"))
        .collect();
    files.sort();
    println!("cargo:rerun-if-changed=build.rs");
    for f in &files {
        println!("cargo:rerun-if-changed={}", f.display());
    }
    let mut networks = Vec::new();
    for f in &files {
        match load_network(f) {
            Ok(n) => networks.push(n),
            Err(e) => {
                eprintln!("error: {}: {e}", f.display());
                panic!("{}: {e}", f.display());
            }
        }
    }
    if let Err(e) = check_across(&networks) {
        panic!("{e}");
    }
    let code = generate(&networks);
    let out =
        PathBuf::from(std::env::var("OUT_DIR").expect("cargo sets OUT_DIR")).join("generated.rs");
    std::fs::write(out, code).expect("write generated.rs");
}

// ---------------------------------------------------------------- model

struct Network {
    file: String,
    /// Module name, from the `DBName` attribute.
    name: String,
    comment: String,
    bitrate: u64,
    default_interface: String,
    nodes: Vec<(String, String)>,
    messages: Vec<Message>,
}

struct Message {
    name: String,
    id: u32,
    extended: bool,
    dlc: u8,
    cycle_ms: u64,
    lockstep_only: bool,
    transmitter: String,
    comment: String,
    e2e: Option<(u16, u8)>,
    signals: Vec<Signal>,
}

struct Signal {
    name: String,
    start: u64,
    len: u64,
    big_endian: bool,
    signed: bool,
    factor: f64,
    offset: f64,
    min: f64,
    max: f64,
    unit: String,
    comment: String,
    receivers: Vec<String>,
    values: Vec<(i64, String)>,
    initial_raw: i64,
    /// CRC or counter of E2E protection: not a field of the typed struct.
    e2e_role: Option<&'static str>,
}

impl Signal {
    fn raw_bounds(&self) -> (i64, i64) {
        if self.signed {
            (-(1i64 << (self.len - 1)), (1i64 << (self.len - 1)) - 1)
        } else if self.len == 64 {
            (0, i64::MAX)
        } else {
            (0, (1i64 << self.len) - 1)
        }
    }
    /// Raw values whose physical value lies in [min, max] with cantools' tolerance.
    fn raw_range(&self) -> (i64, i64) {
        let tol = self.factor.abs() * RANGE_TOLERANCE;
        let a = (self.min - tol - self.offset) / self.factor;
        let b = (self.max + tol - self.offset) / self.factor;
        let (lo, hi) = if a <= b { (a, b) } else { (b, a) };
        (lo.ceil() as i64, hi.floor() as i64)
    }
}

fn num(v: &NumericValue) -> f64 {
    match *v {
        NumericValue::Uint(u) => u as f64,
        NumericValue::Int(i) => i as f64,
        NumericValue::Double(d) => d,
    }
}

fn attr_int(v: Option<&AttributeValue>) -> Option<i64> {
    match v? {
        AttributeValue::Uint(u) => Some(*u as i64),
        AttributeValue::Int(i) => Some(*i),
        AttributeValue::Double(d) => Some(*d as i64),
        AttributeValue::String(_) => None,
    }
}

fn attr_str(v: Option<&AttributeValue>) -> Option<String> {
    match v? {
        AttributeValue::String(s) => Some(s.clone()),
        _ => None,
    }
}

fn db_attr<'a>(dbc: &'a Dbc, name: &str) -> Option<&'a AttributeValue> {
    dbc.attribute_values_database
        .iter()
        .find(|a| a.name == name)
        .map(|a| &a.value)
        .or_else(|| dbc.attribute_default(name))
}

/// Enum attributes are stored by index; resolve to the label.
fn enum_label(dbc: &Dbc, attr: &str, v: Option<&AttributeValue>) -> Option<String> {
    let v = v?;
    if let AttributeValue::String(s) = v {
        return Some(s.clone());
    }
    let idx = usize::try_from(attr_int(Some(v))?).ok()?;
    dbc.attribute_definitions.iter().find_map(|def| match def {
        can_dbc::AttributeDefinition::Message(name, can_dbc::AttributeValueType::Enum(labels))
            if name == attr =>
        {
            labels.get(idx).cloned()
        }
        _ => None,
    })
}

fn load_network(path: &Path) -> Result<Network, String> {
    let text = std::fs::read_to_string(path).map_err(|e| format!("cannot read: {e}"))?;
    let dbc = Dbc::try_from(text.as_str()).map_err(|e| format!("cannot parse: {e:?}"))?;
    let file = path
        .file_name()
        .map(|s| s.to_string_lossy().into_owned())
        .unwrap_or_default();
    let name = attr_str(db_attr(&dbc, "DBName"))
        .filter(|s| !s.is_empty())
        .ok_or("no DBName attribute")?;
    if !name
        .chars()
        .all(|c| c.is_ascii_lowercase() || c.is_ascii_digit() || c == '_')
    {
        return Err(format!("DBName {name:?} must be a lower-case identifier"));
    }
    let bitrate = attr_int(db_attr(&dbc, "Baudrate")).ok_or("no Baudrate attribute")? as u64;
    let default_interface =
        attr_str(db_attr(&dbc, "EhbDefaultInterface")).ok_or("no EhbDefaultInterface attribute")?;
    let comment = dbc
        .comments
        .iter()
        .find_map(|c| match c {
            can_dbc::Comment::Plain { comment } => Some(comment.clone()),
            _ => None,
        })
        .ok_or("no network comment (CM_ \"...\";)")?;
    let mut nodes = Vec::new();
    for n in &dbc.nodes {
        let c = dbc
            .comments
            .iter()
            .find_map(|c| match c {
                can_dbc::Comment::Node { name, comment } if *name == n.0 => Some(comment.clone()),
                _ => None,
            })
            .ok_or_else(|| format!("node {} has no comment", n.0))?;
        nodes.push((n.0.clone(), c));
    }
    if !dbc.signal_extended_value_type_list.is_empty() {
        return Err("SIG_VALTYPE_ (float signals) is not supported by this generator".into());
    }
    let mut messages = Vec::new();
    for m in &dbc.messages {
        let ctx = |s: &str| format!("message {}: {s}", m.name);
        let (id, extended) = match m.id {
            MessageId::Standard(id) => (u32::from(id), false),
            MessageId::Extended(id) => (id, true),
        };
        if (!extended && id > 0x7FF) || id > 0x1FFF_FFFF {
            return Err(ctx("ID out of range"));
        }
        if m.size > 8 {
            return Err(ctx("DLC above 8 (CAN FD is not supported)"));
        }
        let transmitter = m
            .transmitter
            .clone()
            .ok_or_else(|| ctx("no transmitter node"))?;
        if !nodes.iter().any(|(n, _)| *n == transmitter) {
            return Err(ctx(&format!("transmitter {transmitter} is not in BU_")));
        }
        let cycle_ms =
            attr_int(dbc.resolved_message_attribute(m.id, "GenMsgCycleTime")).unwrap_or(0);
        if cycle_ms <= 0 {
            return Err(ctx(
                "every message is cyclic here: GenMsgCycleTime must be > 0",
            ));
        }
        let comment = dbc
            .message_comment(m.id)
            .ok_or_else(|| ctx("no comment"))?
            .to_string();
        let lockstep_only = match enum_label(
            &dbc,
            "EhbLockstepOnly",
            dbc.resolved_message_attribute(m.id, "EhbLockstepOnly"),
        )
        .as_deref()
        {
            None | Some("No") => false,
            Some("Yes") => true,
            Some(other) => return Err(ctx(&format!("unknown EhbLockstepOnly {other}"))),
        };
        let profile = enum_label(
            &dbc,
            "E2E_Profile",
            dbc.resolved_message_attribute(m.id, "E2E_Profile"),
        )
        .unwrap_or_else(|| "None".into());
        let e2e = match profile.as_str() {
            "None" => None,
            "P11" => {
                let data_id = attr_int(dbc.message_attribute(m.id, "E2E_DataID"))
                    .ok_or_else(|| ctx("E2E_Profile P11 needs E2E_DataID"))?;
                let max_delta =
                    attr_int(dbc.resolved_message_attribute(m.id, "E2E_MaxDeltaCounter"))
                        .unwrap_or(1);
                if !(0..=0xFFFF).contains(&data_id) || !(1..=14).contains(&max_delta) {
                    return Err(ctx(
                        "E2E_DataID must fit 16 bits and E2E_MaxDeltaCounter 1..14",
                    ));
                }
                Some((data_id as u16, max_delta as u8))
            }
            other => return Err(ctx(&format!("unknown E2E_Profile {other}"))),
        };
        let mut signals = Vec::new();
        let mut used = 0u64;
        for s in &m.signals {
            let sctx = |t: &str| format!("message {} signal {}: {t}", m.name, s.name);
            if s.multiplexer_indicator != MultiplexIndicator::Plain {
                return Err(sctx(
                    "multiplexed signals are not supported by this generator",
                ));
            }
            if s.size == 0 || s.size > 63 {
                return Err(sctx("length must be 1..63 bits"));
            }
            let big_endian = matches!(s.byte_order, ByteOrder::BigEndian);
            let mask = bit_mask(s.start_bit, s.size, big_endian)
                .ok_or_else(|| sctx("does not fit in 8 bytes"))?;
            if m.size < 8 && mask >> (8 * m.size) != 0 {
                return Err(sctx("lies outside the DLC"));
            }
            if used & mask != 0 {
                return Err(sctx("overlaps another signal"));
            }
            used |= mask;
            if s.factor == 0.0 || !s.factor.is_finite() || !s.offset.is_finite() {
                return Err(sctx("factor must be finite and non-zero"));
            }
            let values: Vec<(i64, String)> = dbc
                .value_descriptions_for_signal(m.id, &s.name)
                .map(|v| v.iter().map(|d| (d.id, d.description.clone())).collect())
                .unwrap_or_default();
            let comment = dbc
                .signal_comment(m.id, &s.name)
                .ok_or_else(|| sctx("no comment"))?
                .to_string();
            let initial_raw =
                attr_int(dbc.resolved_signal_attribute(m.id, &s.name, "GenSigStartValue"))
                    .unwrap_or(0);
            let sig = Signal {
                name: s.name.clone(),
                start: s.start_bit,
                len: s.size,
                big_endian,
                signed: matches!(s.value_type, ValueType::Signed),
                factor: s.factor,
                offset: s.offset,
                min: num(&s.min),
                max: num(&s.max),
                unit: s.unit.clone(),
                comment,
                receivers: s
                    .receivers
                    .iter()
                    .filter(|r| *r != "Vector__XXX")
                    .cloned()
                    .collect(),
                values,
                initial_raw,
                e2e_role: None,
            };
            let (blo, bhi) = sig.raw_bounds();
            let (rlo, rhi) = sig.raw_range();
            if sig.min > sig.max || rlo < blo || rhi > bhi {
                return Err(sctx("[min|max] does not fit the raw bit range"));
            }
            if initial_raw < rlo || initial_raw > rhi {
                return Err(sctx("GenSigStartValue lies outside [min|max]"));
            }
            unit_suffix(&sig.unit).ok_or_else(|| {
                sctx(&format!(
                    "unit {:?} has no field suffix; add it to unit_suffix()",
                    sig.unit
                ))
            })?;
            for (v, d) in &sig.values {
                if *v < rlo || *v > rhi {
                    return Err(sctx(&format!(
                        "VAL_ entry {v} {d:?} lies outside [min|max]"
                    )));
                }
            }
            if sig.len == 1 && sig.values.is_empty() {
                return Err(sctx("a one-bit signal needs a VAL_ table"));
            }
            for r in &sig.receivers {
                if !nodes.iter().any(|(n, _)| n == r) {
                    return Err(sctx(&format!("receiver {r} is not in BU_")));
                }
            }
            signals.push(sig);
        }
        if e2e.is_some() {
            check_e2e_layout(&mut signals).map_err(|e| ctx(&e))?;
        }
        messages.push(Message {
            name: m.name.clone(),
            id,
            extended,
            dlc: m.size as u8,
            cycle_ms: cycle_ms as u64,
            lockstep_only,
            transmitter,
            comment,
            e2e,
            signals,
        });
    }
    let mut ids = BTreeSet::new();
    for m in &messages {
        if !ids.insert((m.extended, m.id)) {
            return Err(format!("message {}: ID 0x{:X} used twice", m.name, m.id));
        }
    }
    Ok(Network {
        file,
        name,
        comment,
        bitrate,
        default_interface,
        nodes,
        messages,
    })
}

/// Mask of the payload bits a signal occupies, as bits of the little-endian u64.
fn bit_mask(start: u64, len: u64, big_endian: bool) -> Option<u64> {
    let mut mask = 0u64;
    if big_endian {
        // Motorola: start is the MSB in DBC "sawtooth" numbering.
        let msb = be_index(start);
        let lsb = msb.checked_sub(len - 1)?;
        for i in lsb..=msb {
            // be index i -> byte 7 - i/8, bit i%8
            let byte = 7 - i / 8;
            mask |= 1 << (byte * 8 + i % 8);
        }
    } else {
        if start + len > 64 {
            return None;
        }
        for i in start..start + len {
            mask |= 1 << i;
        }
    }
    Some(mask)
}

/// Position of DBC bit `b` in the big-endian u64 view of the payload.
fn be_index(b: u64) -> u64 {
    (7 - b / 8) * 8 + b % 8
}

/// E2E Profile 11 with offset 0: CRC is byte 0, the counter the low nibble of byte 1.
fn check_e2e_layout(signals: &mut [Signal]) -> Result<(), String> {
    let mut crc = false;
    let mut ctr = false;
    for s in signals.iter_mut() {
        let plain = !s.big_endian && !s.signed && s.factor == 1.0 && s.offset == 0.0;
        match s.name.as_str() {
            "CRC" if plain && s.start == 0 && s.len == 8 => {
                s.e2e_role = Some("crc");
                crc = true;
            }
            "Counter" if plain && s.start == 8 && s.len == 4 && s.max <= 14.0 => {
                s.e2e_role = Some("counter");
                ctr = true;
            }
            "CRC" | "Counter" => {
                return Err(format!(
                    "E2E signal {} must be Intel unsigned (1,0): CRC 0|8, Counter 8|4 [0|14]",
                    s.name
                ))
            }
            _ => {}
        }
    }
    if crc && ctr {
        Ok(())
    } else {
        Err("E2E_Profile P11 needs signals CRC (0|8) and Counter (8|4)".into())
    }
}

fn check_across(nets: &[Network]) -> Result<(), String> {
    let mut data_ids = BTreeMap::new();
    let mut names = BTreeMap::new();
    let mut iface = BTreeMap::new();
    for n in nets {
        if let Some(other) = iface.insert(n.default_interface.clone(), n.file.clone()) {
            return Err(format!(
                "{} and {other} both default to interface {}",
                n.file, n.default_interface
            ));
        }
        for m in &n.messages {
            if let Some((id, _)) = m.e2e {
                if let Some(other) = data_ids.insert(id, m.name.clone()) {
                    return Err(format!(
                        "{}: E2E_DataID {id} already used by {other}",
                        m.name
                    ));
                }
            }
            if let Some(other) = names.insert(m.name.clone(), n.file.clone()) {
                return Err(format!(
                    "message name {} used in {} and {other}",
                    m.name, n.file
                ));
            }
        }
    }
    Ok(())
}

// ---------------------------------------------------------------- naming

fn snake(name: &str) -> String {
    let chars: Vec<char> = name.chars().collect();
    let mut out = String::new();
    for (i, &c) in chars.iter().enumerate() {
        if c == '_' {
            if !out.ends_with('_') && !out.is_empty() {
                out.push('_');
            }
            continue;
        }
        if c.is_ascii_uppercase() && i > 0 {
            let prev = chars[i - 1];
            let next_lower = chars.get(i + 1).is_some_and(|n| n.is_ascii_lowercase());
            if (prev.is_ascii_lowercase()
                || prev.is_ascii_digit()
                || (prev.is_ascii_uppercase() && next_lower))
                && !out.ends_with('_')
            {
                out.push('_');
            }
        }
        out.push(c.to_ascii_lowercase());
    }
    out
}

fn camel(name: &str) -> String {
    snake(name)
        .split('_')
        .filter(|p| !p.is_empty())
        .map(|p| {
            let mut c = p.chars();
            match c.next() {
                Some(f) => f.to_ascii_uppercase().to_string() + c.as_str(),
                None => String::new(),
            }
        })
        .collect()
}

fn variant(desc: &str) -> String {
    let cleaned: String = desc
        .chars()
        .map(|c| if c.is_ascii_alphanumeric() { c } else { '_' })
        .collect();
    let v = camel(&cleaned);
    if v.chars().next().is_some_and(|c| c.is_ascii_digit()) || v.is_empty() {
        format!("V{v}")
    } else {
        v
    }
}

/// Field-name suffix per unit, so that every physical field names its unit.
fn unit_suffix(unit: &str) -> Option<&'static str> {
    Some(match unit {
        "" => "",
        "N" => "_n",
        "Nm" => "_nm",
        "MPa" => "_mpa",
        "km/h" => "_kmh",
        "%" => "_pct",
        "V" => "_v",
        "A" => "_a",
        "kW" => "_kw",
        "mm" => "_mm",
        "m/s^2" => "_mps2",
        "rpm" => "_rpm",
        "rad/s" => "_radps",
        "Hz" => "_hz",
        "rad" => "_rad",
        "cm^3" => "_cm3",
        _ => return None,
    })
}

fn field_name(s: &Signal) -> String {
    let base = snake(&s.name);
    if s.values.is_empty() {
        base + unit_suffix(&s.unit).unwrap_or("")
    } else {
        base
    }
}

fn f64_lit(v: f64) -> String {
    let s = format!("{v:?}");
    if s.contains('.') || s.contains('e') || s.contains("inf") || s.contains("NaN") {
        s
    } else {
        format!("{s}.0")
    }
}

fn esc(s: &str) -> String {
    s.replace('\\', "\\\\").replace('"', "\\\"")
}

// ---------------------------------------------------------------- code

fn generate(nets: &[Network]) -> String {
    let mut o = String::new();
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

    // Nodes.
    writeln!(o, "/// Every node that any network's DBC names (`BU_`).").ok();
    writeln!(
        o,
        "#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, PartialOrd, Ord)]\npub enum NodeId {{"
    )
    .ok();
    for n in &all_nodes {
        writeln!(o, "    /// {}\n    {},", esc(&node_comment[n]), camel(n)).ok();
    }
    writeln!(o, "}}\nimpl NodeId {{\n    /// Every node, in name order.\n    pub const ALL: &'static [NodeId] = &[{}];", all_nodes.iter().map(|n| format!("NodeId::{}", camel(n))).collect::<Vec<_>>().join(", ")).ok();
    writeln!(o, "    /// The node's name as the DBC spells it.\n    pub const fn name(self) -> &'static str {{\n        match self {{").ok();
    for n in &all_nodes {
        writeln!(o, "            NodeId::{} => \"{}\",", camel(n), n).ok();
    }
    writeln!(o, "        }}\n    }}\n}}\n").ok();

    // Networks.
    writeln!(o, "/// The CAN networks, one per DBC file.\n#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, PartialOrd, Ord)]\npub enum Network {{").ok();
    for n in nets {
        writeln!(
            o,
            "    /// `{}`: {}\n    {},",
            n.file,
            esc(&n.comment),
            camel(&n.name)
        )
        .ok();
    }
    writeln!(o, "}}\nimpl Network {{\n    /// Every network.\n    pub const ALL: &'static [Network] = &[{}];", nets.iter().map(|n| format!("Network::{}", camel(&n.name))).collect::<Vec<_>>().join(", ")).ok();
    writeln!(o, "    /// The network's description from its DBC.\n    pub const fn info(self) -> &'static NetworkInfo {{\n        match self {{").ok();
    for n in nets {
        writeln!(
            o,
            "            Network::{} => &{}::NETWORK,",
            camel(&n.name),
            n.name
        )
        .ok();
    }
    writeln!(o, "        }}\n    }}\n}}\n").ok();

    writeln!(
        o,
        "/// Every message of every network.\npub static ALL_MESSAGES: &[&MessageInfo] = &["
    )
    .ok();
    for n in nets {
        for m in &n.messages {
            writeln!(o, "    &{}::{}::INFO,", n.name, snake(&m.name)).ok();
        }
    }
    writeln!(o, "];\n").ok();

    writeln!(o, "/// Encode a message by name from physical values looked up by signal name (enums by raw value),\n/// through its typed struct. `None` for an unknown name. E2E fields stay zero.").ok();
    writeln!(o, "pub fn encode_values(name: &str, get: &mut dyn FnMut(&'static str) -> f64) -> Option<Result<Payload, EncodeError>> {{\n    match name {{").ok();
    for n in nets {
        for m in &n.messages {
            writeln!(
                o,
                "        \"{}\" => Some({}::{}::from_values(get).and_then(|m| m.encode())),",
                m.name,
                n.name,
                camel(&m.name)
            )
            .ok();
        }
    }
    writeln!(o, "        _ => None,\n    }}\n}}\n").ok();
    writeln!(o, "/// Decode a message by name through its typed struct into (signal, physical value) pairs\n/// (enums as raw values, E2E fields left out). `None` for an unknown name.").ok();
    writeln!(o, "pub fn decode_values(name: &str, data: &[u8]) -> Option<Result<Vec<(&'static str, f64)>, DecodeError>> {{\n    match name {{").ok();
    for n in nets {
        for m in &n.messages {
            writeln!(o, "        \"{}\" => Some(<{}::{} as CanMessage>::decode(data).map(|m| m.values().to_vec())),", m.name, n.name, camel(&m.name)).ok();
        }
    }
    writeln!(o, "        _ => None,\n    }}\n}}\n").ok();

    for n in nets {
        gen_network(&mut o, n);
    }
    o
}

fn gen_network(o: &mut String, n: &Network) {
    let net = camel(&n.name);
    writeln!(o, "/// Messages of `{}`: {}\n#[allow(clippy::all, clippy::pedantic, clippy::unreadable_literal)]\npub mod {} {{", n.file, esc(&n.comment), n.name).ok();
    writeln!(o, "    use super::*;").ok();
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
    .ok();
    for m in &n.messages {
        gen_message(o, n, m);
        writeln!(o, "    pub use {}::{};", snake(&m.name), camel(&m.name)).ok();
    }
    writeln!(o, "}}\n").ok();
}

fn gen_message(o: &mut String, n: &Network, m: &Message) {
    let ty = camel(&m.name);
    let modname = snake(&m.name);
    let net = camel(&n.name);
    writeln!(
        o,
        "    /// `{}` (0x{:X}): {}\n    pub mod {modname} {{\n        use super::*;",
        m.name,
        m.id,
        esc(&m.comment)
    )
    .ok();

    // Enums.
    for s in m
        .signals
        .iter()
        .filter(|s| !s.values.is_empty() && s.e2e_role.is_none())
    {
        let en = camel(&s.name);
        writeln!(o, "        /// Values of `{}`: {}\n        #[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]\n        pub enum {en} {{", s.name, esc(&s.comment)).ok();
        for (v, d) in &s.values {
            writeln!(
                o,
                "            /// `{v}` \"{}\"\n            {} = {v},",
                esc(d),
                variant(d)
            )
            .ok();
        }
        writeln!(o, "        }}\n        impl {en} {{").ok();
        writeln!(o, "            /// The variant for a raw value, if the DBC defines one.\n            #[inline]\n            pub const fn from_raw(raw: i64) -> Option<Self> {{\n                match raw {{").ok();
        for (v, d) in &s.values {
            writeln!(o, "                    {v} => Some(Self::{}),", variant(d)).ok();
        }
        writeln!(
            o,
            "                    _ => None,\n                }}\n            }}"
        )
        .ok();
        writeln!(o, "            /// The raw value.\n            #[inline]\n            pub const fn raw(self) -> i64 {{ self as i64 }}").ok();
        writeln!(o, "            /// The DBC's text for this value.\n            pub const fn label(self) -> &'static str {{\n                match self {{").ok();
        for (_, d) in &s.values {
            writeln!(
                o,
                "                    Self::{} => \"{}\",",
                variant(d),
                esc(d)
            )
            .ok();
        }
        writeln!(o, "                }}\n            }}\n        }}").ok();
    }

    // The physical signals' ranges, as constants the nodes clamp with.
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
        .ok();
    }

    // Metadata.
    writeln!(o, "        /// Signals of the message, in DBC order.\n        pub static SIGNALS: &[SignalInfo] = &[").ok();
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
        .ok();
    }
    writeln!(o, "        ];").ok();
    let e2e = match m.e2e {
        Some((id, d)) => format!("Some(E2eConfig {{ data_id: {id}, max_delta_counter: {d} }})"),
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
        "        /// Description of `{}`.\n        pub static INFO: MessageInfo = MessageInfo {{ name: \"{}\", id: {}, extended: {}, dlc: {}, cycle_time_ms: {}, lockstep_only: {}, network: Network::{net}, transmitter: NodeId::{}, receivers: &[{rx}], e2e: {e2e}, comment: \"{}\", signals: SIGNALS }};",
        m.name, m.name, m.id, m.extended, m.dlc, m.cycle_ms, m.lockstep_only, camel(&m.transmitter), esc(&m.comment)
    )
    .ok();

    // Struct.
    writeln!(o, "        /// {}\n        ///\n        /// Physical values; the E2E counter and CRC are not fields, the E2E layer writes them.\n        #[derive(Clone, Copy, Debug, PartialEq)]\n        pub struct {ty} {{", esc(&m.comment)).ok();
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
        )
        .ok();
    }
    writeln!(o, "        }}").ok();

    // Default from GenSigStartValue.
    writeln!(o, "        impl Default for {ty} {{\n            /// Values from each signal's `GenSigStartValue` (raw 0 where none is set).\n            fn default() -> Self {{\n                Self {{").ok();
    for s in m.signals.iter().filter(|s| s.e2e_role.is_none()) {
        if s.values.is_empty() {
            writeln!(
                o,
                "                    {}: {}_f64 * {} + {},",
                field_name(s),
                s.initial_raw,
                f64_lit(s.factor),
                f64_lit(s.offset)
            )
            .ok();
        } else {
            let d = s
                .values
                .iter()
                .find(|(v, _)| *v == s.initial_raw)
                .map(|(_, d)| variant(d))
                .unwrap_or_else(|| {
                    panic!(
                        "message {} signal {}: GenSigStartValue {} has no VAL_ entry",
                        m.name, s.name, s.initial_raw
                    )
                });
            writeln!(
                o,
                "                    {}: {}::{d},",
                field_name(s),
                camel(&s.name)
            )
            .ok();
        }
    }
    writeln!(o, "                }}\n            }}\n        }}").ok();

    // Access by signal name.
    let fields: Vec<&Signal> = m.signals.iter().filter(|s| s.e2e_role.is_none()).collect();
    writeln!(o, "        impl {ty} {{").ok();
    writeln!(o, "            /// Build from physical values by signal name (enums by raw value). E2E signals are not asked for.\n            pub fn from_values(get: &mut dyn FnMut(&'static str) -> f64) -> Result<Self, EncodeError> {{").ok();
    writeln!(o, "                Ok(Self {{").ok();
    for s in &fields {
        if s.values.is_empty() {
            writeln!(
                o,
                "                    {}: get(\"{}\"),",
                field_name(s),
                s.name
            )
            .ok();
        } else {
            writeln!(o, "                    {}: {{ let v = get(\"{}\"); {}::from_raw(v as i64).filter(|_| v.fract() == 0.0).ok_or(EncodeError::OutOfRange {{ message: \"{}\", signal: \"{}\", value: v, min: {}, max: {} }})? }},", field_name(s), s.name, camel(&s.name), m.name, s.name, f64_lit(s.min), f64_lit(s.max)).ok();
        }
    }
    writeln!(o, "                }})\n            }}").ok();
    writeln!(o, "            /// (signal, physical value) pairs, enums as raw values, E2E signals left out.\n            pub fn values(&self) -> [(&'static str, f64); {}] {{\n                [", fields.len()).ok();
    for s in &fields {
        if s.values.is_empty() {
            writeln!(
                o,
                "                    (\"{}\", self.{}),",
                s.name,
                field_name(s)
            )
            .ok();
        } else {
            writeln!(
                o,
                "                    (\"{}\", self.{}.raw() as f64),",
                s.name,
                field_name(s)
            )
            .ok();
        }
    }
    writeln!(o, "                ]\n            }}\n        }}").ok();

    // Codec.
    let has_be = m
        .signals
        .iter()
        .any(|s| s.big_endian && s.e2e_role.is_none());
    let has_le = m
        .signals
        .iter()
        .any(|s| !s.big_endian && s.e2e_role.is_none());
    writeln!(o, "        impl CanMessage for {ty} {{\n            const INFO: &'static MessageInfo = &INFO;").ok();
    // decode
    writeln!(
        o,
        "            #[inline]\n            fn decode(data: &[u8]) -> Result<Self, DecodeError> {{"
    )
    .ok();
    writeln!(o, "                if data.len() != {} {{ return Err(DecodeError::WrongLength {{ message: \"{}\", expected: {}, got: data.len() }}); }}", m.dlc, m.name, m.dlc).ok();
    writeln!(
        o,
        "                let mut b = [0u8; 8];\n                b[..{}].copy_from_slice(data);",
        m.dlc
    )
    .ok();
    if has_le {
        writeln!(o, "                let le = u64::from_le_bytes(b);").ok();
    }
    if has_be {
        writeln!(o, "                let be = u64::from_be_bytes(b);").ok();
    }
    for s in m.signals.iter().filter(|s| s.e2e_role.is_none()) {
        let (src, shift) = if s.big_endian {
            ("be", be_index(s.start) + 1 - s.len)
        } else {
            ("le", s.start)
        };
        let mask = if s.len == 64 {
            u64::MAX
        } else {
            (1u64 << s.len) - 1
        };
        let fname = field_name(s);
        if s.signed {
            writeln!(o, "                let r_{fname} = (((({src} >> {shift}) & 0x{mask:X}) as i64) << {sh}) >> {sh};", sh = 64 - s.len).ok();
        } else {
            writeln!(
                o,
                "                let r_{fname} = (({src} >> {shift}) & 0x{mask:X}) as i64;"
            )
            .ok();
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
                writeln!(o, "                if {} {{ return Err(DecodeError::OutOfRange {{ message: \"{}\", signal: \"{}\", raw: r_{fname} }}); }}", conds.join(" || "), m.name, s.name).ok();
            }
        } else {
            writeln!(o, "                let Some(v_{fname}) = {}::from_raw(r_{fname}) else {{ return Err(DecodeError::UnknownValue {{ message: \"{}\", signal: \"{}\", raw: r_{fname} }}); }};", camel(&s.name), m.name, s.name).ok();
        }
    }
    writeln!(o, "                Ok(Self {{").ok();
    for s in m.signals.iter().filter(|s| s.e2e_role.is_none()) {
        let fname = field_name(s);
        if s.values.is_empty() {
            writeln!(
                o,
                "                    {fname}: r_{fname} as f64 * {} + {},",
                f64_lit(s.factor),
                f64_lit(s.offset)
            )
            .ok();
        } else {
            writeln!(o, "                    {fname}: v_{fname},").ok();
        }
    }
    writeln!(o, "                }})\n            }}").ok();
    // encode
    writeln!(
        o,
        "            #[inline]\n            fn encode(&self) -> Result<Payload, EncodeError> {{"
    )
    .ok();
    if has_le {
        writeln!(o, "                let mut le = 0u64;").ok();
    }
    if has_be {
        writeln!(o, "                let mut be = 0u64;").ok();
    }
    for s in m.signals.iter().filter(|s| s.e2e_role.is_none()) {
        let fname = field_name(s);
        let (dst, shift) = if s.big_endian {
            ("be", be_index(s.start) + 1 - s.len)
        } else {
            ("le", s.start)
        };
        let mask = if s.len == 64 {
            u64::MAX
        } else {
            (1u64 << s.len) - 1
        };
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
            .ok();
        } else {
            writeln!(o, "                let r_{fname} = self.{fname}.raw();").ok();
        }
        writeln!(
            o,
            "                {dst} |= ((r_{fname} as u64) & 0x{mask:X}) << {shift};"
        )
        .ok();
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
    )
    .ok();
    writeln!(o, "    }}").ok();
}
