//! The robot registry: a robot URL's scheme names who opens it.
//!
//! `sim` and `replay` are the simulated world (physics taps, or the papers' replay of the
//! simulated test set); `rapid://host[:port]` and `egm://addr[:port][?realtime=N]` are the ABB
//! drivers of `activetouch-abb`; with the feature `zenoh`, `zenoh/NAME[?connect=tcp/HOST:PORT]`
//! is the robot node `NAME` of a rig split across machines (`activetouch_ros::zenoh_link`).
//! A third party adds a scheme with [`RobotRegistry::register`]
//! (one line), without touching any of those crates.

use crate::RigError;
use activetouch_abb::{EgmConfig, EgmMonitor, EgmRobot, RapidClientConfig, RapidRobot};
use activetouch_devices::Robot;
use std::collections::BTreeMap;

/// A robot URL split into its parts: `scheme://address[?key=value&…]`, or a bare scheme
/// (`sim`, `replay`).
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct RobotUrl {
    /// The URL as given.
    pub text: String,
    pub scheme: String,
    /// `host:port`, a bind address, or a name; empty for a bare scheme.
    pub address: String,
    /// The `?key=value` options, in order.
    pub options: Vec<(String, String)>,
}

impl RobotUrl {
    pub fn parse(text: &str) -> Result<Self, RigError> {
        let Some((scheme, rest)) = text.split_once("://") else {
            if let Some(url) = Self::parse_named(text) {
                return Ok(url);
            }
            if !text.is_empty() && text.chars().all(|c| c.is_ascii_alphanumeric() || c == '-') {
                return Ok(Self {
                    text: text.into(),
                    scheme: text.into(),
                    address: String::new(),
                    options: Vec::new(),
                });
            }
            return Err(RigError::config(format!(
                "robot `{text}` is not a robot URL (`sim`, `replay`, `rapid://host:port`, \
                 `egm://addr:port`, or a registered scheme)"
            )));
        };
        let (rest, query) = match rest.split_once('?') {
            Some((rest, query)) => (rest, Some(query)),
            None => (rest, None),
        };
        let address = rest.trim_end_matches('/');
        if address.is_empty() {
            return Err(RigError::config(format!(
                "robot `{text}`: nothing after `{scheme}://`"
            )));
        }
        let mut options = Vec::new();
        for pair in query.into_iter().flat_map(|q| q.split('&')) {
            let (k, v) = pair.split_once('=').unwrap_or((pair, ""));
            options.push((k.to_string(), v.to_string()));
        }
        Ok(Self {
            text: text.into(),
            scheme: scheme.into(),
            address: address.into(),
            options,
        })
    }

    /// `scheme/NAME[?options]`: a device named on a middleware (`zenoh/arm`).
    fn parse_named(text: &str) -> Option<Self> {
        let (scheme, rest) = text.split_once('/')?;
        let (name, query) = match rest.split_once('?') {
            Some((name, query)) => (name, Some(query)),
            None => (rest, None),
        };
        let word = |w: &str| {
            !w.is_empty()
                && w.chars()
                    .all(|c| c.is_ascii_alphanumeric() || c == '-' || c == '_')
        };
        if !word(scheme) || !name.split('/').all(word) {
            return None;
        }
        let options = query
            .into_iter()
            .flat_map(|q| q.split('&'))
            .map(|pair| {
                let (k, v) = pair.split_once('=').unwrap_or((pair, ""));
                (k.to_string(), v.to_string())
            })
            .collect();
        Some(Self {
            text: text.into(),
            scheme: scheme.into(),
            address: name.into(),
            options,
        })
    }

    /// `host:port` with `default` as the port when none is given (`[::1]` → `[::1]:default`);
    /// a port that is not a number in 1–65535 is an error naming it.
    pub fn host_port(&self, default: u16) -> Result<String, RigError> {
        let a = &self.address;
        if a.contains('/') {
            return Err(RigError::config(format!(
                "robot `{}`: expected only host:port after `{}://`",
                self.text, self.scheme
            )));
        }
        match a.rsplit_once(':') {
            Some((host, port)) if !a.ends_with(']') && !host.is_empty() => {
                match port.parse::<u16>() {
                    Ok(p) if p > 0 => Ok(a.clone()),
                    _ => Err(RigError::config(format!(
                        "robot `{}`: port `{port}` is not a port number (1–65535)",
                        self.text
                    ))),
                }
            }
            _ => Ok(format!("{a}:{default}")),
        }
    }
}

/// The live link of a streaming robot (EGM), read at the end of a run for its log.
pub trait LinkMonitor: Send {
    /// The whole report, for the run log.
    fn report(&self) -> serde_json::Value;
    /// One line for people.
    fn digest(&self) -> String;
}

impl LinkMonitor for EgmMonitor {
    fn report(&self) -> serde_json::Value {
        serde_json::to_value(EgmMonitor::report(self)).unwrap_or(serde_json::Value::Null)
    }
    fn digest(&self) -> String {
        EgmMonitor::report(self).to_string()
    }
}

/// Where a robot's work object is applied.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum FrameSupport {
    /// The controller takes the tool and work object (RAPID, the simulator).
    Controller,
    /// The controller's frame is fixed (EGM: `EGMActPose` in RAPID): the work object is applied
    /// on this side ([`activetouch_devices::LocalWorkObject`]) and the tool cannot be changed.
    Fixed,
}

/// A connected robot and what the rig needs to know about it.
pub struct OpenedRobot {
    pub robot: Box<dyn Robot + Send>,
    pub frame: FrameSupport,
    pub link: Option<Box<dyn LinkMonitor>>,
}

/// What an opener may use besides the URL: the simulated world the rig built (its robot is
/// the `sim` / `replay` robot).
#[derive(Default)]
pub struct OpenContext {
    pub world: Option<activetouch_sim::SimWorld>,
}

/// Opens the robot of one scheme.
pub type Opener =
    Box<dyn Fn(&RobotUrl, &OpenContext) -> Result<OpenedRobot, RigError> + Send + Sync>;

struct Scheme {
    form: &'static str,
    simulated: bool,
    open: Opener,
}

/// Robot schemes and their openers.
pub struct RobotRegistry {
    schemes: BTreeMap<String, Scheme>,
}

impl RobotRegistry {
    /// No scheme at all.
    pub fn empty() -> Self {
        Self {
            schemes: BTreeMap::new(),
        }
    }

    /// `sim`, `replay`, `rapid` and `egm`.
    pub fn standard() -> Self {
        let mut r = Self::empty();
        r.register_simulated("sim", "sim", Box::new(open_world));
        r.register_simulated("replay", "replay", Box::new(open_world));
        r.register("rapid", "rapid://host[:5000]", Box::new(open_rapid));
        r.register(
            "egm",
            "egm://addr[:6510][?realtime=1..99]",
            Box::new(open_egm),
        );
        #[cfg(feature = "zenoh")]
        r.register(
            "zenoh",
            "zenoh/NAME[?connect=tcp/HOST:PORT&listen=…&timeout_s=S]",
            Box::new(zenoh::open_robot),
        );
        r
    }

    /// Adds (or replaces) a hardware scheme; `form` is how its URLs look, for messages.
    pub fn register(&mut self, scheme: &str, form: &'static str, open: Opener) {
        self.schemes.insert(
            scheme.into(),
            Scheme {
                form,
                simulated: false,
                open,
            },
        );
    }

    /// Adds a scheme whose robot is the simulated world's (its sensor is the world's too).
    pub fn register_simulated(&mut self, scheme: &str, form: &'static str, open: Opener) {
        self.schemes.insert(
            scheme.into(),
            Scheme {
                form,
                simulated: true,
                open,
            },
        );
    }

    /// The URL forms of every scheme, for messages and `--help`.
    pub fn forms(&self) -> Vec<&'static str> {
        self.schemes.values().map(|s| s.form).collect()
    }

    /// Parses `url` and checks that its scheme is registered; `Ok(true)` for a simulated one.
    pub fn is_simulated(&self, url: &RobotUrl) -> Result<bool, RigError> {
        self.scheme(url).map(|s| s.simulated)
    }

    fn scheme(&self, url: &RobotUrl) -> Result<&Scheme, RigError> {
        self.schemes.get(&url.scheme).ok_or_else(|| {
            RigError::config(format!(
                "robot `{}`: unknown scheme `{}` (known: {})",
                url.text,
                url.scheme,
                self.forms().join(", ")
            ))
        })
    }

    pub fn open(&self, url: &RobotUrl, context: &OpenContext) -> Result<OpenedRobot, RigError> {
        (self.scheme(url)?.open)(url, context)
    }
}

fn no_options(url: &RobotUrl) -> Result<(), RigError> {
    match url.options.first() {
        None => Ok(()),
        Some((k, _)) => Err(RigError::config(format!(
            "robot `{}`: {}:// takes no option `{k}`",
            url.text, url.scheme
        ))),
    }
}

fn open_world(url: &RobotUrl, context: &OpenContext) -> Result<OpenedRobot, RigError> {
    no_options(url)?;
    let world = context.world.as_ref().ok_or_else(|| {
        RigError::config(format!(
            "robot `{}` is the simulated world, which this command does not build",
            url.text
        ))
    })?;
    Ok(OpenedRobot {
        robot: Box::new(world.robot()),
        frame: FrameSupport::Controller,
        link: None,
    })
}

/// `rapid://host[:port]` → [`RapidRobot`] with the lab defaults (identity TCP and work object,
/// 20 mm/s, 20 deg/s, fine points).
fn open_rapid(url: &RobotUrl, _: &OpenContext) -> Result<OpenedRobot, RigError> {
    no_options(url)?;
    let addr = url.host_port(5000)?;
    let robot = RapidRobot::connect(addr.as_str(), RapidClientConfig::default())
        .map_err(|e| RigError::Device(format!("robot `{}`: {e}", url.text)))?;
    Ok(OpenedRobot {
        robot: Box::new(robot),
        frame: FrameSupport::Controller,
        link: None,
    })
}

/// `egm://addr[:port][?realtime=N]` → [`EgmRobot`] bound there, answering the controller from
/// its own thread (under `SCHED_FIFO` priority N with `realtime`; a refusal is logged).
fn open_egm(url: &RobotUrl, _: &OpenContext) -> Result<OpenedRobot, RigError> {
    let bind = url.host_port(6510)?;
    let mut realtime_priority = None;
    for (k, v) in &url.options {
        if k != "realtime" {
            return Err(RigError::config(format!(
                "robot `{}`: unknown option `{k}` (egm:// takes realtime=PRIORITY)",
                url.text
            )));
        }
        let p = v.parse::<u8>().ok().filter(|p| (1..=99).contains(p));
        realtime_priority = Some(p.ok_or_else(|| {
            RigError::config(format!(
                "robot `{}`: realtime={v} is not a SCHED_FIFO priority (1–99)",
                url.text
            ))
        })?);
    }
    let robot = EgmRobot::bind(
        bind.as_str(),
        EgmConfig {
            realtime_priority,
            ..EgmConfig::default()
        },
    )
    .map_err(|e| RigError::Device(format!("robot `{}`: {e}", url.text)))?;
    let monitor = robot.client().monitor();
    Ok(OpenedRobot {
        robot: Box::new(robot),
        frame: FrameSupport::Fixed,
        link: Some(Box::new(monitor)),
    })
}

/// The devices of a rig split across machines: `zenoh/NAME?connect=…&listen=…&timeout_s=…`.
#[cfg(feature = "zenoh")]
pub mod zenoh {
    use super::{FrameSupport, OpenContext, OpenedRobot, RobotUrl};
    use crate::RigError;
    use activetouch_ros::zenoh_link::{LinkConfig, ZenohRobot, ZenohSensor};
    use std::time::Duration;

    /// The session endpoints and reply timeout a `zenoh/NAME?…` URL gives.
    pub fn link_of(
        url: &RobotUrl,
        default_timeout: Duration,
    ) -> Result<(LinkConfig, Duration), RigError> {
        let mut link = LinkConfig::default();
        let mut timeout = default_timeout;
        for (k, v) in &url.options {
            match k.as_str() {
                "connect" => link.connect.push(v.clone()),
                "listen" => link.listen.push(v.clone()),
                "timeout_s" => {
                    timeout = v
                        .parse::<f64>()
                        .ok()
                        .filter(|t| t.is_finite() && *t > 0.0)
                        .map(Duration::from_secs_f64)
                        .ok_or_else(|| {
                            RigError::config(format!(
                                "`{}`: timeout_s={v} is not a positive number of seconds",
                                url.text
                            ))
                        })?
                }
                other => {
                    return Err(RigError::config(format!(
                        "`{}`: unknown option `{other}` (zenoh/NAME takes connect=, listen=, timeout_s=)",
                        url.text
                    )))
                }
            }
        }
        Ok((link, timeout))
    }

    pub(super) fn open_robot(url: &RobotUrl, _: &OpenContext) -> Result<OpenedRobot, RigError> {
        let (link, timeout) = link_of(url, activetouch_ros::zenoh_link::ROBOT_TIMEOUT)?;
        let session = link
            .open()
            .map_err(|e| RigError::Device(format!("robot `{}`: {e}", url.text)))?;
        let robot = ZenohRobot::connect(session, &url.address, timeout)
            .map_err(|e| RigError::Device(format!("robot `{}`: {e}", url.text)))?;
        Ok(OpenedRobot {
            robot: Box::new(robot),
            frame: FrameSupport::Controller,
            link: None,
        })
    }

    /// The sensor node of `--sensor-device zenoh/NAME?…`.
    pub fn open_sensor(device: &str) -> Result<ZenohSensor, RigError> {
        let url = RobotUrl::parse(device)?;
        let (link, timeout) = link_of(&url, activetouch_ros::zenoh_link::SENSOR_TIMEOUT)?;
        let session = link
            .open()
            .map_err(|e| RigError::Device(format!("sensor `{device}`: {e}")))?;
        ZenohSensor::connect(session, &url.address, timeout)
            .map_err(|e| RigError::Device(format!("sensor `{device}`: {e}")))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn urls_split_into_scheme_address_and_options() {
        let u = RobotUrl::parse("egm://0.0.0.0:6511/?realtime=80").unwrap();
        assert_eq!(
            (u.scheme.as_str(), u.address.as_str()),
            ("egm", "0.0.0.0:6511")
        );
        assert_eq!(u.options, vec![("realtime".into(), "80".into())]);
        assert_eq!(RobotUrl::parse("sim").unwrap().scheme, "sim");
        assert_eq!(
            RobotUrl::parse("rapid://192.168.125.1")
                .unwrap()
                .host_port(5000)
                .unwrap(),
            "192.168.125.1:5000"
        );
        assert_eq!(
            RobotUrl::parse("egm://[::1]")
                .unwrap()
                .host_port(6510)
                .unwrap(),
            "[::1]:6510"
        );
        let e = RobotUrl::parse("rapid://127.0.0.1:99999")
            .unwrap()
            .host_port(5000)
            .unwrap_err()
            .to_string();
        assert!(e.contains("port `99999` is not a port number"), "{e}");
        assert!(RobotUrl::parse("rapid://").is_err());
        assert!(RobotUrl::parse("not a url").is_err());
    }

    #[test]
    fn unknown_schemes_and_options_are_named() {
        let registry = RobotRegistry::standard();
        let e = registry
            .open(
                &RobotUrl::parse("ftp://x:1").unwrap(),
                &OpenContext::default(),
            )
            .err()
            .unwrap()
            .to_string();
        assert!(
            e.contains("unknown scheme `ftp`") && e.contains("rapid://host"),
            "{e}"
        );
        for (url, says) in [
            ("egm://0.0.0.0?realtime=100", "is not a SCHED_FIFO priority"),
            ("egm://0.0.0.0?rt=80", "unknown option `rt`"),
            ("rapid://10.0.0.1?realtime=80", "takes no option `realtime`"),
        ] {
            let e = registry
                .open(&RobotUrl::parse(url).unwrap(), &OpenContext::default())
                .err()
                .unwrap()
                .to_string();
            assert!(e.contains(says), "{url}: {e}");
        }
    }

    #[test]
    fn a_third_party_scheme_is_one_registration() {
        let mut registry = RobotRegistry::standard();
        registry.register(
            "zenoh",
            "zenoh/<name>",
            Box::new(|_, _| {
                Ok(OpenedRobot {
                    robot: Box::new(activetouch_devices::RecordingRobot::at(
                        activetouch_devices::Pose::identity(),
                    )),
                    frame: FrameSupport::Controller,
                    link: None,
                })
            }),
        );
        let url = RobotUrl::parse("zenoh://arm1").unwrap();
        assert!(!registry.is_simulated(&url).unwrap());
        let mut opened = registry.open(&url, &OpenContext::default()).unwrap();
        assert!(opened.robot.pose().is_ok());
    }
}
