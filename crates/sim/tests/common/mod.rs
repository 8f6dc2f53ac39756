//! Single-tap maximum-likelihood error curves with the perception crate's `HistogramModel`
//! (manipulation paper eqs. 2–3, 8; exploration paper eq. 7).

use activetouch_perception::Dataset;

/// Per location class: (mean |location error| mm, mean |angle error| deg) of single-tap
/// maximum-likelihood classification of `test` with the perception crate's `HistogramModel`
/// (100 bins) trained on `train`.
pub fn errors_by_location(train: &Dataset, test: &Dataset) -> Vec<(f64, f64)> {
    use activetouch_perception::{HistogramConfig, HistogramModel};
    use rayon::prelude::*;
    let model = HistogramModel::train(train, &HistogramConfig::default()).unwrap();
    let grid = test.grid();
    let preds: Vec<usize> = test
        .taps()
        .par_iter()
        .map(|t| {
            let ll = model.log_likelihood(t).unwrap();
            (0..ll.len()).fold(0, |b, c| if ll[c] > ll[b] { c } else { b })
        })
        .collect();
    let mut sum = vec![(0.0, 0.0, 0usize); grid.n_locations()];
    for (i, &pred) in preds.iter().enumerate() {
        let (l, a) = test.label(i);
        let (pl, pa) = grid.class_labels(pred);
        let e = &mut sum[l];
        e.0 += (grid.locations_mm()[l] - grid.locations_mm()[pl]).abs();
        e.1 += activetouch_perception::wrap_angle_deg(
            grid.identities_deg()[a] - grid.identities_deg()[pa],
        )
        .abs();
        e.2 += 1;
    }
    sum.iter()
        .map(|(a, b, n)| (a / *n as f64, b / *n as f64))
        .collect()
}
