//! A minimal local histogram maximum-likelihood classifier (manipulation paper eqs. 2–3,
//! exploration paper eq. 7) used to check the calibration until/independently of the
//! perception crate's `HistogramModel`.
#![allow(dead_code)]

use activetouch_perception::{Dataset, Tap};

pub struct Hist {
    n_bins: usize,
    lo: Vec<f32>,
    width: Vec<f32>,
    n_dims: usize,
    /// [class][dim][bin] log-probabilities.
    logp: Vec<f32>,
    n_classes: usize,
}

impl Hist {
    pub fn train(data: &Dataset, n_bins: usize) -> Self {
        let n_dims = data.n_dims();
        let mut lo = vec![f32::INFINITY; n_dims];
        let mut hi = vec![f32::NEG_INFINITY; n_dims];
        for tap in data.taps() {
            for j in 0..tap.n_samples() {
                for (k, &v) in tap.sample(j).iter().enumerate() {
                    lo[k] = lo[k].min(v);
                    hi[k] = hi[k].max(v);
                }
            }
        }
        let width: Vec<f32> = lo
            .iter()
            .zip(&hi)
            .map(|(l, h)| ((h - l) / n_bins as f32).max(1e-9))
            .collect();
        let n_classes = data.grid().n_classes();
        let mut counts = vec![0.0f32; n_classes * n_dims * n_bins];
        let mut totals = vec![0.0f32; n_classes];
        for (i, tap) in data.taps().iter().enumerate() {
            let c = data.class_of(i);
            totals[c] += tap.n_samples() as f32;
            for j in 0..tap.n_samples() {
                for (k, &v) in tap.sample(j).iter().enumerate() {
                    let b = (((v - lo[k]) / width[k]) as isize).clamp(0, n_bins as isize - 1) as usize;
                    counts[(c * n_dims + k) * n_bins + b] += 1.0;
                }
            }
        }
        let eps = 1e-3f32;
        let logp = counts
            .iter()
            .enumerate()
            .map(|(idx, &n)| {
                let c = idx / (n_dims * n_bins);
                ((n + eps) / (totals[c] + eps * n_bins as f32)).ln()
            })
            .collect();
        Self {
            n_bins,
            lo,
            width,
            n_dims,
            logp,
            n_classes,
        }
    }

    pub fn classify(&self, tap: &Tap) -> usize {
        let bins: Vec<usize> = (0..tap.n_samples())
            .flat_map(|j| {
                tap.sample(j).iter().enumerate().map(move |(k, &v)| {
                    (((v - self.lo[k]) / self.width[k]) as isize).clamp(0, self.n_bins as isize - 1)
                        as usize
                        + k * self.n_bins
                })
            })
            .collect();
        let stride = self.n_dims * self.n_bins;
        let mut best = (f32::NEG_INFINITY, 0);
        for c in 0..self.n_classes {
            let table = &self.logp[c * stride..(c + 1) * stride];
            let ll: f32 = bins.iter().map(|&b| table[b]).sum();
            if ll > best.0 {
                best = (ll, c);
            }
        }
        best.1
    }
}

/// Per location class: (mean |location error| mm, mean |angle error| deg) of ML on `test`.
pub fn errors_by_location(train: &Dataset, test: &Dataset) -> Vec<(f64, f64)> {
    let model = Hist::train(train, 100);
    let grid = test.grid();
    let mut sum = vec![(0.0, 0.0, 0usize); grid.n_locations()];
    let preds: Vec<usize> = {
        use rayon::prelude::*;
        test.taps().par_iter().map(|t| model.classify(t)).collect()
    };
    for (i, &pred) in preds.iter().enumerate() {
        let (l, a) = test.label(i);
        let (pl, pa) = grid.class_labels(pred);
        let e = &mut sum[l];
        e.0 += (grid.locations_mm()[l] - grid.locations_mm()[pl]).abs();
        e.1 += activetouch_perception::wrap_angle_deg(grid.identities_deg()[a] - grid.identities_deg()[pa]).abs();
        e.2 += 1;
    }
    sum.iter()
        .map(|(a, b, n)| (a / *n as f64, b / *n as f64))
        .collect()
}
