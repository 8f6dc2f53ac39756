//! `activetouch train | likelihood | validate`: the perception core from the command line.

use std::path::PathBuf;

use anyhow::{Context, Result};

use super::bad_input;
use activetouch_workflow::progress::{Progress, Reporter};

fn mode_name(mode: Mode) -> &'static str {
    match mode {
        Mode::Passive => "passive",
        Mode::Active => "active",
        Mode::Infogain => "infogain",
    }
}
use clap::{Args, ValueEnum};

use activetouch_perception::npy::{write_npz, NpyArray, NpyData};
use activetouch_perception::validation::{
    run_validation_with_progress, LikelihoodTable, ValidationConfig, ValidationMode,
    DEFAULT_MAX_TAPS,
};
use activetouch_perception::{
    Dataset, HistogramConfig, HistogramModel, DEFAULT_EPSILON, DEFAULT_N_BINS,
};

/// Train a histogram likelihood model (manipulation paper eq. 3) from a dataset.
#[derive(Args, Debug)]
pub struct TrainArgs {
    /// Training dataset (.npz: taps, location_index, identity_index, locations_mm, identities_deg).
    #[arg(long)]
    pub data: PathBuf,
    /// Number of equal bins per data dimension.
    #[arg(long, default_value_t = DEFAULT_N_BINS)]
    pub bins: usize,
    /// Regularising count ε added to every bin (eq. 3).
    #[arg(long, default_value_t = DEFAULT_EPSILON, allow_negative_numbers = true)]
    pub epsilon: f64,
    /// Where to write the model (bincode with a magic + format-version header).
    #[arg(long)]
    pub out: PathBuf,
}

/// Evaluate a model on every tap of a dataset; writes loglik f64 [n_taps, n_locations, n_identities].
#[derive(Args, Debug)]
pub struct LikelihoodArgs {
    /// Model written by `activetouch train` (.bin).
    #[arg(long)]
    pub model: PathBuf,
    /// Dataset to evaluate (.npz, with the model's class grid and tap dimensions).
    #[arg(long)]
    pub data: PathBuf,
    /// Output .npz: loglik, location_index, identity_index, locations_mm, identities_deg.
    #[arg(long)]
    pub out: PathBuf,
}

#[derive(ValueEnum, Clone, Copy, Debug)]
pub enum Mode {
    /// Sensor fixed during each perception.
    Passive,
    /// After each tap move by target − x_MAP (fixation), shifting the belief.
    Active,
    /// After each tap move where the next tap is expected to reduce the angle entropy most.
    Infogain,
}

/// Offline Monte Carlo validation (angle/position paper §III-B/C) writing JSON results.
#[derive(Args, Debug)]
pub struct ValidateArgs {
    /// Model written by `activetouch train` (.bin).
    #[arg(long)]
    pub model: PathBuf,
    /// Test dataset (.npz; every class needs at least one tap).
    #[arg(long)]
    pub data: PathBuf,
    /// passive: the sensor stays put; active: it moves to the fixation target after each tap.
    #[arg(long, value_enum)]
    pub mode: Mode,
    /// Comma-separated decision thresholds, each in (0, 1].
    #[arg(long, value_delimiter = ',', required = true, num_args = 1..)]
    pub thresholds: Vec<f64>,
    /// Trials per threshold.
    #[arg(long, default_value_t = 10_000)]
    pub iterations: usize,
    /// Active-mode fixation target in mm, on the grid's location axis (default: the grid's
    /// centre location; the nearest location class is fixated).
    #[arg(long)]
    pub target_location_mm: Option<f64>,
    /// Safeguard: a trial stops and decides by MAP after this many taps.
    #[arg(long, default_value_t = DEFAULT_MAX_TAPS)]
    pub max_taps: usize,
    /// Seed of the Monte Carlo draws: the same seed gives the same results on any thread count.
    #[arg(long, default_value_t = 0)]
    pub seed: u64,
    /// Output JSON: per threshold mean angle error (deg), position error (mm), reaction time (taps).
    #[arg(long)]
    pub out: PathBuf,
}

pub fn train(args: &TrainArgs) -> Result<()> {
    if args.bins == 0 {
        bad_input!("--bins must be at least 1");
    }
    if !(args.epsilon.is_finite() && args.epsilon > 0.0) {
        bad_input!("--epsilon must be a positive number, got {}", args.epsilon);
    }
    super::refuse_same_path("--out", &args.out, &[("--data", &args.data)])?;
    super::warn_on_extension("--out", &args.out, &["bin"], "a model (.bin)");
    let progress = Reporter::stderr("train", Some(3), "steps");
    progress.set_message(&format!("loading {}", args.data.display()));
    let data = Dataset::load_npz(&args.data).context("loading the training data")?;
    progress.inc(1);
    let config = HistogramConfig {
        n_bins: args.bins,
        epsilon: args.epsilon,
    };
    progress.set_message(&format!(
        "training on {} taps of {} classes",
        data.len(),
        data.grid().n_classes()
    ));
    let model = HistogramModel::train(&data, &config)
        .with_context(|| format!("training on {}", args.data.display()))?;
    progress.inc(1);
    progress.set_message(&format!("writing {}", args.out.display()));
    model.save(&args.out)?;
    progress.inc(1);
    progress.finish();
    println!(
        "trained {} classes ({} locations × {} identities), {} dims, {} bins, epsilon {} -> {}",
        model.n_classes(),
        model.grid().n_locations(),
        model.grid().n_identities(),
        model.n_dims(),
        model.n_bins(),
        model.epsilon(),
        args.out.display()
    );
    Ok(())
}

fn load_pair(model: &PathBuf, data: &PathBuf) -> Result<(HistogramModel, Dataset)> {
    let m = HistogramModel::load(model).context("loading the model")?;
    let d = Dataset::load_npz(data).context("loading the data")?;
    if d.n_dims() != m.n_dims() {
        bad_input!(
            "{}: taps have {} dims but the model {} was trained on {}",
            data.display(),
            d.n_dims(),
            model.display(),
            m.n_dims()
        );
    }
    if d.grid() != m.grid() {
        bad_input!(
            "{}: its class grid ({} locations × {} identities) differs from the model's ({} × {})",
            data.display(),
            d.grid().n_locations(),
            d.grid().n_identities(),
            m.grid().n_locations(),
            m.grid().n_identities()
        );
    }
    Ok((m, d))
}

pub fn likelihood(args: &LikelihoodArgs) -> Result<()> {
    super::refuse_same_path(
        "--out",
        &args.out,
        &[("--model", &args.model), ("--data", &args.data)],
    )?;
    super::warn_on_extension("--out", &args.out, &["npz"], "a .npz archive");
    let (model, data) = load_pair(&args.model, &args.data)?;
    let loglik = model.log_likelihood_batch(data.taps())?;
    let grid = model.grid();
    let n = data.len();
    let labels = |v: &[usize]| NpyData::I32(v.iter().map(|&x| x as i32).collect());
    write_npz(
        &args.out,
        &[
            (
                "loglik",
                NpyArray::new(
                    vec![n, grid.n_locations(), grid.n_identities()],
                    NpyData::F64(loglik),
                ),
            ),
            (
                "location_index",
                NpyArray::new(vec![n], labels(data.location_index())),
            ),
            (
                "identity_index",
                NpyArray::new(vec![n], labels(data.identity_index())),
            ),
            (
                "locations_mm",
                NpyArray::new(
                    vec![grid.n_locations()],
                    NpyData::F64(grid.locations_mm().to_vec()),
                ),
            ),
            (
                "identities_deg",
                NpyArray::new(
                    vec![grid.n_identities()],
                    NpyData::F64(grid.identities_deg().to_vec()),
                ),
            ),
        ],
    )?;
    println!(
        "wrote log-likelihoods of {n} taps × {} classes -> {}",
        grid.n_classes(),
        args.out.display()
    );
    Ok(())
}

pub fn validate(args: &ValidateArgs) -> Result<()> {
    if let Some(t) = args.thresholds.iter().find(|t| !(**t > 0.0 && **t <= 1.0)) {
        bad_input!("--thresholds: {t} is outside (0, 1]");
    }
    if args.iterations == 0 {
        bad_input!("--iterations must be at least 1");
    }
    if args.max_taps == 0 {
        bad_input!("--max-taps must be at least 1");
    }
    if let Some(x) = args.target_location_mm {
        if !x.is_finite() {
            bad_input!("--target-location-mm must be a finite number");
        }
    }
    super::refuse_same_path(
        "--out",
        &args.out,
        &[("--model", &args.model), ("--data", &args.data)],
    )?;
    super::warn_on_extension("--out", &args.out, &["json"], "JSON");
    let (model, data) = load_pair(&args.model, &args.data)?;
    let table = LikelihoodTable::from_model(&model, &data)
        .with_context(|| format!("preparing the test data {}", args.data.display()))?;
    let mode = match args.mode {
        Mode::Passive => ValidationMode::Passive,
        Mode::Active => ValidationMode::Active,
        Mode::Infogain => ValidationMode::InfoGain,
    };
    let mut config =
        ValidationConfig::new(mode, args.thresholds.clone(), args.iterations, args.seed);
    config.target_location_mm = args.target_location_mm;
    config.max_taps = args.max_taps;
    let progress = Reporter::stderr(
        &format!("validate ({})", mode_name(args.mode)),
        Some(args.iterations as u64),
        "trials",
    );
    let result = match mode {
        ValidationMode::InfoGain => {
            let policy = activetouch_control::InfoGain::new(&model, Default::default())?;
            activetouch_perception::validation::run_validation_with_policy(
                &table, &config, &policy,
            )?
        }
        _ => run_validation_with_progress(&table, &config, &|_, _| progress.inc(1))?,
    };
    progress.finish();
    let json = serde_json::to_string_pretty(&result)?;
    super::write_output(&args.out, json + "\n")?;
    // means ± their standard errors
    println!(
        "threshold  angle_err_deg (± se)  position_err_mm (± se)  reaction_taps (± se)  capped"
    );
    for r in &result.results {
        let [angle_se, position_se, taps_se] = r.standard_errors();
        println!(
            "{:9.3}  {:9.3} ± {:<8.3}  {:11.3} ± {:<8.3}  {:10.3} ± {:<7.3}  {:6}",
            r.threshold,
            r.mean_angle_error_deg,
            angle_se,
            r.mean_position_error_mm,
            position_se,
            r.mean_reaction_time_taps,
            taps_se,
            r.capped_trials
        );
    }
    Ok(())
}
