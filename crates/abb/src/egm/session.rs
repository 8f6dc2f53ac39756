//! Sensor-side EGM session bookkeeping from the controller's header `seqno` and `tm`.
//!
//! Pure logic (no sockets) so that it is unit-tested and fuzzed directly.

use super::proto;

/// What to do with one decoded `EgmRobot`.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum SessionVerdict {
    /// Answer it. `event` says whether this message started a session or broke continuity.
    Accept { event: SessionEvent },
    /// Do not answer: the seqno or tm went backwards (a stale or reordered datagram).
    Reject { reason: RejectReason },
}

#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum SessionEvent {
    /// In sequence (or a tolerated repeat/skip).
    Continue,
    /// seqno 0, or the first message seen: a new session.
    NewSession,
    /// Accepted, but continuity was broken (too many repeats or skips, or a tm gap above the
    /// limit): the link must be treated as lost once.
    Discontinuity,
}

#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum RejectReason {
    DecreasingSeqno { last: u32, got: u32 },
    DecreasingTm { last: u32, got: u32 },
}

/// Tracks the controller's sequence numbers and clock.
#[derive(Debug, Clone)]
pub struct SessionTracker {
    last_seqno: Option<u32>,
    last_tm: Option<u32>,
    consecutive_repeats: u32,
    /// Repeated seqnos tolerated in a row.
    pub max_repeats: u32,
    /// Missing seqnos tolerated between two messages.
    pub max_skip: u32,
    /// Largest accepted gap in `tm` (ms) between two messages.
    pub max_tm_gap_ms: u32,
    /// Repeated seqnos seen (tolerated or not).
    pub repeated: u64,
    /// Seqnos skipped in total.
    pub skipped: u64,
}

impl SessionTracker {
    pub fn new(max_repeats: u32, max_skip: u32, max_tm_gap_ms: u32) -> Self {
        Self {
            last_seqno: None,
            last_tm: None,
            consecutive_repeats: 0,
            max_repeats,
            max_skip,
            max_tm_gap_ms,
            repeated: 0,
            skipped: 0,
        }
    }

    /// Forgets the session (the next message starts a new one).
    pub fn reset(&mut self) {
        self.last_seqno = None;
        self.last_tm = None;
        self.consecutive_repeats = 0;
    }

    pub fn last_seqno(&self) -> Option<u32> {
        self.last_seqno
    }

    /// Judges the header of one `EgmRobot` and, if accepted, records it.
    pub fn observe(&mut self, header: &proto::EgmHeader) -> SessionVerdict {
        let seqno = header.seqno.unwrap_or(0);
        let tm = header.tm;
        let accept = |event| SessionVerdict::Accept { event };
        let Some(last) = self.last_seqno else {
            self.start(seqno, tm);
            return accept(SessionEvent::NewSession);
        };
        // seqno 0 starts a new session; a repeat of the very first message (same tm) does not.
        if seqno == 0 && (last != 0 || (tm.is_some() && tm != self.last_tm)) {
            self.start(seqno, tm);
            return accept(SessionEvent::NewSession);
        }
        if seqno < last {
            return SessionVerdict::Reject {
                reason: RejectReason::DecreasingSeqno { last, got: seqno },
            };
        }
        let mut event = SessionEvent::Continue;
        if let (Some(last_tm), Some(tm)) = (self.last_tm, tm) {
            // tm is a u32 millisecond clock: compare with wrap-around.
            let delta = tm.wrapping_sub(last_tm);
            if delta > u32::MAX / 2 {
                return SessionVerdict::Reject {
                    reason: RejectReason::DecreasingTm {
                        last: last_tm,
                        got: tm,
                    },
                };
            }
            if delta > self.max_tm_gap_ms {
                event = SessionEvent::Discontinuity;
            }
        }
        if seqno == last {
            self.repeated += 1;
            self.consecutive_repeats += 1;
            if self.consecutive_repeats > self.max_repeats {
                event = SessionEvent::Discontinuity;
            }
        } else {
            self.consecutive_repeats = 0;
            let gap = seqno - last - 1;
            self.skipped += u64::from(gap);
            if gap > self.max_skip {
                event = SessionEvent::Discontinuity;
            }
        }
        self.last_seqno = Some(seqno);
        if tm.is_some() {
            self.last_tm = tm;
        }
        accept(event)
    }

    fn start(&mut self, seqno: u32, tm: Option<u32>) {
        self.last_seqno = Some(seqno);
        self.last_tm = tm;
        self.consecutive_repeats = 0;
    }
}

/// The controller states that gate commanding, from one `EgmRobot`.
#[derive(Debug, Clone, Copy, PartialEq, Eq, serde::Serialize)]
pub struct Readiness {
    pub motors_on: bool,
    pub mci_running: bool,
    /// RAPID RUNNING, or UNDEFINED (a known controller quirk).
    pub rapid_ok: bool,
}

impl Readiness {
    /// Missing state fields count as "not ready".
    pub fn of(msg: &proto::EgmRobot) -> Self {
        use proto::egm_mci_state::MciStateType;
        use proto::egm_motor_state::MotorStateType;
        use proto::egm_rapid_ctrl_exec_state::RapidCtrlExecStateType;
        Self {
            motors_on: msg
                .motor_state
                .as_ref()
                .is_some_and(|m| m.state == MotorStateType::MotorsOn as i32),
            mci_running: msg
                .mci_state
                .as_ref()
                .is_some_and(|m| m.state == MciStateType::MciRunning as i32),
            rapid_ok: msg.rapid_exec_state.as_ref().is_some_and(|r| {
                r.state == RapidCtrlExecStateType::RapidRunning as i32
                    || r.state == RapidCtrlExecStateType::RapidUndefined as i32
            }),
        }
    }

    pub fn ready(&self) -> bool {
        self.motors_on && self.mci_running && self.rapid_ok
    }

    /// Why the robot may not be commanded, for error messages.
    pub fn describe(&self) -> String {
        let mut why = Vec::new();
        if !self.motors_on {
            why.push("motors are not ON");
        }
        if !self.mci_running {
            why.push("the motion control interface is not RUNNING");
        }
        if !self.rapid_ok {
            why.push("RAPID is not RUNNING");
        }
        if why.is_empty() {
            "ready".into()
        } else {
            why.join(", ")
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn header(seqno: u32, tm: u32) -> proto::EgmHeader {
        proto::EgmHeader {
            seqno: Some(seqno),
            tm: Some(tm),
            mtype: Some(proto::egm_header::MessageType::MsgtypeData as i32),
        }
    }

    fn accept(event: SessionEvent) -> SessionVerdict {
        SessionVerdict::Accept { event }
    }

    #[test]
    fn in_order_messages_continue_and_zero_starts_a_session() {
        let mut s = SessionTracker::new(3, 5, 200);
        assert_eq!(s.observe(&header(0, 100)), accept(SessionEvent::NewSession));
        for i in 1..10 {
            assert_eq!(
                s.observe(&header(i, 100 + 4 * i)),
                accept(SessionEvent::Continue)
            );
        }
        assert_eq!(
            s.observe(&header(0, 5000)),
            accept(SessionEvent::NewSession)
        );
        assert_eq!(s.last_seqno(), Some(0));
        // A duplicate of the first message is a repeat, a fresh seqno 0 a new session.
        assert_eq!(s.observe(&header(0, 5000)), accept(SessionEvent::Continue));
        assert_eq!(
            s.observe(&header(0, 5004)),
            accept(SessionEvent::NewSession)
        );
    }

    #[test]
    fn decreasing_seqno_and_tm_are_rejected() {
        let mut s = SessionTracker::new(3, 5, 200);
        s.observe(&header(10, 1000));
        assert!(matches!(
            s.observe(&header(9, 1004)),
            SessionVerdict::Reject {
                reason: RejectReason::DecreasingSeqno { last: 10, got: 9 }
            }
        ));
        assert!(matches!(
            s.observe(&header(11, 990)),
            SessionVerdict::Reject {
                reason: RejectReason::DecreasingTm { .. }
            }
        ));
        // The rejected ones did not move the session on.
        assert_eq!(s.observe(&header(11, 1008)), accept(SessionEvent::Continue));
    }

    #[test]
    fn a_few_repeats_and_skips_are_tolerated_but_not_many() {
        let mut s = SessionTracker::new(2, 3, 200);
        s.observe(&header(1, 0));
        assert_eq!(s.observe(&header(1, 4)), accept(SessionEvent::Continue));
        assert_eq!(s.observe(&header(1, 8)), accept(SessionEvent::Continue));
        assert_eq!(
            s.observe(&header(1, 12)),
            accept(SessionEvent::Discontinuity)
        );
        assert_eq!(s.observe(&header(5, 16)), accept(SessionEvent::Continue));
        assert_eq!(
            s.observe(&header(20, 20)),
            accept(SessionEvent::Discontinuity)
        );
        assert_eq!(s.skipped, 3 + 14);
        assert_eq!(s.repeated, 3);
    }

    #[test]
    fn a_long_tm_gap_is_a_discontinuity_and_tm_wraps() {
        let mut s = SessionTracker::new(3, 5, 200);
        s.observe(&header(1, u32::MAX - 2));
        assert_eq!(s.observe(&header(2, 1)), accept(SessionEvent::Continue));
        assert_eq!(
            s.observe(&header(3, 500)),
            accept(SessionEvent::Discontinuity)
        );
    }
}
