//! Beyond the papers: the information-gain policy ([`activetouch_control::InfoGain`]) against
//! the papers' passive and active (fixation) perception, on the same Monte Carlo (angle/position
//! paper §III-B/C: same thresholds, iterations, seed and test taps) for two setups — the
//! angle/position iCub setup and the TacTip edge setup of the exploration paper — as mean error
//! against mean reaction time.
//!
//! Info-gain runs twice, with the policy's two predictions of the next tap's evidence
//! ([`InfoGain::new`]: eq. 1 of `activetouch_control::infogain`; [`InfoGain::from_training`]:
//! the cross-validated eq. 1b). The claim checked, per setup and variant: info-gain reaches active fixation's best angle and best
//! position error (each within the larger of the two points' standard errors) with at least
//! 20 % fewer mean taps, **or** has a lower error than active fixation at equal mean taps
//! (its error below active's curve, interpolated linearly in reaction time, on average over its
//! points in the common reaction-time range) — for angle and for position. Either can fail; the
//! report says which held and by how much.

use crate::angle_position::{fig7_panels, thresholds, ErrorCurve};
use crate::common::{self, Effort, BASE_SEED};
use crate::output::{csv, json, Cell};
use crate::plot::{self, PALETTE};
use crate::report::{Claim, PaperSection};
use crate::ExperimentError;
use activetouch_control::{InfoGain, InfoGainConfig};
use activetouch_perception::validation::{
    run_validation, run_validation_with_policy, LikelihoodTable, ThresholdResult, ValidationConfig,
    ValidationMode, ValidationResult,
};
use activetouch_sim::EdgeSetup;
use std::path::Path;

/// Fewer mean taps info-gain must need to reach active fixation's best errors.
pub const TAP_SAVING: f64 = 0.2;

/// Runs both setups into `dir`.
pub fn run(dir: &Path, effort: Effort) -> Result<PaperSection, ExperimentError> {
    let mut section = PaperSection {
        title: "Beyond the papers: where to tap next by expected information gain".into(),
        paper_file: "active-angle-position-perception.txt".into(),
        ..Default::default()
    };
    section.notes.push(
        "Info-gain (crates/control/src/infogain.rs, docs/infogain.md) moves after every tap that \
         does not decide to the reachable location whose next tap is expected to reduce the \
         angle entropy most; passive and active fixation are the papers' modes. All run the \
         same Monte Carlo (same thresholds, iterations, seed and test taps). Two predictions \
         of the next tap's evidence are compared: eq. 1, the expected log-likelihood under the \
         model's own histograms, and eq. 1b, the same expectation cross-validated on the \
         training taps (each tap left out of its own class). Neither is tuned per setup."
            .into(),
    );
    // The active targets are the papers' fixation points: the iCub's centre class (9 mm, as
    // in Fig. 7) and r = 0 on the TacTip edge (the exploration paper's r_fix).
    let setups = [
        (
            "iCub angle/position",
            "beyond_icub",
            EdgeSetup::icub_edge(),
            9.0,
        ),
        (
            "TacTip edge",
            "beyond_tactip",
            EdgeSetup::tactip_edge(),
            0.0,
        ),
    ];
    for (label, stem, setup, target_mm) in setups {
        crate::progress::stage(&format!("{label}: training the model"));
        let trained = common::train_edge(&setup, BASE_SEED)?;
        let table = LikelihoodTable::from_model(&trained.model, &trained.test)?;
        let config = InfoGainConfig::default();
        let policies = [
            InfoGain::new(&trained.model, config)?,
            InfoGain::from_training(&trained.model, &trained.train, config)?,
        ];
        crate::progress::stage(&format!(
            "{label}: passive, active and info-gain validation"
        ));
        let results = compare(&table, &policies, target_mm, effort)?;
        write(dir, stem, &results)?;
        let curves: Vec<ErrorCurve> = results
            .iter()
            .zip(MODES)
            .zip(PALETTE)
            .map(|((r, name), color)| ErrorCurve::line(name, &r.results, color))
            .collect();
        let charts = fig7_panels([label; 4], &curves);
        // Errors against reaction time only (panels C, D): the comparison at equal taps.
        plot::panels(&dir.join(stem), (1100, 420), 2, &charts[2..])?;
        section.figures.push(stem.into());
        for (variant, result) in ["eq. 1", "cross-validated eq. 1b"]
            .iter()
            .zip(&results[2..])
        {
            section.claims.push(claim(
                &format!("{label}, info-gain {variant}"),
                &results[1].results,
                &result.results,
            ));
        }
    }
    Ok(section)
}

/// The curves of each setup, in the order of [`compare`]'s results.
const MODES: [&str; 4] = [
    "passive",
    "active fixation",
    "info-gain (eq. 1)",
    "info-gain (cross-validated, eq. 1b)",
];

/// Passive, active fixation on `target_mm`, then info-gain with each policy, in that order.
fn compare(
    table: &LikelihoodTable,
    policies: &[InfoGain],
    target_mm: f64,
    effort: Effort,
) -> Result<Vec<ValidationResult>, ExperimentError> {
    let config =
        |mode| ValidationConfig::new(mode, thresholds(), effort.iterations(), BASE_SEED + 26);
    let passive = run_validation(table, &config(ValidationMode::Passive))?;
    let mut active_config = config(ValidationMode::Active);
    active_config.target_location_mm = Some(target_mm);
    let active = run_validation(table, &active_config)?;
    let mut results = vec![passive, active];
    for policy in policies {
        results.push(run_validation_with_policy(
            table,
            &config(ValidationMode::InfoGain),
            policy,
        )?);
    }
    Ok(results)
}

fn write(dir: &Path, stem: &str, results: &[ValidationResult]) -> Result<(), ExperimentError> {
    json(dir, stem, &results)?;
    csv(
        dir,
        stem,
        &[
            "mode",
            "threshold",
            "mean_angle_error_deg",
            "mean_position_error_mm",
            "mean_reaction_time_taps",
            "capped_trials",
            "se_angle_error_deg",
            "se_position_error_mm",
            "se_reaction_time_taps",
        ],
        results.iter().zip(MODES).flat_map(|(r, mode)| {
            r.results.iter().map(move |t| {
                let [a, p, n] = t.standard_errors();
                vec![
                    Cell::from(mode.to_string()),
                    t.threshold.into(),
                    t.mean_angle_error_deg.into(),
                    t.mean_position_error_mm.into(),
                    t.mean_reaction_time_taps.into(),
                    t.capped_trials.into(),
                    a.into(),
                    p.into(),
                    n.into(),
                ]
            })
        }),
    )?;
    Ok(())
}

/// Which error of a result: angle (deg) or position (mm), with its standard error.
#[derive(Clone, Copy)]
pub enum Quantity {
    Angle,
    Position,
}

impl Quantity {
    fn of(self, r: &ThresholdResult) -> (f64, f64) {
        let [a, p, _] = r.standard_errors();
        match self {
            Quantity::Angle => (r.mean_angle_error_deg, a),
            Quantity::Position => (r.mean_position_error_mm, p),
        }
    }
}

/// The comparison of one quantity (see the module docs).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Comparison {
    /// Active fixation's best error and its mean taps.
    pub active_best: f64,
    pub active_taps: f64,
    /// Info-gain's fewest mean taps with an error within the band of `active_best`, if any.
    pub infogain_taps: Option<f64>,
    /// Mean of (active's interpolated error − info-gain's error) over info-gain's points in the
    /// common reaction-time range; `None` when the ranges do not overlap.
    pub mean_advantage: Option<f64>,
}

impl Comparison {
    pub fn fewer_taps(&self) -> bool {
        self.infogain_taps
            .is_some_and(|t| t <= (1.0 - TAP_SAVING) * self.active_taps)
    }
    pub fn lower_error(&self) -> bool {
        self.mean_advantage.is_some_and(|d| d > 0.0)
    }
    pub fn holds(&self) -> bool {
        self.fewer_taps() || self.lower_error()
    }
}

/// Compares info-gain's curve with active fixation's for `quantity`.
pub fn compare_curves(
    active: &[ThresholdResult],
    infogain: &[ThresholdResult],
    quantity: Quantity,
) -> Comparison {
    let best = active
        .iter()
        .filter(|r| quantity.of(r).0.is_finite())
        .min_by(|a, b| quantity.of(a).0.total_cmp(&quantity.of(b).0));
    let Some(best) = best else {
        return Comparison {
            active_best: f64::NAN,
            active_taps: f64::NAN,
            infogain_taps: None,
            mean_advantage: None,
        };
    };
    let (active_best, active_se) = quantity.of(best);
    let infogain_taps = infogain
        .iter()
        .filter(|r| {
            let (e, se) = quantity.of(r);
            e <= active_best + active_se.max(se)
        })
        .map(|r| r.mean_reaction_time_taps)
        .min_by(f64::total_cmp);
    let mut curve: Vec<(f64, f64)> = active
        .iter()
        .map(|r| (r.mean_reaction_time_taps, quantity.of(r).0))
        .filter(|p| p.0.is_finite() && p.1.is_finite())
        .collect();
    curve.sort_by(|a, b| a.0.total_cmp(&b.0));
    let diffs: Vec<f64> = infogain
        .iter()
        .filter_map(|r| {
            let at = interpolate(&curve, r.mean_reaction_time_taps)?;
            Some(at - quantity.of(r).0)
        })
        .collect();
    Comparison {
        active_best,
        active_taps: best.mean_reaction_time_taps,
        infogain_taps,
        mean_advantage: (!diffs.is_empty()).then(|| diffs.iter().sum::<f64>() / diffs.len() as f64),
    }
}

/// Piecewise-linear value of a curve sorted by x at `x`, `None` outside its range.
fn interpolate(curve: &[(f64, f64)], x: f64) -> Option<f64> {
    let (first, last) = (curve.first()?, curve.last()?);
    if !(x >= first.0 && x <= last.0) {
        return None;
    }
    let i = curve.partition_point(|p| p.0 < x);
    if i == 0 {
        return Some(first.1);
    }
    let (a, b) = (curve[i - 1], curve[i]);
    if b.0 == a.0 {
        return Some(a.1.min(b.1));
    }
    Some(a.1 + (b.1 - a.1) * (x - a.0) / (b.0 - a.0))
}

fn claim(label: &str, active: &[ThresholdResult], infogain: &[ThresholdResult]) -> Claim {
    let angle = compare_curves(active, infogain, Quantity::Angle);
    let position = compare_curves(active, infogain, Quantity::Position);
    let describe = |c: &Comparison, unit: &str| {
        let reach = match c.infogain_taps {
            Some(t) => format!(
                "reached in {t:.2} taps ({:+.0} %)",
                100.0 * (t / c.active_taps - 1.0)
            ),
            None => "not reached".to_string(),
        };
        let advantage = match c.mean_advantage {
            Some(d) => format!("{d:+.3} {unit} lower at equal taps"),
            None => "no common taps range".to_string(),
        };
        format!(
            "active best {:.3} {unit} at {:.2} taps; info-gain {reach}, {advantage}",
            c.active_best, c.active_taps
        )
    };
    Claim::new(
        label,
        "info-gain reaches active fixation's best angle and position errors with ≥ 20 % fewer \
         mean taps, or has lower error at equal mean taps (each of angle and position)",
        "— (not in the papers)",
        format!(
            "angle: {}; position: {}",
            describe(&angle, "°"),
            describe(&position, "mm")
        ),
        angle.holds() && position.holds(),
    )
}

#[cfg(test)]
mod tests {
    use super::*;

    fn point(taps: f64, angle: f64) -> ThresholdResult {
        ThresholdResult {
            threshold: 0.5,
            mean_angle_error_deg: angle,
            mean_position_error_mm: angle / 10.0,
            mean_reaction_time_taps: taps,
            std_angle_error_deg: 0.0,
            std_position_error_mm: 0.0,
            std_reaction_time_taps: 0.0,
            capped_trials: 0,
            iterations: 100,
        }
    }

    #[test]
    fn fewer_taps_to_the_same_error_holds_and_more_taps_does_not() {
        let active = [point(1.0, 10.0), point(5.0, 4.0), point(10.0, 3.0)];
        let faster = [point(1.0, 9.0), point(4.0, 3.0)];
        let c = compare_curves(&active, &faster, Quantity::Angle);
        assert_eq!((c.active_best, c.active_taps), (3.0, 10.0));
        assert_eq!(c.infogain_taps, Some(4.0));
        assert!(c.fewer_taps() && c.holds());
        let slower = [point(2.0, 12.0), point(9.5, 3.0)];
        let c = compare_curves(&active, &slower, Quantity::Angle);
        assert!(!c.fewer_taps());
        // at 2 taps active is at 8.5°, at 9.5 taps at 3.1°: info-gain is worse on average
        assert!(!c.lower_error() && !c.holds(), "{c:?}");
    }

    #[test]
    fn interpolation_stays_inside_the_curve() {
        let curve = [(1.0, 10.0), (3.0, 6.0)];
        assert_eq!(interpolate(&curve, 2.0), Some(8.0));
        assert_eq!(interpolate(&curve, 0.5), None);
        assert_eq!(interpolate(&curve, 3.5), None);
        assert_eq!(interpolate(&curve, 1.0), Some(10.0));
    }
}
