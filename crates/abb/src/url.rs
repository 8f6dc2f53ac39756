//! Robot URLs: `rapid://host:port` and `egm://bind_addr:port[?realtime=PRIORITY]`.

use crate::egm::{EgmConfig, EgmMonitor, EgmRobot};
use crate::rapid::{RapidClientConfig, RapidRobot};
use activetouch_devices::{DeviceError, Robot};

/// A parsed robot URL.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum RobotUrl {
    /// `rapid://host[:port]` — the RAPID socket server (default port 5000).
    Rapid { addr: String },
    /// `egm://bind_addr[:port][?realtime=PRIORITY]` — bind this local UDP address and wait
    /// for the controller's `EgmRobot` messages (default port 6510); `realtime` runs the
    /// answering thread under `SCHED_FIFO` at that priority (1–99,
    /// [`EgmConfig::realtime_priority`]).
    Egm {
        bind: String,
        realtime_priority: Option<u8>,
    },
}

impl RobotUrl {
    pub fn parse(url: &str) -> Result<Self, DeviceError> {
        let bad = |reason: String| DeviceError::InvalidArgument {
            command: "robot url".into(),
            reason,
        };
        let (scheme, rest) = url.split_once("://").ok_or_else(|| {
            bad(format!(
                "`{url}` is not of the form rapid://host:port or egm://addr:port"
            ))
        })?;
        let (rest, query) = match rest.split_once('?') {
            Some((rest, query)) => (rest, Some(query)),
            None => (rest, None),
        };
        let rest = rest.trim_end_matches('/');
        if rest.is_empty() || rest.contains('/') {
            return Err(bad(format!(
                "`{url}`: expected only host:port after `{scheme}://`"
            )));
        }
        let with_port = |default: u16| {
            let port = match rest.rsplit_once(':') {
                // `[::1]:5000` or `host:5000`; a bare IPv6 `[::1]` has no port.
                Some((_, p)) if !rest.ends_with(']') && !p.is_empty() => {
                    p.bytes().all(|b| b.is_ascii_digit()).then_some(p)
                }
                _ => None,
            };
            match port {
                Some(p) if p.parse::<u16>().is_err() => Err(bad(format!(
                    "`{url}`: port {p} is out of range (a port is 1–65535)"
                ))),
                Some(_) => Ok(rest.to_string()),
                None => Ok(format!("{rest}:{default}")),
            }
        };
        let mut realtime_priority = None;
        for pair in query.into_iter().flat_map(|q| q.split('&')) {
            match (scheme, pair.split_once('=')) {
                ("egm", Some(("realtime", value))) => {
                    let priority = value
                        .parse::<u8>()
                        .ok()
                        .filter(|p| (1..=99).contains(p))
                        .ok_or_else(|| {
                            bad(format!(
                                "`{url}`: realtime={value} is not a SCHED_FIFO priority (1–99)"
                            ))
                        })?;
                    realtime_priority = Some(priority);
                }
                ("egm", _) => {
                    return Err(bad(format!(
                        "`{url}`: unknown option `{pair}` (egm:// takes realtime=PRIORITY)"
                    )))
                }
                _ => {
                    return Err(bad(format!(
                        "`{url}`: {scheme}:// takes no options after `?`"
                    )))
                }
            }
        }
        match scheme {
            "rapid" => Ok(RobotUrl::Rapid {
                addr: with_port(5000)?,
            }),
            "egm" => Ok(RobotUrl::Egm {
                bind: with_port(6510)?,
                realtime_priority,
            }),
            other => Err(bad(format!(
                "unknown robot scheme `{other}` in `{url}` (expected rapid:// or egm://)"
            ))),
        }
    }
}

/// Connects the robot named by `url` with default settings:
///
/// - `rapid://127.0.0.1:5000` → [`RapidRobot`] with the lab defaults (identity TCP and work
///   object, 20 mm/s, 20 deg/s, fine points);
/// - `egm://0.0.0.0:6510` → [`EgmRobot`] bound there, answering the controller from its own
///   thread (the first `pose()` waits for the controller's first message); with
///   `?realtime=80` that thread asks for `SCHED_FIFO` priority 80 (a refusal is logged and the
///   robot runs time-shared).
///
/// Wrap the result in `activetouch_devices::SafeRobot` before commanding it.
pub fn connect_robot_url(url: &str) -> Result<Box<dyn Robot + Send>, DeviceError> {
    Ok(connect_robot_url_with_monitor(url)?.0)
}

/// As [`connect_robot_url`], with an [`EgmMonitor`] on the EGM link (`None` for RAPID), so
/// that a run log can report the link's counters, latency and scheduling at the end.
pub fn connect_robot_url_with_monitor(
    url: &str,
) -> Result<(Box<dyn Robot + Send>, Option<EgmMonitor>), DeviceError> {
    match RobotUrl::parse(url)? {
        RobotUrl::Rapid { addr } => Ok((
            Box::new(RapidRobot::connect(
                addr.as_str(),
                RapidClientConfig::default(),
            )?),
            None,
        )),
        RobotUrl::Egm {
            bind,
            realtime_priority,
        } => {
            let robot = EgmRobot::bind(
                bind.as_str(),
                EgmConfig {
                    realtime_priority,
                    ..EgmConfig::default()
                },
            )?;
            let monitor = robot.client().monitor();
            Ok((Box::new(robot), Some(monitor)))
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_port_out_of_range_is_named() {
        let error = RobotUrl::parse("rapid://127.0.0.1:99999").unwrap_err();
        assert!(
            error.to_string().contains("port 99999 is out of range"),
            "{error}"
        );
        assert!(RobotUrl::parse("egm://0.0.0.0:70000").is_err());
    }

    #[test]
    fn parses_both_schemes_with_default_ports() {
        assert_eq!(
            RobotUrl::parse("rapid://127.0.0.1:5000").unwrap(),
            RobotUrl::Rapid {
                addr: "127.0.0.1:5000".into()
            }
        );
        assert_eq!(
            RobotUrl::parse("rapid://192.168.125.1").unwrap(),
            RobotUrl::Rapid {
                addr: "192.168.125.1:5000".into()
            }
        );
        assert_eq!(
            RobotUrl::parse("egm://0.0.0.0:6511/").unwrap(),
            RobotUrl::Egm {
                bind: "0.0.0.0:6511".into(),
                realtime_priority: None,
            }
        );
        assert_eq!(
            RobotUrl::parse("egm://[::1]").unwrap(),
            RobotUrl::Egm {
                bind: "[::1]:6510".into(),
                realtime_priority: None,
            }
        );
        assert!(RobotUrl::parse("sim").is_err());
        assert!(RobotUrl::parse("ftp://x:1").is_err());
        assert!(RobotUrl::parse("rapid://").is_err());
    }

    #[test]
    fn egm_takes_a_realtime_priority_and_nothing_else() {
        assert_eq!(
            RobotUrl::parse("egm://0.0.0.0?realtime=80").unwrap(),
            RobotUrl::Egm {
                bind: "0.0.0.0:6510".into(),
                realtime_priority: Some(80),
            }
        );
        assert_eq!(
            RobotUrl::parse("egm://0.0.0.0:6511/?realtime=1").unwrap(),
            RobotUrl::Egm {
                bind: "0.0.0.0:6511".into(),
                realtime_priority: Some(1),
            }
        );
        let refused = |url: &str, says: &str| {
            let e = RobotUrl::parse(url).unwrap_err().to_string();
            assert!(e.contains(says), "{url}: {e}");
        };
        for bad in ["0", "100", "high", "", "-5"] {
            refused(
                &format!("egm://0.0.0.0?realtime={bad}"),
                "is not a SCHED_FIFO priority",
            );
        }
        refused("egm://0.0.0.0?rt=80", "unknown option `rt=80`");
        refused("egm://0.0.0.0?realtime", "unknown option `realtime`");
        refused("rapid://10.0.0.1?realtime=80", "rapid:// takes no options");
    }
}
