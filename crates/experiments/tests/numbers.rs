//! "By the numbers": verdicts of computed values against the papers' stated values and bounds,
//! and their rendering in REPORT.md and report.json.

use activetouch_experiments::report::{
    markdown, verdict_counts, PaperNumber, PaperSection, Stated, Verdict,
};

#[test]
fn values_are_judged_by_their_factor_to_the_paper_either_way() {
    assert_eq!(Verdict::judge(Stated::Value, 3.4, 3.4), Verdict::Within25);
    assert_eq!(Verdict::judge(Stated::Value, 3.4, 4.2), Verdict::Within25);
    assert_eq!(Verdict::judge(Stated::Value, 3.4, 2.8), Verdict::Within25);
    // 3.4 / 0.63 = 5.4: the issue's touch-alone radial error.
    assert_eq!(Verdict::judge(Stated::Value, 3.4, 0.63), Verdict::Off);
    assert_eq!(Verdict::judge(Stated::Value, 3.4, 1.8), Verdict::Within2x);
    assert_eq!(Verdict::judge(Stated::Value, 3.4, 6.8), Verdict::Within2x);
    assert_eq!(Verdict::judge(Stated::Value, 3.4, 6.9), Verdict::Off);
    assert_eq!(Verdict::judge(Stated::Value, 3.4, f64::NAN), Verdict::Off);
    assert_eq!(Verdict::judge(Stated::Value, 3.4, 0.0), Verdict::Off);
}

#[test]
fn bounds_hold_or_are_judged_by_how_far_they_are_missed() {
    // "≲ 0.5 mm": anything at or below holds, however small.
    assert_eq!(Verdict::judge(Stated::AtMost, 0.5, 0.01), Verdict::Within25);
    assert_eq!(Verdict::judge(Stated::AtMost, 0.5, 0.6), Verdict::Within25);
    assert_eq!(Verdict::judge(Stated::AtMost, 0.5, 0.9), Verdict::Within2x);
    assert_eq!(Verdict::judge(Stated::AtMost, 1.0, 3.4), Verdict::Off);
    // "≳ 5 mm".
    assert_eq!(
        Verdict::judge(Stated::AtLeast, 5.0, 44.0),
        Verdict::Within25
    );
    assert_eq!(Verdict::judge(Stated::AtLeast, 5.0, 3.0), Verdict::Within2x);
    assert_eq!(Verdict::judge(Stated::AtLeast, 5.0, 2.0), Verdict::Off);
}

#[test]
fn a_range_holds_inside_and_is_judged_by_the_nearer_end_outside() {
    let four_to_six = Stated::Range {
        low: 4.0,
        high: 6.0,
    };
    for inside in [4.0, 5.0, 6.0] {
        assert_eq!(Verdict::judge(four_to_six, 5.0, inside), Verdict::Within25);
    }
    // 4 / 3.46 = 1.16 and 7.2 / 6 = 1.2; against the middle 5 they would be 1.45 and 1.44.
    assert_eq!(Verdict::judge(four_to_six, 5.0, 3.46), Verdict::Within25);
    assert_eq!(Verdict::judge(four_to_six, 5.0, 7.2), Verdict::Within25);
    assert_eq!(Verdict::judge(four_to_six, 5.0, 3.0), Verdict::Within2x);
    assert_eq!(Verdict::judge(four_to_six, 5.0, 12.5), Verdict::Off);
    assert_eq!(Verdict::judge(four_to_six, 5.0, 37.7), Verdict::Off);
    assert_eq!(Verdict::judge(four_to_six, 5.0, f64::NAN), Verdict::Off);
    let mut s = PaperSection::default();
    s.number("sat", "Fig. 7C", "taps", four_to_six, 5.0, 3.46, None);
    let md = markdown(&[s.clone()], true, 1.0);
    assert!(md.contains("| sat | Fig. 7C | 4.00–6.00 taps | 3.46 taps | 0.69 | within 25 % |"));
    let json = serde_json::to_value(&s.numbers[0]).unwrap();
    assert_eq!(json["stated"]["range"]["low"], 4.0);
    let back: PaperNumber = serde_json::from_value(json).unwrap();
    assert_eq!(back.stated, four_to_six);
}

fn section() -> PaperSection {
    let mut s = PaperSection {
        title: "P".into(),
        paper_file: "p.txt".into(),
        ..Default::default()
    };
    s.number("a", "Table I", "mm", Stated::Value, 3.4, 3.0, Some(0.1));
    s.number("b", "Fig. 6", "mm", Stated::AtMost, 0.5, 0.31, None);
    s.number("c", "Fig. 7A", "°", Stated::Value, 12.2, 37.6, None);
    s.number("d", "Table II", "°", Stated::Value, 4.0, 7.0, None);
    s.shape("a U", "Fig. 10", "minimum at 0.3", true);
    s
}

#[test]
fn the_report_counts_the_verdicts_and_tabulates_every_number() {
    let sections = [section()];
    assert_eq!(verdict_counts(&sections), (2, 3, 4));
    let md = markdown(&sections, true, 1.0);
    assert!(md.contains("## By the numbers"));
    assert!(md.contains(
        "4 numbers stated by the papers and computed by this run: 2 within 25 %, 3 within 2×"
    ));
    assert!(md.contains("| p | a | Table I | 3.40 mm | 3.00 ± 0.100 mm | 0.88 | within 25 % |"));
    assert!(md.contains("| p | b | Fig. 6 | ≲ 0.500 mm | 0.310 mm | 0.62 | within 25 % |"));
    assert!(md.contains("| p | c | Fig. 7A | 12.2 ° | 37.6 ° | 3.08 | **off** |"));
    assert!(md.contains("| p | d | Table II | 4.00 ° | 7.00 ° | 1.75 | within 2× |"));
    assert!(md.contains("Curve shapes: 1 of 1 hold"));
}

#[test]
fn report_json_entries_carry_the_fields_a_reader_needs() {
    let json = serde_json::to_value([section()]).unwrap();
    let n = &json[0]["numbers"][2];
    for key in [
        "paper",
        "quantity",
        "source",
        "paper_value",
        "ours",
        "ratio",
        "verdict",
    ] {
        assert!(n.get(key).is_some(), "missing {key} in {n}");
    }
    assert_eq!(n["verdict"], "off");
    assert_eq!(json[0]["numbers"][0]["verdict"], "within 25 %");
    assert_eq!(json[0]["numbers"][3]["verdict"], "within 2×");
    assert_eq!(n["stated"], "value");
    assert_eq!(json[0]["numbers"][1]["stated"], "at_most");
    // Older report.json files without the new fields still read.
    let old: Vec<PaperSection> = serde_json::from_str(
        r#"[{"title":"P","paper_file":"p.txt","claims":[],"figures":[],"notes":[]}]"#,
    )
    .unwrap();
    assert!(old[0].numbers.is_empty());
    let _: PaperNumber = serde_json::from_value(n.clone()).unwrap();
}

#[test]
fn a_bar_inside_a_cell_does_not_split_the_table() {
    let mut s = section();
    s.number(
        "α = 0: mean |error|",
        "Fig. 7B",
        "mm",
        Stated::AtMost,
        1.0,
        3.2,
        None,
    );
    let md = markdown(&[s], true, 1.0);
    assert!(
        md.contains("| p | α = 0: mean \\|error\\| | Fig. 7B |"),
        "{md}"
    );
}
