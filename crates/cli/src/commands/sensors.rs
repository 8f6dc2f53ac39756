//! `activetouch pins detect | track` and `activetouch icub dump`: the sensor drivers of
//! `activetouch-hal` from the command line.
//!
//! - `pins detect` finds the TacTip pins of one frame (PNG) and writes their sub-pixel centres
//!   (JSON, pixels with pixel centres at integers);
//! - `pins track` tracks the pins of a reference frame through a directory of PNG frames and
//!   writes positions, displacements and match flags (`.npz`);
//! - `icub dump` decodes iCub fingertip CAN frames from a candump log (or, with the `socketcan`
//!   feature, a live interface) into raw values and baseline-compensated pressures (`.npz`).

use std::path::PathBuf;
use std::time::Duration;

use super::bad_input;
use anyhow::{Context, Result};
use clap::{Args, Subcommand};
use serde::Serialize;

use activetouch_hal::icub::{self, CandumpReplay};
use activetouch_hal::tactip::{
    track_frames, DetectorConfig, Dome, GrayFrame, Pin, PinDetector, PngSequence, TrackerConfig,
};
use activetouch_perception::npy::{write_npz, NpyArray, NpyData};

/// TacTip pin detection and tracking on PNG frames.
#[derive(Args, Debug)]
pub struct PinsArgs {
    #[command(subcommand)]
    pub command: PinsCommand,
}

#[derive(Subcommand, Debug)]
pub enum PinsCommand {
    /// Detect the pins of one frame (PNG) → JSON with centres (px) and count.
    Detect(DetectArgs),
    /// Track the pins of a reference frame through a directory of PNG frames → .npz.
    Track(TrackArgs),
    /// Render synthetic TacTip frames of a press with known pin positions (PNG + truth .npz).
    Render(RenderArgs),
}

#[derive(Args, Debug)]
pub struct RenderArgs {
    /// Output directory: reference.png, frames/frame_NNN.png, truth.npz.
    #[arg(long)]
    pub out_dir: PathBuf,
    /// Frames of the press (after the reference).
    #[arg(long, default_value_t = 16)]
    pub frames: usize,
    /// Rings of the hexagonal pin lattice (10 = 331 pins).
    #[arg(long, default_value_t = 10)]
    pub rings: usize,
    /// Pin pitch (px).
    #[arg(long, default_value_t = 17.0)]
    pub pitch_px: f32,
    /// Peak radial push of the press (px).
    #[arg(long, default_value_t = 4.0)]
    pub push_px: f32,
    /// Noise seed.
    #[arg(long, default_value_t = 1)]
    pub seed: u64,
}

/// Detector options shared by `detect` and `track`.
#[derive(Args, Debug, Clone)]
pub struct DetectorOptions {
    /// Detector settings as TOML (keys: background_window_px, threshold, min_area_px,
    /// max_area_px, max_aspect, min_fill, min_contrast, rim_margin); flags below override it.
    #[arg(long)]
    pub detector_config: Option<PathBuf>,
    /// Local background window (px, odd).
    #[arg(long)]
    pub background_window_px: Option<usize>,
    /// Gray levels above the local background for a pin pixel.
    #[arg(long)]
    pub threshold: Option<f32>,
    /// Fraction of the dome radius ignored at the rim.
    #[arg(long)]
    pub rim_margin: Option<f32>,
}

impl DetectorOptions {
    fn config(&self) -> Result<DetectorConfig> {
        let mut c = match &self.detector_config {
            Some(p) => {
                let text = std::fs::read_to_string(p)
                    .with_context(|| format!("reading {}", p.display()))?;
                toml::from_str(&text).with_context(|| format!("parsing {}", p.display()))?
            }
            None => DetectorConfig::default(),
        };
        if let Some(v) = self.background_window_px {
            c.background_window_px = v;
        }
        if let Some(v) = self.threshold {
            c.threshold = v;
        }
        if let Some(v) = self.rim_margin {
            c.rim_margin = v;
        }
        c.validate()?;
        Ok(c)
    }
}

#[derive(Args, Debug)]
pub struct DetectArgs {
    /// The frame (PNG; RGB is converted to gray).
    pub frame: PathBuf,
    /// Output JSON file (`-` for standard output).
    #[arg(long, default_value = "-")]
    pub out: String,
    /// Fail unless exactly this many pins are found.
    #[arg(long)]
    pub expected_pins: Option<usize>,
    #[command(flatten)]
    pub detector: DetectorOptions,
}

#[derive(Args, Debug)]
pub struct TrackArgs {
    /// Directory of PNG frames, read in natural order of their names.
    pub frames: PathBuf,
    /// The no-contact reference frame (PNG).
    #[arg(long)]
    pub reference: PathBuf,
    /// Output .npz: reference, positions, displacements, matched, metadata.
    #[arg(long)]
    pub out: PathBuf,
    /// Fail unless the reference has exactly this many pins.
    #[arg(long)]
    pub expected_pins: Option<usize>,
    /// Largest frame-to-frame pin motion (px); default half the pin pitch.
    #[arg(long)]
    pub radius_px: Option<f32>,
    /// A pin unmatched for more consecutive frames than this is an error.
    #[arg(long, default_value_t = 10)]
    pub max_lost_frames: u32,
    #[command(flatten)]
    pub detector: DetectorOptions,
}

#[derive(Serialize)]
struct DetectOutput<'a> {
    frame: String,
    width: usize,
    height: usize,
    count: usize,
    dome: Dome,
    pins: &'a [Pin],
}

pub fn pins(args: &PinsArgs) -> Result<()> {
    match &args.command {
        PinsCommand::Detect(a) => detect(a),
        PinsCommand::Track(a) => track(a),
        PinsCommand::Render(a) => render(a),
    }
}

fn render(args: &RenderArgs) -> Result<()> {
    use activetouch_hal::tactip::{hex_lattice, render_frame, RenderConfig};
    if args.frames == 0 || args.rings > 30 || !(args.pitch_px > 2.0 && args.pitch_px < 100.0) {
        bad_input!("need --frames ≥ 1, --rings ≤ 30 and 2 < --pitch-px < 100");
    }
    let config = RenderConfig::default();
    let base = hex_lattice(
        args.rings,
        args.pitch_px,
        [config.dome_center_x, config.dome_center_y],
    );
    let frames_dir = args.out_dir.join("frames");
    std::fs::create_dir_all(&frames_dir)
        .with_context(|| format!("creating {}", frames_dir.display()))?;
    render_frame(&base, &config, args.seed)?.save_png(args.out_dir.join("reference.png"))?;
    let contact = [config.dome_center_x + 20.0, config.dome_center_y - 10.0];
    let mut truth = Vec::new();
    for t in 0..args.frames {
        let s = (std::f32::consts::PI * (t + 1) as f32 / (args.frames + 1) as f32).sin();
        let pins: Vec<[f32; 2]> = base
            .iter()
            .map(|p| {
                let (dx, dy) = (p[0] - contact[0], p[1] - contact[1]);
                let r = (dx * dx + dy * dy).sqrt().max(1e-3);
                let push = args.push_px * s * (-(r * r) / (2.0 * 60.0 * 60.0)).exp();
                [p[0] + push * dx / r, p[1] + push * dy / r]
            })
            .collect();
        render_frame(&pins, &config, args.seed + 1 + t as u64)?
            .save_png(frames_dir.join(format!("frame_{t:03}.png")))?;
        truth.extend(pins.iter().flatten().copied());
    }
    let n = base.len();
    write_npz(
        &args.out_dir.join("truth.npz"),
        &[
            (
                "reference",
                NpyArray::new(
                    vec![n, 2],
                    NpyData::F32(base.iter().flatten().copied().collect()),
                ),
            ),
            (
                "positions",
                NpyArray::new(vec![args.frames, n, 2], NpyData::F32(truth)),
            ),
        ],
    )?;
    eprintln!(
        "{} frames of {n} pins → {}",
        args.frames,
        args.out_dir.display()
    );
    Ok(())
}

fn detect(args: &DetectArgs) -> Result<()> {
    if args.out != "-" {
        let out = std::path::Path::new(&args.out);
        super::refuse_same_path("--out", out, &[("the frame", &args.frame)])?;
        super::warn_on_extension("--out", out, &["json"], "JSON");
    }
    let frame = GrayFrame::load_png(&args.frame)?;
    let mut detector = PinDetector::new(args.detector.config()?)?;
    let dome = detector
        .find_dome(&frame)
        .with_context(|| format!("finding the dome in {}", args.frame.display()))?;
    detector.set_dome(Some(dome));
    let pins = detector.detect(&frame)?;
    if let Some(n) = args.expected_pins {
        if pins.len() != n {
            bad_input!(
                "{}: expected {n} pins, detected {}",
                args.frame.display(),
                pins.len()
            );
        }
    }
    let out = DetectOutput {
        frame: args.frame.display().to_string(),
        width: frame.width(),
        height: frame.height(),
        count: pins.len(),
        dome,
        pins: &pins,
    };
    let text = serde_json::to_string_pretty(&out)?;
    if args.out == "-" {
        println!("{text}");
    } else {
        super::write_output(std::path::Path::new(&args.out), text + "\n")?;
        eprintln!("{} pins → {}", pins.len(), args.out);
    }
    Ok(())
}

fn track(args: &TrackArgs) -> Result<()> {
    super::refuse_same_path("--out", &args.out, &[("--reference", &args.reference)])?;
    super::warn_on_extension("--out", &args.out, &["npz"], "a .npz archive");
    let reference = GrayFrame::load_png(&args.reference)?;
    let mut frames = PngSequence::open(&args.frames)?;
    let names: Vec<String> = frames
        .files()
        .iter()
        .map(|p| {
            p.file_name()
                .unwrap_or_default()
                .to_string_lossy()
                .into_owned()
        })
        .collect();
    let tracker = TrackerConfig {
        radius_px: args.radius_px,
        max_lost_frames: args.max_lost_frames,
    };
    let result = track_frames(
        &reference,
        &mut frames,
        args.detector.config()?,
        tracker,
        args.expected_pins,
    )
    .map_err(|e| match e {
        activetouch_hal::HalError::Reference(ref m) if !m.starts_with("frame ") => {
            anyhow::anyhow!("{}: {e}", args.reference.display())
        }
        other => anyhow::anyhow!("{}: {other}", args.frames.display()),
    })?;
    let lost: usize = result.steps.iter().map(|s| s.lost).sum();
    let metadata = serde_json::json!({
        "generator": "activetouch pins track",
        "units": "px (pixel centres at integers); displacements = position - reference; \
                  the tap layout is dx0, dy0, dx1, dy1, ...",
        "reference": args.reference.display().to_string(),
        "frames": names,
        "n_pins": result.reference.n_pins(),
        "n_frames": result.n_frames,
        "radius_px": args.radius_px,
        "lost_pin_frames": lost,
    });
    let mut arrays = result.npz_arrays();
    arrays.push((
        "metadata",
        NpyArray::new(vec![], NpyData::Str(metadata.to_string())),
    ));
    write_npz(&args.out, &arrays)?;
    eprintln!(
        "{} pins tracked through {} frames ({} pin-frames kept their previous position) → {}",
        result.reference.n_pins(),
        result.n_frames,
        lost,
        args.out.display()
    );
    Ok(())
}

/// iCub fingertip tools.
#[derive(Args, Debug)]
pub struct IcubArgs {
    #[command(subcommand)]
    pub command: IcubCommand,
}

#[derive(Subcommand, Debug)]
pub enum IcubCommand {
    /// Decode fingertip CAN frames (candump log or live interface) → .npz of readings.
    Dump(DumpArgs),
}

#[derive(Args, Debug)]
pub struct DumpArgs {
    /// A candump log (`candump -l` format).
    #[arg(long, conflicts_with = "iface")]
    pub candump: Option<PathBuf>,
    /// A live SocketCAN interface such as can0 (needs the `socketcan` feature).
    #[arg(long)]
    pub iface: Option<String>,
    /// Keep only frames recorded on this interface (candump logs).
    #[arg(long)]
    pub log_iface: Option<String>,
    /// Fingertip board address (0..15); with --triangle, keeps one fingertip.
    #[arg(long, requires = "triangle")]
    pub board: Option<u8>,
    /// Fingertip triangle number (0..15).
    #[arg(long, requires = "board")]
    pub triangle: Option<u8>,
    /// Readings per fingertip averaged into its no-contact baseline (0 = no compensation).
    #[arg(long, default_value_t = 10)]
    pub baseline_readings: usize,
    /// Also cut consecutive readings into taps of this many samples (`taps` array).
    #[arg(long)]
    pub samples_per_tap: Option<usize>,
    /// Stop after this many readings (needed to end a live capture).
    #[arg(long)]
    pub max_readings: Option<usize>,
    /// Stop a live capture when nothing arrived for this long (s).
    #[arg(long, default_value_t = 2.0)]
    pub idle_timeout_s: f64,
    /// Output .npz.
    #[arg(long)]
    pub out: PathBuf,
}

pub fn icub(args: &IcubArgs) -> Result<()> {
    match &args.command {
        IcubCommand::Dump(a) => dump(a),
    }
}

fn dump(args: &DumpArgs) -> Result<()> {
    if let Some(candump) = &args.candump {
        super::refuse_same_path("--out", &args.out, &[("--candump", candump)])?;
    }
    super::warn_on_extension("--out", &args.out, &["npz"], "a .npz archive");
    let filter = args.board.zip(args.triangle);
    if let Some((b, t)) = filter {
        if b > 15 || t > 15 {
            bad_input!("--board {b} / --triangle {t}: both must be in 0..15");
        }
    }
    if !(args.idle_timeout_s.is_finite() && args.idle_timeout_s > 0.0) {
        bad_input!("--idle-timeout-s must be a positive number of seconds");
    }
    if args.samples_per_tap == Some(0) {
        bad_input!("--samples-per-tap must be at least 1");
    }
    let idle = Duration::from_secs_f64(args.idle_timeout_s);
    let (dump, source, corrupt, first_errors) = match (&args.candump, &args.iface) {
        (Some(path), None) => {
            let mut replay = CandumpReplay::open(path)?;
            if let Some(i) = &args.log_iface {
                replay = replay.with_interface(i);
            }
            let d = icub::dump(
                &mut replay,
                filter,
                args.max_readings,
                idle,
                args.baseline_readings,
            )?;
            let errors: Vec<String> = replay
                .errors()
                .iter()
                .take(5)
                .map(|e| e.to_string())
                .collect();
            (
                d,
                path.display().to_string(),
                replay.corrupt_lines(),
                errors,
            )
        }
        (None, Some(iface)) => {
            let d = dump_iface(iface, filter, args, idle)?;
            (d, iface.clone(), 0, Vec::new())
        }
        _ => bad_input!("give exactly one of --candump FILE or --iface NAME"),
    };
    let stats = dump.stats;
    for e in &first_errors {
        eprintln!("warning: {e}");
    }
    let metadata = serde_json::json!({
        "generator": "activetouch icub dump",
        "source": source,
        "units": "raw: converter counts (high = no load); pressure = 255 - raw - baseline",
        "corrupt_lines": corrupt,
        "frames": stats.frames,
        "readings": stats.readings,
        "invalid_frames": stats.invalid_frames,
        "other_fingertips": stats.other_sources,
        "orphan_tails": stats.orphan_tails,
        "replaced_heads": stats.replaced_heads,
        "baselines": dump.baselines.iter().map(|((b, t), base)| serde_json::json!({
            "board": b, "triangle": t, "values": base.values.to_vec()
        })).collect::<Vec<_>>(),
    });
    let mut arrays = dump.npz_arrays(args.samples_per_tap);
    arrays.push((
        "metadata",
        NpyArray::new(vec![], NpyData::Str(metadata.to_string())),
    ));
    let counts = format!(
        "{} readings from {} frames ({} corrupt lines, {} invalid frames, {} orphan tails)",
        stats.readings, stats.frames, corrupt, stats.invalid_frames, stats.orphan_tails,
    );
    if dump.readings.is_empty() {
        bad_input!("{source}: no complete fingertip reading (head + tail) found: {counts}; nothing written");
    }
    write_npz(&args.out, &arrays)?;
    eprintln!("{counts} → {}", args.out.display());
    Ok(())
}

#[cfg(feature = "socketcan")]
fn dump_iface(
    iface: &str,
    filter: Option<(u8, u8)>,
    args: &DumpArgs,
    idle: Duration,
) -> Result<icub::Dump> {
    let mut t = icub::SocketCanTransport::open(iface)?;
    Ok(icub::dump(
        &mut t,
        filter,
        args.max_readings,
        idle,
        args.baseline_readings,
    )?)
}

#[cfg(not(feature = "socketcan"))]
fn dump_iface(
    iface: &str,
    _filter: Option<(u8, u8)>,
    _args: &DumpArgs,
    _idle: Duration,
) -> Result<icub::Dump> {
    anyhow::bail!(
        "--iface {iface}: live CAN interfaces need the `socketcan` feature \
         (cargo build --release -p activetouch --features socketcan); or record with \
         `candump -l {iface}` and pass --candump"
    )
}
