use activetouch_control::*;
use activetouch_experiments::common::*;
use activetouch_sim::{Object, SensorKind};
fn main() {
    let kind: SensorKind = std::env::args().nth(1).unwrap_or("icub-edge".into()).parse().unwrap();
    let setup = edge_setup(kind);
    let t0 = std::time::Instant::now();
    let trained = train_edge(&setup, BASE_SEED).unwrap();
    eprintln!("trained in {:?}", t0.elapsed());
    let objects = vec![Object::disk([0.0, 0.0], 10.0).unwrap(), Object::disk([0.0, 0.0], 20.0).unwrap(), Object::tape_dispenser([0.0,0.0],0.0).unwrap(), Object::ellipse([0.0,0.0],[40.0,20.0],30.0).unwrap()];
    for g in [0.5, 1.0, 1.5, 2.0] {
    for o in &objects {
        let t0 = std::time::Instant::now();
        let (policy, cfg): (Box<dyn EdgePolicy>, FollowConfig) = if kind == SensorKind::IcubEdge {
            (Box::new(Fixation { target_mm: 0.0, exploratory_step_mm: 2.0 * g }), FollowConfig { threshold: 0.8, radial: radial_axis(&setup), ..FollowConfig::default() })
        } else {
            (Box::new(EdgeServo::paper(g)), FollowConfig { threshold: 2.0 / 18.0, radial: radial_axis(&setup), ..FollowConfig::default() })
        };
        let run = follow_on_physics(&setup, &trained.model, o, policy.as_ref(), &cfg, None, 0.0, 7, None).unwrap();
        let s = &run.summary;
        println!("g={g} {} {:?} {} taps={} dec={} tpd={:.1?} ang={:.1?} pos={:.2?} rad={:.2?} turn={:.0} ({:?})", o.name(), run.status, run.reason, s.n_taps, s.n_decisions, s.mean_taps_per_decision, s.mean_angle_error_deg, s.mean_position_error_mm, s.mean_radial_error_mm, s.turning_deg, t0.elapsed());
    }}
}
