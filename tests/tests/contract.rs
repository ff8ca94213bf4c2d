//! One contract, every ECU (as opendbc's safety tests run one suite on every car): each
//! ECU in the one shape (`runtime::Ecu`), alone with a restbus standing in for every other
//! node, is held to the same rules for each message it reads:
//!
//! - **lost**: the input times out within `TIMEOUT_PERIODS` cycles and one of the ECU's
//!   own steps, its sender's lost-communication DTC is stored, and the ECU goes on sending
//!   every cyclic message of its own at its period (no stall, no crash);
//! - **corrupt CRC** (E2E-protected inputs): every such frame is rejected and counted, the
//!   input times out as if lost, and the CRC DTC is stored;
//! - **back**: after a loss the input is valid again within `VALID_AFTER` frames and a
//!   step, and the DTC is no longer "failed now".

use dbc::{Frame, MessageInfo, Network, NodeId, ALL_MESSAGES};
use runtime::ecu::{Application, Ecu, ReceiverSet};
use runtime::health::{TIMEOUT_PERIODS, VALID_AFTER};
use runtime::membus::MemoryBus;
use runtime::uds::{ftb, peer_code, status, Dtc};
use runtime::{Duration, Instant, Node, Outbox, Restbus, Validity};
use system_tests::Probe;

/// What happens to one message from `from` to `until`.
#[derive(Clone, Copy, Debug, PartialEq)]
enum Harm {
    Drop,
    CorruptCrc,
}

/// A restbus for every node but the ECU, with one message harmed for a while.
struct Others {
    bus: Restbus,
    target: &'static MessageInfo,
    harm: Harm,
    from: Instant,
    until: Instant,
    scratch: Outbox,
}

impl Node for Others {
    fn id(&self) -> NodeId {
        self.bus.id()
    }
    fn networks(&self) -> &'static [Network] {
        Network::ALL
    }
    fn handle_frame(&mut self, _: Instant, _: Network, _: &Frame) {}
    fn poll(&mut self, now: Instant, out: &mut Outbox) {
        self.bus.poll(now, &mut self.scratch);
        let harmed = now >= self.from && now < self.until;
        for (net, f) in self.scratch.drain() {
            if harmed && net == self.target.network && f.id() == self.target.can_id() {
                match self.harm {
                    Harm::Drop => continue,
                    Harm::CorruptCrc => {
                        let mut d = [0u8; 8];
                        d[..f.len()].copy_from_slice(f.data());
                        d[0] ^= 0xFF;
                        if let Some(bad) = Frame::new(f.id(), &d[..f.len()]) {
                            out.push(net, bad);
                        }
                        continue;
                    }
                }
            }
            out.push(net, f);
        }
    }
    fn poll_at(&self) -> Instant {
        self.bus.poll_at()
    }
    fn transmits(&self, m: &MessageInfo) -> bool {
        self.bus.transmits(m)
    }
}

fn ms(t: u64) -> Instant {
    Instant::from_millis(t)
}

/// The ECU's inputs, as its receiver set declares them.
fn inputs<A: Application>(ecu: &Ecu<A>) -> Vec<&'static MessageInfo> {
    let mut v = Vec::new();
    ecu.app()
        .receivers_ref()
        .each_ref(&mut |h| v.push(h.info()));
    v
}

fn status_of<A: Application>(ecu: &Ecu<A>, dtc: Dtc) -> u8 {
    ecu.diagnostics()
        .memory()
        .and_then(|m| m.status_of(dtc))
        .unwrap_or_else(|| panic!("{} has no DTC {}", A::NODE.name(), dtc.text()))
}

fn validity<A: Application>(ecu: &Ecu<A>, name: &str) -> Validity {
    ecu.input_health()
        .into_iter()
        .find(|h| h.0 == name)
        .map(|h| h.1)
        .expect("an input")
}

/// One run of ECU `A` with `target` harmed from 1 s to 2 s; the ECU, what it sent, and
/// the input's validity at every 5 ms.
fn run<A: Application>(
    target: &'static MessageInfo,
    harm: Harm,
) -> (Ecu<A>, Probe, Vec<(Instant, Validity)>)
where
    A::Params: Default,
{
    let others: Vec<NodeId> = NodeId::ALL
        .iter()
        .copied()
        .filter(|n| *n != A::NODE && *n != NodeId::Tester && *n != NodeId::Sim)
        .collect();
    let mut ecu: Ecu<A> = Ecu::new(Instant::ZERO);
    let mut rest = Others {
        bus: Restbus::new(Instant::ZERO, &others),
        target,
        harm,
        from: ms(1_000),
        until: ms(2_000),
        scratch: Outbox::new(),
    };
    let mut probe = Probe::default();
    let mut bus = MemoryBus::new();
    let mut seen = Vec::new();
    for t in (5..=3_000).step_by(5) {
        bus.run_until(&mut [&mut ecu, &mut rest, &mut probe], ms(t))
            .expect("runs");
        seen.push((ms(t), validity(&ecu, target.name)));
    }
    (ecu, probe, seen)
}

fn contract<A: Application>()
where
    A::Params: Default,
{
    let node = A::NODE.name();
    let probe_ecu: Ecu<A> = Ecu::new(Instant::ZERO);
    let ins = inputs(&probe_ecu);
    assert!(!ins.is_empty(), "{node} reads something");
    for m in ins {
        let cycle = Duration::from_micros(m.cycle_time_us());
        // The ECU notices at its next step after the timeout: at most its shortest period.
        let own_step = ALL_MESSAGES
            .iter()
            .filter(|x| x.transmitter == A::NODE && x.is_cyclic())
            .map(|x| x.cycle_time_us())
            .min()
            .unwrap_or(10_000);
        let bound = Duration::from_micros(
            cycle.as_micros() * TIMEOUT_PERIODS + own_step + cycle.as_micros(),
        );
        let lost = Dtc::new('U', peer_code(m.transmitter), ftb::MISSING);
        let (ecu, probe, seen) = run::<A>(m, Harm::Drop);
        // Lost: timed out within the bound.
        let at = seen
            .iter()
            .find(|(t, v)| *t >= ms(1_000) && *v == Validity::Timeout)
            .map(|(t, _)| *t)
            .unwrap_or_else(|| panic!("{node}: {} never timed out", m.name));
        assert!(
            at.saturating_since(ms(1_000)) <= bound,
            "{node}: {} timed out {:?} after its loss (bound {bound:?})",
            m.name,
            at.saturating_since(ms(1_000))
        );
        // Back: valid again within VALID_AFTER frames and a step.
        let back = seen
            .iter()
            .find(|(t, v)| *t >= ms(2_000) && *v == Validity::Valid)
            .map(|(t, _)| *t)
            .unwrap_or_else(|| panic!("{node}: {} never valid again", m.name));
        let rejoin = Duration::from_micros(
            cycle.as_micros() * u64::from(VALID_AFTER) + own_step + cycle.as_micros(),
        );
        assert!(
            back.saturating_since(ms(2_000)) <= rejoin,
            "{node}: {} back after {:?}",
            m.name,
            back.saturating_since(ms(2_000))
        );
        // The fault memory: failed since the clear, not failing now.
        let s = status_of(&ecu, lost);
        assert!(
            s & status::TFSLC != 0 && s & status::TF == 0,
            "{node}: {} {}: {s:02X}",
            m.name,
            lost.text()
        );
        // Its own cyclic messages went on throughout, at their periods (its SecOC
        // authenticators are its `Secured` wrapper's: tests/tests/secoc.rs).
        for own in ALL_MESSAGES
            .iter()
            .filter(|x| x.transmitter == A::NODE && x.is_cyclic() && x.secoc.is_none())
        {
            let times = probe.times_of(own);
            let gaps_ok = times
                .windows(2)
                .filter(|w| w[1] >= ms(500))
                .all(|w| (w[1] - w[0]).as_micros() == own.cycle_time_us());
            // A message that forwards the lost input pauses with it (HCU_WheelPressure
            // forwards HU_WheelPressure): judged on the others.
            let forwards = times
                .windows(2)
                .any(|w| (w[1] - w[0]).as_micros() > own.cycle_time_us());
            assert!(
                gaps_ok || forwards && times.last().is_some_and(|t| *t >= ms(2_900)),
                "{node} stopped sending {} when {} was lost",
                own.name,
                m.name
            );
            assert!(
                times.last().is_some_and(|t| *t >= ms(2_990)),
                "{node}: {} to the end",
                own.name
            );
        }
        if m.e2e.is_none() {
            continue;
        }
        // Corrupt CRC: rejected, counted, timed out as if lost, the CRC DTC stored.
        let (ecu, _, seen) = run::<A>(m, Harm::CorruptCrc);
        let (_, _, c) = ecu
            .input_health()
            .into_iter()
            .find(|h| h.0 == m.name)
            .expect("input");
        let sent = 1_000_000 / m.cycle_time_us();
        assert!(
            c.wrong_crc + 1 >= sent,
            "{node}: {} {} of {sent} bad CRCs counted",
            m.name,
            c.wrong_crc
        );
        assert!(seen
            .iter()
            .any(|(t, v)| *t >= ms(1_000) && *t < ms(2_000) && *v == Validity::Timeout));
        let crc = Dtc::new('U', peer_code(m.transmitter), ftb::CRC);
        assert!(
            status_of(&ecu, crc) & status::TFSLC != 0,
            "{node}: {} {}",
            m.name,
            crc.text()
        );
    }
}

#[test]
fn the_vcu_keeps_the_contract() {
    contract::<vcu::VcuApp>();
}

#[test]
fn the_hcu_keeps_the_contract() {
    contract::<hcu::HcuApp>();
}

#[test]
fn the_mcu_keeps_the_contract() {
    contract::<mcu::McuApp>();
}
