//! Temporary tuning harness (noise from env JSON).
mod common;
use activetouch_sim::icub::{IcubFingertip, IcubNoise};
use activetouch_sim::tactip::{TactipEdgeSensor, TactipNoise};
use activetouch_sim::*;

#[test]
fn tune() {
    let which = std::env::var("TUNE").unwrap_or_default();
    let angles: usize = std::env::var("ANGLES").ok().and_then(|s| s.parse().ok()).unwrap_or(18);
    let (setup, rtr, rte) = if which == "tactip" {
        let n: TactipNoise = std::env::var("NOISE").ok().map(|s| serde_json::from_str(&s).unwrap()).unwrap_or(TactipNoise::calibrated());
        (EdgeSetup::tactip_edge_with(TactipEdgeSensor::with_noise(n)), 5, 2)
    } else if which == "icub" {
        let n: IcubNoise = std::env::var("NOISE").ok().map(|s| serde_json::from_str(&s).unwrap()).unwrap_or(IcubNoise::calibrated());
        (EdgeSetup::icub_edge_with(IcubFingertip::with_noise(n)), 1, 1)
    } else {
        return;
    };
    let o = |split, r| GenerateOptions { n_angles: Some(angles), repeats: Some(r), ..GenerateOptions::new(5, split) };
    let train = generate_edge(&setup, &o(Split::Train, rtr)).unwrap();
    let test = generate_edge(&setup, &o(Split::Test, rte)).unwrap();
    if std::env::var("SHOW").is_ok() {
        for (label, tap) in examples::fig5_taps(setup.kind(), 1).unwrap() {
            let n = tap.n_dims();
            let maxes: Vec<f32> = (0..n).map(|k| (0..tap.n_samples()).map(|j| tap.sample(j)[k].abs()).fold(0.0, f32::max)).collect();
            eprintln!("{label}: max per dim {:?}", &maxes[..n.min(24)]);
        }
    }
    let e = common::errors_by_location(&train, &test);
    let (mut sl, mut sa) = (0.0, 0.0);
    for (x, (el, ea)) in test.grid().locations_mm().iter().zip(&e) {
        eprintln!("  loc {x:7.2}: e_loc {el:5.2} e_ang {ea:5.1}");
        sl += el; sa += ea;
    }
    eprintln!("mean e_loc {:.2} e_ang {:.1}", sl / e.len() as f64, sa / e.len() as f64);
}
