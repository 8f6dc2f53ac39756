//! Times the closed-form 3 × 3 eigen-solver (`cargo run --release --example eigen_speed`).
fn main() {
    let n = 217_088;
    let mats: Vec<[f64; 6]> = (0..n)
        .map(|i| {
            let x = i as f64 * 0.001;
            [
                100.0 + x.sin(),
                3.0 * x.cos(),
                1.0,
                80.0 + x,
                2.0 * x.sin(),
                5.0 + 0.1 * x.cos(),
            ]
        })
        .collect();
    for _ in 0..3 {
        let t = std::time::Instant::now();
        let mut acc = 0.0;
        for m in &mats {
            acc += activetouch_vision::eigen::sym_eigen3_upper(*m)
                .unwrap()
                .values[0];
        }
        println!(
            "{n} full eigen-decompositions: {:?} ({acc:.3})",
            t.elapsed()
        );
        let t = std::time::Instant::now();
        let mut acc = 0.0;
        for m in &mats {
            acc += activetouch_vision::eigen::smallest_eigenpair_upper(*m)
                .unwrap()
                .0;
        }
        println!("{n} smallest eigenpairs: {:?} ({acc:.3})", t.elapsed());
    }
}
