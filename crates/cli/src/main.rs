//! `activetouch`: the command-line front end of the toolkit.
//!
//! Every capability of the library crates is reachable from here with machine-readable output
//! (JSON, CSV or `.npz`), so that anyone can check a result from outside. Each area of the tool
//! lives in its own module under `commands/`.

mod commands;

use clap::{Parser, Subcommand};

/// Biomimetic active touch: Bayesian perception over taps, on a simulator or real hardware.
#[derive(Parser)]
#[command(name = "activetouch", version, about, long_about = None)]
struct Cli {
    /// Write a self-describing run directory (manifest with the resolved arguments, version,
    /// seed and status, plus the outputs). Handled before parsing; listed here for `--help`.
    #[arg(long, global = true, value_name = "DIR")]
    run_dir: Option<std::path::PathBuf>,
    /// With --run-dir: replace a run directory whose run did not succeed (a successful run is
    /// never replaced). Handled before parsing; listed here for `--help`.
    #[arg(long, global = true)]
    force: bool,
    /// train, likelihood, validate: take flags from a setup file's `[<command>]` table
    /// (command-line flags win). Handled before parsing; `follow`, `manipulate` and `collect`
    /// take their own `--setup`.
    #[arg(long, value_name = "FILE", hide = true)]
    setup: Option<std::path::PathBuf>,
    /// No progress bar or status lines on stderr (errors, warnings and `--log` output remain).
    #[arg(long, short = 'q', global = true)]
    quiet: bool,
    /// Log filter (tracing `EnvFilter` syntax), e.g. `info` or `activetouch_control=debug`.
    #[arg(long, global = true, default_value = "warn", env = "ACTIVETOUCH_LOG")]
    log: String,
    #[command(subcommand)]
    command: Command,
}

#[derive(Subcommand)]
enum Command {
    // -- perception: train, likelihood, validate
    /// Train a histogram likelihood model from a dataset (.npz).
    #[command(
        after_help = "Example:\n  activetouch train --data train.npz --out model.bin\n\nFlags can come from a setup: --setup FILE takes any of them from its [train] table\n(snake_case keys; the command line wins)."
    )]
    Train(commands::perception::TrainArgs),
    /// Evaluate a model on a dataset: log-likelihoods of every tap (.npz).
    #[command(
        after_help = "Example:\n  activetouch likelihood --model model.bin --data test.npz --out loglik.npz\n\nFlags can come from a setup: --setup FILE takes any of them from its [likelihood] table\n(snake_case keys; the command line wins)."
    )]
    Likelihood(commands::perception::LikelihoodArgs),
    /// Offline Monte Carlo validation, passive or active (JSON).
    #[command(
        after_help = "Example:\n  activetouch validate --model model.bin --data test.npz --mode active \\\n      --thresholds 0.5,0.8,0.95 --iterations 2000 --seed 3 --out active.json\n\nFlags can come from a setup: --setup FILE takes any of them from its [validate] table\n(snake_case keys; its seed fills --seed; the command line wins)."
    )]
    Validate(commands::perception::ValidateArgs),
    // -- simulation: simulate
    /// Simulated sensors: generate datasets, example taps, single physics taps.
    #[command(
        after_help = "Example:\n  activetouch simulate dataset --sensor icub-edge --split train --seed 1 --out train.npz"
    )]
    Simulate(commands::simulate::SimulateArgs),
    // -- control and experiments: follow, manipulate, reproduce
    /// Follow an object's edge with active touch (JSON run log: status, trajectory, errors).
    Follow(commands::control::FollowArgs),
    /// Roll the cylinder along the paper's trajectory with tactile feedback (JSON run log).
    Manipulate(commands::control::ManipulateArgs),
    /// Reproduce the papers' figures and write REPORT.md (claim · paper · ours · holds).
    #[command(
        after_help = "Example (or `cargo xtask reproduce --quick`, which builds it first):\n  activetouch reproduce --quick --out target/reproduce",
        mut_arg("quick", |a| a.help("Fewer Monte Carlo iterations and runs (what CI runs); the same claims are checked")),
        mut_arg("out", |a| a.help("Directory for REPORT.md, report.json and every figure (SVG + PNG) and CSV"))
    )]
    Reproduce(commands::control::ReproduceArgs),
    // -- vision: vision
    /// Depth-camera vision: contour from a depth frame, simulated Kinect frames, normals.
    #[command(
        after_help = "Example:\n  activetouch vision render --object disk:radius=50 --write-extrinsics cam.toml --out depth.png\n  activetouch vision contour depth.png --extrinsics cam.toml --out contour.json"
    )]
    Vision(commands::vision::VisionArgs),
    // -- abb: abb
    /// ABB robot tools: `abb serve` runs a virtual ABB controller (RAPID server + EGM).
    #[command(
        after_help = "Example:\n  activetouch abb serve --rapid 127.0.0.1:5000 --egm-to 127.0.0.1:6510 --time-scale 4"
    )]
    Abb(commands::abb::AbbArgs),
    // -- sensors: pins, icub
    /// TacTip pins: `pins detect frame.png`, `pins track frames/ --reference ref.png`.
    #[command(
        after_help = "Example:\n  activetouch pins render --out-dir press/\n  activetouch pins detect press/reference.png --out pins.json\n  activetouch pins track press/frames --reference press/reference.png --out track.npz"
    )]
    Pins(commands::sensors::PinsArgs),
    /// iCub fingertip over CAN: `icub dump --candump file.log --out taps.npz`.
    #[command(
        after_help = "Example:\n  activetouch icub dump --candump fingertip.log --out taps.npz"
    )]
    Icub(commands::sensors::IcubArgs),
    // -- workflow: collect
    /// Collect a dataset over a setup's class grid (resumable; simulated or real rig).
    Collect(commands::workflow::CollectArgs),
    // -- distributed: node (feature zenoh)
    /// Serve a robot or a tactile sensor on Zenoh for a rig split across machines.
    #[cfg(feature = "zenoh")]
    Node(commands::node::NodeArgs),
}

fn main() -> std::process::ExitCode {
    let expanded = match commands::run_config::expand(std::env::args_os().collect()) {
        Ok(expanded) => expanded,
        // The setup file named by --setup: unreadable or invalid is bad input.
        Err(error) => return exit_with(&error, commands::exit::ExitKind::BadInput),
    };
    let cli = Cli::parse_from(&expanded.argv);
    if let Err(error) = init_logging(&cli.log) {
        eprintln!("error: --log (or ACTIVETOUCH_LOG) `{}`: {error}", cli.log);
        return std::process::ExitCode::from(commands::exit::ExitKind::BadInput.code());
    }
    activetouch_workflow::progress::set_quiet(cli.quiet);
    let run = match commands::run_config::begin(&expanded) {
        Ok(run) => run,
        Err(error) => return exit_with(&error, commands::exit::ExitKind::Error),
    };
    let result: anyhow::Result<()> = match cli.command {
        // -- perception
        Command::Train(args) => commands::perception::train(&args),
        Command::Likelihood(args) => commands::perception::likelihood(&args),
        Command::Validate(args) => commands::perception::validate(&args),
        // -- simulation
        Command::Simulate(args) => commands::simulate::run(&args),
        // -- control and experiments
        Command::Follow(args) => commands::control::follow(&args),
        Command::Manipulate(args) => commands::control::manipulate(&args),
        Command::Reproduce(args) => commands::control::reproduce(&args),
        // -- vision
        Command::Vision(args) => commands::vision::run(&args),
        // -- abb
        Command::Abb(args) => commands::abb::run(args),
        // -- sensors
        Command::Pins(args) => commands::sensors::pins(&args),
        Command::Icub(args) => commands::sensors::icub(&args),
        // -- workflow
        Command::Collect(args) => commands::workflow::collect_command(&args),
        #[cfg(feature = "zenoh")]
        Command::Node(args) => commands::node::run(&args),
    };
    let result = match (
        commands::run_config::finish(&expanded, run, &result),
        result,
    ) {
        (Err(error), Ok(())) => Err(error),
        (_, result) => result,
    };
    match result {
        Ok(()) => std::process::ExitCode::SUCCESS,
        Err(error) => exit_with(&error, commands::exit::ExitKind::Error),
    }
}

/// Prints `error: …` and ends with the error's exit kind ([`commands::exit::exit_kind`]), or
/// `unclassified` when neither a `Failure` nor a known library error says which kind it is.
fn exit_with(
    error: &anyhow::Error,
    unclassified: commands::exit::ExitKind,
) -> std::process::ExitCode {
    eprintln!("error: {}", commands::error_report(error));
    let kind = match commands::exit::exit_kind(error) {
        commands::exit::ExitKind::Error => unclassified,
        kind => kind,
    };
    std::process::ExitCode::from(kind.code())
}

/// A filter that does not parse is an error, not a silent fallback to the default. Colour
/// codes only when stderr is a terminal: a piped or redirected log stays plain text.
fn init_logging(filter: &str) -> Result<(), tracing_subscriber::filter::ParseError> {
    use std::io::IsTerminal;
    let filter = tracing_subscriber::EnvFilter::try_new(filter)?;
    tracing_subscriber::fmt()
        .with_env_filter(filter)
        .with_writer(std::io::stderr)
        .with_ansi(std::io::stderr().is_terminal())
        .init();
    Ok(())
}
