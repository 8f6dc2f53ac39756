use activetouch_control::*;
use activetouch_experiments::common::*;
use activetouch_sim::{Object, SensorKind};
fn main() {
    let kind: SensorKind = std::env::args().nth(1).unwrap_or("icub-edge".into()).parse().unwrap();
    let thr: f64 = std::env::args().nth(2).map(|s| s.parse().unwrap()).unwrap_or(0.8);
    let setup = edge_setup(kind);
    let trained = train_edge(&setup, BASE_SEED).unwrap();
    let o = Object::disk([0.0, 0.0], 20.0).unwrap();
    let cfg = FollowConfig { threshold: thr, radial: radial_axis(&setup), max_taps: 60, ..FollowConfig::default() };
    let pol = Fixation { target_mm: 0.0, exploratory_step_mm: 2.0 };
    let run = follow_on_physics(&setup, &trained.model, &o, &pol, &cfg, None, 0.0, 7, None).unwrap();
    for s in run.steps.iter().take(40) {
        let t = s.truth.unwrap();
        println!("p=({:.1},{:.1}) r_est={:.1} true_r={:.2} map={:.0} true={:.0} conf={:.3} dec={} mv=({:.1},{:.1})", s.sensor_mm[0], s.sensor_mm[1], s.radial_estimate_mm, t.signed_distance_mm, s.map_angle_deg, t.tangent_deg, s.confidence, s.decided, s.move_mm[0], s.move_mm[1]);
    }
    println!("{:?} {}", run.status, run.reason);
}
