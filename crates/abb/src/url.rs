//! Robot URLs: `rapid://host:port` and `egm://bind_addr:port`.

use crate::egm::{EgmConfig, EgmRobot};
use crate::rapid::{RapidClientConfig, RapidRobot};
use activetouch_devices::{DeviceError, Robot};

/// A parsed robot URL.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum RobotUrl {
    /// `rapid://host[:port]` — the RAPID socket server (default port 5000).
    Rapid { addr: String },
    /// `egm://bind_addr[:port]` — bind this local UDP address and wait for the controller's
    /// `EgmRobot` messages (default port 6510).
    Egm { bind: String },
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
        let rest = rest.trim_end_matches('/');
        if rest.is_empty() || rest.contains('/') || rest.contains('?') {
            return Err(bad(format!(
                "`{url}`: expected only host:port after `{scheme}://`"
            )));
        }
        let with_port = |default: u16| {
            let has_port = match rest.rsplit_once(':') {
                // `[::1]:5000` or `host:5000`; a bare IPv6 `[::1]` has no port.
                Some((_, p)) => !rest.ends_with(']') && p.parse::<u16>().is_ok(),
                None => false,
            };
            if has_port {
                rest.to_string()
            } else {
                format!("{rest}:{default}")
            }
        };
        match scheme {
            "rapid" => Ok(RobotUrl::Rapid {
                addr: with_port(5000),
            }),
            "egm" => Ok(RobotUrl::Egm {
                bind: with_port(6510),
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
///   thread (the first `pose()` waits for the controller's first message).
///
/// Wrap the result in `activetouch_devices::SafeRobot` before commanding it.
pub fn connect_robot_url(url: &str) -> Result<Box<dyn Robot + Send>, DeviceError> {
    match RobotUrl::parse(url)? {
        RobotUrl::Rapid { addr } => Ok(Box::new(RapidRobot::connect(
            addr.as_str(),
            RapidClientConfig::default(),
        )?)),
        RobotUrl::Egm { bind } => Ok(Box::new(EgmRobot::bind(
            bind.as_str(),
            EgmConfig::default(),
        )?)),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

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
                bind: "0.0.0.0:6511".into()
            }
        );
        assert_eq!(
            RobotUrl::parse("egm://[::1]").unwrap(),
            RobotUrl::Egm {
                bind: "[::1]:6510".into()
            }
        );
        assert!(RobotUrl::parse("sim").is_err());
        assert!(RobotUrl::parse("ftp://x:1").is_err());
        assert!(RobotUrl::parse("rapid://").is_err());
    }
}
