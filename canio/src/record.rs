//! The bus recorder's socket and line format: what `candump -L` writes, taken in
//! batches.
//!
//! `candump` takes one frame per `select` and `recvmsg`: two system calls a frame, and a
//! wake-up for each when it keeps up. On a machine whose system calls are slow (User-Mode
//! Linux) that is the largest cost of a recorded lockstep run. The recorder takes every
//! frame queued on a socket in one `recvmmsg` (with the kernel's receive timestamp and
//! drop count, as candump does) and writes the lines `candump -L` writes, byte for byte,
//! so that every tool that reads candump logs (`canplayer`, `cantools`, `conformance`)
//! reads these.

use std::fmt::Write as _;
use std::io;
use std::os::fd::{AsFd, AsRawFd, BorrowedFd};

use nix::sys::socket::{self, MultiHeaders};
use nix::sys::time::TimeVal;
use socketcan::{CanFdSocket, Socket};

/// Frames taken per `recvmmsg`.
pub const BATCH: usize = 64;

/// `sizeof(struct canfd_frame)`; a classic frame is `CAN_MTU` bytes.
const CANFD_MTU: usize = 72;
const CAN_MTU: usize = 16;
const CAN_EFF_FLAG: u32 = 0x8000_0000;
const CAN_RTR_FLAG: u32 = 0x4000_0000;
const CAN_ERR_FLAG: u32 = 0x2000_0000;
const CAN_SFF_MASK: u32 = 0x0000_07FF;
const CAN_EFF_MASK: u32 = 0x1FFF_FFFF;

/// One received frame as the kernel laid it out: `struct can_frame` or
/// `struct canfd_frame`, `len` bytes of `buf`.
fn frame_text(buf: &[u8; CANFD_MTU], len: usize, out: &mut String) -> bool {
    if len != CAN_MTU && len != CANFD_MTU {
        return false;
    }
    let raw = u32::from_ne_bytes([buf[0], buf[1], buf[2], buf[3]]);
    // candump: error frames and extended IDs as 8 hex digits (with the error flag kept
    // for an error frame), standard IDs as 3.
    if raw & (CAN_ERR_FLAG | CAN_EFF_FLAG) != 0 {
        let id = if raw & CAN_ERR_FLAG != 0 {
            raw & (CAN_ERR_FLAG | CAN_EFF_MASK)
        } else {
            raw & CAN_EFF_MASK
        };
        let _ = write!(out, "{id:08X}");
    } else {
        let _ = write!(out, "{:03X}", raw & CAN_SFF_MASK);
    }
    let n = usize::from(buf[4]);
    if len == CANFD_MTU {
        if n > 64 {
            return false;
        }
        // `ID##F` and the data: F the flags nibble (BRS, ESI, FDF).
        let _ = write!(out, "##{:X}", buf[5] & 0x0F);
    } else {
        if n > 8 {
            return false;
        }
        out.push('#');
        if raw & CAN_RTR_FLAG != 0 {
            out.push('R');
            if n > 0 {
                let _ = write!(out, "{n:X}");
            }
            return true;
        }
    }
    for b in &buf[8..8 + n] {
        let _ = write!(out, "{b:02X}");
    }
    true
}

/// Append `candump -L`'s line for a frame received on `iface` at `ts`; false (nothing
/// appended) for what is not a CAN or CAN FD frame.
pub fn log_line(
    ts: TimeVal,
    iface: &str,
    buf: &[u8; CANFD_MTU],
    len: usize,
    out: &mut String,
) -> bool {
    let start = out.len();
    let _ = write!(out, "({:010}.{:06}) {iface} ", ts.tv_sec(), ts.tv_usec());
    if !frame_text(buf, len, out) {
        out.truncate(start);
        return false;
    }
    out.push('\n');
    true
}

/// What one receive call brought.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct Taken {
    /// Frames written out.
    pub frames: usize,
    /// Messages that were no CAN frame (not written).
    pub odd: usize,
    /// The kernel's count of frames dropped from this socket's queue since it was
    /// opened (`SO_RXQ_OVFL`), as of the newest frame taken.
    pub dropped_total: Option<u32>,
}

/// Receive headers with room for the timestamp and the drop count, made afresh after each
/// batch (as `raw::rx_headers`: nix's `recvmmsg` leaves a header's control length as the
/// kernel shrank it, and the drop count would then not fit).
fn headers() -> MultiHeaders<()> {
    MultiHeaders::preallocate(BATCH, Some(nix::cmsg_space!(TimeVal, u32)))
}

/// A recording socket on one interface: every frame, CAN FD too, with its receive time.
#[derive(Debug)]
pub struct RecordSocket {
    iface: String,
    sock: CanFdSocket,
    headers: MultiHeaders<()>,
    bufs: Box<[[u8; CANFD_MTU]; BATCH]>,
}

impl RecordSocket {
    /// Open `iface`, non-blocking, with kernel timestamps and the drop count; a receive
    /// buffer of `rcvbuf` bytes when given (forced past `rmem_max` when allowed).
    pub fn open(iface: &str, rcvbuf: Option<usize>) -> io::Result<RecordSocket> {
        let sock = CanFdSocket::open(iface)?;
        sock.set_nonblocking(true)?;
        let fd = sock.as_fd();
        socket::setsockopt(&fd, socket::sockopt::ReceiveTimestamp, &true)
            .map_err(io::Error::from)?;
        socket::setsockopt(&fd, socket::sockopt::RxqOvfl, &1).map_err(io::Error::from)?;
        if let Some(n) = rcvbuf {
            if socket::setsockopt(&fd, socket::sockopt::RcvBufForce, &n).is_err() {
                socket::setsockopt(&fd, socket::sockopt::RcvBuf, &n).map_err(io::Error::from)?;
            }
        }
        Ok(RecordSocket {
            iface: iface.to_string(),
            sock,
            headers: headers(),
            bufs: Box::new([[0; CANFD_MTU]; BATCH]),
        })
    }

    /// The interface.
    pub fn iface(&self) -> &str {
        &self.iface
    }

    /// The descriptor, to wait on.
    pub fn fd(&self) -> BorrowedFd<'_> {
        self.sock.as_fd()
    }

    /// Take up to [`BATCH`] queued frames without waiting, appending their lines to `out`.
    pub fn take(&mut self, out: &mut String) -> io::Result<Taken> {
        let mut got = Taken::default();
        let mut lens = [0usize; BATCH];
        let mut stamps = [TimeVal::new(0, 0); BATCH];
        let n = crate::raw::recv_batch(
            self.sock.as_raw_fd(),
            &mut self.headers,
            &mut self.bufs,
            &mut lens,
            |i, c| match c {
                socket::ControlMessageOwned::ScmTimestamp(tv) => stamps[i] = tv,
                socket::ControlMessageOwned::RxqOvfl(total) => got.dropped_total = Some(total),
                _ => {}
            },
        )?;
        if n > 0 {
            self.headers = headers();
        }
        for ((buf, &len), &ts) in self.bufs[..n].iter().zip(&lens[..n]).zip(&stamps[..n]) {
            if log_line(ts, &self.iface, buf, len, out) {
                got.frames += 1;
            } else {
                got.odd += 1;
            }
        }
        Ok(got)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn kernel(raw: u32, len: u8, flags: u8, data: &[u8], mtu: usize) -> ([u8; CANFD_MTU], usize) {
        let mut b = [0u8; CANFD_MTU];
        b[..4].copy_from_slice(&raw.to_ne_bytes());
        b[4] = len;
        b[5] = flags;
        b[8..8 + data.len()].copy_from_slice(data);
        (b, mtu)
    }

    fn line(raw: u32, len: u8, flags: u8, data: &[u8], mtu: usize) -> Option<String> {
        let (b, n) = kernel(raw, len, flags, data, mtu);
        let mut s = String::new();
        log_line(TimeVal::new(1_700_000_000, 42), "vcan0", &b, n, &mut s).then_some(s)
    }

    #[test]
    fn lines_are_candumps() {
        // The forms of can-utils' lib.c (sprint_canframe) as candump -L writes them.
        assert_eq!(
            line(
                0x080,
                8,
                0,
                &[0xDE, 0xAD, 0xBE, 0xEF, 0, 1, 2, 0xA0],
                CAN_MTU
            )
            .as_deref(),
            Some("(1700000000.000042) vcan0 080#DEADBEEF000102A0\n")
        );
        assert_eq!(
            line(0x7F0, 0, 0, &[], CAN_MTU).as_deref(),
            Some("(1700000000.000042) vcan0 7F0#\n")
        );
        assert_eq!(
            line(0x1234_5678 | CAN_EFF_FLAG, 2, 0, &[1, 2], CAN_MTU).as_deref(),
            Some("(1700000000.000042) vcan0 12345678#0102\n")
        );
        assert_eq!(
            line(0x123 | CAN_RTR_FLAG, 4, 0, &[], CAN_MTU).as_deref(),
            Some("(1700000000.000042) vcan0 123#R4\n")
        );
        assert_eq!(
            line(0x123 | CAN_RTR_FLAG, 0, 0, &[], CAN_MTU).as_deref(),
            Some("(1700000000.000042) vcan0 123#R\n")
        );
        assert_eq!(
            line(0x004 | CAN_ERR_FLAG, 8, 0, &[0; 8], CAN_MTU).as_deref(),
            Some("(1700000000.000042) vcan0 20000004#0000000000000000\n")
        );
        assert_eq!(
            line(0x123, 12, 0x01, &[0xAB; 12], CANFD_MTU).as_deref(),
            Some("(1700000000.000042) vcan0 123##1ABABABABABABABABABABABAB\n")
        );
    }

    #[test]
    fn what_is_no_frame_writes_nothing() {
        assert_eq!(line(0x080, 9, 0, &[], CAN_MTU), None);
        assert_eq!(line(0x080, 65, 0, &[], CANFD_MTU), None);
        assert_eq!(line(0x080, 0, 0, &[], 8), None);
    }
}
