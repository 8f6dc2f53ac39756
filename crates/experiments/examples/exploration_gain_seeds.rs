//! Robustness of the exploration gain sweep (Fig. 11, Table II) over seeds: for each gain, how
//! many runs close, touch alone and touch + vision (σ = 0.3), and the median contacts before
//! touch alone is lost. `cargo run --release -p activetouch-experiments --example
//! exploration_gain_seeds -- [SEEDS]` (default 12: the report's seeds and seeds + 1000·k).

use activetouch_control::RunStatus;
use activetouch_experiments::common::{train_edge, BASE_SEED};
use activetouch_experiments::exploration::{run_one, visual_contour, DISK_RADIUS_MM, SWEEP_SIGMA};
use activetouch_sim::{EdgeSetup, Object};

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let seeds: u64 = match std::env::args().nth(1) {
        Some(a) => a.parse().map_err(|e| format!("SEEDS {a:?}: {e}"))?,
        None => 12,
    };
    let setup = EdgeSetup::tactip_edge();
    let trained = train_edge(&setup, BASE_SEED)?;
    let disk = Object::disk([0.0, 0.0], DISK_RADIUS_MM)?;
    let contour = visual_contour(&disk, BASE_SEED + 200)?;
    println!("gain | touch closed | touch + vision closed | touch lost after (taps)");
    for (g, gain) in [0.5, 1.0, 1.5, 2.0].into_iter().enumerate() {
        let (mut touch, mut fused, mut lost_after) = (0, 0, Vec::new());
        for k in 0..seeds {
            // The report's seeds for k = 0 (touch 500 + g, touch + vision 510 + g).
            let seed = BASE_SEED + 500 + g as u64 + 1000 * k;
            let t = run_one(&setup, &trained.model, &disk, None, None, gain, seed)?;
            let v = run_one(
                &setup,
                &trained.model,
                &disk,
                Some(&contour),
                Some(SWEEP_SIGMA),
                gain,
                seed + 10,
            )?;
            touch += usize::from(t.status == RunStatus::Closed);
            fused += usize::from(v.status == RunStatus::Closed);
            if t.status == RunStatus::Lost {
                lost_after.push(t.summary.n_taps);
            }
        }
        lost_after.sort_unstable();
        let median = lost_after.get(lost_after.len() / 2);
        println!(
            "{gain} | {touch} / {seeds} | {fused} / {seeds} | {} lost, median {}",
            lost_after.len(),
            median.map_or("-".to_string(), |m| m.to_string())
        );
    }
    Ok(())
}
