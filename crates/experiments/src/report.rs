//! The reproduction report: per paper, a table "claim · paper value · ours · holds", computed
//! from the runs (DESIGN §6).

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

/// The claims of one paper and the files its runners wrote.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
pub struct PaperSection {
    pub title: String,
    pub paper_file: String,
    pub claims: Vec<Claim>,
    pub figures: Vec<String>,
    pub notes: Vec<String>,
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
    for s in sections {
        let _ = writeln!(out, "## {}\n", s.title);
        let _ = writeln!(out, "Paper: `{}`\n", s.paper_file);
        let _ = writeln!(out, "| figure | claim | paper value | ours | holds |");
        let _ = writeln!(out, "|---|---|---|---|---|");
        for c in &s.claims {
            let _ = writeln!(
                out,
                "| {} | {} | {} | {} | {} |",
                c.figure,
                c.claim,
                c.paper,
                c.ours,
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
