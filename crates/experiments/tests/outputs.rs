//! The output plumbing every runner relies on: figures in both formats with the bundled font,
//! CSV quoting, and the report table.

use activetouch_experiments::output::{csv, Cell};
use activetouch_experiments::plot::{chart, Chart, Series, PALETTE};
use activetouch_experiments::report::{markdown, Claim, PaperSection};

#[test]
fn a_chart_is_written_as_svg_and_png() {
    let dir = tempfile::tempdir().unwrap();
    let c = Chart {
        title: "test".into(),
        x_label: "x".into(),
        y_label: "y".into(),
        series: vec![Series::line(
            "line",
            vec![(0.0, 1.0), (1.0, 2.0), (2.0, 0.5)],
            PALETTE[0],
        )],
        log_x: false,
        ..Default::default()
    };
    chart(&dir.path().join("fig"), (300, 200), &c).unwrap();
    let svg = std::fs::read_to_string(dir.path().join("fig.svg")).unwrap();
    assert!(svg.contains("<svg") && svg.contains("test"));
    let png = std::fs::read(dir.path().join("fig.png")).unwrap();
    assert_eq!(&png[1..4], b"PNG");
}

#[test]
fn csv_quotes_cells_with_commas() {
    let dir = tempfile::tempdir().unwrap();
    let p = csv(
        dir.path(),
        "t",
        &["a", "b"],
        vec![vec![Cell::from("x, y"), Cell::from(1.5)]],
    )
    .unwrap();
    assert_eq!(std::fs::read_to_string(p).unwrap(), "a,b\n\"x, y\",1.5\n");
}

#[test]
fn report_counts_and_marks_failing_claims() {
    let s = PaperSection {
        title: "P".into(),
        paper_file: "p.txt".into(),
        claims: vec![
            Claim::new("Fig. 1", "a", "1", "1.1", true),
            Claim::new("Fig. 2", "b", "2", "9", false),
        ],
        ..Default::default()
    };
    let md = markdown(&[s], true, 1.0);
    assert!(md.contains("**1 of 2 claims hold.**"));
    assert!(md.contains("| Fig. 2 | b | 2 | 9 | **no** |"));
}
