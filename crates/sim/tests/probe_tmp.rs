use activetouch_perception::{HistogramConfig, HistogramModel};
use activetouch_sim::*;
use rand::Rng;
#[test]
fn probe() {
    let train = generate(SensorKind::IcubEdge, &GenerateOptions::new(1, Split::Train)).unwrap();
    let test = generate(SensorKind::IcubEdge, &GenerateOptions::new(1, Split::Test)).unwrap();
    let m = HistogramModel::train(&train, &HistogramConfig::default()).unwrap();
    let g = test.grid();
    let mut rng = activetouch_sim::rng::stream(1, 0, 0, 0);
    for l in [2usize, 6, 9, 12, 16] {
        let lls: Vec<(usize, Vec<f64>)> = (0..72).flat_map(|i| test.indices_of_class(l, i).to_vec().into_iter().map(move |k| (i, k))).map(|(i, k)| (i, m.log_likelihood(&test.taps()[k]).unwrap())).collect();
        let (mut taps, mut err, mut n, mut e1) = (0.0, 0.0, 0.0, 0.0);
        for i in 0..72 {
            let mine: Vec<&Vec<f64>> = lls.iter().filter(|(a, _)| *a == i).map(|(_, v)| v).collect();
            // single-tap ML angle error
            for v in &mine { let b = (0..v.len()).fold(0, |b, c| if v[c] > v[b] { c } else { b }); e1 += activetouch_perception::wrap_angle_deg(g.identities_deg()[g.class_labels(b).1] - g.identities_deg()[i]).abs() / mine.len() as f64; }
            for _ in 0..5 {
                let mut logp = vec![0.0f64; g.n_classes()];
                for t in 1..=40 {
                    let v = mine[rng.random_range(0..mine.len())];
                    logp.iter_mut().zip(v).for_each(|(p, x)| *p += x);
                    let mx = logp.iter().cloned().fold(f64::MIN, f64::max);
                    let z: f64 = logp.iter().map(|v| (v - mx).exp()).sum();
                    let mut id = vec![0.0; 72];
                    for (c, v) in logp.iter().enumerate() { id[g.class_labels(c).1] += (v - mx).exp() / z; }
                    let (bi, bp) = id.iter().enumerate().fold((0, 0.0), |b, (j, &v)| if v > b.1 { (j, v) } else { b });
                    if bp > 0.45 || t == 40 { taps += t as f64; n += 1.0; err += activetouch_perception::wrap_angle_deg(g.identities_deg()[bi] - g.identities_deg()[i]).abs(); break; }
                }
            }
        }
        eprintln!("icub loc {l}: single-tap angle err {:.1}°, passive θ=0.45 → {:.1} taps, err {:.1}°", e1 / 72.0, taps / n, err / n);
    }
}
