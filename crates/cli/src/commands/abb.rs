//! `activetouch abb serve`: the virtual ABB controller (RAPID socket server + EGM robot side)
//! as a development stand-in for RobotStudio, with optional fault injection.

use std::io::Write;
use std::path::PathBuf;
use std::time::{Duration, Instant};

use super::bad_input;
use activetouch_abb::{RapidCommand, VirtualController, VirtualControllerConfig, ZoneViolation};
use anyhow::{Context, Result};
use clap::{Args, Subcommand, ValueEnum};

/// ABB robot tools.
#[derive(Args, Debug)]
pub struct AbbArgs {
    #[command(subcommand)]
    pub command: AbbCommand,
}

#[derive(Subcommand, Debug)]
pub enum AbbCommand {
    /// Run a virtual ABB controller: the RAPID socket server and/or the EGM robot side.
    ///
    /// Prints one JSON line with the bound addresses when ready, and the server statistics as
    /// JSON when it stops (after --duration-s, or on Ctrl-C / SIGTERM).
    Serve(ServeArgs),
}

#[derive(Clone, Copy, Debug, ValueEnum)]
pub enum ZoneViolationArg {
    /// Stop at the zone and drop the connection (the real server's behaviour).
    Drop,
    /// Stop at the zone and answer ack 0.
    Ack0,
}

#[derive(Args, Debug)]
pub struct ServeArgs {
    /// TOML file with the controller configuration: rapid, egm_to, egm_bind, egm_period_ms,
    /// egm_max_speed_mm_s, egm_max_angular_speed_deg_s, egm_comm_timeout_ms, time_scale,
    /// world_zones, start_joints_deg, serial, … and the [rapid_faults] and [egm_faults] tables;
    /// the flags below override it.
    #[arg(long)]
    pub config: Option<PathBuf>,
    /// RAPID server address (default 127.0.0.1:5000 when neither --rapid nor --egm-to is given;
    /// port 0 picks a free port).
    #[arg(long)]
    pub rapid: Option<String>,
    /// Send EgmRobot messages at 250 Hz to this sensor address (e.g. 127.0.0.1:6510).
    #[arg(long)]
    pub egm_to: Option<String>,
    /// Local address of the EGM socket.
    #[arg(long)]
    pub egm_bind: Option<String>,
    /// RAPID moves run this many times faster than real time (default 1: as slow as a real
    /// arm; 10 makes a RAPID `follow` of a disk take seconds instead of minutes).
    #[arg(long)]
    pub time_scale: Option<f64>,
    /// Do not enforce the server's world zones.
    #[arg(long)]
    pub no_world_zones: bool,
    /// What a move into a world zone does.
    #[arg(long, value_enum)]
    pub zone_violation: Option<ZoneViolationArg>,
    /// Report motors OFF over EGM (the sensor must then refuse to command).
    #[arg(long)]
    pub motors_off: bool,
    /// Answer ack 0 on this RAPID command (name like move_linear, or code); repeatable.
    #[arg(long = "ack0-on", value_name = "COMMAND")]
    pub ack0_on: Vec<String>,
    /// Drop the connection instead of answering this RAPID command; repeatable.
    #[arg(long = "drop-on", value_name = "COMMAND")]
    pub drop_on: Vec<String>,
    /// Close the RAPID connection instead of answering request N+1 (once).
    #[arg(long, value_name = "N")]
    pub disconnect_after: Option<u64>,
    /// Delay every RAPID reply by this many ms.
    #[arg(long)]
    pub reply_delay_ms: Option<u64>,
    /// Probability of dropping each EGM datagram.
    #[arg(long)]
    pub egm_drop: Option<f64>,
    /// Probability of sending each EGM datagram twice.
    #[arg(long)]
    pub egm_duplicate: Option<f64>,
    /// Probability of corrupting each EGM datagram.
    #[arg(long)]
    pub egm_corrupt: Option<f64>,
    /// Probability of delaying each EGM datagram by --egm-delay-ms.
    #[arg(long)]
    pub egm_delay: Option<f64>,
    /// How long a delayed EGM datagram is held back (ms).
    #[arg(long)]
    pub egm_delay_ms: Option<u64>,
    /// Stop sending EGM datagrams this many seconds after start...
    #[arg(long)]
    pub egm_silence_after_s: Option<f64>,
    /// ...for this many seconds (a link outage).
    #[arg(long)]
    pub egm_silence_for_s: Option<f64>,
    /// Seed of the fault-injection random generator.
    #[arg(long)]
    pub seed: Option<u64>,
    /// Stop after this many seconds and print statistics (default: run until killed).
    #[arg(long)]
    pub duration_s: Option<f64>,
}

pub fn run(args: AbbArgs) -> Result<()> {
    match args.command {
        AbbCommand::Serve(a) => serve(a),
    }
}

fn parse_commands(names: &[String], flag: &str) -> Result<Vec<RapidCommand>> {
    names
        .iter()
        .map(|n| {
            RapidCommand::from_name(n).with_context(|| {
                let known: Vec<&str> = RapidCommand::ALL.iter().map(|c| c.name()).collect();
                format!(
                    "{flag}: unknown RAPID command `{n}` (known: {})",
                    known.join(", ")
                )
            })
        })
        .collect()
}

fn probability(flag: &str, v: Option<f64>, into: &mut f64) -> Result<()> {
    if let Some(p) = v {
        if !(0.0..=1.0).contains(&p) {
            bad_input!("{flag} must be a probability within 0..=1, got {p}");
        }
        *into = p;
    }
    Ok(())
}

/// Builds the configuration from the TOML file (if any) and the flags.
pub fn build_config(a: &ServeArgs) -> Result<VirtualControllerConfig> {
    let mut c = match &a.config {
        Some(path) => {
            let text = std::fs::read_to_string(path)
                .with_context(|| format!("cannot read {}", path.display()))?;
            toml::from_str::<VirtualControllerConfig>(&text)
                .with_context(|| format!("invalid virtual controller config {}", path.display()))?
        }
        None => VirtualControllerConfig::default(),
    };
    if a.rapid.is_some() {
        c.rapid.clone_from(&a.rapid);
    }
    if a.egm_to.is_some() {
        c.egm_to.clone_from(&a.egm_to);
    }
    if c.rapid.is_none() && c.egm_to.is_none() {
        c.rapid = Some("127.0.0.1:5000".into());
    }
    if let Some(b) = &a.egm_bind {
        c.egm_bind.clone_from(b);
    }
    if let Some(t) = a.time_scale {
        if !(t.is_finite() && t > 0.0) {
            bad_input!("--time-scale must be a positive number, got {t}");
        }
        c.time_scale = t;
    }
    if a.no_world_zones {
        c.world_zones = false;
    }
    if let Some(z) = a.zone_violation {
        c.zone_violation = match z {
            ZoneViolationArg::Drop => ZoneViolation::Drop,
            ZoneViolationArg::Ack0 => ZoneViolation::AckZero,
        };
    }
    if a.motors_off {
        c.egm_states.motors_on = false;
    }
    c.rapid_faults
        .ack_zero_on
        .extend(parse_commands(&a.ack0_on, "--ack0-on")?);
    c.rapid_faults
        .drop_on
        .extend(parse_commands(&a.drop_on, "--drop-on")?);
    if a.disconnect_after.is_some() {
        c.rapid_faults.disconnect_after_requests = a.disconnect_after;
    }
    if let Some(d) = a.reply_delay_ms {
        c.rapid_faults.reply_delay_ms = d;
    }
    let f = &mut c.egm_faults;
    probability("--egm-drop", a.egm_drop, &mut f.drop_probability)?;
    probability(
        "--egm-duplicate",
        a.egm_duplicate,
        &mut f.duplicate_probability,
    )?;
    probability("--egm-corrupt", a.egm_corrupt, &mut f.corrupt_probability)?;
    probability("--egm-delay", a.egm_delay, &mut f.delay_probability)?;
    if let Some(ms) = a.egm_delay_ms {
        f.delay_ms = ms;
    }
    if a.egm_silence_after_s.is_some() {
        f.silence_after_s = a.egm_silence_after_s;
    }
    if let Some(s) = a.egm_silence_for_s {
        f.silence_for_s = s;
    }
    if let Some(seed) = a.seed {
        f.seed = seed;
    }
    Ok(c)
}

fn serve(a: ServeArgs) -> Result<()> {
    let config = build_config(&a)?;
    let handle = VirtualController::spawn(config).context("cannot start the virtual controller")?;
    let ready = serde_json::json!({
        "rapid": handle.rapid_addr().map(|a| a.to_string()),
        "egm_local": handle.egm_local_addr().map(|a| a.to_string()),
        "egm_to": handle.egm_to().map(|a| a.to_string()),
    });
    let mut out = std::io::stdout();
    writeln!(out, "{ready}")?;
    out.flush()?;
    tracing::info!("virtual ABB controller running: {ready}");
    // Runs for --duration-s, or until Ctrl-C / SIGTERM; either way the statistics are printed
    // (the soak tests read them after stopping the server).
    let end = match a.duration_s {
        Some(s) if !(s.is_finite() && s >= 0.0) => {
            bad_input!("--duration-s must be a non-negative number, got {s}")
        }
        Some(s) => Some(Instant::now() + Duration::from_secs_f64(s)),
        None => None,
    };
    let stop = super::stop_on_signal()?;
    while !stop.load(std::sync::atomic::Ordering::Relaxed) && end.is_none_or(|e| Instant::now() < e)
    {
        std::thread::sleep(Duration::from_millis(20));
    }
    let egm = handle.egm_stats();
    let stats = serde_json::json!({
        "rapid": handle.rapid_stats(),
        "egm": egm,
        "egm_round_trip_p99_us": egm.round_trip.quantile_us(0.99),
        "tcp_pose": handle.tcp_pose().to_wire(),
    });
    writeln!(out, "{stats}")?;
    out.flush()?;
    handle.shutdown();
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;
    use clap::Parser;

    #[derive(Parser)]
    struct Wrapper {
        #[command(flatten)]
        serve: ServeArgs,
    }

    fn parse(args: &[&str]) -> Result<VirtualControllerConfig> {
        let w = Wrapper::try_parse_from(std::iter::once("serve").chain(args.iter().copied()))?;
        build_config(&w.serve)
    }

    #[test]
    fn defaults_to_the_rapid_port_5000() {
        let c = parse(&[]).unwrap();
        assert_eq!(c.rapid.as_deref(), Some("127.0.0.1:5000"));
        assert!(c.egm_to.is_none());
    }

    #[test]
    fn fault_flags_reach_the_config() {
        let c = parse(&[
            "--egm-to",
            "127.0.0.1:6510",
            "--ack0-on",
            "move_linear",
            "--ack0-on",
            "9",
            "--drop-on",
            "set-tool",
            "--egm-corrupt",
            "0.25",
            "--seed",
            "3",
            "--zone-violation",
            "ack0",
            "--motors-off",
        ])
        .unwrap();
        assert!(c.rapid.is_none());
        assert_eq!(c.egm_to.as_deref(), Some("127.0.0.1:6510"));
        assert!(c
            .rapid_faults
            .ack_zero_on
            .contains(&RapidCommand::MoveLinear));
        assert!(c.rapid_faults.ack_zero_on.contains(&RapidCommand::GetPose));
        assert!(c.rapid_faults.drop_on.contains(&RapidCommand::SetTool));
        assert_eq!(c.egm_faults.corrupt_probability, 0.25);
        assert_eq!(c.egm_faults.seed, 3);
        assert_eq!(c.zone_violation, ZoneViolation::AckZero);
        assert!(!c.egm_states.motors_on);
    }

    #[test]
    fn bad_values_are_refused_with_the_flag_name() {
        let e = parse(&["--egm-drop", "1.5"]).unwrap_err().to_string();
        assert!(e.contains("--egm-drop"), "{e}");
        let e = parse(&["--ack0-on", "fly"]).unwrap_err().to_string();
        assert!(e.contains("fly") && e.contains("move_linear"), "{e}");
    }
}
