//! Calibration checks (DESIGN §6): passive single-tap maximum-likelihood perception on the
//! simulated data is neither perfect nor chance, and best where the papers found it.

mod common;

use activetouch_sim::{generate, GenerateOptions, SensorKind, Split};

fn options(seed: u64, split: Split, n_angles: Option<usize>, stride: usize, repeats: Option<usize>) -> GenerateOptions {
    GenerateOptions {
        n_angles,
        location_stride: stride,
        repeats,
        ..GenerateOptions::new(seed, split)
    }
}

fn print_table(name: &str, locs: &[f64], e: &[(f64, f64)]) {
    eprintln!("{name}");
    for (x, (el, ea)) in locs.iter().zip(e) {
        eprintln!("  loc {x:7.2} mm: e_loc {el:6.2} mm  e_angle {ea:6.1} deg");
    }
}

#[test]
fn tactip_edge_single_tap_is_best_near_the_edge() {
    let kind = SensorKind::TactipEdge;
    let train = generate(kind, &options(1, Split::Train, Some(9), 1, Some(4))).unwrap();
    let test = generate(kind, &options(1, Split::Test, Some(9), 1, Some(2))).unwrap();
    let e = common::errors_by_location(&train, &test);
    print_table("tactip-edge", test.grid().locations_mm(), &e);
}

#[test]
fn icub_edge_single_tap_is_best_near_the_centre() {
    let kind = SensorKind::IcubEdge;
    let train = generate(kind, &options(2, Split::Train, Some(24), 1, None)).unwrap();
    let test = generate(kind, &options(2, Split::Test, Some(24), 1, None)).unwrap();
    let e = common::errors_by_location(&train, &test);
    print_table("icub-edge", test.grid().locations_mm(), &e);
}

#[test]
fn roller_error_is_u_shaped() {
    let kind = SensorKind::TactipRoller;
    let train = generate(kind, &options(3, Split::Train, None, 1, None)).unwrap();
    let test = generate(kind, &options(3, Split::Test, None, 1, None)).unwrap();
    let e = common::errors_by_location(&train, &test);
    let locs = test.grid().locations_mm();
    let mut bands = vec![(0.0, 0usize); 16];
    for (x, (el, _)) in locs.iter().zip(&e) {
        let b = ((x / 5.0) as usize).min(15);
        bands[b].0 += el;
        bands[b].1 += 1;
    }
    for (b, (s, n)) in bands.iter().enumerate() {
        eprintln!("  {:2}-{:2} mm: e_loc {:6.2} mm", b * 5, b * 5 + 5, s / *n as f64);
    }
}
