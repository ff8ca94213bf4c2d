//! ISO-TP (ISO 15765-2) on classic CAN, sans-IO: one [`Channel`] is one end of a
//! connection (a tester's or an ECU's: frames from the peer in, frames to the peer out,
//! `now` passed in), full duplex, normal addressing (the CAN identifiers are the caller's).
//!
//! What it does, as the standard says:
//! - single frames (`0N`, 1..7 bytes), first frames (`1N NN`, 8..4095 bytes),
//!   consecutive frames (`2N`, sequence number 1, 2, ..., 15, 0, ...), flow control
//!   (`30` continue to send, `31` wait, `32` overflow) with block size and STmin, both
//!   ways: the receiver answers a first frame with its own block size and STmin and again
//!   after every block; the sender waits for flow control after the first frame and after
//!   each block and paces consecutive frames by the receiver's STmin (0..127 ms, or
//!   100..900 µs for F1..F9; any other value is taken as 127 ms);
//! - padding: frames out are padded to 8 bytes with [`Config::padding`] (none: the
//!   shortest length); frames in may be padded with anything;
//! - timeouts: N_Bs (no flow control within [`Config::n_bs`] after a first frame or a
//!   block, or after a wait) and N_Cr (no consecutive frame within [`Config::n_cr`])
//!   abort the transfer; more than [`Config::max_wait`] waits in a row abort it too;
//! - a consecutive frame with the wrong sequence number aborts the reception; a single or
//!   first frame during a reception aborts it and starts the new message (N_UNEXP_PDU);
//!   a consecutive frame or flow control nobody waits for is ignored; a first frame for
//!   more than [`Config::max_len`] bytes is answered with overflow.
//!
//! Every abort is an [`Event::Error`], counted, and the channel is idle again.

use std::collections::VecDeque;

use crate::time::{Duration, Instant};

/// The largest payload of classic ISO-TP (a first frame's 12-bit length).
pub const MAX_LEN: usize = 4095;

/// One frame's bytes (its data field), `len` of `data`.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Pdu {
    /// Data length, 1..=8.
    pub len: u8,
    /// The bytes; those past `len` are zero.
    pub data: [u8; 8],
}

impl Pdu {
    fn new(bytes: &[u8], padding: Option<u8>) -> Pdu {
        let mut data = [padding.unwrap_or(0); 8];
        data[..bytes.len()].copy_from_slice(bytes);
        let len = if padding.is_some() {
            8
        } else {
            bytes.len() as u8
        };
        if padding.is_none() {
            data[bytes.len()..].fill(0);
        }
        Pdu { len, data }
    }

    /// The data field.
    pub fn bytes(&self) -> &[u8] {
        &self.data[..usize::from(self.len)]
    }
}

/// A channel's settings.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Config {
    /// Block size this end asks for when it receives (0: no limit).
    pub block_size: u8,
    /// STmin this end asks for when it receives (the raw byte: 0..=0x7F ms, 0xF1..=0xF9
    /// 100..900 µs).
    pub st_min: u8,
    /// The byte frames out are padded with (to 8 bytes); `None`: not padded.
    pub padding: Option<u8>,
    /// N_Bs: how long a sender waits for flow control.
    pub n_bs: Duration,
    /// N_Cr: how long a receiver waits for the next consecutive frame.
    pub n_cr: Duration,
    /// Flow-control waits accepted in a row before the transfer is aborted.
    pub max_wait: u8,
    /// The largest message this end takes.
    pub max_len: usize,
}

impl Default for Config {
    /// ISO 15765-2's timeouts (N_Bs, N_Cr 1000 ms), no block limit, no STmin, padded with
    /// 0xCC (the value most testers use), messages up to 4095 bytes.
    fn default() -> Config {
        Config {
            block_size: 0,
            st_min: 0,
            padding: Some(0xCC),
            n_bs: Duration::from_millis(1000),
            n_cr: Duration::from_millis(1000),
            max_wait: 10,
            max_len: MAX_LEN,
        }
    }
}

/// Why a transfer was aborted, or a send refused.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Error {
    /// N_Bs: no flow control came in time.
    FlowControlTimeout,
    /// N_Cr: no consecutive frame came in time.
    ConsecutiveTimeout,
    /// A consecutive frame out of sequence (expected, got).
    WrongSequence(u8, u8),
    /// A single or first frame came while a message was being received: that one is lost.
    Interrupted,
    /// The peer answered overflow: the message is too long for it.
    PeerOverflow,
    /// A first frame for more than this end takes (answered with overflow).
    TooLong(usize),
    /// More flow-control waits than [`Config::max_wait`].
    TooManyWaits,
    /// A flow control with an unknown flow status.
    BadFlowStatus(u8),
    /// `send` while a message is still going out.
    Busy,
    /// `send` of an empty message, or of more than [`MAX_LEN`] bytes.
    BadLength(usize),
}

/// What happened on a channel.
#[derive(Clone, Debug, PartialEq, Eq)]
pub enum Event {
    /// A whole message came.
    Received(Vec<u8>),
    /// The message being sent has gone out whole.
    Sent,
    /// A transfer was aborted.
    Error(Error),
}

/// Counts of a channel's life.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct Counts {
    /// Messages received whole.
    pub received: u64,
    /// Messages sent whole.
    pub sent: u64,
    /// Transfers aborted, either way.
    pub aborted: u64,
    /// Frames that were no ISO-TP frame or came when nothing waited for them.
    pub ignored: u64,
}

#[derive(Debug)]
enum Tx {
    Idle,
    /// First frame sent: waiting for flow control.
    WaitFc {
        msg: Vec<u8>,
        offset: usize,
        sn: u8,
        since: Instant,
        waits: u8,
    },
    /// Sending consecutive frames.
    Send {
        msg: Vec<u8>,
        offset: usize,
        sn: u8,
        /// Frames left in this block (`None`: no limit).
        left: Option<u8>,
        st_min: Duration,
        next_at: Instant,
    },
}

#[derive(Debug)]
enum Rx {
    Idle,
    Receiving {
        msg: Vec<u8>,
        len: usize,
        sn: u8,
        left: Option<u8>,
        deadline: Instant,
    },
}

/// One end of an ISO-TP connection.
#[derive(Debug)]
pub struct Channel {
    cfg: Config,
    tx: Tx,
    rx: Rx,
    out: VecDeque<Pdu>,
    events: VecDeque<Event>,
    counts: Counts,
}

/// STmin as the standard encodes it.
pub fn st_min_duration(raw: u8) -> Duration {
    match raw {
        0x00..=0x7F => Duration::from_millis(u64::from(raw)),
        0xF1..=0xF9 => Duration::from_micros(u64::from(raw - 0xF0) * 100),
        _ => Duration::from_millis(0x7F),
    }
}

impl Channel {
    /// A channel with settings `cfg`.
    pub fn new(cfg: Config) -> Channel {
        Channel {
            cfg,
            tx: Tx::Idle,
            rx: Rx::Idle,
            out: VecDeque::new(),
            events: VecDeque::new(),
            counts: Counts::default(),
        }
    }

    /// The settings.
    pub fn config(&self) -> &Config {
        &self.cfg
    }

    /// Counts so far.
    pub fn counts(&self) -> Counts {
        self.counts
    }

    /// True while a message is going out.
    pub fn sending(&self) -> bool {
        !matches!(self.tx, Tx::Idle)
    }

    /// True while a segmented message is coming in.
    pub fn receiving(&self) -> bool {
        matches!(self.rx, Rx::Receiving { .. })
    }

    fn pdu(&mut self, bytes: &[u8]) {
        self.out.push_back(Pdu::new(bytes, self.cfg.padding));
    }

    fn abort(&mut self, e: Error) {
        self.counts.aborted += 1;
        self.events.push_back(Event::Error(e));
    }

    /// Start sending `msg` (1..=4095 bytes). A single frame goes out at the next
    /// [`poll`](Channel::poll); a longer message as a first frame, then as flow control allows.
    pub fn send(&mut self, now: Instant, msg: &[u8]) -> Result<(), Error> {
        if self.sending() {
            return Err(Error::Busy);
        }
        if msg.is_empty() || msg.len() > MAX_LEN {
            return Err(Error::BadLength(msg.len()));
        }
        if msg.len() <= 7 {
            let mut b = [0u8; 8];
            b[0] = msg.len() as u8;
            b[1..=msg.len()].copy_from_slice(msg);
            self.pdu(&b[..=msg.len()]);
            self.counts.sent += 1;
            self.events.push_back(Event::Sent);
            return Ok(());
        }
        let len = msg.len();
        let mut b = [0u8; 8];
        b[0] = 0x10 | ((len >> 8) as u8 & 0x0F);
        b[1] = (len & 0xFF) as u8;
        b[2..8].copy_from_slice(&msg[..6]);
        self.pdu(&b);
        self.tx = Tx::WaitFc {
            msg: msg.to_vec(),
            offset: 6,
            sn: 1,
            since: now,
            waits: 0,
        };
        Ok(())
    }

    /// A frame from the peer (its data field).
    pub fn on_frame(&mut self, now: Instant, data: &[u8]) {
        let Some(&pci) = data.first() else {
            self.counts.ignored += 1;
            return;
        };
        match pci >> 4 {
            0 => self.on_single(data),
            1 => self.on_first(now, data),
            2 => self.on_consecutive(now, data),
            3 => self.on_flow_control(now, data),
            _ => self.counts.ignored += 1,
        }
    }

    fn interrupt_rx(&mut self) {
        if self.receiving() {
            self.rx = Rx::Idle;
            self.abort(Error::Interrupted);
        }
    }

    fn on_single(&mut self, data: &[u8]) {
        let n = usize::from(data[0] & 0x0F);
        if n == 0 || n > 7 || data.len() < n + 1 {
            self.counts.ignored += 1;
            return;
        }
        self.interrupt_rx();
        self.counts.received += 1;
        self.events.push_back(Event::Received(data[1..=n].to_vec()));
    }

    fn on_first(&mut self, now: Instant, data: &[u8]) {
        if data.len() < 8 {
            self.counts.ignored += 1;
            return;
        }
        let len = (usize::from(data[0] & 0x0F) << 8) | usize::from(data[1]);
        if len < 8 {
            // Escape sequence (a 32-bit length, CAN FD) or a length a single frame holds.
            self.counts.ignored += 1;
            return;
        }
        self.interrupt_rx();
        if len > self.cfg.max_len {
            self.pdu(&[0x32, 0, 0]);
            self.abort(Error::TooLong(len));
            return;
        }
        let mut msg = Vec::with_capacity(len);
        msg.extend_from_slice(&data[2..8]);
        self.rx = Rx::Receiving {
            msg,
            len,
            sn: 1,
            left: (self.cfg.block_size > 0).then_some(self.cfg.block_size),
            deadline: now + self.cfg.n_cr,
        };
        self.pdu(&[0x30, self.cfg.block_size, self.cfg.st_min]);
    }

    fn on_consecutive(&mut self, now: Instant, data: &[u8]) {
        let Rx::Receiving {
            msg,
            len,
            sn,
            left,
            deadline,
        } = &mut self.rx
        else {
            self.counts.ignored += 1;
            return;
        };
        let got = data[0] & 0x0F;
        if got != *sn {
            let want = *sn;
            self.rx = Rx::Idle;
            self.abort(Error::WrongSequence(want, got));
            return;
        }
        let take = (*len - msg.len()).min(7);
        if data.len() < 1 + take {
            self.counts.ignored += 1;
            return;
        }
        msg.extend_from_slice(&data[1..=take]);
        *sn = (*sn + 1) & 0x0F;
        *deadline = now + self.cfg.n_cr;
        if msg.len() == *len {
            let done = std::mem::take(msg);
            self.rx = Rx::Idle;
            self.counts.received += 1;
            self.events.push_back(Event::Received(done));
            return;
        }
        if let Some(l) = left {
            *l -= 1;
            if *l == 0 {
                *l = self.cfg.block_size;
                let fc = [0x30, self.cfg.block_size, self.cfg.st_min];
                self.pdu(&fc);
            }
        }
    }

    fn on_flow_control(&mut self, now: Instant, data: &[u8]) {
        if data.len() < 3 {
            self.counts.ignored += 1;
            return;
        }
        let tx = std::mem::replace(&mut self.tx, Tx::Idle);
        let Tx::WaitFc {
            msg,
            offset,
            sn,
            waits,
            ..
        } = tx
        else {
            self.tx = tx;
            self.counts.ignored += 1;
            return;
        };
        match data[0] & 0x0F {
            0 => {
                let block_size = data[1];
                self.tx = Tx::Send {
                    msg,
                    offset,
                    sn,
                    left: (block_size > 0).then_some(block_size),
                    st_min: st_min_duration(data[2]),
                    next_at: now,
                };
            }
            1 if waits < self.cfg.max_wait => {
                self.tx = Tx::WaitFc {
                    msg,
                    offset,
                    sn,
                    since: now,
                    waits: waits + 1,
                };
            }
            1 => self.abort(Error::TooManyWaits),
            2 => self.abort(Error::PeerOverflow),
            // Unknown flow status: the transfer is aborted (ISO 15765-2 N_INVALID_FS).
            s => self.abort(Error::BadFlowStatus(s)),
        }
    }

    /// Do what is due at `now`: the timeouts, and the next consecutive frames STmin allows.
    pub fn poll(&mut self, now: Instant) {
        if let Rx::Receiving { deadline, .. } = self.rx {
            if now >= deadline {
                self.rx = Rx::Idle;
                self.abort(Error::ConsecutiveTimeout);
            }
        }
        if let Tx::WaitFc { since, .. } = self.tx {
            if now >= since + self.cfg.n_bs {
                self.tx = Tx::Idle;
                self.abort(Error::FlowControlTimeout);
            }
        }
        while let Tx::Send {
            msg,
            offset,
            sn,
            left,
            st_min,
            next_at,
            ..
        } = &mut self.tx
        {
            if now < *next_at {
                return;
            }
            let take = (msg.len() - *offset).min(7);
            let mut b = [0u8; 8];
            b[0] = 0x20 | *sn;
            b[1..=take].copy_from_slice(&msg[*offset..*offset + take]);
            *offset += take;
            *sn = (*sn + 1) & 0x0F;
            *next_at = now + *st_min;
            let finished = *offset == msg.len();
            let block_done = left.as_mut().is_some_and(|l| {
                *l -= 1;
                *l == 0
            });
            let paced = st_min.as_micros() > 0;
            self.pdu(&b[..=take]);
            if finished {
                self.tx = Tx::Idle;
                self.counts.sent += 1;
                self.events.push_back(Event::Sent);
                return;
            }
            if block_done {
                // The block is out: wait for the receiver's next flow control.
                if let Tx::Send {
                    msg, offset, sn, ..
                } = std::mem::replace(&mut self.tx, Tx::Idle)
                {
                    self.tx = Tx::WaitFc {
                        msg,
                        offset,
                        sn,
                        since: now,
                        waits: 0,
                    };
                }
                return;
            }
            if paced {
                return;
            }
        }
    }

    /// When [`poll`](Channel::poll) must be called next (a timeout or a paced frame).
    pub fn poll_at(&self) -> Option<Instant> {
        let rx = match self.rx {
            Rx::Receiving { deadline, .. } => Some(deadline),
            Rx::Idle => None,
        };
        let tx = match &self.tx {
            Tx::WaitFc { since, .. } => Some(*since + self.cfg.n_bs),
            Tx::Send { next_at, .. } => Some(*next_at),
            Tx::Idle => None,
        };
        match (rx, tx) {
            (Some(a), Some(b)) => Some(a.min(b)),
            (a, b) => a.or(b),
        }
    }

    /// True while frames wait for [`take_frame`](Channel::take_frame) (a flow control
    /// owed to the peer, a single frame just sent): the caller sends them now.
    pub fn has_frames(&self) -> bool {
        !self.out.is_empty()
    }

    /// The next frame to send, if any.
    pub fn take_frame(&mut self) -> Option<Pdu> {
        self.out.pop_front()
    }

    /// The next event, if any.
    pub fn take_event(&mut self) -> Option<Event> {
        self.events.pop_front()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn ms(t: u64) -> Instant {
        Instant::from_millis(t)
    }

    fn frames(c: &mut Channel) -> Vec<Pdu> {
        std::iter::from_fn(|| c.take_frame()).collect()
    }

    fn events(c: &mut Channel) -> Vec<Event> {
        std::iter::from_fn(|| c.take_event()).collect()
    }

    /// Run a transfer from `a` to `b` to its end on a clock stepping `step_us`, each frame
    /// delivered at once; the times of `a`'s consecutive frames.
    fn transfer(a: &mut Channel, b: &mut Channel, step_us: u64, until_ms: u64) -> Vec<u64> {
        let mut cf_times = Vec::new();
        let mut t = 0;
        while t <= until_ms * 1000 {
            let now = Instant::from_micros(t);
            a.poll(now);
            b.poll(now);
            for f in frames(a) {
                if f.data[0] >> 4 == 2 {
                    cf_times.push(t);
                }
                b.on_frame(now, f.bytes());
            }
            for f in frames(b) {
                a.on_frame(now, f.bytes());
            }
            t += step_us;
        }
        cf_times
    }

    #[test]
    fn a_single_frame_is_padded_and_read_back() {
        let mut a = Channel::new(Config::default());
        a.send(ms(0), &[0x22, 0xF1, 0x90]).expect("sends");
        let f = frames(&mut a);
        assert_eq!(f.len(), 1);
        assert_eq!(
            f[0].bytes(),
            &[0x03, 0x22, 0xF1, 0x90, 0xCC, 0xCC, 0xCC, 0xCC]
        );
        assert_eq!(events(&mut a), vec![Event::Sent]);
        let mut b = Channel::new(Config::default());
        b.on_frame(ms(0), f[0].bytes());
        assert_eq!(
            events(&mut b),
            vec![Event::Received(vec![0x22, 0xF1, 0x90])]
        );
        // Unpadded: the shortest frame.
        let mut c = Channel::new(Config {
            padding: None,
            ..Config::default()
        });
        c.send(ms(0), &[0x3E, 0x00]).expect("sends");
        assert_eq!(frames(&mut c)[0].bytes(), &[0x02, 0x3E, 0x00]);
    }

    #[test]
    fn every_length_up_to_4095_goes_across_with_block_size_and_st_min() {
        for (len, bs, st) in [
            (8, 0, 0),
            (20, 0, 0),
            (62, 3, 0),
            (700, 8, 0xF5),
            (4095, 0, 0),
        ] {
            let msg: Vec<u8> = (0..len).map(|i| (i * 7 + 3) as u8).collect();
            let mut a = Channel::new(Config::default());
            let mut b = Channel::new(Config {
                block_size: bs,
                st_min: st,
                ..Config::default()
            });
            a.send(ms(0), &msg).expect("sends");
            transfer(&mut a, &mut b, 100, 2_000);
            assert_eq!(events(&mut b), vec![Event::Received(msg.clone())], "{len}");
            assert_eq!(events(&mut a), vec![Event::Sent], "{len}");
            assert!(!a.sending() && !b.receiving());
        }
    }

    #[test]
    fn consecutive_frames_keep_the_receivers_st_min() {
        let msg = vec![0x55; 100];
        // 0x0A: 10 ms; 0xF3: 300 µs.
        for (st, gap_us) in [(0x0A, 10_000), (0xF3, 300)] {
            let mut a = Channel::new(Config::default());
            let mut b = Channel::new(Config {
                st_min: st,
                ..Config::default()
            });
            a.send(ms(0), &msg).expect("sends");
            let times = transfer(&mut a, &mut b, 50, 1_000);
            assert_eq!(times.len(), 14, "(100 - 6) / 7 rounded up");
            for w in times.windows(2) {
                assert!(w[1] - w[0] >= gap_us, "{st:#x}: {times:?}");
            }
            assert_eq!(events(&mut b), vec![Event::Received(msg.clone())]);
        }
        assert_eq!(
            st_min_duration(0x80),
            Duration::from_millis(127),
            "reserved: the longest"
        );
        assert_eq!(st_min_duration(0xFA), Duration::from_millis(127));
    }

    #[test]
    fn the_sender_waits_for_flow_control_after_each_block() {
        let mut a = Channel::new(Config::default());
        a.send(ms(0), &[1; 30]).expect("sends");
        assert_eq!(frames(&mut a).len(), 1, "the first frame alone");
        a.poll(ms(1));
        assert!(frames(&mut a).is_empty(), "nothing before flow control");
        a.on_frame(ms(1), &[0x30, 2, 0]);
        a.poll(ms(1));
        assert_eq!(frames(&mut a).len(), 2, "a block of two");
        a.poll(ms(2));
        assert!(frames(&mut a).is_empty(), "then it waits again");
        a.on_frame(ms(2), &[0x30, 0, 0]);
        a.poll(ms(2));
        // 30 bytes = 6 in the first frame + 7 + 7 + 7 + 3: four consecutive frames.
        assert_eq!(frames(&mut a).len(), 2, "the other two");
        a.poll(ms(3));
        assert_eq!(frames(&mut a).len(), 0);
        assert_eq!(events(&mut a), vec![Event::Sent]);
    }

    #[test]
    fn wait_overflow_and_silence_end_a_send_as_the_standard_says() {
        // WAIT restarts N_Bs; more than max_wait waits abort.
        let cfg = Config {
            max_wait: 2,
            ..Config::default()
        };
        let mut a = Channel::new(cfg);
        a.send(ms(0), &[1; 20]).expect("sends");
        a.on_frame(ms(900), &[0x31, 0, 0]);
        a.poll(ms(1500));
        assert!(a.sending(), "a wait restarted the N_Bs timer");
        a.on_frame(ms(1500), &[0x31, 0, 0]);
        a.on_frame(ms(1600), &[0x31, 0, 0]);
        assert_eq!(events(&mut a), vec![Event::Error(Error::TooManyWaits)]);
        assert!(!a.sending());
        // Overflow.
        a.send(ms(0), &[1; 20]).expect("sends");
        a.on_frame(ms(1), &[0x32, 0, 0]);
        assert_eq!(events(&mut a), vec![Event::Error(Error::PeerOverflow)]);
        // An unknown flow status.
        a.send(ms(0), &[1; 20]).expect("sends");
        a.on_frame(ms(1), &[0x37, 0, 0]);
        assert_eq!(events(&mut a), vec![Event::Error(Error::BadFlowStatus(7))]);
        // No flow control: N_Bs.
        a.send(ms(0), &[1; 20]).expect("sends");
        a.poll(ms(999));
        assert!(a.sending());
        assert_eq!(a.poll_at(), Some(ms(1000)));
        a.poll(ms(1000));
        assert_eq!(
            events(&mut a),
            vec![Event::Error(Error::FlowControlTimeout)]
        );
        assert_eq!(a.counts().aborted, 4);
        // Busy and bad lengths are refused, nothing sent.
        a.send(ms(0), &[1; 20]).expect("sends");
        assert_eq!(a.send(ms(0), &[1]), Err(Error::Busy));
        let mut c = Channel::new(Config::default());
        assert_eq!(c.send(ms(0), &[]), Err(Error::BadLength(0)));
        assert_eq!(c.send(ms(0), &[0; 4096]), Err(Error::BadLength(4096)));
        assert!(frames(&mut c).is_empty());
    }

    #[test]
    fn a_reception_ends_on_a_wrong_sequence_number_or_silence() {
        let mut b = Channel::new(Config::default());
        b.on_frame(ms(0), &[0x10, 20, 1, 2, 3, 4, 5, 6]);
        assert_eq!(
            frames(&mut b)[0].bytes()[..3],
            [0x30, 0, 0],
            "flow control: go on"
        );
        b.on_frame(ms(1), &[0x21, 7, 8, 9, 10, 11, 12, 13]);
        b.on_frame(ms(2), &[0x23, 0, 0, 0, 0, 0, 0, 0]);
        assert_eq!(
            events(&mut b),
            vec![Event::Error(Error::WrongSequence(2, 3))]
        );
        assert!(!b.receiving());
        // The rest of that message is ignored, counted.
        b.on_frame(ms(3), &[0x22, 0, 0, 0, 0, 0, 0, 0]);
        assert_eq!(b.counts().ignored, 1);
        // N_Cr.
        b.on_frame(ms(10), &[0x10, 20, 1, 2, 3, 4, 5, 6]);
        b.poll(ms(1009));
        assert!(b.receiving());
        b.on_frame(ms(1009), &[0x21, 7, 8, 9, 10, 11, 12, 13]);
        b.poll(ms(2008));
        assert!(b.receiving(), "each frame restarts N_Cr");
        b.poll(ms(2009));
        assert_eq!(
            events(&mut b),
            vec![Event::Error(Error::ConsecutiveTimeout)]
        );
    }

    #[test]
    fn a_new_message_mid_reception_replaces_it() {
        let mut b = Channel::new(Config::default());
        b.on_frame(ms(0), &[0x10, 20, 1, 2, 3, 4, 5, 6]);
        b.on_frame(ms(1), &[0x02, 0x3E, 0x00]);
        assert_eq!(
            events(&mut b),
            vec![
                Event::Error(Error::Interrupted),
                Event::Received(vec![0x3E, 0x00])
            ]
        );
        b.on_frame(ms(2), &[0x10, 20, 1, 2, 3, 4, 5, 6]);
        b.on_frame(ms(3), &[0x10, 9, 9, 9, 9, 9, 9, 9]);
        b.on_frame(ms(4), &[0x21, 8, 7, 6, 0, 0, 0, 0]);
        assert_eq!(
            events(&mut b),
            vec![
                Event::Error(Error::Interrupted),
                Event::Received(vec![9, 9, 9, 9, 9, 9, 8, 7, 6])
            ]
        );
    }

    #[test]
    fn what_is_no_valid_frame_is_ignored_and_a_message_too_long_is_refused() {
        let mut b = Channel::new(Config {
            max_len: 100,
            ..Config::default()
        });
        for bad in [
            &[][..],
            &[0x00, 1],
            &[0x08, 1, 2, 3, 4, 5, 6, 7],
            &[0x05, 1, 2],
            &[0x10, 5, 1, 2, 3, 4, 5, 6],
            &[0x10, 20, 1],
            &[0x30, 0],
            &[0x30, 0, 0],
            &[0x40, 0, 0],
            &[0xF0],
        ] {
            b.on_frame(ms(0), bad);
        }
        assert!(events(&mut b).is_empty());
        assert_eq!(b.counts().ignored, 10);
        assert!(frames(&mut b).is_empty(), "no answer to junk");
        b.on_frame(ms(0), &[0x11, 0x00, 1, 2, 3, 4, 5, 6]);
        assert_eq!(frames(&mut b)[0].bytes()[0], 0x32, "overflow");
        assert_eq!(events(&mut b), vec![Event::Error(Error::TooLong(256))]);
        assert!(!b.receiving());
    }

    #[test]
    fn random_frames_never_panic_and_leave_a_working_channel() {
        let mut b = Channel::new(Config::default());
        let mut x: u64 = 0x9E37_79B9_7F4A_7C15;
        for k in 0..50_000u64 {
            x ^= x << 13;
            x ^= x >> 7;
            x ^= x << 17;
            let len = (x % 9) as usize;
            let bytes = x.to_le_bytes();
            b.on_frame(Instant::from_micros(k * 100), &bytes[..len]);
            b.poll(Instant::from_micros(k * 100));
            while b.take_frame().is_some() {}
            while b.take_event().is_some() {}
        }
        // Still a channel: a clean message goes through.
        let mut a = Channel::new(Config::default());
        let t = 6_000;
        b.poll(ms(t));
        a.send(ms(t), &[7; 50]).expect("sends");
        for now in t..t + 100 {
            a.poll(ms(now));
            b.poll(ms(now));
            for f in frames(&mut a) {
                b.on_frame(ms(now), f.bytes());
            }
            for f in frames(&mut b) {
                a.on_frame(ms(now), f.bytes());
            }
        }
        assert!(events(&mut b).contains(&Event::Received(vec![7; 50])));
    }
}
