//! Reading a DBC file into the model, and the rules the project holds DBC files to.

use std::collections::{BTreeMap, BTreeSet};
use std::path::Path;

use can_dbc::{
    AttributeValue, ByteOrder, Dbc, MessageId, MultiplexIndicator, NumericValue, ValueType,
};

use crate::model::{Message, Network, SecOc, Signal, ValueTable};
use crate::names::unit_suffix;

pub(crate) fn num(v: &NumericValue) -> f64 {
    match *v {
        NumericValue::Uint(u) => u as f64,
        NumericValue::Int(i) => i as f64,
        NumericValue::Double(d) => d,
    }
}

pub(crate) fn attr_int(v: Option<&AttributeValue>) -> Option<i64> {
    match v? {
        AttributeValue::Uint(u) => Some(*u as i64),
        AttributeValue::Int(i) => Some(*i),
        AttributeValue::Double(d) => Some(*d as i64),
        AttributeValue::String(_) => None,
    }
}

pub(crate) fn attr_str(v: Option<&AttributeValue>) -> Option<String> {
    match v? {
        AttributeValue::String(s) => Some(s.clone()),
        _ => None,
    }
}

pub(crate) fn db_attr<'a>(dbc: &'a Dbc, name: &str) -> Option<&'a AttributeValue> {
    dbc.attribute_values_database
        .iter()
        .find(|a| a.name == name)
        .map(|a| &a.value)
        .or_else(|| dbc.attribute_default(name))
}

/// Enum attributes are stored by index; resolve to the label.
pub(crate) fn enum_label(dbc: &Dbc, attr: &str, v: Option<&AttributeValue>) -> Option<String> {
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

/// Read and check one DBC file.
pub(crate) fn load_network(path: &Path) -> Result<Network, String> {
    let text = std::fs::read_to_string(path).map_err(|e| format!("cannot read: {e}"))?;
    let file = path
        .file_name()
        .map(|s| s.to_string_lossy().into_owned())
        .unwrap_or_default();
    load_text(&file, &text)
}

/// Check one DBC text; `file` is its file name (as the generated code names it).
pub(crate) fn load_text(file: &str, text: &str) -> Result<Network, String> {
    let file = file.to_string();
    let dbc = Dbc::try_from(text).map_err(|e| format!("cannot parse: {e:?}"))?;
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
    let mut tables = Vec::new();
    for t in &dbc.value_tables {
        if !t
            .name
            .chars()
            .next()
            .is_some_and(|c| c.is_ascii_uppercase())
            || !t.name.chars().all(|c| c.is_ascii_alphanumeric())
        {
            return Err(format!(
                "VAL_TABLE_ {}: name it in CamelCase (it names a Rust enum)",
                t.name
            ));
        }
        if tables.iter().any(|(n, _)| *n == t.name) {
            return Err(format!("VAL_TABLE_ {} defined twice", t.name));
        }
        let values: Vec<(i64, String)> = t
            .descriptions
            .iter()
            .map(|d| (d.id, d.description.clone()))
            .collect();
        if let Some((other, _)) = tables.iter().find(|(_, v)| *v == values) {
            return Err(format!(
                "VAL_TABLE_ {} has the entries of {other}: keep one",
                t.name
            ));
        }
        tables.push((t.name.clone(), values));
    }
    let mut messages = dbc
        .messages
        .iter()
        .map(|m| load_message(&dbc, m, &nodes))
        .collect::<Result<Vec<_>, _>>()?;
    for s in messages.iter_mut().flat_map(|m| m.signals.iter_mut()) {
        s.table = tables
            .iter()
            .find(|(_, v)| !s.values.is_empty() && *v == s.values)
            .map(|(n, _)| n.clone());
    }
    let mut ids = BTreeSet::new();
    for m in &messages {
        if !ids.insert((m.extended, m.id)) {
            return Err(format!("message {}: ID 0x{:X} used twice", m.name, m.id));
        }
    }
    check_secoc(&messages)?;
    Ok(Network {
        file,
        name,
        comment,
        bitrate,
        default_interface,
        nodes,
        tables,
        messages,
    })
}

/// One message: ID, DLC, transmitter, cycle time, E2E protection and its signals, checked.
fn load_message(
    dbc: &Dbc,
    m: &can_dbc::Message,
    nodes: &[(String, String)],
) -> Result<Message, String> {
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
    let (diag, cycle_ms, jitter_us) = load_timing(dbc, m).map_err(|e| ctx(&e))?;
    let comment = dbc
        .message_comment(m.id)
        .ok_or_else(|| ctx("no comment"))?
        .to_string();
    let lockstep_only = match enum_label(
        dbc,
        "EhbLockstepOnly",
        dbc.resolved_message_attribute(m.id, "EhbLockstepOnly"),
    )
    .as_deref()
    {
        None | Some("No") => false,
        Some("Yes") => true,
        Some(other) => return Err(ctx(&format!("unknown EhbLockstepOnly {other}"))),
    };
    let e2e = load_e2e(dbc, m).map_err(|e| ctx(&e))?;
    let mut signals = Vec::new();
    let mut used = 0u64;
    for s in &m.signals {
        signals.push(load_signal(dbc, m, s, &mut used, nodes)?);
    }
    if e2e.is_some() {
        check_e2e_layout(&mut signals).map_err(|e| ctx(&e))?;
    }
    let secoc = load_secoc(dbc, m, &signals).map_err(|e| ctx(&e))?;
    if secoc.is_some() && e2e.is_some() {
        return Err(ctx(
            "a SecOC authenticator or sync message has no E2E protection of its own",
        ));
    }
    Ok(Message {
        name: m.name.clone(),
        id,
        extended,
        dlc: m.size as u8,
        cycle_ms: cycle_ms as u64,
        jitter_us: jitter_us as u64,
        lockstep_only,
        diag,
        transmitter,
        comment,
        e2e,
        secoc,
        signals,
    })
}

/// A message's diagnostic role (`DiagRequest`, `DiagResponse`), cycle time (`GenMsgCycleTime`:
/// every application message is cyclic, a diagnostic one is not and has 8 bytes) and p99
/// jitter bound (`EhbJitterP99MaxUs`), ms and µs.
fn load_timing(
    dbc: &Dbc,
    m: &can_dbc::Message,
) -> Result<(Option<&'static str>, i64, i64), String> {
    let yes = |attr: &str| -> Result<bool, String> {
        match enum_label(dbc, attr, dbc.resolved_message_attribute(m.id, attr)).as_deref() {
            None | Some("No") => Ok(false),
            Some("Yes") => Ok(true),
            Some(other) => Err(format!("unknown {attr} {other}")),
        }
    };
    let diag = match (yes("DiagRequest")?, yes("DiagResponse")?) {
        (false, false) => None,
        (true, false) => Some("Request"),
        (false, true) => Some("Response"),
        (true, true) => return Err("DiagRequest and DiagResponse both Yes".into()),
    };
    let cycle_ms = attr_int(dbc.resolved_message_attribute(m.id, "GenMsgCycleTime")).unwrap_or(0);
    if diag.is_some() {
        if cycle_ms != 0 {
            return Err(String::from(
                "a diagnostic message (DiagRequest/DiagResponse) is not cyclic: no GenMsgCycleTime",
            ));
        }
        if m.size != 8 {
            return Err(String::from(
                "a diagnostic message is 8 bytes (ISO-TP frames, padded)",
            ));
        }
    } else if cycle_ms <= 0 {
        return Err(String::from(
            "every application message is cyclic here: GenMsgCycleTime must be > 0",
        ));
    }
    let jitter_us =
        attr_int(dbc.resolved_message_attribute(m.id, "EhbJitterP99MaxUs")).unwrap_or(0);
    if jitter_us <= 0 {
        return Err(String::from(
            "every message states its p99 jitter bound: EhbJitterP99MaxUs must be > 0",
        ));
    }
    Ok((diag, cycle_ms, jitter_us))
}

/// A message's E2E protection (`E2E_Profile` P11: `E2E_DataID`, `E2E_MaxDeltaCounter`).
fn load_e2e(dbc: &Dbc, m: &can_dbc::Message) -> Result<Option<(u16, u8)>, String> {
    let profile = enum_label(
        dbc,
        "E2E_Profile",
        dbc.resolved_message_attribute(m.id, "E2E_Profile"),
    )
    .unwrap_or_else(|| "None".into());
    let e2e = match profile.as_str() {
        "None" => None,
        "P11" => {
            let data_id = attr_int(dbc.message_attribute(m.id, "E2E_DataID"))
                .ok_or("E2E_Profile P11 needs E2E_DataID")?;
            let max_delta =
                attr_int(dbc.resolved_message_attribute(m.id, "E2E_MaxDeltaCounter")).unwrap_or(1);
            if !(0..=0xFFFF).contains(&data_id) || !(1..=14).contains(&max_delta) {
                return Err(String::from(
                    "E2E_DataID must fit 16 bits and E2E_MaxDeltaCounter 1..14",
                ));
            }
            Some((data_id as u16, max_delta as u8))
        }
        other => return Err(format!("unknown E2E_Profile {other}")),
    };
    Ok(e2e)
}

/// `SecOcRole` (`Auth`: `SecOcAuthFor`, the ID of the message it authenticates; `Sync`)
/// and `SecOcDataId`, with the signals each role must have (the runtime's layout).
fn load_secoc(
    dbc: &Dbc,
    m: &can_dbc::Message,
    signals: &[Signal],
) -> Result<Option<SecOc>, String> {
    let role = enum_label(
        dbc,
        "SecOcRole",
        dbc.resolved_message_attribute(m.id, "SecOcRole"),
    )
    .unwrap_or_else(|| "None".into());
    let data_id = attr_int(dbc.message_attribute(m.id, "SecOcDataId"));
    let has = |name: &str, len: u64, start: u64| {
        signals.iter().any(|s| {
            s.name == name && s.len == len && s.start == start && !s.big_endian && !s.signed
        })
    };
    let data_id = || -> Result<u16, String> {
        data_id
            .and_then(|d| u16::try_from(d).ok())
            .ok_or_else(|| "a SecOC message needs SecOcDataId (16 bits)".to_string())
    };
    match role.as_str() {
        "None" => Ok(None),
        "Auth" => {
            if !(has("FvCounter", 8, 0) && has("Mac", 32, 8)) || signals.len() != 2 {
                return Err("a SecOC authenticator has exactly FvCounter 0|8 and Mac 8|32 (little-endian, unsigned)".into());
            }
            let of = attr_int(dbc.message_attribute(m.id, "SecOcAuthFor"))
                .and_then(|v| u32::try_from(v).ok())
                .ok_or_else(|| {
                    "a SecOC authenticator needs SecOcAuthFor (the ID it authenticates)".to_string()
                })?;
            let mut of = vec![of];
            if let Some(second) = attr_int(dbc.message_attribute(m.id, "SecOcAuthFor2")) {
                of.push(u32::try_from(second).map_err(|_| "SecOcAuthFor2 is an ID".to_string())?);
            }
            Ok(Some(SecOc::Auth {
                of,
                data_id: data_id()?,
            }))
        }
        "Sync" => {
            if !(has("Epoch", 32, 0) && has("Mac", 32, 32)) || signals.len() != 2 {
                return Err("a SecOC sync message has exactly Epoch 0|32 and Mac 32|32 (little-endian, unsigned)".into());
            }
            Ok(Some(SecOc::Sync {
                data_id: data_id()?,
            }))
        }
        other => Err(format!("unknown SecOcRole {other}")),
    }
}

/// One signal of message `m`: its layout (`used`: the payload bits taken so far),
/// scaling, range, value table, start value, comment and receivers, checked.
fn load_signal(
    dbc: &Dbc,
    m: &can_dbc::Message,
    s: &can_dbc::Signal,
    used: &mut u64,
    nodes: &[(String, String)],
) -> Result<Signal, String> {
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
    let mask =
        bit_mask(s.start_bit, s.size, big_endian).ok_or_else(|| sctx("does not fit in 8 bytes"))?;
    if m.size < 8 && mask >> (8 * m.size) != 0 {
        return Err(sctx("lies outside the DLC"));
    }
    if *used & mask != 0 {
        return Err(sctx("overlaps another signal"));
    }
    *used |= mask;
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
        attr_int(dbc.resolved_signal_attribute(m.id, &s.name, "GenSigStartValue")).unwrap_or(0);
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
        table: None,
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
    if !sig.values.is_empty() && !sig.values.iter().any(|(v, _)| *v == initial_raw) {
        return Err(sctx(&format!(
            "GenSigStartValue {initial_raw} has no VAL_ entry (a signal with a value table starts at one of its values)"
        )));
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
    Ok(sig)
}

/// Mask of the payload bits a signal occupies, as bits of the little-endian u64.
pub(crate) fn bit_mask(start: u64, len: u64, big_endian: bool) -> Option<u64> {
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
pub(crate) fn be_index(b: u64) -> u64 {
    (7 - b / 8) * 8 + b % 8
}

/// E2E Profile 11 with offset 0: CRC is byte 0, the counter the low nibble of byte 1.
pub(crate) fn check_e2e_layout(signals: &mut [Signal]) -> Result<(), String> {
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

/// Each authenticator follows a cyclic message of its network, sent by the same node at the
/// same cycle time with the same receivers, at a later ID (it comes after the data in an
/// instant's arbitration order, as it does in its sender's queue), one per message.
fn check_secoc(messages: &[Message]) -> Result<(), String> {
    let mut secured = BTreeSet::new();
    for a in messages {
        let Some(SecOc::Auth { of, .. }) = &a.secoc else {
            continue;
        };
        let ctx = |s: &str| format!("message {}: {s}", a.name);
        let mut rx_all = BTreeSet::new();
        for &of in of {
            let m = messages
                .iter()
                .find(|m| !m.extended && m.id == of)
                .ok_or_else(|| ctx(&format!("SecOcAuthFor {of} is no message of this network")))?;
            if m.secoc.is_some() || m.diag.is_some() || m.lockstep_only {
                return Err(ctx(&format!("{} cannot be authenticated", m.name)));
            }
            if m.transmitter != a.transmitter
                || m.cycle_ms != a.cycle_ms
                || a.extended
                || a.id <= m.id
            {
                return Err(ctx(&format!(
                    "an authenticator has {}'s sender and cycle time and a later 11-bit ID",
                    m.name
                )));
            }
            rx_all.extend(m.signals.iter().flat_map(|s| s.receivers.iter().cloned()));
            if !secured.insert(of) {
                return Err(ctx(&format!("{} has two authenticators", m.name)));
            }
        }
        let rx_auth: BTreeSet<String> = a
            .signals
            .iter()
            .flat_map(|s| s.receivers.iter().cloned())
            .collect();
        if rx_all != rx_auth {
            return Err(ctx(
                "an authenticator has the receivers of the messages it authenticates",
            ));
        }
    }
    Ok(())
}

pub(crate) fn check_across(nets: &[Network]) -> Result<(), String> {
    let mut data_ids = BTreeMap::new();
    let mut secoc_ids = BTreeMap::new();
    let mut syncs = 0;
    let mut names = BTreeMap::new();
    let mut iface = BTreeMap::new();
    let mut tables: BTreeMap<&str, (&ValueTable, &str)> = BTreeMap::new();
    for n in nets {
        for (name, values) in &n.tables {
            if let Some((v, other)) = tables.insert(name, (values, &n.file)) {
                if v != values {
                    return Err(format!(
                        "VAL_TABLE_ {name} differs between {other} and {}",
                        n.file
                    ));
                }
            }
        }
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
            if let Some(SecOc::Auth { data_id, .. } | SecOc::Sync { data_id }) = &m.secoc {
                let data_id = *data_id;
                if let Some(other) = secoc_ids.insert(data_id, m.name.clone()) {
                    return Err(format!(
                        "{}: SecOcDataId {data_id} already used by {other}",
                        m.name
                    ));
                }
            }
            if matches!(m.secoc, Some(SecOc::Sync { .. })) {
                syncs += 1;
            }
            if let Some(other) = names.insert(m.name.clone(), n.file.clone()) {
                return Err(format!(
                    "message name {} used in {} and {other}",
                    m.name, n.file
                ));
            }
        }
    }
    let secured = nets
        .iter()
        .flat_map(|n| &n.messages)
        .any(|m| matches!(m.secoc, Some(SecOc::Auth { .. })));
    if syncs > 1 || (secured && syncs == 0) {
        return Err(format!(
            "SecOC needs one sync message (SecOcRole Sync) across the DBCs, not {syncs}"
        ));
    }
    Ok(())
}
