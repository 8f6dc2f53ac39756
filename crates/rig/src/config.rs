//! Typed options of the rig commands, and the one merge: defaults, then the setup file (its
//! rig description and its `[<command>]` table), then the command-line flags, which win.
//!
//! Each options struct is both the command's flags (`clap::Args`, feature `clap`) and its
//! setup table (serde, unknown keys refused), so a flag and a key cannot drift apart: every
//! flag may appear in a setup table under its snake_case name (`max_taps = 200`, `seed = 3`).
//! A misspelt or ill-typed key is an error naming the file, the table, the key and the
//! accepted keys.

use crate::RigError;
use serde::{Deserialize, Serialize};
use std::path::{Path, PathBuf};

/// Declares an options struct whose fields are all `Option`s, with its key list and the
/// field-by-field overlay.
macro_rules! options {
    (
        $(#[$meta:meta])*
        pub struct $name:ident {
            $( $(#[$fmeta:meta])* pub $field:ident : $ty:ty, )*
        }
    ) => {
        $(#[$meta])*
        #[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
        #[cfg_attr(feature = "clap", derive(clap::Args))]
        #[serde(deny_unknown_fields)]
        pub struct $name {
            $( $(#[$fmeta])* pub $field: $ty, )*
        }

        impl $name {
            /// The setup-table keys (the flags' snake_case names).
            pub const KEYS: &'static [&'static str] = &[$(stringify!($field)),*];

            /// `self` overlaid by `over`: a value `over` has wins.
            pub fn overlay(self, over: Self) -> Self {
                Self { $( $field: over.$field.or(self.$field), )* }
            }
        }

        impl Overlay for $name {
            fn overlay_with(self, over: Self) -> Self {
                self.overlay(over)
            }
        }

        impl CommandOptions for $name {
            fn keys() -> &'static [&'static str] {
                Self::KEYS
            }
        }
    };
}

/// An options struct that a setup table can fill.
pub trait CommandOptions: for<'de> Deserialize<'de> + Default {
    fn keys() -> &'static [&'static str];

    /// Reads the `[<command>]` table of the setup file `path` (none: all unset).
    fn from_table(
        path: &Path,
        command: &str,
        table: Option<&toml::Table>,
    ) -> Result<Self, RigError> {
        let Some(table) = table else {
            return Ok(Self::default());
        };
        let at = |key: &str, what: String| {
            RigError::config(format!(
                "{}: [{command}] `{key}`: {what}; the keys of [{command}] are {}",
                path.display(),
                Self::keys().join(", ")
            ))
        };
        for key in table.keys() {
            if !Self::keys().contains(&key.as_str()) {
                let hint = match Self::keys().iter().find(|k| k.replace('_', "-") == *key) {
                    Some(k) => format!(" (write `{k}`)"),
                    None => String::new(),
                };
                return Err(at(key, format!("unknown key{hint}")));
            }
        }
        // A wrong type: find the key whose value alone does not deserialise.
        Self::deserialize(toml::Value::Table(table.clone())).map_err(|whole| {
            for (key, value) in table {
                let mut one = toml::Table::new();
                one.insert(key.clone(), value.clone());
                if let Err(e) = Self::deserialize(toml::Value::Table(one)) {
                    return at(
                        key,
                        format!("{} (got `{value}`)", first_line(&e.to_string())),
                    );
                }
            }
            RigError::config(format!("{}: [{command}]: {whole}", path.display()))
        })
    }
}

fn first_line(s: &str) -> &str {
    s.lines().next().unwrap_or(s).trim()
}

fn number(what: &str, s: &str) -> Result<f64, String> {
    let x: f64 = s
        .trim()
        .parse()
        .map_err(|_| format!("{what} = {s:?} is not a number"))?;
    if !x.is_finite() {
        return Err(format!("{what} = {s:?} must be finite"));
    }
    Ok(x)
}

/// `x,y` in mm.
pub fn parse_xy(s: &str) -> Result<[f64; 2], String> {
    let parts: Vec<&str> = s.split(',').collect();
    match parts.as_slice() {
        [x, y] => Ok([number("x", x)?, number("y", y)?]),
        _ => Err(format!("expected `x,y` in mm, got {s:?}")),
    }
}

/// `x,y,z` in mm.
pub fn parse_xyz(s: &str) -> Result<[f64; 3], String> {
    let parts: Vec<&str> = s.split(',').collect();
    match parts.as_slice() {
        [x, y, z] => Ok([number("x", x)?, number("y", y)?, number("z", z)?]),
        _ => Err(format!("expected `x,y,z` in mm, e.g. 400,0,100, got {s:?}")),
    }
}

/// `MM@SECONDS`.
pub fn parse_disturbance(s: &str) -> Result<(f64, f64), String> {
    let (a, b) = s
        .split_once('@')
        .ok_or_else(|| format!("expected `MM@SECONDS`, e.g. 20@50, got {s:?}"))?;
    let mm = number("the jump (mm)", a)?;
    let t = number("the time (s)", b)?;
    if t < 0.0 {
        return Err(format!("disturbance {s:?}: the time must not be negative"));
    }
    Ok((mm, t))
}

options! {
    /// Options of `follow` (edge following around an object outline).
    pub struct FollowOptions {
        /// The object: `disk:radius=20`, `ellipse:a=40,b=25[,rot=30]`, `rect:w=80,h=40[,r=5]`,
        /// `tape` (all with optional `x=`, `y=` centre, mm), or a JSON shape file.
        #[cfg_attr(feature = "clap", arg(long))]
        pub object: Option<String>,
        /// `sim` (default), `replay` (taps from the simulated test set), or a real controller
        /// `rapid://host[:port]` / `egm://addr[:port][?realtime=N]` (the simulated sensor then
        /// taps at the pose the controller reports; the object sits at the work-object origin).
        #[cfg_attr(feature = "clap", arg(long))]
        pub robot: Option<String>,
        /// Sensor: `tactip-edge` (exploration paper, default) or `icub-edge` (angle/position
        /// paper), simulated; or `tactip-camera` / `icub-can` with `--sensor-device`.
        #[cfg_attr(feature = "clap", arg(long))]
        pub sensor: Option<String>,
        /// A real sensor (with a real robot and a `--model` trained on its taps): a camera
        /// (`/dev/video0`, feature `opencv`) or PNG frame directory for the TacTip; a SocketCAN
        /// interface (`can0`, feature `socketcan`) or candump log for the iCub.
        #[cfg_attr(feature = "clap", arg(long))]
        pub sensor_device: Option<String>,
        /// With `--sensor-device`: how many TacTip pins to track (default: all that are found).
        #[cfg_attr(feature = "clap", arg(long))]
        pub sensor_elements: Option<usize>,
        /// Policy: `edge-servo` (exploration eqs. 4–6: step 3g mm, radial correction g),
        /// `fixation` (angle/position eqs. 8–9: 2g mm steps, Δ = target − x_MAP) or `infogain`
        /// (the radial move expected to tell the angle best, docs/infogain.md; 2g mm steps);
        /// default edge-servo for the TacTip, fixation for the iCub.
        #[cfg_attr(feature = "clap", arg(long))]
        pub policy: Option<String>,
        /// Gain g of the policy (default 1).
        #[cfg_attr(feature = "clap", arg(long, allow_negative_numbers = true))]
        pub gain: Option<f64>,
        /// Decision threshold in (0, 1]; default 2/N_θ for the TacTip, 0.8 for the iCub.
        #[cfg_attr(feature = "clap", arg(long, allow_negative_numbers = true))]
        pub threshold: Option<f64>,
        /// Power-law prior α in [0, 1] across decision episodes (manipulation eq. 6): each
        /// episode starts from the last posterior^α (times the visual prior with `--vision`);
        /// unset = each episode starts afresh (the exploration paper).
        #[cfg_attr(feature = "clap", arg(long, allow_negative_numbers = true))]
        pub alpha: Option<f64>,
        /// Start position `x,y` in mm (default: the outline's rightmost point).
        #[cfg_attr(feature = "clap", arg(long, value_parser = parse_xy, allow_negative_numbers = true))]
        pub start_mm: Option<[f64; 2]>,
        /// A trained model (`activetouch train`); default: trained on simulated data of the sensor.
        #[cfg_attr(feature = "clap", arg(long))]
        pub model: Option<PathBuf>,
        /// Tap budget (default 4000).
        #[cfg_attr(feature = "clap", arg(long, allow_negative_numbers = true))]
        pub max_taps: Option<usize>,
        /// Placement noise of the simulated robot (sd, mm; default 0).
        #[cfg_attr(feature = "clap", arg(long, allow_negative_numbers = true))]
        pub robot_noise_mm: Option<f64>,
        /// Real robots: the work object (object frame) `x,y,z` in mm in the robot base frame;
        /// the object's top face is its origin (default 400,0,100, reachable by an IRB 120 with
        /// the tool pointing down).
        #[cfg_attr(feature = "clap", arg(long, value_parser = parse_xyz, allow_negative_numbers = true))]
        pub work_object_mm: Option<[f64; 3]>,
        /// Real robots: the safety box is the outline's bounding box grown by this margin (mm,
        /// default 60).
        #[cfg_attr(feature = "clap", arg(long, allow_negative_numbers = true))]
        pub envelope_margin_mm: Option<f64>,
        /// Real robots: the largest single move the safety envelope admits (mm, default 40).
        #[cfg_attr(feature = "clap", arg(long, allow_negative_numbers = true))]
        pub max_step_mm: Option<f64>,
        /// Visual prior (exploration §III-B, eq. 9): `sim` (the simulated Kinect V2 frame of the
        /// object), `kinect2[:SERIAL]` (a live frame, feature `kinect2`), or a 16-bit depth PNG
        /// (mm, 0 = invalid) read with `--intrinsics` / `--extrinsics`. Without a contour the
        /// run falls back to touch alone with a warning.
        #[cfg_attr(feature = "clap", arg(long))]
        pub vision: Option<String>,
        /// Precision σ of the visual prior (paper optimum 0.3, the default; small = trust
        /// vision); needs `--vision`.
        #[cfg_attr(feature = "clap", arg(long, allow_negative_numbers = true))]
        pub sigma: Option<f64>,
        /// With `--vision depth.png`: `kinect2` (default) or a TOML/JSON file with width,
        /// height, fx, fy, cx, cy (pixels).
        #[cfg_attr(feature = "clap", arg(long))]
        pub intrinsics: Option<String>,
        /// With `--vision depth.png` or `kinect2`: camera-to-robot extrinsics TOML (as `vision
        /// render --write-extrinsics` writes); identity if omitted.
        #[cfg_attr(feature = "clap", arg(long))]
        pub extrinsics: Option<PathBuf>,
        /// Seed of the simulated noise and vision (default: the setup's seed, else 1).
        #[cfg_attr(feature = "clap", arg(long))]
        pub seed: Option<u64>,
        /// The run log (JSON: status, trajectory, decisions, errors); required unless
        /// `--run-dir` gives a place.
        #[cfg_attr(feature = "clap", arg(long))]
        pub out: Option<PathBuf>,
    }
}

options! {
    /// Options of `manipulate` (rolling the cylinder along the paper's trajectory).
    pub struct ManipulateOptions {
        /// Power-law prior exponent α in [0, 1] (manipulation eq. 6; 1 = recursive Bayes,
        /// 0 = maximum likelihood; default 1).
        #[cfg_attr(feature = "clap", arg(long, allow_negative_numbers = true))]
        pub alpha: Option<f64>,
        /// Unknown disturbance `MM@SECONDS` (e.g. `20@50`: the sweep location jumps by 20 mm
        /// at 50 s).
        #[cfg_attr(feature = "clap", arg(long, allow_hyphen_values = true))]
        pub disturbance: Option<String>,
        /// `sim` (the physics world, default), `replay` (taps from the simulated test set,
        /// the papers' offline validation), or a controller (`rapid://HOST:PORT`,
        /// `egm://HOST:PORT`): the arm moves for real and the cylinder under the fingertip is
        /// simulated at the poses the controller reports.
        #[cfg_attr(feature = "clap", arg(long))]
        pub robot: Option<String>,
        /// On a controller: the work object (the roller rig's frame) `x,y,z` in mm in the
        /// robot base frame (default 400,0,100).
        #[cfg_attr(feature = "clap", arg(long, value_parser = parse_xyz, allow_negative_numbers = true))]
        pub work_object_mm: Option<[f64; 3]>,
        /// On a controller: the safety box is the trajectory's range grown by this margin (mm,
        /// default 60).
        #[cfg_attr(feature = "clap", arg(long, allow_negative_numbers = true))]
        pub envelope_margin_mm: Option<f64>,
        /// On a controller: the largest single move the safety envelope admits (mm, default 40).
        #[cfg_attr(feature = "clap", arg(long, allow_negative_numbers = true))]
        pub max_step_mm: Option<f64>,
        /// The same as `--robot replay`.
        #[cfg_attr(feature = "clap", arg(long, num_args = 0..=1, default_missing_value = "true"))]
        pub replay: Option<bool>,
        /// Length of the run in seconds (default 100).
        #[cfg_attr(feature = "clap", arg(long, allow_negative_numbers = true))]
        pub duration_s: Option<f64>,
        /// Placement noise of the simulated robot (sd, mm; default: the online runs' 0.1,
        /// 0 for replay).
        #[cfg_attr(feature = "clap", arg(long, allow_negative_numbers = true))]
        pub robot_noise_mm: Option<f64>,
        /// Seed of the simulated noise (default: the setup's seed, else 1).
        #[cfg_attr(feature = "clap", arg(long))]
        pub seed: Option<u64>,
        /// The run log (JSON); required unless `--run-dir` gives a place.
        #[cfg_attr(feature = "clap", arg(long))]
        pub out: Option<PathBuf>,
    }
}

options! {
    /// Options of `collect` (a dataset over the setup's class grid).
    pub struct CollectOptions {
        /// Override the setup's robot: `sim` simulates robot and sensor (hardware sensors are
        /// replaced by their simulated counterparts), or a robot URL (`rapid://host:port`,
        /// `egm://addr:port`).
        #[cfg_attr(feature = "clap", arg(long))]
        pub robot: Option<String>,
        /// Override the setup's sensor kind: a simulated kind (`tactip-edge`, `icub-edge`) with
        /// a real robot taps the rig's simulated straight edge at the pose the robot reports —
        /// a stand-in to check a robot, its work object and envelope before the real sensor.
        #[cfg_attr(feature = "clap", arg(long))]
        pub sensor: Option<String>,
        /// Override the setup's seed.
        #[cfg_attr(feature = "clap", arg(long))]
        pub seed: Option<u64>,
        /// Record at most this many taps in this run, then stop cleanly (exit 0); run the
        /// command again to continue.
        #[cfg_attr(feature = "clap", arg(long, allow_negative_numbers = true))]
        pub max_taps: Option<u64>,
        /// Output directory: the journal, the resolved setup and, when complete, dataset.npz;
        /// the same command again resumes an interrupted collection.
        #[cfg_attr(feature = "clap", arg(long))]
        pub out: Option<PathBuf>,
    }
}

/// How `validate` moves the sensor between taps.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[cfg_attr(feature = "clap", derive(clap::ValueEnum))]
#[serde(rename_all = "lowercase")]
pub enum ValidateMode {
    /// Sensor fixed during each perception.
    Passive,
    /// After each tap move by target − x_MAP (fixation), shifting the belief.
    Active,
    /// After each tap move where the next tap is expected to reduce the angle entropy most.
    Infogain,
}

options! {
    /// Options of `train` (a histogram likelihood model from a dataset).
    pub struct TrainOptions {
        /// Training dataset (.npz: taps, location_index, identity_index, locations_mm,
        /// identities_deg).
        #[cfg_attr(feature = "clap", arg(long))]
        pub data: Option<PathBuf>,
        /// Number of equal bins per data dimension (default 100).
        #[cfg_attr(feature = "clap", arg(long, allow_negative_numbers = true))]
        pub bins: Option<usize>,
        /// Regularising count ε added to every bin (eq. 3; default 0.01).
        #[cfg_attr(feature = "clap", arg(long, allow_negative_numbers = true))]
        pub epsilon: Option<f64>,
        /// Where to write the model (bincode with a magic + format-version header).
        #[cfg_attr(feature = "clap", arg(long))]
        pub out: Option<PathBuf>,
    }
}

options! {
    /// Options of `likelihood` (a model evaluated on every tap of a dataset).
    pub struct LikelihoodOptions {
        /// Model written by `activetouch train` (.bin).
        #[cfg_attr(feature = "clap", arg(long))]
        pub model: Option<PathBuf>,
        /// Dataset to evaluate (.npz, with the model's class grid and tap dimensions).
        #[cfg_attr(feature = "clap", arg(long))]
        pub data: Option<PathBuf>,
        /// Output .npz: loglik, location_index, identity_index, locations_mm, identities_deg.
        #[cfg_attr(feature = "clap", arg(long))]
        pub out: Option<PathBuf>,
    }
}

options! {
    /// Options of `validate` (the offline Monte Carlo validation).
    pub struct ValidateOptions {
        /// Model written by `activetouch train` (.bin).
        #[cfg_attr(feature = "clap", arg(long))]
        pub model: Option<PathBuf>,
        /// Test dataset (.npz; every class needs at least one tap).
        #[cfg_attr(feature = "clap", arg(long))]
        pub data: Option<PathBuf>,
        /// passive: the sensor stays put; active: it moves to the fixation target after each
        /// tap; infogain: where the next tap is expected to tell the angle best.
        #[cfg_attr(feature = "clap", arg(long, value_enum))]
        pub mode: Option<ValidateMode>,
        /// Comma-separated decision thresholds, each in (0, 1] (in a setup: a list).
        #[cfg_attr(feature = "clap", arg(long, value_delimiter = ',', num_args = 1.., allow_negative_numbers = true))]
        pub thresholds: Option<Vec<f64>>,
        /// Trials per threshold (default 10000).
        #[cfg_attr(feature = "clap", arg(long, allow_negative_numbers = true))]
        pub iterations: Option<usize>,
        /// Active-mode fixation target in mm, on the grid's location axis (default: the grid's
        /// centre location; the nearest location class is fixated).
        #[cfg_attr(feature = "clap", arg(long, allow_negative_numbers = true))]
        pub target_location_mm: Option<f64>,
        /// Safeguard: a trial stops and decides by MAP after this many taps (default 200).
        #[cfg_attr(feature = "clap", arg(long, allow_negative_numbers = true))]
        pub max_taps: Option<usize>,
        /// Seed of the Monte Carlo draws (default: the setup's seed, else 0): the same seed
        /// gives the same results on any thread count.
        #[cfg_attr(feature = "clap", arg(long))]
        pub seed: Option<u64>,
        /// Output JSON: per threshold mean angle error (deg), position error (mm), reaction
        /// time (taps).
        #[cfg_attr(feature = "clap", arg(long))]
        pub out: Option<PathBuf>,
    }
}

/// A setup file read once, with its path for messages.
pub struct LoadedSetup {
    pub path: PathBuf,
    pub setup: activetouch_workflow::Setup,
}

impl LoadedSetup {
    pub fn load(path: &Path) -> Result<Self, RigError> {
        let setup =
            activetouch_workflow::Setup::load(path).map_err(|e| RigError::config(e.to_string()))?;
        Ok(Self {
            path: path.to_path_buf(),
            setup,
        })
    }

    /// The command's options from this setup's `[<command>]` table.
    pub fn options<O: CommandOptions>(&self, command: &str) -> Result<O, RigError> {
        O::from_table(&self.path, command, self.setup.command_table(command))
    }
}

/// The options of `command`: the setup's table (if any) overlaid by the flags.
pub fn merged<O: CommandOptions + Overlay>(
    setup: Option<&LoadedSetup>,
    command: &str,
    flags: O,
) -> Result<O, RigError> {
    Ok(match setup {
        Some(s) => s.options::<O>(command)?.overlay_with(flags),
        None => flags,
    })
}

/// The overlay of the options structs, as a trait for [`merged`].
pub trait Overlay {
    fn overlay_with(self, over: Self) -> Self;
}

#[cfg(test)]
mod tests {
    use super::*;

    fn table(text: &str) -> toml::Table {
        toml::from_str(text).unwrap()
    }

    #[test]
    fn every_flag_is_a_key_and_flags_win() {
        let p = Path::new("rig.toml");
        let t = table(
            "seed = 7\ngain = 2.0\nmax_taps = 30\nstart_mm = [1, 2]\nwork_object_mm = [400, 0, 90]",
        );
        let from_setup = FollowOptions::from_table(p, "follow", Some(&t)).unwrap();
        assert_eq!(from_setup.seed, Some(7));
        assert_eq!(from_setup.start_mm, Some([1.0, 2.0]));
        assert_eq!(from_setup.work_object_mm, Some([400.0, 0.0, 90.0]));
        let flags = FollowOptions {
            gain: Some(0.5),
            ..Default::default()
        };
        let merged = from_setup.overlay(flags);
        assert_eq!(merged.gain, Some(0.5));
        assert_eq!(merged.seed, Some(7));
        assert_eq!(merged.max_taps, Some(30));
    }

    #[test]
    fn a_typo_names_file_table_key_and_the_accepted_keys() {
        let t = table("epsilno = 3");
        let e = FollowOptions::from_table(Path::new("x/rig.toml"), "follow", Some(&t))
            .unwrap_err()
            .to_string();
        assert!(
            e.contains("x/rig.toml: [follow] `epsilno`: unknown key"),
            "{e}"
        );
        assert!(
            e.contains("gain") && e.contains("max_taps") && e.contains("seed"),
            "{e}"
        );
        let e =
            FollowOptions::from_table(Path::new("r.toml"), "follow", Some(&table("max-taps = 3")))
                .unwrap_err()
                .to_string();
        assert!(e.contains("(write `max_taps`)"), "{e}");
    }

    #[test]
    fn a_wrong_type_names_the_key_and_the_value() {
        let t = table("seed = 1\ngain = \"high\"");
        let e = FollowOptions::from_table(Path::new("rig.toml"), "follow", Some(&t))
            .unwrap_err()
            .to_string();
        assert!(e.contains("rig.toml: [follow] `gain`"), "{e}");
        assert!(e.contains("\"high\""), "{e}");
        let t = table("max_taps = -3");
        let e = CollectOptions::from_table(Path::new("rig.toml"), "collect", Some(&t))
            .unwrap_err()
            .to_string();
        assert!(e.contains("`max_taps`"), "{e}");
    }

    #[test]
    fn comma_lists_parse_with_their_units() {
        assert_eq!(parse_xyz("400,0,100").unwrap(), [400.0, 0.0, 100.0]);
        assert_eq!(parse_xy("-5, 2.5").unwrap(), [-5.0, 2.5]);
        assert!(parse_xyz("400,0").unwrap_err().contains("x,y,z"));
        assert!(parse_xy("a,1").unwrap_err().contains("not a number"));
        assert_eq!(parse_disturbance("-20@50").unwrap(), (-20.0, 50.0));
        assert!(parse_disturbance("20@-1").is_err());
    }
}
