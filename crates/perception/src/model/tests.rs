use super::arch::portable::{plane_sums_chunk, PairedRuns, PLANE_CHUNK, ROW_TILE};
use super::batch::{BatchKernel, Taps, LINE_TAPS};
use super::binning::{BinScratch, PlainRuns};
use super::evaluate::{CodedRuns, SumScratch, TapPairs};
use super::*;
use crate::DatasetMetadata;

/// 2 locations × 1 identity, 1 dim, 2 samples per tap; hand-computable.
fn tiny() -> Dataset {
    let grid = ClassGrid::locations_only(vec![0.0, 1.0]).unwrap();
    let taps = vec![
        Tap::new(2, 1, vec![0.0, 0.1]).unwrap(),
        Tap::new(2, 1, vec![1.0, 0.95]).unwrap(),
    ];
    Dataset::new(
        grid,
        taps,
        vec![0, 1],
        vec![0, 0],
        DatasetMetadata::default(),
    )
    .unwrap()
}

#[test]
fn matches_the_written_definition() {
    let cfg = HistogramConfig {
        n_bins: 10,
        epsilon: 0.5,
    };
    let m = HistogramModel::train(&tiny(), &cfg).unwrap();
    assert_eq!(m.bin(0, 0.0), 0);
    assert_eq!(m.bin(0, 0.1), 1);
    assert_eq!(m.bin(0, 1.0), 9); // the maximum clamps to the last bin
    assert_eq!(m.bin(0, -5.0), 0);
    assert_eq!(m.counts(0, 0)[0], 1);
    assert_eq!(m.counts(0, 0)[1], 1);
    assert_eq!(m.counts(1, 0)[9], 2);
    // tap [0.0, 0.95]: class 0 → bins 0 (count 1) and 9 (count 0); class 1 → 0 and 2
    let ll = m
        .log_likelihood(&Tap::new(2, 1, vec![0.0, 0.95]).unwrap())
        .unwrap();
    let want0 = (((1.0f64 + 0.5) / 2.0).ln() + (0.5f64 / 2.0).ln()) / 2.0;
    let want1 = ((0.5f64 / 2.0).ln() + (2.5f64 / 2.0).ln()) / 2.0;
    // δ is stored as f32: within the documented bound (here ln(2.5/0.5) · 2⁻²⁴ + 1e-10)
    let tol = m.tolerance();
    assert!(tol < 1e-7, "{tol}");
    assert!(
        (ll[0] - want0).abs() <= tol && (ll[1] - want1).abs() <= tol,
        "{ll:?}"
    );
}

/// The written definition evaluated directly in f64 from the counts: mean over samples and
/// dims of `ln((n_kc(b) + ε) / Σ_b n_kc(b))`.
fn reference_loglik(m: &HistogramModel, tap: &Tap) -> Vec<f64> {
    (0..m.n_classes())
        .map(|c| {
            let mut sum = 0.0;
            for row in tap.values().chunks_exact(tap.n_dims()) {
                for (k, &v) in row.iter().enumerate() {
                    let counts = m.counts(c, k);
                    let total: u32 = counts.iter().sum();
                    let n = f64::from(counts[m.bin(k, v)]);
                    sum += ((n + m.epsilon()) / f64::from(total)).ln();
                }
            }
            sum / (tap.n_samples() * tap.n_dims()) as f64
        })
        .collect()
}

#[test]
fn compact_tables_stay_within_the_documented_tolerance() {
    use crate::synthetic::{synthetic_contact_dataset, synthetic_dataset, SyntheticSpec};
    // few classes (dense rows) and many (sparse rows); contact-like and noisy data
    for (grid, contact) in [
        (
            ClassGrid::regular(0.0, 1.0, 4, 0.0, 90.0, 4).unwrap(),
            false,
        ),
        (
            ClassGrid::regular(0.0, 1.0, 12, 0.0, 20.0, 18).unwrap(),
            true,
        ),
    ] {
        let spec = |seed, noise| SyntheticSpec {
            n_samples: 12,
            n_dims: 9,
            taps_per_class: 3,
            noise,
            seed,
        };
        let make = |seed, noise| {
            if contact {
                synthetic_contact_dataset(&grid, &spec(seed, noise)).unwrap()
            } else {
                synthetic_dataset(&grid, &spec(seed, noise)).unwrap()
            }
        };
        let m = HistogramModel::train(&make(1, 0.2), &HistogramConfig::default()).unwrap();
        assert!(m.tolerance() < 1e-6, "{}", m.tolerance());
        let test = make(2, 0.4);
        let batch = m.log_likelihood_batch(test.taps()).unwrap();
        let mut worst: f64 = 0.0;
        for (i, tap) in test.taps().iter().enumerate() {
            let want = reference_loglik(&m, tap);
            let got = m.log_likelihood(tap).unwrap();
            for c in 0..m.n_classes() {
                assert!((got[c] - batch[i * m.n_classes() + c]).abs() <= BATCH_TOLERANCE);
                worst = worst.max((got[c] - want[c]).abs());
                // numpy.allclose with its default tolerances
                assert!((got[c] - want[c]).abs() <= 1e-8 + 1e-5 * want[c].abs());
            }
        }
        assert!(worst <= m.tolerance(), "{worst} > {}", m.tolerance());
        assert!(worst > 0.0, "f32 tables should differ from f64 somewhere");
    }
}

/// A model trained on synthetic taps over `n_classes` locations and a test set of one tap
/// per class (`n_samples × n_dims` taps, `noise` wide, `n_bins` bins, ε).
fn synthetic_model(
    n_classes: usize,
    (n_samples, n_dims, noise): (usize, usize, f64),
    (n_bins, epsilon): (usize, f64),
    taps_per_class: usize,
) -> (HistogramModel, Dataset) {
    use crate::synthetic::{synthetic_dataset, SyntheticSpec};
    let grid = ClassGrid::locations_only((0..n_classes).map(|c| c as f64).collect()).unwrap();
    let spec = |seed, taps_per_class| SyntheticSpec {
        n_samples,
        n_dims,
        taps_per_class,
        noise,
        seed,
    };
    let cfg = HistogramConfig { n_bins, epsilon };
    let train = synthetic_dataset(&grid, &spec(1, taps_per_class)).unwrap();
    let m = HistogramModel::train(&train, &cfg).unwrap();
    (m, synthetic_dataset(&grid, &spec(2, 1)).unwrap())
}

#[test]
fn batch_tiles_padding_and_blocks_agree_with_single_taps() {
    // 599 classes (a padded last class block), 40 dims × 20 bins with wide noise: several row
    // tiles of dense rows plus sparse rows; 599 taps: three tap blocks
    let (m, test) = synthetic_model(599, (8, 40, 0.6), (20, 0.01), 4);
    assert!(m.n_dense_rows() > 2 * ROW_TILE, "{}", m.n_dense_rows());
    assert!(!m.plan.sparse_class.is_empty());
    assert!(!m.plan.dense_code.is_empty());
    let auto = m.log_likelihood_batch(test.taps()).unwrap();
    let batch = m.batch(test.taps().into(), BatchKernel::Blocked).unwrap();
    let matmul = m.log_likelihood_batch_matmul(test.taps()).unwrap();
    // every output entry is written (the output starts uninitialised), by every kernel
    for out in [&auto, &batch, &matmul] {
        assert_eq!(out.len(), test.len() * m.n_classes());
        assert!(out.iter().all(|v| v.is_finite()));
    }
    for kernel in [BatchKernel::Auto, BatchKernel::Blocked, BatchKernel::Matmul] {
        assert!(m.batch(Taps::Owned(&[]), kernel).unwrap().is_empty());
    }
    for (i, tap) in test.taps().iter().enumerate().step_by(7) {
        let single = m.log_likelihood(tap).unwrap();
        let want = reference_loglik(&m, tap);
        assert_eq!(single, auto[i * m.n_classes()..(i + 1) * m.n_classes()]);
        for c in 0..m.n_classes() {
            let (b, p) = (batch[i * m.n_classes() + c], matmul[i * m.n_classes() + c]);
            assert!(
                (single[c] - b).abs() <= BATCH_TOLERANCE,
                "{} vs {b}",
                single[c]
            );
            assert!(
                (single[c] - p).abs() <= BATCH_TOLERANCE,
                "{} vs {p}",
                single[c]
            );
            assert!((single[c] - want[c]).abs() <= m.tolerance());
        }
    }
}

#[test]
fn fixed_point_dense_kernel_is_exact_and_matches_the_scalar_sums() {
    // 150 classes: two full 64-class lines and a padded one (three nibble lines, two of
    // them half full); 80 training samples per class and dim in 16 bins: counts below
    // and above 16
    let (m, test) = synthetic_model(150, (20, 30, 0.5), (16, 0.01), 4);
    assert!(!m.plan.dense_code.is_empty() && m.n_dense_rows() > 8);
    assert_eq!(m.n_uncoded_columns(), 0);
    let used = check_coded_rows_and_sums(&m, &test);
    assert!(
        used[0] > 0 && used[1] > 0,
        "nibble and narrow runs: {used:?}"
    );
}

#[test]
fn partly_used_last_lines_need_only_their_first_vectors() {
    // the last 64-class line holding 64, 48, 36, 20 and 1 classes: the kernel adds 4, 3, 3,
    // 2 and 1 of its vectors there, and still equals the scalar sums
    for n_classes in [128, 112, 100, 84, 65] {
        let (m, test) = synthetic_model(n_classes, (20, 30, 0.5), (16, 0.01), 2);
        assert!(!m.plan.dense_code.is_empty());
        let used = check_coded_rows_and_sums(&m, &test);
        assert!(used[0] + used[1] > 0, "{n_classes} classes: {used:?}");
    }
}

/// The stored deltas of every coded column (dense and sparse rows alike) are exactly
/// `q · 2^−s` of its codes, within the tolerance of the definition; the kernel's integer
/// sums equal the scalar loop's and the f64 sums of the stored deltas; the nibble table
/// holds the same counts; the runs are sorted by code the same way while binning as after.
///
/// Returns how many runs of the checked taps were nibble, narrow, wide and uncoded.
fn check_coded_rows_and_sums(m: &HistogramModel, test: &Dataset) -> [usize; 4] {
    let n_classes = m.n_classes();
    let eps = m.epsilon();
    let stored = |col: usize| {
        let mut row = vec![0.0; n_classes];
        m.add_row(&mut row, col, 1.0);
        row
    };
    for col in 0..m.plan.rows.len() {
        if m.is_uncoded_column(col as u32) {
            continue;
        }
        for (c, v) in stored(col).into_iter().enumerate() {
            let n = m.plan.dense_code[col * m.plan.code_lines + c / 64].0[code_pos(c % 64)];
            assert_eq!(
                v,
                f64::from(m.plan.code_q[usize::from(n)]) * m.plan.fixed_unit
            );
            let exact = if n > 0 {
                (f64::from(n) + eps).ln() - eps.ln()
            } else {
                0.0
            };
            assert!((v - exact).abs() <= m.tolerance());
        }
    }
    for col in 0..m.plan.rows.len() {
        if m.plan.column_code[col] == ColumnCode::Uncoded {
            // its byte planes hold the fixed-point deltas of its f32 row
            let first = m.plan.raw_first_line[col] as usize;
            for (c, v) in stored(col).into_iter().enumerate() {
                let q: u32 = (0..3)
                    .map(|p| {
                        let line = first + p * m.plan.code_lines + c / 64;
                        let byte = m.plan.raw_planes[line].0[code_pos(c % 64)];
                        u32::from(byte) << (8 * p)
                    })
                    .sum();
                assert_eq!(f64::from(q) * m.plan.fixed_unit, v);
            }
        }
        if m.plan.column_code[col] == ColumnCode::Nibble {
            for c in 0..n_classes {
                let at = code_pos(c % 64);
                let byte = m.plan.nibble_code[col * m.plan.nibble_lines + c / 128].0[at];
                let nibble = (byte >> (4 * ((c / 64) % 2))) & 15;
                assert_eq!(
                    nibble,
                    m.plan.dense_code[col * m.plan.code_lines + c / 64].0[at]
                );
            }
        }
    }
    let mut scratch = BinScratch::default();
    let (mut sorted, mut while_binning) = (CodedRuns::default(), CodedRuns::default());
    let mut partial: Vec<[i32; 16]> = Vec::new();
    let mut used = [0usize; 4];
    for tap in test.taps().iter().step_by(11) {
        m.tap_runs(tap.view(), &mut scratch);
        let runs = &scratch.runs.clone();
        let coded: Vec<(u32, u32)> = runs
            .iter()
            .filter(|&&(col, _)| !m.is_uncoded_column(col))
            .copied()
            .collect();
        let uncoded: Vec<(u32, u32)> = runs
            .iter()
            .filter(|&&(col, _)| m.is_uncoded_column(col))
            .copied()
            .collect();
        if runs.iter().any(|&(_, w)| w > 127) {
            continue;
        }
        m.sort_runs(runs, &mut sorted);
        assert_eq!(sorted.uncoded, uncoded);
        used[3] += uncoded.len();
        // each list holds its code's runs in run order, then pads of count 0
        for (v, code) in [ColumnCode::Nibble, ColumnCode::Narrow, ColumnCode::Wide]
            .into_iter()
            .enumerate()
        {
            let lines = if v == 0 {
                m.plan.nibble_lines
            } else {
                m.plan.code_lines
            };
            let want: Vec<(u32, u8)> = runs
                .iter()
                .filter(|&&(col, _)| m.plan.column_code[col as usize] == code)
                .map(|&(col, w)| ((64 * col as usize * lines) as u32, w as u8))
                .collect();
            let (at, weight) = sorted.rows(v);
            assert_eq!(at.len(), want.len().div_ceil(4) * 4);
            let got: Vec<(u32, u8)> = at.iter().copied().zip(weight.iter().copied()).collect();
            assert_eq!(&got[..want.len()], &want[..]);
            assert!(got[want.len()..]
                .iter()
                .all(|&(a, w)| a == got[0].0 && w == 0));
            used[v] += want.len();
        }
        #[cfg(target_arch = "x86_64")]
        if m.sorts_while_binning(tap.view()) {
            m.tap_runs_sorted(tap.view(), &mut scratch, &mut while_binning);
            for v in 0..3 {
                assert_eq!(while_binning.rows(v), sorted.rows(v));
            }
            assert_eq!(while_binning.uncoded, sorted.uncoded);
        }
        let mut scalar = vec![0u64; n_classes];
        m.dense_sums_generic(&coded, &mut scalar);
        let mut f64_sum = vec![0.0; n_classes];
        for &(col, w) in &coded {
            m.add_row(&mut f64_sum, col as usize, f64::from(w));
        }
        // the kernel adds the uncoded columns too: their stored deltas are whole units
        let mut with_uncoded = scalar.clone();
        for &(col, w) in &uncoded {
            for (t, v) in with_uncoded.iter_mut().zip(stored(col as usize)) {
                *t += u64::from(w) * (v / m.plan.fixed_unit) as u64;
            }
        }
        for (&t, &f) in scalar.iter().zip(&f64_sum) {
            assert!((t as f64 * m.plan.fixed_unit - f).abs() <= 1e-9 * f.abs().max(1.0));
        }
        #[cfg(target_arch = "x86_64")]
        if let Some(t) = super::arch::avx512::Avx512::new() {
            let tables = m.code_tables();
            let mut fast = vec![0u64; n_classes];
            t.dense_sums(
                &tables,
                &m.plan.code_planes,
                &sorted,
                &mut fast,
                &mut partial,
            );
            assert_eq!(fast, with_uncoded);
        } else {
            eprintln!("AVX-512 kernel sums not checked: this CPU lacks AVX-512 (VBMI/VNNI)");
        }
        // the plane kernels (every column, uncoded ones included) give the same integers
        let planes = plan::plane_table(&m.definition(), |_| true);
        let mut paired = PairedRuns::default();
        paired.prepare(runs);
        assert!(paired.fit(&planes));
        let plane_sums = |chunk_sums: &dyn Fn(usize, &mut [u64; PLANE_CHUNK])| {
            let mut all = vec![0u64; planes.n_chunks() * PLANE_CHUNK];
            for (chunk, piece) in all.chunks_exact_mut(PLANE_CHUNK).enumerate() {
                chunk_sums(chunk, piece.try_into().unwrap());
            }
            all.truncate(n_classes);
            all
        };
        let portable = plane_sums(&|chunk, s| plane_sums_chunk(&planes, &paired, chunk, s));
        assert_eq!(portable, with_uncoded);
        #[cfg(target_arch = "x86_64")]
        if let Some(t) = super::arch::avx2::Avx2::new() {
            let mut wide = vec![[[0u32; PLANE_CHUNK]; 3]; planes.n_chunks()];
            t.plane_add_all(&planes, &paired, &mut wide);
            let fast = plane_sums(&|chunk, s| super::arch::portable::combine(&wide[chunk], s));
            assert_eq!(fast, with_uncoded);
        } else {
            eprintln!("AVX2 kernel sums not checked: this CPU lacks AVX2/FMA/BMI2");
        }
        // the kernel path (uncoded columns through their planes) and the scalar path
        // (uncoded columns from f32 rows, summed in f64) agree bit for bit
        let scale = 1.0 / (tap.n_samples() * tap.n_dims()) as f64;
        let mut via_kernel = vec![0.0; n_classes];
        m.evaluate_fixed(&mut via_kernel, runs, &mut SumScratch::default(), scale);
        let mut via_f32 = vec![0.0; n_classes];
        m.accumulate_f32_rows(&mut via_f32, &uncoded);
        m.finish_fixed(&mut via_f32, &scalar, !uncoded.is_empty(), scale);
        assert_eq!(via_kernel, via_f32);
    }
    // several taps line by line: the same bits as one by one
    let taps: Vec<Tap> = test
        .taps()
        .iter()
        .step_by(7)
        .take(LINE_TAPS + 3)
        .cloned()
        .collect();
    let mut by_line = vec![0.0; taps.len() * n_classes];
    for (rows, chunk) in by_line
        .chunks_mut(LINE_TAPS * n_classes)
        .zip(taps.chunks(LINE_TAPS))
    {
        m.evaluate_by_line(chunk.into(), rows);
    }
    for (tap, row) in taps.iter().zip(by_line.chunks_exact(n_classes)) {
        assert_eq!(m.log_likelihood(tap).unwrap(), row);
    }
    used
}

/// Counts from 64 to 127 are coded with the two-register lookup; a column with a larger
/// count is added from its byte planes (kernel) or its f32 row (scalar path, taken here by
/// the taps' counts above 127), with the same result as the definition.
#[test]
fn wide_codes_and_uncoded_columns_match_the_definition() {
    // 150 samples per tap and narrow noise: training counts above 127 in some bins
    let (m, test) = synthetic_model(130, (150, 6, 0.05), (12, 1e-9), 1);
    let max_coded = m
        .plan
        .dense_code
        .iter()
        .flat_map(|l| l.0.iter())
        .copied()
        .max()
        .unwrap();
    assert!(
        max_coded >= 64 && m.plan.column_code.contains(&ColumnCode::Wide),
        "{max_coded}"
    );
    assert!(m.n_uncoded_columns() > 0 && !m.plan.dense_code.is_empty());
    let used = check_coded_rows_and_sums(&m, &test);
    assert!(
        used[2] > 0 && used[3] > 0,
        "wide and uncoded runs: {used:?}"
    );
    // the taps have 150 samples: weights above 127 take the scalar path, same integers
    for tap in test.taps().iter().step_by(17) {
        let got = m.log_likelihood(tap).unwrap();
        let want = reference_loglik(&m, tap);
        for (g, w) in got.iter().zip(&want) {
            assert!((g - w).abs() <= m.tolerance(), "{g} vs {w}");
        }
    }
}

/// Values on and next to every bin edge (and far outside the range): the fast binning
/// of `tap_runs` gives exactly the bins of the definition.
#[test]
fn fast_binning_is_exact_at_bin_edges() {
    let grid = ClassGrid::locations_only(vec![0.0, 1.0]).unwrap();
    let (lo, hi) = ([-0.37f32, 0.1, 3.0, -1e-3], [2.71f32, 0.3, 3.0, 7e4]);
    let train = Dataset::new(
        grid,
        vec![
            Tap::new(1, 4, lo.to_vec()).unwrap(),
            Tap::new(1, 4, hi.to_vec()).unwrap(),
        ],
        vec![0, 1],
        vec![0, 0],
        DatasetMetadata::default(),
    )
    .unwrap();
    for n_bins in [7, 100, 1000] {
        let config = HistogramConfig {
            n_bins,
            ..HistogramConfig::default()
        };
        let m = HistogramModel::train(&train, &config).unwrap();
        let mut values = Vec::new();
        for e in 0..=n_bins + 1 {
            let row: Vec<f32> = (0..4)
                .map(|k| {
                    let (l, h) = (f64::from(lo[k]), f64::from(hi[k]));
                    (l + (h - l) * e as f64 / n_bins as f64) as f32
                })
                .collect();
            for step in [-2i32, -1, 0, 1, 2] {
                for &v in &row {
                    let bits = v.to_bits() as i32;
                    let moved = if v >= 0.0 { bits + step } else { bits - step };
                    values.push(f32::from_bits(moved as u32));
                }
            }
        }
        values.extend([f32::MAX, f32::MIN, -1e30, 1e30]);
        values.extend([0.0, -0.0, f32::MIN_POSITIVE, -f32::MIN_POSITIVE]);
        // taps of at most 200 samples (longer taps count in the four-byte cell table)
        for chunk in values.chunks(4 * 200) {
            let tap = Tap::new(chunk.len() / 4, 4, chunk.to_vec()).unwrap();
            let mut want = std::collections::BTreeMap::new();
            for row in tap.values().chunks_exact(4) {
                for (k, &v) in row.iter().enumerate() {
                    *want
                        .entry((k * n_bins + m.bin(k, v)) as u32)
                        .or_insert(0u32) += 1;
                }
            }
            let mut scratch = BinScratch::default();
            m.tap_runs(tap.view(), &mut scratch);
            assert_eq!(scratch.runs, want.into_iter().collect::<Vec<_>>());
            // the portable build of the same code (what CPUs without AVX2 run) agrees
            let dispatched = scratch.runs.clone();
            m.tap_runs_generic(tap.view(), &mut scratch);
            assert_eq!(scratch.runs, dispatched);
        }
        // a long tap (the four-byte cell table) counts every sample
        let long = Tap::new(values.len() / 4, 4, values.clone()).unwrap();
        let mut scratch = BinScratch::default();
        m.tap_runs(long.view(), &mut scratch);
        let total: u32 = scratch.runs.iter().map(|&(_, n)| n).sum();
        assert_eq!(total as usize, values.len());
    }
    // Ranges and values (found by search) where a multiply by `n_bins / range` would round
    // across the edge: x is 57.99999999999999 by the definition and 58 by the multiply.
    let lo = [-4.475_570_7f32, -4.882_157, 3.881_877, -4.6722];
    let hi = [-0.345_266_82f32, 1.094_761_5, 5.384_190_6, 2.999_120_2];
    let v = [-2.079_994_4f32, 0.616_608, 4.032_108_3, -0.222_834_35];
    let grid = ClassGrid::locations_only(vec![0.0, 1.0]).unwrap();
    let train = Dataset::new(
        grid,
        vec![
            Tap::new(1, 4, lo.to_vec()).unwrap(),
            Tap::new(1, 4, hi.to_vec()).unwrap(),
        ],
        vec![0, 1],
        vec![0, 0],
        DatasetMetadata::default(),
    )
    .unwrap();
    let m = HistogramModel::train(&train, &HistogramConfig::default()).unwrap();
    let mut scratch = BinScratch::default();
    m.tap_runs(Tap::new(1, 4, v.to_vec()).unwrap().view(), &mut scratch);
    let want: Vec<(u32, u32)> = (0..4)
        .map(|k| ((k * 100 + m.bin(k, v[k])) as u32, 1))
        .collect();
    assert_eq!(scratch.runs, want);
    assert_eq!(want[0].0, 57);
}

#[test]
fn tap_runs_count_the_defined_bins() {
    // dim 1 is constant in training (bin 0 always); test values reach outside the range
    let grid = ClassGrid::locations_only(vec![0.0, 1.0]).unwrap();
    let train = Dataset::new(
        grid,
        vec![
            Tap::new(2, 3, vec![0.0, 5.0, -1.0, 1.0, 5.0, 1.0]).unwrap(),
            Tap::new(2, 3, vec![0.3, 5.0, 0.0, 0.7, 5.0, 0.5]).unwrap(),
        ],
        vec![0, 1],
        vec![0, 0],
        DatasetMetadata::default(),
    )
    .unwrap();
    let m = HistogramModel::train(&train, &HistogramConfig::default()).unwrap();
    let values: Vec<f32> = (0..40 * 3).map(|i| (i as f32 * 0.37).sin() * 1.6).collect();
    let tap = Tap::new(40, 3, values).unwrap();
    // the four-byte cell table of long taps, forced on a short one
    let mut sink = PlainRuns(Vec::new());
    m.count_runs::<u32, _>(tap.view(), &mut Vec::new(), &mut Vec::new(), &mut sink);
    let runs = sink.0;
    let mut want = std::collections::BTreeMap::new();
    for row in tap.values().chunks_exact(3) {
        for (k, &v) in row.iter().enumerate() {
            *want
                .entry((k * m.n_bins() + m.bin(k, v)) as u32)
                .or_insert(0u32) += 1;
        }
    }
    let want: Vec<_> = want.into_iter().collect();
    assert_eq!(runs, want);
    let mut scratch = BinScratch::default();
    m.tap_runs(tap.view(), &mut scratch);
    assert_eq!(scratch.runs, want);
    assert!(runs.iter().any(|&(c, _)| c == 0) && runs.iter().any(|&(c, _)| c == 99));
}

#[test]
fn bytes_round_trip_and_refusals() {
    let m = HistogramModel::train(&tiny(), &HistogramConfig::default()).unwrap();
    let bytes = m.to_bytes().unwrap();
    let back = HistogramModel::from_bytes(&bytes).unwrap();
    assert_eq!(back.base, m.base);
    assert_eq!(back.plan.dense, m.plan.dense);
    assert_eq!(back.plan.sparse_delta, m.plan.sparse_delta);
    let e = HistogramModel::from_bytes(&bytes[..bytes.len() - 5])
        .unwrap_err()
        .to_string();
    assert!(e.contains("truncated"), "{e}");
    let e = HistogramModel::from_bytes(b"PK\x03\x04 not a model")
        .unwrap_err()
        .to_string();
    assert!(e.contains("bad magic"), "{e}");
    let mut old = bytes.clone();
    old[8] = 0;
    let e = HistogramModel::from_bytes(&old).unwrap_err().to_string();
    assert!(e.contains("format version 0"), "{e}");
    // the borrowed encoding `to_bytes` and `save` write is the owned `ModelFile`'s, byte for
    // byte (files written before and after read alike)
    let owned = super::file::ModelFile {
        grid: m.grid.clone(),
        n_bins: m.config.n_bins as u32,
        epsilon: m.config.epsilon,
        n_dims: m.n_dims as u32,
        n_samples: m.n_samples as u32,
        mins: m.mins.clone(),
        maxs: m.maxs.clone(),
        taps_per_class: m.taps_per_class.clone(),
        counts: m.counts.clone(),
    };
    let payload = bincode::serde::encode_to_vec(&owned, bincode::config::standard()).unwrap();
    assert_eq!(&bytes[12..], &payload[..]);
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("m.bin");
    m.save(&path).unwrap();
    assert_eq!(std::fs::read(&path).unwrap(), bytes);
}

#[test]
fn zero_bins_and_empty_class_are_errors() {
    let cfg = HistogramConfig {
        n_bins: 0,
        epsilon: 0.01,
    };
    assert!(HistogramModel::train(&tiny(), &cfg).is_err());
    let grid = ClassGrid::locations_only(vec![0.0, 1.0, 2.0]).unwrap();
    let d = Dataset::new(
        grid,
        tiny().taps().to_vec(),
        vec![0, 2],
        vec![0, 0],
        DatasetMetadata::default(),
    )
    .unwrap();
    let e = HistogramModel::train(&d, &HistogramConfig::default())
        .unwrap_err()
        .to_string();
    assert!(e.contains("class 1 (location 1 = 1 mm"), "{e}");
}

#[test]
fn a_model_larger_than_the_available_memory_is_refused_before_it_is_built() {
    assert!(super::check_memory(1_000_000, Some(1 << 30)).is_ok());
    assert!(super::check_memory(1_000_000, None).is_ok());
    match super::check_memory(1_000_000_000, Some(4_000_000_000)) {
        Err(crate::PerceptionError::InvalidArgument(m)) => {
            assert!(m.contains("can need 10.0 GB"), "{m}");
            assert!(m.contains("4.0 GB available; use fewer bins"), "{m}");
        }
        other => panic!("{other:?}"),
    }
    // this machine reports something sensible
    if cfg!(target_os = "linux") {
        assert!(super::available_memory_bytes().is_some_and(|b| b > 1 << 20));
    }
}

/// Whether `a` and `b` hold the same f64 values bit for bit.
fn same_bits(a: &[f64], b: &[f64]) -> bool {
    a.len() == b.len() && a.iter().zip(b).all(|(x, y)| x.to_bits() == y.to_bits())
}

/// The portable batch walks the dense table a stretch at a time for a block of taps: stretches
/// of one row, of a few rows and of the whole table give the scalar reference's bits (runs
/// of counts above the lanes' window, sparse rows beside the dense ones, taps whose runs end
/// before the last stretch).
#[test]
fn portable_batch_stretches_give_the_scalar_references_bits() {
    let models = [
        synthetic_model(150, (20, 30, 0.5), (16, 0.01), 4),
        synthetic_model(40, (300, 8, 0.3), (16, 0.01), 1),
    ];
    for (m, test) in models {
        let scalar = m.clone().with_level(Level::Scalar).unwrap();
        let portable = m.with_level(Level::Portable).unwrap();
        assert!(portable.batches_q_by_stretch());
        let taps: Vec<Tap> = test.taps().iter().step_by(5).take(40).cloned().collect();
        let want: Vec<f64> = taps
            .iter()
            .flat_map(|t| scalar.log_likelihood(t).unwrap())
            .collect();
        let n = portable.n_classes();
        for stretch_bytes in [0, 4 * n, 3 * 4 * n + 1, usize::MAX / 2] {
            let mut got = vec![f64::NAN; want.len()];
            portable.evaluate_q_block(Taps::Owned(&taps), &mut got, stretch_bytes);
            let same = same_bits(&got, &want);
            assert!(
                same,
                "stretch of {stretch_bytes} bytes differs from the scalar reference"
            );
        }
    }
}

/// Every level the CPU has gives the scalar reference's log-likelihoods bit for bit, single
/// taps and batches, on models with nibble, narrow, wide and uncoded columns, dense and
/// sparse rows, a partly used last class chunk and taps of more than 255 samples; a level it
/// lacks is refused by name.
#[test]
fn every_level_gives_the_scalar_references_bits() {
    let models = [
        synthetic_model(150, (20, 30, 0.5), (16, 0.01), 4),
        synthetic_model(599, (25, 40, 0.15), (20, 0.01), 2),
        synthetic_model(130, (150, 6, 0.05), (12, 1e-9), 1),
        synthetic_model(33, (30, 70, 0.3), (100, 0.01), 3),
        // more than 255 samples (four-byte cells, runs split above 64)
        synthetic_model(40, (300, 8, 0.3), (16, 0.01), 1),
    ];
    for (m, test) in models {
        let scalar = m.clone().with_level(Level::Scalar).unwrap();
        let taps: Vec<Tap> = test.taps().iter().step_by(3).cloned().collect();
        let want_single: Vec<Vec<f64>> = taps
            .iter()
            .map(|t| scalar.log_likelihood(t).unwrap())
            .collect();
        let want_batch = scalar.log_likelihood_batch(&taps).unwrap();
        assert_eq!(want_batch, want_single.concat());
        for level in Level::ALL {
            if !level.is_supported() {
                let e = m.clone().with_level(level).unwrap_err().to_string();
                let missing = level.missing_features();
                assert!(e.contains(level.name()) && e.contains(missing[0]), "{e}");
                eprintln!(
                    "level {level} not checked: this CPU lacks {}",
                    missing.join(", ")
                );
                continue;
            }
            let at = m.clone().with_level(level).unwrap();
            assert_eq!(at.level(), level);
            for (tap, want) in taps.iter().zip(&want_single) {
                let got = at.log_likelihood(tap).unwrap();
                let same = same_bits(&got, want);
                assert!(
                    same,
                    "level {level}: single tap differs from the scalar reference"
                );
            }
            let got = at.log_likelihood_batch(&taps).unwrap();
            let same = same_bits(&got, &want_batch);
            assert!(
                same,
                "level {level}: batch differs from the scalar reference"
            );
            for (g, r) in got
                .chunks_exact(m.n_classes())
                .zip(taps.iter().map(|t| reference_loglik(&m, t)))
            {
                for (g, r) in g.iter().zip(&r) {
                    assert!((g - r).abs() <= m.tolerance(), "level {level}: {g} vs {r}");
                }
            }
        }
    }
}

/// `ACTIVETOUCH_SIMD` (as `.ci/run` sets it for each level) is the level models are built
/// for; without it, the best level the CPU has.
#[test]
fn models_are_built_for_the_chosen_level() {
    let m = HistogramModel::train(&tiny(), &HistogramConfig::default()).unwrap();
    let chosen = crate::simd::current().unwrap();
    assert_eq!(m.level(), chosen);
    match std::env::var(crate::simd::ENV_VAR) {
        Ok(name) => assert_eq!(chosen, Level::parse(&name).unwrap()),
        Err(_) => assert_eq!(chosen, Level::detect()),
    }
    // forcing the chosen level again is fine; another one is refused (it was read once)
    assert_eq!(crate::simd::force(chosen).unwrap(), chosen);
    let other = if chosen == Level::Scalar {
        Level::Portable
    } else {
        Level::Scalar
    };
    let e = crate::simd::force(other).unwrap_err().to_string();
    assert!(e.contains("already chosen"), "{e}");
    assert!(Level::parse("avx3")
        .unwrap_err()
        .to_string()
        .contains("avx3"));
    assert_eq!(Level::parse("AVX2").unwrap(), Level::Avx2);
    assert!(Level::supported().contains(&Level::Scalar) && Level::Portable.is_supported());
}

/// Taps stored back to back and borrowed evaluate to the owned batch's bits, through every
/// batch kernel's block split (599 taps: several blocks, a short last one), one by one too;
/// a batch of bad shape or with a non-finite value is refused naming the tap, sample and dim.
#[test]
fn a_borrowed_batch_equals_the_owned_batch_bit_for_bit() {
    use crate::{TapBatch, TapView};
    let (m, test) = synthetic_model(599, (8, 40, 0.6), (20, 0.01), 4);
    let (n_samples, n_dims) = (test.taps()[0].n_samples(), test.taps()[0].n_dims());
    let flat: Vec<f32> = test
        .taps()
        .iter()
        .flat_map(|t| t.values().to_vec())
        .collect();
    let view = TapBatch::new(test.len(), n_samples, n_dims, &flat).unwrap();
    let owned = m.log_likelihood_batch(test.taps()).unwrap();
    let borrowed = m.log_likelihood_batch_view(view).unwrap();
    assert_eq!(owned.len(), borrowed.len());
    assert!(owned
        .iter()
        .zip(&borrowed)
        .all(|(a, b)| a.to_bits() == b.to_bits()));
    for kernel in [BatchKernel::Blocked, BatchKernel::Matmul] {
        let a = m.batch(test.taps().into(), kernel).unwrap();
        let b = m.batch(Taps::Flat(view), kernel).unwrap();
        assert!(a.iter().zip(&b).all(|(x, y)| x.to_bits() == y.to_bits()));
    }
    let i = 311;
    let one = TapView::new(n_samples, n_dims, view.get(i).values()).unwrap();
    let single = m.log_likelihood_view(one).unwrap();
    assert_eq!(single, m.log_likelihood(&test.taps()[i]).unwrap());

    let mut bad = flat.clone();
    bad[2 * n_samples * n_dims + 3 * n_dims + 5] = f32::NAN;
    let err = TapBatch::new(test.len(), n_samples, n_dims, &bad).unwrap_err();
    assert!(
        err.to_string()
            .contains("NaN at tap 2, sample 3, dim 5 is not finite"),
        "{err}"
    );
    let err = TapBatch::new(test.len() + 1, n_samples, n_dims, &flat).unwrap_err();
    assert!(err.to_string().contains("do not fill 600 taps"), "{err}");
    // a batch of another dim count than the model's is refused by the model
    let other = TapBatch::new(1, 1, n_dims * n_samples, &flat[..n_dims * n_samples]).unwrap();
    assert!(m.log_likelihood_batch_view(other).is_err());
}

/// Runs paired for the plane kernels keep every count, split counts above 64, and close a
/// window before its counts could overflow the 16-bit lanes — also for runs that are not
/// sorted by column.
#[test]
fn paired_runs_keep_every_count_in_windows_the_16_bit_lanes_hold() {
    let runs = [
        (3, 200),
        (2047, 1),
        (2048, 5),
        (2055, 64),
        (6145, 130),
        (6146, 1),
        (1, 7),
    ];
    let mut p = PairedRuns::default();
    p.prepare(&runs);
    let mut per_column = std::collections::BTreeMap::new();
    let mut next = 0;
    for &(s, e) in &p.windows {
        assert_eq!(s, next, "the windows cover the pairs in order");
        next = e;
        let mut window = 0;
        for pair in &p.pairs[s as usize..e as usize] {
            assert!(pair.weights.iter().all(|&w| w <= 64), "{pair:?}");
            window += u32::from(pair.weights[0]) + u32::from(pair.weights[1]);
            *per_column.entry(pair.a).or_insert(0) += u32::from(pair.weights[0]);
            *per_column.entry(pair.b).or_insert(0) += u32::from(pair.weights[1]);
        }
        assert!(window * 255 <= u32::from(u16::MAX), "window of {window}");
    }
    assert_eq!(next as usize, p.pairs.len());
    per_column.retain(|_, w| *w > 0);
    assert_eq!(per_column, runs.iter().copied().collect());
}

/// The portable integer kernel's sums are exact whatever the counts: windows of ones longer
/// than its u32 lanes hold, counts above them (split) and the largest deltas.
#[test]
fn integer_row_sums_are_exact_past_their_windows() {
    use super::arch::portable::{q_row_sums, QLanes, QRuns};
    let n = 37;
    let rows = 9;
    let q: Vec<u32> = (0..rows * n)
        .map(|i| ((i as u64 * 2_654_435_761) % (1 << 24)) as u32)
        .chain(std::iter::repeat_n((1 << 24) - 1, n))
        .collect();
    let runs: Vec<(u32, u32)> = (0..700)
        .map(|i| {
            (
                (i % (rows + 1)) as u32,
                [
                    1, 2, 3, 4, 5, 9, 50, 7, 255, 256, 300, 1000, 6, 14, 24, 96, 127, 192, 224, 240,
                ][i % 20],
            )
        })
        .collect();
    let mut want = vec![0u64; n];
    let mut prepared = QRuns::default();
    for &(row, w) in &runs {
        prepared.push(row * n as u32, w);
        for (c, t) in want.iter_mut().enumerate() {
            *t += u64::from(w) * u64::from(q[row as usize * n + c]);
        }
    }
    let (mut lanes, mut got) = (QLanes::default(), vec![0u64; n]);
    q_row_sums(&q, &prepared, &mut lanes, &mut got);
    assert_eq!(got, want);
}

/// The counts the portable kernel adds as shifted rows are exactly those shifts, every form
/// comes up, and a count of three set bits that is no difference of two powers is multiplied.
#[test]
fn counts_as_shifts_are_exact() {
    use super::arch::portable::{shifts_of, Shifts};
    let mut forms = [0usize; 3];
    for w in 1..=256u32 {
        let Some(s) = shifts_of(w) else {
            assert!(w.count_ones() >= 3, "{w} is a power or a sum of two");
            continue;
        };
        let (value, form) = match s {
            Shifts::One(a) => (1u64 << a, 0),
            Shifts::Sum(a, b) => ((1u64 << a) + (1 << b), 1),
            Shifts::Difference(a, b) => ((1u64 << a) - (1 << b), 2),
        };
        assert_eq!(value, u64::from(w), "{w} as {s:?}");
        let largest = match s {
            Shifts::One(a) | Shifts::Sum(a, _) | Shifts::Difference(a, _) => a,
        };
        assert!(largest <= 8, "{w} as {s:?} shifts past 8");
        forms[form] += 1;
    }
    assert!(forms.iter().all(|&n| n > 0), "{forms:?}");
    assert_eq!(shifts_of(7), Some(Shifts::Difference(3, 0)));
    assert_eq!(shifts_of(11), None);
}

/// Pairing runs none of which is split (the fast path) gives the pairs and windows of the
/// splitting pairing, windows closed where the 16-bit lanes would overflow included.
#[test]
fn pairing_without_splits_matches_the_splitting_pairing() {
    let mut state = 0x9e37_79b9_7f4a_7c15u64;
    let mut next = |n: u32| {
        state ^= state << 13;
        state ^= state >> 7;
        state ^= state << 17;
        (state % u64::from(n)) as u32
    };
    for len in [0, 1, 2, 3, 7, 64, 301] {
        let runs: Vec<(u32, u32)> = (0..len).map(|i| (3 * i + next(3), 1 + next(64))).collect();
        let (mut short, mut splitting) = (PairedRuns::default(), PairedRuns::default());
        short.prepare(&runs);
        splitting.prepare_splitting(&runs);
        assert_eq!(short, splitting, "{len} runs");
        if len == 301 {
            assert!(short.windows.len() > 10, "windows: {}", short.windows.len());
        }
    }
}

/// Runs split and paired while binning (the AVX2 level's single-tap and batch path) are the
/// pairs of the tap's runs split afterwards, on models with nibble-coded and wider columns.
#[test]
fn pairs_made_while_binning_are_the_split_runs_paired() {
    if !Level::Avx2.is_supported() {
        eprintln!("not checked: this CPU lacks AVX2/FMA/BMI2");
        return;
    }
    let models = [
        synthetic_model(150, (20, 30, 0.5), (16, 0.01), 4),
        synthetic_model(599, (25, 40, 0.15), (20, 0.01), 2),
        // more than 255 samples: the four-byte cell table
        synthetic_model(40, (300, 8, 0.3), (16, 0.01), 1),
    ];
    for (m, test) in models {
        let m = m.with_level(Level::Avx2).unwrap();
        assert!(m.uses_planes());
        let codes = &m.plan.column_code;
        assert!(
            codes.contains(&ColumnCode::Nibble) && codes.iter().any(|&c| c != ColumnCode::Nibble)
        );
        for tap in test.taps().iter().step_by(5) {
            let (mut fused, mut split) = (TapPairs::default(), TapPairs::default());
            let mut bins = BinScratch::default();
            let fits = m.tap_pairs(tap.view(), &mut bins, &mut fused);
            m.tap_runs(tap.view(), &mut bins);
            assert_eq!(fits, m.prepare_planes(&bins.runs, &mut split));
            assert!(fits);
            assert_eq!(
                (&fused.planes, &fused.nibbles),
                (&split.planes, &split.nibbles)
            );
            assert!(!fused.nibbles.pairs.is_empty() && !fused.planes.pairs.is_empty());
        }
    }
}
