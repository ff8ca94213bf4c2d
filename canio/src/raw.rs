//! One SocketCAN raw socket for the real-time loop: kernel receive filters from the DBC,
//! every queued frame taken in one `recvmmsg`, a poll's frames written in one `sendmmsg`,
//! and the kernel's count of frames it dropped from the receive queue (`SO_RXQ_OVFL`).
//!
//! `socketcan` opens and binds the socket and sets the filters; the batched calls are
//! nix's safe wrappers on its file descriptor. Nothing here allocates per frame (the
//! receive headers are renewed per batch, `rx_headers`).

use std::io::{self, IoSlice, IoSliceMut};
use std::os::fd::{AsFd, AsRawFd};

use dbc::{Frame, MessageInfo, Network};
use embedded_can::{ExtendedId, Id, StandardId};
use nix::sys::socket::{self, MsgFlags, MultiHeaders};
use socketcan::{CanFilter, CanSocket, Socket, SocketOptions};

/// Frames taken per `recvmmsg` (and written per `sendmmsg`); more are taken in further calls.
pub const BATCH: usize = 32;

/// `sizeof(struct can_frame)`: classic CAN only (the socket does not enable FD frames).
const CAN_MTU: usize = 16;
const CAN_EFF_FLAG: u32 = 0x8000_0000;
const CAN_RTR_FLAG: u32 = 0x4000_0000;
const CAN_ERR_FLAG: u32 = 0x2000_0000;
const CAN_SFF_MASK: u32 = 0x0000_07FF;
const CAN_EFF_MASK: u32 = 0x1FFF_FFFF;

/// What one receive call brought.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct Received {
    /// Data frames handed on.
    pub frames: usize,
    /// Remote, error or malformed frames, not handed on.
    pub ignored: usize,
    /// The kernel's count of frames dropped from this socket's receive queue since it
    /// was opened (`SO_RXQ_OVFL`), as of the newest frame taken.
    pub overflow_total: Option<u32>,
}

/// A raw CAN socket on one interface.
#[derive(Debug)]
pub struct RawCan {
    sock: CanSocket,
    rx_headers: MultiHeaders<()>,
    tx_headers: MultiHeaders<()>,
    rx_bufs: [[u8; CAN_MTU]; BATCH],
    tx_bufs: [[u8; CAN_MTU]; BATCH],
}

/// The kernel filter entries for `ids`: each an exact match on the identifier, its
/// frame format, and data (not remote) frames.
pub fn filters(ids: impl Iterator<Item = (u32, bool)>) -> Vec<CanFilter> {
    ids.map(filter_for)
        .map(|(id, mask)| CanFilter::new(id, mask))
        .collect()
}

/// One kernel filter entry, `(can_id, can_mask)`.
fn filter_for((id, extended): (u32, bool)) -> (u32, u32) {
    if extended {
        (
            id | CAN_EFF_FLAG,
            CAN_EFF_MASK | CAN_EFF_FLAG | CAN_RTR_FLAG,
        )
    } else {
        (id, CAN_SFF_MASK | CAN_EFF_FLAG | CAN_RTR_FLAG)
    }
}

/// The identifiers a node takes on `network`: every message of the DBC for which
/// `receives` is true.
pub fn receive_ids(network: Network, receives: impl Fn(&MessageInfo) -> bool) -> Vec<(u32, bool)> {
    network
        .info()
        .messages
        .iter()
        .filter(|m| receives(m))
        .map(|m| (m.id, m.extended))
        .collect()
}

/// Receive headers with room for the drop count. nix's `recvmmsg` leaves each header's
/// control-buffer length as the kernel shrank it to what the message used (none, when no
/// frame was lost yet), so a header that has received is not reused: the next count would
/// not fit and be lost. Made afresh after every batch that brought frames (one allocation
/// per batch, none per frame).
fn rx_headers() -> MultiHeaders<()> {
    MultiHeaders::preallocate(BATCH, Some(nix::cmsg_space!(u32)))
}

/// One `recvmmsg` without waiting into `bufs`: each message's length into `lens` and its
/// control messages, with its index, to `cmsg`. The number taken; 0 when none was queued.
/// (The caller renews `headers` after a batch that brought any: see [`rx_headers`].)
pub(crate) fn recv_batch<const M: usize, const B: usize>(
    fd: std::os::fd::RawFd,
    headers: &mut MultiHeaders<()>,
    bufs: &mut [[u8; M]; B],
    lens: &mut [usize; B],
    mut cmsg: impl FnMut(usize, socket::ControlMessageOwned),
) -> io::Result<usize> {
    let mut iovs: [[IoSliceMut<'_>; 1]; B] = bufs.each_mut().map(|b| [IoSliceMut::new(b)]);
    let res = match socket::recvmmsg(fd, headers, iovs.iter_mut(), MsgFlags::MSG_DONTWAIT, None) {
        Ok(r) => r,
        Err(nix::errno::Errno::EAGAIN) => return Ok(0),
        Err(e) => return Err(e.into()),
    };
    let mut n = 0;
    for (i, msg) in res.enumerate() {
        lens[i] = msg.bytes;
        if let Ok(cmsgs) = msg.cmsgs() {
            for c in cmsgs {
                cmsg(i, c);
            }
        }
        n = i + 1;
    }
    Ok(n)
}

impl RawCan {
    /// Open `iface` non-blocking, taking only the frames `ids` names (all frames when
    /// `ids` is `None`).
    pub fn open(iface: &str, ids: Option<&[(u32, bool)]>) -> io::Result<RawCan> {
        let sock = CanSocket::open(iface)?;
        sock.set_nonblocking(true)?;
        if let Some(ids) = ids {
            if ids.is_empty() {
                sock.set_filter_drop_all()?;
            } else {
                sock.set_filters(&filters(ids.iter().copied()))?;
            }
        }
        socket::setsockopt(&sock.as_fd(), socket::sockopt::RxqOvfl, &1).map_err(io::Error::from)?;
        Ok(RawCan {
            sock,
            rx_headers: rx_headers(),
            tx_headers: MultiHeaders::preallocate(BATCH, None),
            rx_bufs: [[0; CAN_MTU]; BATCH],
            tx_bufs: [[0; CAN_MTU]; BATCH],
        })
    }

    /// The socket's file descriptor, to wait on.
    pub fn fd(&self) -> std::os::fd::BorrowedFd<'_> {
        self.sock.as_fd()
    }

    /// Take up to [`BATCH`] queued frames without waiting, handing each data frame to `f`
    /// in arrival order. `Ok` with zero frames when the queue was empty.
    pub fn recv(&mut self, mut f: impl FnMut(Frame)) -> io::Result<Received> {
        let mut got = Received::default();
        let mut lens = [0usize; BATCH];
        let n = recv_batch(
            self.sock.as_raw_fd(),
            &mut self.rx_headers,
            &mut self.rx_bufs,
            &mut lens,
            |_, c| {
                if let socket::ControlMessageOwned::RxqOvfl(total) = c {
                    got.overflow_total = Some(total);
                }
            },
        )?;
        if n > 0 {
            self.rx_headers = rx_headers();
        }
        for (buf, &len) in self.rx_bufs[..n].iter().zip(&lens[..n]) {
            match decode(buf, len) {
                Some(frame) => {
                    got.frames += 1;
                    f(frame);
                }
                None => got.ignored += 1,
            }
        }
        Ok(got)
    }

    /// Write `frames` (at most [`BATCH`]) in one call; returns how many the kernel took
    /// (fewer when the transmit queue is full: `Ok(0)` then, not an error).
    pub fn send(&mut self, frames: &[&Frame]) -> io::Result<usize> {
        let n = frames.len().min(BATCH);
        if n == 0 {
            return Ok(0);
        }
        for (buf, f) in self.tx_bufs.iter_mut().zip(frames) {
            encode(f, buf);
        }
        let iovs: [[IoSlice<'_>; 1]; BATCH] = self.tx_bufs.each_ref().map(|b| [IoSlice::new(b)]);
        let addrs = [None::<()>; BATCH];
        match socket::sendmmsg(
            self.sock.as_raw_fd(),
            &mut self.tx_headers,
            iovs[..n].iter(),
            &addrs[..n],
            [],
            MsgFlags::MSG_DONTWAIT,
        ) {
            Ok(r) => Ok(r.count()),
            Err(nix::errno::Errno::EAGAIN | nix::errno::Errno::ENOBUFS) => Ok(0),
            Err(e) => Err(e.into()),
        }
    }
}

/// A `struct can_frame` from the kernel as a data frame; `None` for remote and error
/// frames and anything of the wrong size.
fn decode(buf: &[u8; CAN_MTU], len: usize) -> Option<Frame> {
    if len != CAN_MTU {
        return None;
    }
    let raw = u32::from_ne_bytes([buf[0], buf[1], buf[2], buf[3]]);
    if raw & (CAN_RTR_FLAG | CAN_ERR_FLAG) != 0 {
        return None;
    }
    let dlc = usize::from(buf[4]);
    if dlc > 8 {
        return None;
    }
    let id = if raw & CAN_EFF_FLAG != 0 {
        Id::Extended(ExtendedId::new(raw & CAN_EFF_MASK)?)
    } else {
        Id::Standard(StandardId::new((raw & CAN_SFF_MASK) as u16)?)
    };
    Frame::new(id, &buf[8..8 + dlc])
}

fn encode(f: &Frame, buf: &mut [u8; CAN_MTU]) {
    let raw = match f.id() {
        Id::Standard(s) => u32::from(s.as_raw()),
        Id::Extended(e) => e.as_raw() | CAN_EFF_FLAG,
    };
    *buf = [0; CAN_MTU];
    buf[..4].copy_from_slice(&raw.to_ne_bytes());
    let data = f.data();
    buf[4] = data.len() as u8;
    buf[8..8 + data.len()].copy_from_slice(data);
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_frame_survives_the_kernel_layout_both_ways() {
        for (id, data) in [
            (
                Id::Standard(StandardId::new(0x80).unwrap()),
                &[1u8, 2, 3, 4, 5, 6, 7, 8][..],
            ),
            (Id::Standard(StandardId::new(0x7FF).unwrap()), &[][..]),
            (
                Id::Extended(ExtendedId::new(0x1FFF_FFF0).unwrap()),
                &[9u8][..],
            ),
        ] {
            let f = Frame::new(id, data).unwrap();
            let mut buf = [0xAA; CAN_MTU];
            encode(&f, &mut buf);
            assert_eq!(buf[5..8], [0, 0, 0], "padding zeroed");
            let back = decode(&buf, CAN_MTU).unwrap();
            assert_eq!((back.id(), back.data()), (f.id(), f.data()));
        }
    }

    #[test]
    fn remote_error_oversized_and_short_frames_are_not_data() {
        let f = Frame::new(StandardId::new(0x10).unwrap(), &[1]).unwrap();
        let mut buf = [0; CAN_MTU];
        encode(&f, &mut buf);
        let mut remote = buf;
        remote[3] |= 0x40;
        assert!(decode(&remote, CAN_MTU).is_none());
        let mut error = buf;
        error[3] |= 0x20;
        assert!(decode(&error, CAN_MTU).is_none());
        let mut long = buf;
        long[4] = 9;
        assert!(decode(&long, CAN_MTU).is_none());
        assert!(decode(&buf, 72).is_none(), "a CAN FD frame's size");
        assert!(decode(&buf, CAN_MTU).is_some());
    }

    #[test]
    fn filters_match_exactly_one_id_and_format_and_no_remote_frames() {
        assert_eq!(
            filter_for((0x80, false)),
            (0x80, 0x7FF | CAN_EFF_FLAG | CAN_RTR_FLAG)
        );
        assert_eq!(
            filter_for((0x1FFF_FFF0, true)),
            (
                0x1FFF_FFF0 | CAN_EFF_FLAG,
                CAN_EFF_MASK | CAN_EFF_FLAG | CAN_RTR_FLAG
            )
        );
        assert_eq!(filters([(0x80, false), (0x90, false)].into_iter()).len(), 2);
    }

    #[test]
    fn the_vcu_takes_what_the_dbc_lists_it_as_a_receiver_of() {
        let ids = receive_ids(Network::Vehicle, |m| {
            m.receivers.contains(&dbc::NodeId::Vcu)
        });
        let named: Vec<&str> = Network::Vehicle
            .info()
            .messages
            .iter()
            .filter(|m| ids.contains(&(m.id, m.extended)))
            .map(|m| m.name)
            .collect();
        assert!(
            named.contains(&"SNS_Pedal") && named.contains(&"HCU_Status"),
            "{named:?}"
        );
        assert!(!named.contains(&"VCU_BrakeCmd"), "not its own");
    }
}
