//! Real-time scheduling of the EGM answering thread.
//!
//! The controller expects an answer within its cycle (4 ms); on a loaded sensor computer a
//! time-shared thread can wait longer than that for the CPU. Under `SCHED_FIFO` the thread runs
//! as soon as its datagram arrives, ahead of every time-shared thread. It blocks in `recv`
//! between messages, so it cannot starve the machine.

/// Whether the answering thread got the real-time policy it was asked for
/// ([`super::EgmConfig::realtime_priority`]).
#[derive(Debug, Clone, PartialEq, Eq, serde::Serialize)]
#[serde(tag = "status", rename_all = "snake_case")]
pub enum RealtimeStatus {
    /// Not asked for: the thread runs under the default time-shared policy.
    NotRequested,
    /// The thread runs under `SCHED_FIFO` at `priority` (read back from the OS).
    Granted { priority: u8 },
    /// Asked for and refused by the OS: the thread runs time-shared. `reason` says why
    /// and how to grant it.
    Refused { priority: u8, reason: String },
}

/// `time-shared`, `SCHED_FIFO 80`, or `time-shared (<why the request was refused>)`.
impl std::fmt::Display for RealtimeStatus {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            RealtimeStatus::NotRequested => write!(f, "time-shared"),
            RealtimeStatus::Granted { priority } => write!(f, "SCHED_FIFO {priority}"),
            RealtimeStatus::Refused { reason, .. } => write!(f, "time-shared ({reason})"),
        }
    }
}

/// The priorities `SCHED_FIFO` accepts on Linux.
pub(super) const PRIORITIES: std::ops::RangeInclusive<u8> = 1..=99;

/// Puts the calling thread under `SCHED_FIFO` at `priority` (when asked) and reports the
/// outcome.
pub(super) fn apply(priority: Option<u8>) -> RealtimeStatus {
    let Some(priority) = priority else {
        return RealtimeStatus::NotRequested;
    };
    match request_fifo(priority) {
        Ok(()) => RealtimeStatus::Granted { priority },
        Err(reason) => RealtimeStatus::Refused { priority, reason },
    }
}

#[cfg(target_os = "linux")]
fn request_fifo(priority: u8) -> Result<(), String> {
    let param = libc::sched_param {
        sched_priority: i32::from(priority),
    };
    // SAFETY: `pthread_self` names the calling thread, which is alive; `param` is a valid
    // `sched_param` for the duration of the call.
    let rc = unsafe { libc::pthread_setschedparam(libc::pthread_self(), libc::SCHED_FIFO, &param) };
    if rc != 0 {
        let error = std::io::Error::from_raw_os_error(rc);
        let hint = if rc == libc::EPERM {
            " (the process needs CAP_SYS_NICE, e.g. `sudo setcap cap_sys_nice+ep <binary>`, \
             or an rtprio limit of at least this priority in /etc/security/limits.conf)"
        } else {
            ""
        };
        return Err(format!("SCHED_FIFO priority {priority}: {error}{hint}"));
    }
    let (policy, actual) = current_policy();
    if policy != libc::SCHED_FIFO || actual != i32::from(priority) {
        return Err(format!(
            "SCHED_FIFO priority {priority} was accepted but the thread reports policy \
             {policy} at priority {actual}"
        ));
    }
    Ok(())
}

/// The calling thread's scheduling policy and priority, as the OS reports them.
#[cfg(target_os = "linux")]
pub(super) fn current_policy() -> (i32, i32) {
    let mut policy = 0;
    let mut param = libc::sched_param { sched_priority: 0 };
    // SAFETY: as in `request_fifo`; both out-pointers are valid for writes.
    let rc = unsafe { libc::pthread_getschedparam(libc::pthread_self(), &mut policy, &mut param) };
    if rc != 0 {
        return (-1, -1);
    }
    (policy, param.sched_priority)
}

#[cfg(not(target_os = "linux"))]
fn request_fifo(priority: u8) -> Result<(), String> {
    Err(format!(
        "SCHED_FIFO priority {priority}: real-time scheduling is only requested on Linux"
    ))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn nothing_requested_changes_nothing() {
        assert_eq!(apply(None), RealtimeStatus::NotRequested);
        assert_eq!(RealtimeStatus::NotRequested.to_string(), "time-shared");
        assert_eq!(
            RealtimeStatus::Granted { priority: 80 }.to_string(),
            "SCHED_FIFO 80"
        );
    }

    /// Run on a thread of its own, which is then dropped with its policy.
    #[cfg(target_os = "linux")]
    #[test]
    fn fifo_is_granted_and_read_back_or_refused_with_a_reason() {
        let (status, after) = std::thread::spawn(|| (apply(Some(7)), current_policy()))
            .join()
            .unwrap();
        match status {
            RealtimeStatus::Granted { priority } => {
                assert_eq!(priority, 7);
                assert_eq!(after, (libc::SCHED_FIFO, 7));
            }
            RealtimeStatus::Refused { priority, reason } => {
                assert_eq!(priority, 7);
                assert!(reason.contains("SCHED_FIFO priority 7"), "{reason}");
                assert_ne!(after.0, libc::SCHED_FIFO, "refused, yet running under FIFO");
                eprintln!("SCHED_FIFO not available here: {reason}");
            }
            RealtimeStatus::NotRequested => panic!("a request was made"),
        }
    }
}
