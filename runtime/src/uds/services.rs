//! The services: one function per UDS service, each request's checks in the order ISO
//! 14229-1 gives its negative responses, on the [`Server`]'s state.

use super::*;

impl Server {
    pub(super) fn answer(&mut self, now: Instant, app: &dyn Diagnosed, req: &[u8]) -> Answer {
        let Some(&sid) = req.first() else {
            return Answer::Negative(nrc::INCORRECT_LENGTH);
        };
        let extended = self.session == Session::Extended;
        match sid {
            0x10 => self.session_control(req),
            0x3E => match req {
                [_, sub] if sub & 0x7F == 0 => positive_or_suppressed(*sub, vec![0x7E, 0x00]),
                [_, _] => Answer::Negative(nrc::SUB_FUNCTION_NOT_SUPPORTED),
                _ => Answer::Negative(nrc::INCORRECT_LENGTH),
            },
            0x11 => match req {
                [_, sub] if matches!(sub & 0x7F, 0x01 | 0x03) => {
                    self.reset_after_send = true;
                    tracing::warn!(
                        node = self.node.name(),
                        reset = sub & 0x7F,
                        "ECU reset requested"
                    );
                    positive_or_suppressed(*sub, vec![0x51, sub & 0x7F])
                }
                [_, _] => Answer::Negative(nrc::SUB_FUNCTION_NOT_SUPPORTED),
                _ => Answer::Negative(nrc::INCORRECT_LENGTH),
            },
            0x22 => self.read_data(app, req),
            0x27 => self.security_access(now, req),
            0x31 => self.routine_control(app, req),
            0x2F => self.io_control_request(app, req),
            0x2E => self.write_data(app, req),
            0x19 => self.read_dtc(req),
            0x14 => match req {
                [_, a, b, c] => {
                    let group = u32::from(*a) << 16 | u32::from(*b) << 8 | u32::from(*c);
                    let ok = self.memory.as_mut().is_some_and(|m| m.clear(group))
                        || (self.memory.is_none() && group == 0xFF_FFFF);
                    if ok {
                        tracing::info!(node = self.node.name(), group, "DTCs cleared");
                        Answer::Positive(vec![0x54])
                    } else {
                        Answer::Negative(nrc::REQUEST_OUT_OF_RANGE)
                    }
                }
                _ => Answer::Negative(nrc::INCORRECT_LENGTH),
            },
            0x28 => {
                let [_, sub, kind] = req else {
                    return Answer::Negative(if req.len() >= 2 && !extended {
                        nrc::SERVICE_NOT_SUPPORTED_IN_SESSION
                    } else {
                        nrc::INCORRECT_LENGTH
                    });
                };
                if !extended {
                    return Answer::Negative(nrc::SERVICE_NOT_SUPPORTED_IN_SESSION);
                }
                let control = sub & 0x7F;
                if control > 0x03 {
                    return Answer::Negative(nrc::SUB_FUNCTION_NOT_SUPPORTED);
                }
                if !matches!(kind & 0x03, 0x01 | 0x03) || kind & 0xF0 != 0 {
                    return Answer::Negative(nrc::REQUEST_OUT_OF_RANGE);
                }
                self.comm = Comm {
                    rx: control & 0x02 == 0,
                    tx: control & 0x01 == 0,
                };
                tracing::warn!(
                    node = self.node.name(),
                    rx = self.comm.rx,
                    tx = self.comm.tx,
                    "communication control"
                );
                positive_or_suppressed(*sub, vec![0x68, control])
            }
            0x85 => match req {
                [_, sub, ..] if !extended => {
                    let _ = sub;
                    Answer::Negative(nrc::SERVICE_NOT_SUPPORTED_IN_SESSION)
                }
                [_, sub] if matches!(sub & 0x7F, 0x01 | 0x02) => {
                    self.dtc_setting = sub & 0x7F == 0x01;
                    positive_or_suppressed(*sub, vec![0xC5, sub & 0x7F])
                }
                [_, _] => Answer::Negative(nrc::SUB_FUNCTION_NOT_SUPPORTED),
                _ => Answer::Negative(nrc::INCORRECT_LENGTH),
            },
            _ => {
                let _ = now;
                Answer::Negative(nrc::SERVICE_NOT_SUPPORTED)
            }
        }
    }

    fn security_access(&mut self, now: Instant, req: &[u8]) -> Answer {
        let Some(&sub) = req.get(1) else {
            return Answer::Negative(nrc::INCORRECT_LENGTH);
        };
        if self.session != Session::Extended {
            return Answer::Negative(nrc::SERVICE_NOT_SUPPORTED_IN_SESSION);
        }
        let outcome = match (sub & 0x7F, &req[2..]) {
            (0x01, []) => self.security.request_seed(now),
            (0x02, key) if key.len() == 16 => self.security.send_key(now, key),
            (0x01 | 0x02, _) => return Answer::Negative(nrc::INCORRECT_LENGTH),
            _ => return Answer::Negative(nrc::SUB_FUNCTION_NOT_SUPPORTED),
        };
        match outcome {
            Outcome::Seed(seed) => {
                let mut b = vec![0x67, 0x01];
                b.extend_from_slice(&seed);
                positive_or_suppressed(sub, b)
            }
            Outcome::Unlocked => {
                tracing::info!(node = self.node.name(), "security access granted");
                positive_or_suppressed(sub, vec![0x67, 0x02])
            }
            Outcome::Refused(code) => Answer::Negative(code),
        }
    }

    fn routine_control(&mut self, app: &dyn Diagnosed, req: &[u8]) -> Answer {
        let [_, sub, hi, lo, args @ ..] = req else {
            return Answer::Negative(nrc::INCORRECT_LENGTH);
        };
        let id = u16::from_be_bytes([*hi, *lo]);
        if !app.routines().iter().any(|r| r.id == id) {
            return Answer::Negative(nrc::REQUEST_OUT_OF_RANGE);
        }
        match sub & 0x7F {
            0x01 => {
                if self.session != Session::Extended {
                    return Answer::Negative(nrc::SUB_FUNCTION_NOT_SUPPORTED_IN_SESSION);
                }
                self.start_routine = Some((id, args.to_vec()));
                Answer::Pending
            }
            0x03 => match app.routine_result(id) {
                Some(Ok(record)) => {
                    let mut b = vec![0x71, 0x03, *hi, *lo];
                    b.extend_from_slice(&record);
                    positive_or_suppressed(*sub, b)
                }
                Some(Err(code)) => Answer::Negative(code),
                None => Answer::Negative(nrc::REQUEST_SEQUENCE_ERROR),
            },
            _ => Answer::Negative(nrc::SUB_FUNCTION_NOT_SUPPORTED),
        }
    }

    fn io_control_request(&mut self, app: &dyn Diagnosed, req: &[u8]) -> Answer {
        let [_, hi, lo, option, state @ ..] = req else {
            return Answer::Negative(nrc::INCORRECT_LENGTH);
        };
        let id = u16::from_be_bytes([*hi, *lo]);
        let Some(io) = app.io_controls().iter().find(|c| c.id == id) else {
            return Answer::Negative(nrc::REQUEST_OUT_OF_RANGE);
        };
        if self.session != Session::Extended {
            return Answer::Negative(nrc::SERVICE_NOT_SUPPORTED_IN_SESSION);
        }
        match (*option, state.len()) {
            (0x00, 0) => {}
            (0x03, n) if n == usize::from(io.state_len) => {}
            (0x00 | 0x03, _) => return Answer::Negative(nrc::INCORRECT_LENGTH),
            _ => return Answer::Negative(nrc::REQUEST_OUT_OF_RANGE),
        }
        if !self.security.unlocked() {
            return Answer::Negative(nrc::SECURITY_ACCESS_DENIED);
        }
        self.io_control = Some((id, *option, state.to_vec()));
        Answer::Deferred
    }

    fn write_data(&mut self, app: &dyn Diagnosed, req: &[u8]) -> Answer {
        let (Some(hi), Some(lo)) = (req.get(1), req.get(2)) else {
            return Answer::Negative(nrc::INCORRECT_LENGTH);
        };
        let id = u16::from_be_bytes([*hi, *lo]);
        let fields = app.calibration_fields();
        let Some(field) = id
            .checked_sub(CALIBRATION_DIDS)
            .and_then(|k| fields.get(usize::from(k)))
        else {
            return Answer::Negative(nrc::REQUEST_OUT_OF_RANGE);
        };
        if self.session != Session::Extended {
            return Answer::Negative(nrc::SERVICE_NOT_SUPPORTED_IN_SESSION);
        }
        let Ok(raw) = <[u8; 4]>::try_from(&req[3..]) else {
            return Answer::Negative(nrc::INCORRECT_LENGTH);
        };
        if !self.security.unlocked() {
            return Answer::Negative(nrc::SECURITY_ACCESS_DENIED);
        }
        let value = f64::from(f32::from_be_bytes(raw));
        if !value.is_finite() || !field.range.contains(value) {
            return Answer::Negative(nrc::REQUEST_OUT_OF_RANGE);
        }
        if let Err(why) = app.check_calibration(field.name, value) {
            tracing::info!(
                node = self.node.name(),
                field = field.name,
                value,
                why,
                "calibration refused"
            );
            return Answer::Negative(nrc::REQUEST_OUT_OF_RANGE);
        }
        tracing::warn!(
            node = self.node.name(),
            field = field.name,
            value,
            "calibration written"
        );
        self.calibrate = Some((field.name, value));
        Answer::Positive(vec![0x6E, *hi, *lo])
    }

    fn session_control(&mut self, req: &[u8]) -> Answer {
        let [_, sub] = req else {
            return Answer::Negative(nrc::INCORRECT_LENGTH);
        };
        let session = match sub & 0x7F {
            0x01 => Session::Default,
            0x03 => Session::Extended,
            _ => return Answer::Negative(nrc::SUB_FUNCTION_NOT_SUPPORTED),
        };
        if session == Session::Default {
            self.end_session();
        }
        if self.session != session {
            tracing::info!(node = self.node.name(), session = ?session, "diagnostic session");
        }
        self.session = session;
        let p2 = (P2.as_micros() / 1000) as u16;
        let p2_star = (P2_STAR.as_micros() / 10_000) as u16;
        let mut b = vec![0x50, session.number()];
        b.extend_from_slice(&p2.to_be_bytes());
        b.extend_from_slice(&p2_star.to_be_bytes());
        positive_or_suppressed(*sub, b)
    }

    fn read_data(&self, app: &dyn Diagnosed, req: &[u8]) -> Answer {
        let ids = &req[1..];
        if ids.is_empty() || !ids.len().is_multiple_of(2) || ids.len() / 2 > MAX_DIDS {
            return Answer::Negative(nrc::INCORRECT_LENGTH);
        }
        let mut out = vec![0x62];
        let mut any = false;
        for pair in ids.chunks_exact(2) {
            let id = u16::from_be_bytes([pair[0], pair[1]]);
            let calibration = id
                .checked_sub(CALIBRATION_DIDS)
                .and_then(|k| app.calibration_fields().get(usize::from(k)))
                .and_then(|f| app.calibration(f.name));
            if let Some(ident) = self.identification(id) {
                out.extend_from_slice(pair);
                out.extend_from_slice(&ident);
                any = true;
            } else if let Some(v) = calibration {
                out.extend_from_slice(pair);
                out.extend_from_slice(&(v as f32).to_be_bytes());
                any = true;
            } else {
                let at = out.len();
                out.extend_from_slice(pair);
                if app.read(id, &mut out) {
                    any = true;
                } else {
                    out.truncate(at);
                }
            }
        }
        if any {
            Answer::Positive(out)
        } else {
            Answer::Negative(nrc::REQUEST_OUT_OF_RANGE)
        }
    }

    /// The identification DIDs every ECU has.
    fn identification(&self, id: u16) -> Option<Vec<u8>> {
        let node = self.node.name();
        Some(match id {
            0xF190 => VIN.as_bytes().to_vec(),
            0xF18C => format!("EHB-{node}-0001").into_bytes(),
            0xF187 => format!("EHB-{node}-01").into_bytes(),
            0xF195 => env!("CARGO_PKG_VERSION").as_bytes().to_vec(),
            0xF186 => vec![self.session.number()],
            _ => return None,
        })
    }

    fn read_dtc(&self, req: &[u8]) -> Answer {
        let Some(&sub) = req.get(1) else {
            return Answer::Negative(nrc::INCORRECT_LENGTH);
        };
        let empty = FaultMemory::new(&[], &[]);
        let mem = self.memory.as_ref().unwrap_or(&empty);
        let s = sub & 0x7F;
        match (s, &req[2..]) {
            (0x01 | 0x02, [mask]) => {
                let hits = mem
                    .entries
                    .iter()
                    .filter(|e| e.status & mask & STATUS_AVAILABILITY != 0);
                if s == 0x01 {
                    let n = hits.count() as u16;
                    let mut b = vec![0x59, 0x01, STATUS_AVAILABILITY, 0x01];
                    b.extend_from_slice(&n.to_be_bytes());
                    positive_or_suppressed(sub, b)
                } else {
                    let mut b = vec![0x59, 0x02, STATUS_AVAILABILITY];
                    for e in hits {
                        b.extend_from_slice(&e.info.dtc.bytes());
                        b.push(e.status);
                    }
                    positive_or_suppressed(sub, b)
                }
            }
            (0x0A, []) => {
                let mut b = vec![0x59, 0x0A, STATUS_AVAILABILITY];
                for e in &mem.entries {
                    b.extend_from_slice(&e.info.dtc.bytes());
                    b.push(e.status);
                }
                positive_or_suppressed(sub, b)
            }
            (0x04 | 0x06, [a, b, c, record]) => {
                let dtc = Dtc::from_bytes([*a, *b, *c]);
                let Some(e) = mem.entries.iter().find(|e| e.info.dtc == dtc) else {
                    return Answer::Negative(nrc::REQUEST_OUT_OF_RANGE);
                };
                let mut out = vec![0x59, s, *a, *b, *c, e.status];
                if s == 0x04 {
                    let wanted: &[usize] = match record {
                        0x01 => &[0],
                        0x02 => &[1],
                        0xFF => &[0, 1],
                        _ => return Answer::Negative(nrc::REQUEST_OUT_OF_RANGE),
                    };
                    for &k in wanted {
                        if let Some(snap) = e.snapshots[k] {
                            out.push(k as u8 + 1);
                            snap.encode(&mut out);
                        }
                    }
                } else {
                    match record {
                        0x01 => out.extend_from_slice(&[0x01, e.occurrences]),
                        0x02 => out.extend_from_slice(&[0x02, e.ageing]),
                        0xFF => out.extend_from_slice(&[0x01, e.occurrences, 0x02, e.ageing]),
                        _ => return Answer::Negative(nrc::REQUEST_OUT_OF_RANGE),
                    }
                }
                positive_or_suppressed(sub, out)
            }
            (0x01 | 0x02 | 0x0A | 0x04 | 0x06, _) => Answer::Negative(nrc::INCORRECT_LENGTH),
            _ => Answer::Negative(nrc::SUB_FUNCTION_NOT_SUPPORTED),
        }
    }
}

pub(super) enum Answer {
    Positive(Vec<u8>),
    Suppressed,
    Negative(u8),
    /// 0x78 responsePending now, the final answer later.
    Pending,
    /// Answered once the ECU has acted, within P2 (no 0x78).
    Deferred,
}

/// The positive response, or none when the sub-function's suppressPosRsp bit is set.
fn positive_or_suppressed(sub: u8, bytes: Vec<u8>) -> Answer {
    if sub & 0x80 != 0 {
        Answer::Suppressed
    } else {
        Answer::Positive(bytes)
    }
}
