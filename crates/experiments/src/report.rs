//! The reproduction report: per paper, a table "claim · paper value · ours · holds", and "by the
//! numbers": every number a paper states that the run also computes, with its ratio to the
//! paper and a verdict (within 25 %, within 2×, off), all computed from the runs (docs/simulation.md).

use serde::{Deserialize, Serialize};
use std::fmt::Write as _;

/// One checked claim of a paper.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Claim {
    pub claim: String,
    pub paper: String,
    pub ours: String,
    pub holds: bool,
    /// Figure or table the claim is about.
    pub figure: String,
}

impl Claim {
    pub fn new(
        figure: &str,
        claim: impl Into<String>,
        paper: impl Into<String>,
        ours: impl Into<String>,
        holds: bool,
    ) -> Self {
        Self {
            claim: claim.into(),
            paper: paper.into(),
            ours: ours.into(),
            holds,
            figure: figure.into(),
        }
    }
}

/// How a paper states a number: as a value ("3.4 mm"), only as a bound ("sub-mm", "≳ 5 mm"),
/// or as a range ("4–6 taps").
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Stated {
    Value,
    /// The paper's value is an upper bound (≲, "sub-mm", "within").
    AtMost,
    /// The paper's value is a lower bound (≳).
    AtLeast,
    /// The paper gives a range, both ends included (the number's `paper_value` is its middle).
    Range {
        low: f64,
        high: f64,
    },
}

/// How close a computed number is to the paper's.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
pub enum Verdict {
    #[serde(rename = "within 25 %")]
    Within25,
    #[serde(rename = "within 2×")]
    Within2x,
    #[serde(rename = "off")]
    Off,
}

impl Verdict {
    pub fn label(self) -> &'static str {
        match self {
            Verdict::Within25 => "within 25 %",
            Verdict::Within2x => "within 2×",
            Verdict::Off => "off",
        }
    }

    /// The verdict of `ours` against a stated paper number. A value is judged by the factor
    /// max(r, 1/r) with r = ours / paper (≤ 1.25 → within 25 %, ≤ 2 → within 2×); a bound that
    /// holds is within 25 %, one that is missed is judged by the same factor against the bound;
    /// a range is two bounds.
    /// A non-finite or non-positive `ours` against a positive paper value is off.
    pub fn judge(stated: Stated, paper_value: f64, ours: f64) -> Self {
        if !(ours.is_finite() && paper_value.is_finite()) || paper_value <= 0.0 || ours <= 0.0 {
            return Verdict::Off;
        }
        let r = ours / paper_value;
        let factor = match stated {
            Stated::Value => r.max(1.0 / r),
            Stated::AtMost => r.max(1.0),
            Stated::AtLeast => (1.0 / r).max(1.0),
            Stated::Range { low, high } => (low / ours).max(ours / high).max(1.0),
        };
        if factor <= 1.25 {
            Verdict::Within25
        } else if factor <= 2.0 {
            Verdict::Within2x
        } else {
            Verdict::Off
        }
    }
}

/// A number a paper states and this run computes.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct PaperNumber {
    /// The paper's file name (as in [`PaperSection::paper_file`]).
    pub paper: String,
    pub quantity: String,
    /// Where the paper states it (table, figure, section).
    pub source: String,
    pub unit: String,
    pub stated: Stated,
    pub paper_value: f64,
    pub ours: f64,
    /// Monte Carlo standard error of `ours`, where the run gives one.
    pub ours_se: Option<f64>,
    /// ours / paper_value.
    pub ratio: f64,
    pub verdict: Verdict,
}

impl PaperNumber {
    #[allow(clippy::too_many_arguments)]
    pub fn new(
        paper: &str,
        quantity: impl Into<String>,
        source: &str,
        unit: &str,
        stated: Stated,
        paper_value: f64,
        ours: f64,
        ours_se: Option<f64>,
    ) -> Self {
        Self {
            paper: paper.into(),
            quantity: quantity.into(),
            source: source.into(),
            unit: unit.into(),
            stated,
            paper_value,
            ours,
            ours_se,
            ratio: ours / paper_value,
            verdict: Verdict::judge(stated, paper_value, ours),
        }
    }
}

/// A curve the paper describes by its shape (a U, a rise), checked with a margin that can fail.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct ShapeCheck {
    pub paper: String,
    pub shape: String,
    pub source: String,
    /// What was measured, with its margin.
    pub ours: String,
    pub holds: bool,
}

/// The claims of one paper and the files its runners wrote.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
pub struct PaperSection {
    pub title: String,
    pub paper_file: String,
    pub claims: Vec<Claim>,
    /// The paper's numbers this run computes ("by the numbers").
    #[serde(default)]
    pub numbers: Vec<PaperNumber>,
    /// The paper's curve shapes, checked with margins.
    #[serde(default)]
    pub shapes: Vec<ShapeCheck>,
    pub figures: Vec<String>,
    pub notes: Vec<String>,
}

impl PaperSection {
    /// Adds a number of this section's paper.
    #[allow(clippy::too_many_arguments)]
    pub fn number(
        &mut self,
        quantity: impl Into<String>,
        source: &str,
        unit: &str,
        stated: Stated,
        paper_value: f64,
        ours: f64,
        ours_se: Option<f64>,
    ) {
        let paper = self.paper_file.clone();
        self.numbers.push(PaperNumber::new(
            &paper,
            quantity,
            source,
            unit,
            stated,
            paper_value,
            ours,
            ours_se,
        ));
    }

    /// Adds a shape check of this section's paper.
    pub fn shape(&mut self, shape: &str, source: &str, ours: impl Into<String>, holds: bool) {
        self.shapes.push(ShapeCheck {
            paper: self.paper_file.clone(),
            shape: shape.into(),
            source: source.into(),
            ours: ours.into(),
            holds,
        });
    }
}

/// Counts of the verdicts over all sections: (within 25 %, within 2× (including within 25 %),
/// total numbers).
pub fn verdict_counts(sections: &[PaperSection]) -> (usize, usize, usize) {
    let all: Vec<&PaperNumber> = sections.iter().flat_map(|s| &s.numbers).collect();
    let w25 = all
        .iter()
        .filter(|n| n.verdict == Verdict::Within25)
        .count();
    let w2 = all.iter().filter(|n| n.verdict != Verdict::Off).count();
    (w25, w2, all.len())
}

/// A table cell: a `|` inside it (as in "mean |error|") would end the cell in Markdown.
fn cell(text: &str) -> String {
    text.replace('|', "\\|")
}

fn fmt_value(v: f64) -> String {
    if !v.is_finite() {
        return format!("{v}");
    }
    let a = v.abs();
    if a >= 100.0 {
        format!("{v:.0}")
    } else if a >= 10.0 {
        format!("{v:.1}")
    } else if a >= 1.0 {
        format!("{v:.2}")
    } else {
        format!("{v:.3}")
    }
}

fn by_the_numbers(out: &mut String, sections: &[PaperSection]) {
    let (w25, w2, total) = verdict_counts(sections);
    if total == 0 {
        return;
    }
    let shapes: Vec<&ShapeCheck> = sections.iter().flat_map(|s| &s.shapes).collect();
    let _ = writeln!(out, "## By the numbers\n");
    let _ = writeln!(
        out,
        "**{total} numbers stated by the papers and computed by this run: {w25} within 25 %, \
         {w2} within 2× (including those within 25 %), {} off.** A bound the paper states \
         (≲, ≳) counts as within 25 % when it holds and is otherwise judged by how far it is \
         missed, a range (a–b) as two bounds; ± is our Monte Carlo standard error.\n",
        total - w2
    );
    let _ = writeln!(
        out,
        "| paper | quantity | source | paper | ours | ratio | verdict |"
    );
    let _ = writeln!(out, "|---|---|---|---|---|---|---|");
    for n in sections.iter().flat_map(|s| &s.numbers) {
        let paper = match n.stated {
            Stated::Value => format!("{} {}", fmt_value(n.paper_value), n.unit),
            Stated::AtMost => format!("≲ {} {}", fmt_value(n.paper_value), n.unit),
            Stated::AtLeast => format!("≳ {} {}", fmt_value(n.paper_value), n.unit),
            Stated::Range { low, high } => {
                format!("{}–{} {}", fmt_value(low), fmt_value(high), n.unit)
            }
        };
        let ours = match n.ours_se {
            Some(se) if se.is_finite() => {
                format!("{} ± {} {}", fmt_value(n.ours), fmt_value(se), n.unit)
            }
            _ => format!("{} {}", fmt_value(n.ours), n.unit),
        };
        let _ = writeln!(
            out,
            "| {} | {} | {} | {} | {} | {:.2} | {} |",
            n.paper.trim_end_matches(".txt"),
            cell(&n.quantity),
            cell(&n.source),
            paper.trim_end(),
            ours.trim_end(),
            n.ratio,
            if n.verdict == Verdict::Off {
                "**off**".to_string()
            } else {
                n.verdict.label().to_string()
            }
        );
    }
    if !shapes.is_empty() {
        let holding = shapes.iter().filter(|s| s.holds).count();
        let _ = writeln!(
            out,
            "\n**Curve shapes: {holding} of {} hold with their margins.**\n",
            shapes.len()
        );
        let _ = writeln!(out, "| paper | shape | source | ours | holds |");
        let _ = writeln!(out, "|---|---|---|---|---|");
        for s in shapes {
            let _ = writeln!(
                out,
                "| {} | {} | {} | {} | {} |",
                s.paper.trim_end_matches(".txt"),
                cell(&s.shape),
                cell(&s.source),
                cell(&s.ours),
                if s.holds { "yes" } else { "**no**" }
            );
        }
    }
    let _ = writeln!(out);
}

/// Renders the Markdown report.
pub fn markdown(sections: &[PaperSection], quick: bool, elapsed_s: f64) -> String {
    let mut out = String::new();
    let _ = writeln!(out, "# activetouch reproduction report\n");
    let _ = writeln!(
        out,
        "Mode: {} · wall time {:.1} s · every value below is computed by this run on the \
         simulator (one calibration per sensor, no per-figure tuning; see docs/reproduction.md).\n",
        if quick {
            "`--quick` (reduced iterations)"
        } else {
            "full"
        },
        elapsed_s
    );
    let total: usize = sections.iter().map(|s| s.claims.len()).sum();
    let holding: usize = sections
        .iter()
        .map(|s| s.claims.iter().filter(|c| c.holds).count())
        .sum();
    let _ = writeln!(out, "**{holding} of {total} claims hold.**\n");
    by_the_numbers(&mut out, sections);
    for s in sections {
        let _ = writeln!(out, "## {}\n", s.title);
        let _ = writeln!(out, "Paper: `{}`\n", s.paper_file);
        let _ = writeln!(out, "| figure | claim | paper value | ours | holds |");
        let _ = writeln!(out, "|---|---|---|---|---|");
        for c in &s.claims {
            let _ = writeln!(
                out,
                "| {} | {} | {} | {} | {} |",
                cell(&c.figure),
                cell(&c.claim),
                cell(&c.paper),
                cell(&c.ours),
                if c.holds { "yes" } else { "**no**" }
            );
        }
        if !s.notes.is_empty() {
            let _ = writeln!(out);
            for n in &s.notes {
                let _ = writeln!(out, "- {n}");
            }
        }
        if !s.figures.is_empty() {
            let _ = writeln!(out, "\nFigures:\n");
            for f in &s.figures {
                let _ = writeln!(out, "- [{f}]({f}.svg) ([png]({f}.png))");
            }
        }
        let _ = writeln!(out);
    }
    out
}
