//! Logging for every binary: `tracing` to stderr, each line with the wall clock and the
//! node time (`t=2.010000s`, set by the driver: `runtime::logtime`), `shutdown` on the
//! lines written once the run is over or a stop was asked for, and no log storms.
//!
//! A warning, or a line about an input (an event with an `input` field: validity
//! changes), is shown at most once per [`WINDOW`] per kind (its call site, node and
//! input, and for an input its message: a timeout after the input's "missing" is a new
//! event, not a repeat). What is held back is counted: the next line of that kind that is shown is
//! preceded by one saying how many were not, and [`flush_suppressed`] (at a node's
//! stop) says the same of the rest. A log line is a system call; in a slow kernel a
//! storm of them is what turns one late frame into a cascade of timeouts.

use std::collections::HashMap;
use std::fmt::Write as _;
use std::sync::Mutex;
use std::time::{Duration, Instant};

use tracing::field::{Field, Visit};
use tracing::{Event, Level, Subscriber};
use tracing_subscriber::fmt::format::Writer;
use tracing_subscriber::fmt::time::FormatTime;
use tracing_subscriber::layer::{Context, Layer};

/// At most one line of a kind per this long.
pub const WINDOW: Duration = Duration::from_secs(1);

/// Wall clock (UTC, as `tracing-subscriber`'s default) then the node time when set.
#[derive(Clone, Copy, Debug, Default)]
pub struct NodeTime;

impl FormatTime for NodeTime {
    fn format_time(&self, w: &mut Writer<'_>) -> std::fmt::Result {
        tracing_subscriber::fmt::time::SystemTime.format_time(w)?;
        if let Some(t) = runtime::logtime::get() {
            write!(w, " t={t}")?;
        }
        if runtime::logtime::shutdown() {
            write!(w, " shutdown")?;
        }
        Ok(())
    }
}

#[derive(Debug)]
struct Kind {
    shown_at: Instant,
    held: u64,
    what: String,
}

/// The rate limiter (a `tracing` layer whose `event_enabled` holds back repeats).
#[derive(Debug, Default)]
pub struct RateLimit {
    kinds: Mutex<HashMap<(usize, String), Kind>>,
}

static LIMITER: std::sync::OnceLock<&'static RateLimit> = std::sync::OnceLock::new();

#[derive(Default)]
struct Fields {
    message: String,
    node: String,
    input: String,
}

impl Visit for Fields {
    fn record_str(&mut self, field: &Field, value: &str) {
        match field.name() {
            "node" => self.node = value.to_string(),
            "input" => self.input = value.to_string(),
            "message" => self.message = value.to_string(),
            _ => {}
        }
    }
    fn record_debug(&mut self, field: &Field, value: &dyn std::fmt::Debug) {
        match field.name() {
            "message" => {
                let _ = write!(self.message, "{value:?}");
            }
            "node" => {
                let _ = write!(self.node, "{value:?}");
            }
            "input" => {
                let _ = write!(self.input, "{value:?}");
            }
            _ => {}
        }
    }
}

impl RateLimit {
    /// Decide for one event at wall time `now`: show it or hold it back. When shown
    /// after some were held, returns the line saying so.
    fn decide(&self, site: usize, f: &Fields, now: Instant) -> (bool, Option<String>) {
        let Ok(mut kinds) = self.kinds.lock() else {
            return (true, None);
        };
        let key = if f.input.is_empty() {
            (site, f.node.clone())
        } else {
            (site, format!("{}/{}/{}", f.node, f.input, f.message))
        };
        match kinds.get_mut(&key) {
            None => {
                kinds.insert(
                    key,
                    Kind {
                        shown_at: now,
                        held: 0,
                        what: String::new(),
                    },
                );
                (true, None)
            }
            Some(k) if now.duration_since(k.shown_at) < WINDOW => {
                if k.held == 0 {
                    k.what = describe(f);
                }
                k.held += 1;
                (false, None)
            }
            Some(k) => {
                let note = (k.held > 0).then(|| held_line(k, now));
                k.shown_at = now;
                k.held = 0;
                (true, note)
            }
        }
    }

    fn flush(&self) {
        let Ok(mut kinds) = self.kinds.lock() else {
            return;
        };
        let now = Instant::now();
        for k in kinds.values_mut().filter(|k| k.held > 0) {
            eprintln!("{}", held_line(k, now));
            k.held = 0;
        }
    }
}

fn describe(f: &Fields) -> String {
    let mut s = format!("\"{}\"", f.message);
    if !f.node.is_empty() {
        let _ = write!(s, " node={}", f.node);
    }
    if !f.input.is_empty() {
        let _ = write!(s, " input={}", f.input);
    }
    s
}

fn held_line(k: &Kind, now: Instant) -> String {
    let mut ts = String::new();
    let _ = NodeTime.format_time(&mut Writer::new(&mut ts));
    format!(
        "{ts}  WARN {} more {} in the last {:.1} s, not shown (at most one a second)",
        k.held,
        k.what,
        now.duration_since(k.shown_at).as_secs_f64()
    )
}

impl<S: Subscriber> Layer<S> for &'static RateLimit {
    fn event_enabled(&self, event: &Event<'_>, _cx: Context<'_, S>) -> bool {
        let meta = event.metadata();
        let level = *meta.level();
        let has_input = meta.fields().field("input").is_some();
        if level > Level::WARN && !(level == Level::INFO && has_input) {
            return true;
        }
        if level == Level::ERROR {
            return true;
        }
        let mut f = Fields::default();
        event.record(&mut f);
        let site = meta as *const _ as usize;
        let (show, note) = self.decide(site, &f, Instant::now());
        if let Some(n) = note {
            eprintln!("{n}");
        }
        show
    }
}

/// Say how many lines of each kind were held back and not shown yet (a node's stop).
pub fn flush_suppressed() {
    if let Some(l) = LIMITER.get() {
        l.flush();
    }
}

/// Set up `tracing` to stderr: `RUST_LOG` if set, else `info`, `debug` with `-v`,
/// `trace` with `-vv`, `warn` with `-q`; repeats held back as the module says.
pub fn init(verbose: u8, quiet: bool) {
    use std::io::IsTerminal as _;
    use tracing_subscriber::layer::SubscriberExt as _;
    use tracing_subscriber::util::SubscriberInitExt as _;
    use tracing_subscriber::EnvFilter;
    let level = match (quiet, verbose) {
        (true, _) => "warn",
        (false, 0) => "info",
        (false, 1) => "debug",
        _ => "trace",
    };
    let filter = EnvFilter::try_from_default_env().unwrap_or_else(|_| EnvFilter::new(level));
    let limiter: &'static RateLimit = LIMITER.get_or_init(|| Box::leak(Box::default()));
    let fmt = tracing_subscriber::fmt::layer()
        .with_writer(std::io::stderr)
        .with_ansi(std::io::stderr().is_terminal())
        .with_target(false)
        .with_timer(NodeTime);
    let _ = tracing_subscriber::registry()
        .with(filter)
        .with(limiter)
        .with(fmt)
        .try_init();
}

#[cfg(test)]
mod tests {
    use super::*;

    fn fields(node: &str, input: &str) -> Fields {
        Fields {
            message: "input stale: timed out".into(),
            node: node.into(),
            input: input.into(),
        }
    }

    #[test]
    fn one_line_a_second_per_kind_and_the_held_ones_counted() {
        let l = RateLimit::default();
        let t0 = Instant::now();
        let ms = |n| t0 + Duration::from_millis(n);
        let a = fields("VCU", "SNS_Pedal");
        assert_eq!(l.decide(1, &a, ms(0)), (true, None));
        for k in 1..=5 {
            assert_eq!(
                l.decide(1, &a, ms(100 * k)),
                (false, None),
                "held within the second"
            );
        }
        // Another input, another site: their own kinds.
        assert!(l.decide(1, &fields("VCU", "SNS_Speed"), ms(100)).0);
        assert!(l.decide(2, &a, ms(100)).0);
        let (show, note) = l.decide(1, &a, ms(1000));
        assert!(show);
        let note = note.expect("the held ones are said");
        assert!(
            note.contains("5 more \"input stale: timed out\" node=VCU input=SNS_Pedal"),
            "{note}"
        );
        // Nothing held since: no note.
        assert_eq!(l.decide(1, &a, ms(2100)), (true, None));
        // The same input's other event at the same site, within the second: shown (a
        // timeout after "missing" is news, not a repeat).
        let missing = Fields {
            message: "input missing: never received".into(),
            ..fields("MCU", "VCU_MotorCmd")
        };
        assert!(l.decide(3, &missing, ms(3000)).0);
        assert!(l.decide(3, &fields("MCU", "VCU_MotorCmd"), ms(3500)).0);
        assert!(
            !l.decide(3, &fields("MCU", "VCU_MotorCmd"), ms(3600)).0,
            "its repeat is held"
        );
    }
}
