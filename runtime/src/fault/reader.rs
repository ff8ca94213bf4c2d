//! The `[[fault]]` entries of a scenario file and its `run.seed`, read and checked (file,
//! line and field in each error): what the plant and an ECU binary's `--faults FILE` take.

use dbc::{MessageInfo, NodeId};
use serde::de::IgnoredAny;
use serde::Deserialize;
use toml::Spanned;

use super::{Action, Fault};
use crate::lockstep::tick_period;
use crate::time::{Duration, Instant};
use crate::toml_read::Doc;

/// A bad `[[fault]]` entry: where and why.
pub type FaultFileError = crate::toml_read::FileError;

/// The faults of a scenario file and the seed of their random choices.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct FaultPlan {
    /// The `[[fault]]` entries.
    pub faults: Vec<Fault>,
    /// `run.seed` (0 when absent).
    pub seed: u64,
}

/// The view of a scenario file the fault reader takes: `[[fault]]` and `run`
/// (the rest of the file is the plant's to check).
#[derive(Debug, Deserialize)]
struct FaultFile {
    fault: Option<Spanned<Vec<Spanned<Entry>>>>,
    faults: Option<Spanned<IgnoredAny>>,
    run: Option<RunView>,
}

/// `[run]` as the fault reader needs it.
#[derive(Debug, Deserialize)]
struct RunView {
    max_time_s: Option<Spanned<f64>>,
    seed: Option<Spanned<f64>>,
}

/// One `[[fault]]` entry as written.
#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct Entry {
    node: Option<Spanned<String>>,
    message: Option<Spanned<String>>,
    action: Option<Spanned<String>>,
    at_s: Option<Spanned<f64>>,
    until_s: Option<Spanned<f64>>,
    probability: Option<Spanned<f64>>,
    delay_ms: Option<Spanned<f64>>,
    signal: Option<Spanned<String>>,
    value: Option<Spanned<f64>>,
    per_tick: Option<Spanned<f64>>,
    restart_after_s: Option<Spanned<f64>>,
}

impl Entry {
    /// The options only some actions take, by name, where given.
    fn action_fields(&self) -> [(&'static str, Option<usize>); 6] {
        let at = |v: &Option<Spanned<f64>>| v.as_ref().map(|v| v.span().start);
        [
            ("probability", at(&self.probability)),
            ("delay_ms", at(&self.delay_ms)),
            ("signal", self.signal.as_ref().map(|v| v.span().start)),
            ("value", at(&self.value)),
            ("per_tick", at(&self.per_tick)),
            ("restart_after_s", at(&self.restart_after_s)),
        ]
    }
}

/// Read the `[[fault]]` entries and `run.seed` of a scenario file (the rest of the
/// file is the plant's to check): what an ECU binary's `--faults FILE` takes.
pub fn parse(text: &str, file: &str) -> Result<FaultPlan, FaultFileError> {
    from_doc(&Doc::parse(text, file)?)
}

/// [`parse`] of an already parsed file.
pub fn from_doc(doc: &Doc<'_>) -> Result<FaultPlan, FaultFileError> {
    let f: FaultFile = doc.read()?;
    if let Some(v) = &f.faults {
        return Err(doc.err_at(
            v,
            "faults",
            "unknown table: the faults are [[fault]] entries",
        ));
    }
    let run = f.run.as_ref();
    // The run's end, to refuse a fault that would never act (the plant's default: 60 s).
    let end_s = run
        .and_then(|r| r.max_time_s.as_ref())
        .map(|v| *v.get_ref())
        .filter(|x| x.is_finite())
        .unwrap_or(60.0);
    let mut plan = FaultPlan::default();
    if let Some(entries) = &f.fault {
        for (i, e) in entries.get_ref().iter().enumerate() {
            plan.faults.push(entry(doc, i, e, end_s)?);
        }
    }
    plan.seed = doc.in_range(
        run.and_then(|r| r.seed.as_ref()),
        "run.seed",
        0.0,
        9.007_199_254_740_991e15,
        0.0,
    )? as u64;
    Ok(plan)
}

/// Seconds as a whole number of lockstep ticks (5 ms), or why not.
fn on_tick_grid(x: f64) -> Option<Instant> {
    let tick = tick_period().as_micros();
    let us = (x * 1e6).round();
    ((0.0..1e15).contains(&us) && (us - x * 1e6).abs() < 1e-3 && (us as u64).is_multiple_of(tick))
        .then(|| Instant::from_micros(us as u64))
}

/// One `[[fault]]` entry being read: where it is, for errors.
struct EntryReader<'a, 'i> {
    doc: &'a Doc<'i>,
    /// The entry's index in the file.
    i: usize,
    /// The entry's header, for errors about what it lacks.
    off: usize,
    t: &'a Entry,
}

impl EntryReader<'_, '_> {
    fn path(&self, key: &str) -> String {
        format!("fault[{}].{key}", self.i)
    }

    fn err(
        &self,
        at: Option<&Spanned<impl Sized>>,
        key: &str,
        why: impl Into<String>,
    ) -> FaultFileError {
        self.doc.err(
            at.map_or(self.off, |v| v.span().start),
            &self.path(key),
            why,
        )
    }

    /// A time in seconds on the lockstep tick grid, if given (an error if `need`ed).
    fn tick_time(
        &self,
        key: &str,
        v: &Option<Spanned<f64>>,
        need: bool,
    ) -> Result<Option<Instant>, FaultFileError> {
        match self.doc.finite(v.as_ref(), &self.path(key))? {
            None if need => Err(self.err(None::<&Spanned<f64>>, key, "missing")),
            None => Ok(None),
            Some(x) => on_tick_grid(x).map(Some).ok_or_else(|| {
                self.err(
                    v.as_ref(),
                    key,
                    format!("{x} s: give a time ≥ 0 on the 5 ms tick grid"),
                )
            }),
        }
    }

    /// A number the action needs, with where it stands.
    fn needed(&self, key: &str, v: &Option<Spanned<f64>>) -> Result<(f64, usize), FaultFileError> {
        let x = self
            .doc
            .finite(v.as_ref(), &self.path(key))?
            .ok_or_else(|| self.err(None::<&Spanned<f64>>, key, "missing"))?;
        Ok((x, v.as_ref().map_or(self.off, |v| v.span().start)))
    }

    /// Refuse the action options not in `keys`.
    fn only(&self, action: &str, keys: &[&str]) -> Result<(), FaultFileError> {
        for (k, at) in self.t.action_fields() {
            if let (false, Some(o)) = (keys.contains(&k), at) {
                return Err(self
                    .doc
                    .err(o, &self.path(k), format!("does not apply to {action}")));
            }
        }
        Ok(())
    }

    /// The node the entry names: one of the ECUs.
    fn node(&self) -> Result<NodeId, FaultFileError> {
        let ecus = [NodeId::Vcu, NodeId::Hcu, NodeId::Mcu];
        let name =
            self.t.node.as_ref().ok_or_else(|| {
                self.err(None::<&Spanned<f64>>, "node", "missing: VCU, HCU or MCU")
            })?;
        NodeId::from_name(name.get_ref())
            .filter(|n| ecus.contains(n))
            .ok_or_else(|| {
                self.err(
                    Some(name),
                    "node",
                    format!("{:?} is not an ECU: VCU, HCU or MCU", name.get_ref()),
                )
            })
    }

    /// The message the entry names, if any: one `node` sends, or (`heard`: an unheard
    /// fault) one it receives.
    fn message(
        &self,
        node: NodeId,
        heard: bool,
    ) -> Result<Option<&'static MessageInfo>, FaultFileError> {
        let Some(m) = &self.t.message else {
            return Ok(None);
        };
        let (verb, list): (&str, Vec<&'static MessageInfo>) = if heard {
            ("receives", node.rx_messages().collect())
        } else {
            ("sends", node.tx_messages().collect())
        };
        list.iter()
            .copied()
            .find(|x| x.name == m.get_ref())
            .map(Some)
            .ok_or_else(|| {
                self.err(
                    Some(m),
                    "message",
                    format!(
                        "{} {verb} no message {:?}; it {verb} {}",
                        node.name(),
                        m.get_ref(),
                        list.iter().map(|x| x.name).collect::<Vec<_>>().join(", ")
                    ),
                )
            })
    }

    /// The action and its options.
    fn action(
        &self,
        name: &str,
        message: Option<&'static MessageInfo>,
    ) -> Result<Action, FaultFileError> {
        let t = self.t;
        let none = None::<&Spanned<f64>>;
        let e2e_only = |what: &str| -> Result<(), FaultFileError> {
            match message {
                Some(m) if m.e2e.is_none() => Err(self.err(
                    none,
                    "message",
                    format!("{} carries no E2E counter and CRC to {what}", m.name),
                )),
                _ => Ok(()),
            }
        };
        Ok(match name {
            "drop" => {
                self.only(name, &["probability"])?;
                Action::Drop
            }
            "delay" => {
                self.only(name, &["delay_ms"])?;
                let (ms, o) = self.needed("delay_ms", &t.delay_ms)?;
                let d = on_tick_grid(ms / 1000.0)
                    .filter(|d| *d > Instant::ZERO && d.as_micros() <= 10_000_000)
                    .ok_or_else(|| self.doc.err(o, &self.path("delay_ms"), format!("{ms} ms: give 5..10000 ms in whole ticks of 5 ms")))?;
                Action::Delay(Duration::from_micros(d.as_micros()))
            }
            "corrupt_crc" => {
                self.only(name, &["probability"])?;
                e2e_only("corrupt")?;
                Action::CorruptCrc
            }
            "freeze_counter" => {
                self.only(name, &[])?;
                e2e_only("freeze")?;
                Action::FreezeCounter
            }
            "stuck" => {
                self.only(name, &["signal", "value"])?;
                let m = message.ok_or_else(|| self.err(none, "message", "stuck needs the message"))?;
                let sname = t
                    .signal
                    .as_ref()
                    .ok_or_else(|| self.err(none, "signal", "missing"))?;
                let sig = m
                    .signal(sname.get_ref())
                    .filter(|s| s.e2e_role.is_none())
                    .ok_or_else(|| self.err(Some(sname), "signal", format!("{} has no signal {:?}", m.name, sname.get_ref())))?;
                let (x, o) = self.needed("value", &t.value)?;
                let raw = dbc::phys_to_raw(x, sig.factor, sig.offset, sig.min, sig.max, m.name, sig.name)
                    .map_err(|e| self.doc.err(o, &self.path("value"), e.to_string()))?;
                Action::Stuck { signal: sig, raw }
            }
            "babble" => {
                self.only(name, &["per_tick"])?;
                let n = self.doc.in_range(t.per_tick.as_ref(), &self.path("per_tick"), 1.0, 100.0, 20.0)?;
                Action::Babble { per_tick: n as u32 }
            }
            "unheard" => {
                self.only(name, &["probability"])?;
                Action::Unheard
            }
            "crash" => {
                self.only(name, &["restart_after_s"])?;
                if message.is_some() {
                    return Err(self.err(none, "message", "a crash stops the whole node: no message"));
                }
                let restart_after = self
                    .tick_time("restart_after_s", &t.restart_after_s, false)?
                    .filter(|d| *d > Instant::ZERO)
                    .map(|d| Duration::from_micros(d.as_micros()));
                Action::Crash { restart_after }
            }
            other => {
                return Err(self.err(
                    t.action.as_ref(),
                    "action",
                    format!("unknown action {other:?}: drop, delay, corrupt_crc, freeze_counter, stuck, babble, crash or unheard"),
                ))
            }
        })
    }
}

/// Fault entry `i`: node, message, when, action and its options, with file/line/field errors.
fn entry(doc: &Doc<'_>, i: usize, e: &Spanned<Entry>, end_s: f64) -> Result<Fault, FaultFileError> {
    let r = EntryReader {
        doc,
        i,
        off: e.span().start,
        t: e.get_ref(),
    };
    let t = r.t;
    let node = r.node()?;
    let heard = t.action.as_ref().is_some_and(|a| a.get_ref() == "unheard");
    let message = r.message(node, heard)?;
    let from = r.tick_time("at_s", &t.at_s, true)?.unwrap_or(Instant::ZERO);
    if from.as_micros() as f64 * 1e-6 >= end_s {
        return Err(r.err(
            t.at_s.as_ref(),
            "at_s",
            format!(
                "{} s is not before the run's end (run.max_time_s {end_s} s): it would never act",
                from.as_micros() as f64 * 1e-6
            ),
        ));
    }
    let until = r.tick_time("until_s", &t.until_s, false)?;
    if until.is_some_and(|u| u <= from) {
        return Err(r.err(t.until_s.as_ref(), "until_s", "must be later than at_s"));
    }
    let name = t
        .action
        .as_ref()
        .map(|a| a.get_ref().as_str())
        .ok_or_else(|| r.err(None::<&Spanned<f64>>, "action", "missing"))?;
    let action = r.action(name, message)?;
    let probability = doc.in_range(
        t.probability.as_ref(),
        &r.path("probability"),
        0.0,
        1.0,
        1.0,
    )?;
    Ok(Fault {
        node,
        message,
        action,
        from,
        until,
        probability,
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn unheard_names_a_message_the_node_receives() {
        let ok = "[[fault]]\nnode = \"HCU\"\nmessage = \"SNS_Speed\"\naction = \"unheard\"\nat_s = 1.0\nprobability = 0.5\n";
        let f = parse(ok, "f.toml").expect("parses").faults[0];
        assert_eq!((f.node, f.action), (NodeId::Hcu, Action::Unheard));
        assert_eq!(f.message.map(|m| m.name), Some("SNS_Speed"));
        assert_eq!(f.probability, 0.5);
        assert!(
            f.describe().starts_with("unheard SNS_Speed from 1.000 s"),
            "{}",
            f.describe()
        );
        // A message it sends is not one it can fail to hear.
        let sent = ok.replace("SNS_Speed", "HCU_Status");
        let e = parse(&sent, "f.toml").expect_err("refused").to_string();
        assert!(
            e.contains("HCU receives no message \"HCU_Status\"; it receives "),
            "{e}"
        );
        assert!(e.contains("SNS_Speed"), "{e}");
        // And a drop still names what the node sends.
        let e = parse(&ok.replace("unheard", "drop"), "f.toml")
            .expect_err("refused")
            .to_string();
        assert!(e.contains("HCU sends no message \"SNS_Speed\""), "{e}");
    }

    #[test]
    fn entries_become_faults_and_a_bad_one_names_its_line_and_field() {
        let text = "[run]\nseed = 3\n\n[[fault]]\nnode = \"hcu\"\nmessage = \"HCU_Status\"\naction = \"corrupt_crc\"\nat_s = 2.0\nuntil_s = 2.5\n";
        let plan = parse(text, "f.toml").expect("parses");
        assert_eq!(plan.seed, 3);
        assert_eq!(plan.faults.len(), 1);
        let f = plan.faults[0];
        assert_eq!(
            (f.node, f.action, f.from),
            (NodeId::Hcu, Action::CorruptCrc, Instant::from_millis(2_000))
        );
        assert_eq!(f.until, Some(Instant::from_millis(2_500)));
        let bad = text.replace("at_s = 2.0", "at_s = 2.0001");
        let e = parse(&bad, "f.toml")
            .expect_err("off the tick grid")
            .to_string();
        assert!(e.contains("f.toml") && e.contains("at_s"), "{e}");
    }
}
