use activetouch_experiments::common::*;
use activetouch_perception::Belief;
use activetouch_sim::SensorKind;
use rand::{Rng, SeedableRng};
fn main() {
    let kind: SensorKind = std::env::args().nth(1).unwrap_or("icub-edge".into()).parse().unwrap();
    let thr: f64 = std::env::args().nth(2).map(|s| s.parse().unwrap()).unwrap_or(0.45);
    let setup = edge_setup(kind);
    let tr = train_edge(&setup, BASE_SEED).unwrap();
    let grid = tr.model.grid().clone();
    let ll = tr.model.log_likelihood_batch(tr.test.taps()).unwrap();
    let nc = grid.n_classes();
    // spread of per-tap loglik
    let mut spread = 0.0; let mut truegap = 0.0;
    for t in 0..tr.test.len() { let row = &ll[t*nc..(t+1)*nc]; let mx = row.iter().cloned().fold(f64::MIN, f64::max); let mut s = row.to_vec(); s.sort_by(|a,b| a.partial_cmp(b).unwrap()); spread += mx - s[nc/2]; truegap += mx - row[tr.test.class_of(t)]; }
    println!("mean max-median loglik {:.3}, mean max-true {:.3}", spread / tr.test.len() as f64, truegap / tr.test.len() as f64);
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(1);
    for loc in 0..grid.n_locations() {
        let (mut ea, mut el, mut nt, n) = (0.0, 0.0, 0.0, 200);
        for _ in 0..n {
            let id = rng.random_range(0..grid.n_identities());
            let members = tr.test.indices_of_class(loc, id);
            let mut b = Belief::uniform(&grid);
            let mut taps = 0;
            loop {
                let k = members[rng.random_range(0..members.len())];
                b.update(&ll[k*nc..(k+1)*nc]).unwrap(); taps += 1;
                if let Some(d) = b.decide(thr) { ea += activetouch_perception::wrap_angle_deg(grid.identities_deg()[d.identity]-grid.identities_deg()[id]).abs(); el += (grid.locations_mm()[d.location]-grid.locations_mm()[loc]).abs(); break; }
                if taps >= 50 { let d = b.forced_decision(); ea += activetouch_perception::wrap_angle_deg(grid.identities_deg()[d.identity]-grid.identities_deg()[id]).abs(); el += (grid.locations_mm()[d.location]-grid.locations_mm()[loc]).abs(); break; }
            }
            nt += taps as f64;
        }
        println!("loc {:5.1}: angle err {:5.1} loc err {:4.2} taps {:4.1}", grid.locations_mm()[loc], ea / n as f64, el / n as f64, nt / n as f64);
    }
}
