//! Every CPU-specific implementation of the likelihood sums, one module per level, and the
//! choice between them (re-exported as `activetouch_perception::simd`).
//!
//! * [`Level::Avx512`] — AVX-512 F/BW/DQ/VBMI/VNNI (+ VBMI2 to sort runs while binning): the
//!   byte-code kernel of `avx512`.
//! * [`Level::Avx2`] — x86-64-v3 (AVX2, FMA, BMI2): `vpmaddubsw` integer sums, nibble-coded
//!   columns by in-lane lookups (`vpshufb`) of their counts, every other column from the byte
//!   planes of its fixed-point deltas (the plan's `PlaneTable`), in `avx2`.
//! * [`Level::Portable`] — no `core::arch` at all: plain loops the compiler vectorises for
//!   whatever target it builds (SSE2 on x86-64, NEON on aarch64), in `portable`.
//! * [`Level::Scalar`] — the reference: one class at a time, integer sums.
//!
//! Every level forms the same exact integer sums `Σ count · q` (or exact f64 sums of the
//! same multiples of the fixed-point unit) and finishes them with the same f64 operations, so
//! every level returns the same bits (tested per level).
//!
//! The level is chosen once per process, at its first use: `ACTIVETOUCH_SIMD=avx512|avx2|
//! portable|scalar` if set, else [`force`] if it was called first, else the best level the CPU
//! has ([`Level::detect`]). A level the CPU lacks is an error naming the missing features,
//! never a silent fallback. A model can also be evaluated at another supported level
//! ([`HistogramModel::with_level`](crate::HistogramModel::with_level)), which benchmarks use to
//! compare levels in one run. Nothing outside this module asks the CPU what it has: the
//! level-specific modules hand out zero-sized witness tokens, constructible only after the
//! detection succeeded, and their safe functions take a token.

use std::sync::OnceLock;

use crate::PerceptionError;

#[cfg(target_arch = "x86_64")]
pub(super) mod avx2;
#[cfg(target_arch = "x86_64")]
pub(super) mod avx512;
pub(super) mod portable;

/// An implementation level of the likelihood kernel, best first.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, PartialOrd, Ord)]
pub enum Level {
    Avx512,
    Avx2,
    Portable,
    Scalar,
}

/// The environment variable that forces a level (`avx512`, `avx2`, `portable`, `scalar`).
pub const ENV_VAR: &str = "ACTIVETOUCH_SIMD";

impl Level {
    /// All levels, best first.
    pub const ALL: [Level; 4] = [Level::Avx512, Level::Avx2, Level::Portable, Level::Scalar];

    /// The name `ACTIVETOUCH_SIMD` takes.
    pub fn name(self) -> &'static str {
        match self {
            Level::Avx512 => "avx512",
            Level::Avx2 => "avx2",
            Level::Portable => "portable",
            Level::Scalar => "scalar",
        }
    }

    /// Parses a level name (as [`Level::name`] writes it; case-insensitive).
    pub fn parse(name: &str) -> Result<Level, PerceptionError> {
        let lower = name.trim().to_ascii_lowercase();
        Level::ALL
            .into_iter()
            .find(|l| l.name() == lower)
            .ok_or_else(|| {
                PerceptionError::InvalidArgument(format!(
                    "unknown SIMD level {name:?}: expected one of avx512, avx2, portable, scalar"
                ))
            })
    }

    /// The CPU features this level needs that this CPU lacks (empty: supported).
    pub fn missing_features(self) -> Vec<&'static str> {
        match self {
            #[cfg(target_arch = "x86_64")]
            Level::Avx512 => avx512::missing_features(),
            #[cfg(target_arch = "x86_64")]
            Level::Avx2 => avx2::missing_features(),
            #[cfg(not(target_arch = "x86_64"))]
            Level::Avx512 | Level::Avx2 => vec!["an x86-64 CPU"],
            Level::Portable | Level::Scalar => Vec::new(),
        }
    }

    /// Whether this CPU can run the level.
    pub fn is_supported(self) -> bool {
        self.missing_features().is_empty()
    }

    /// The levels this CPU can run, best first.
    pub fn supported() -> Vec<Level> {
        Level::ALL
            .into_iter()
            .filter(|l| l.is_supported())
            .collect()
    }

    /// The best level this CPU can run.
    pub fn detect() -> Level {
        Level::ALL
            .into_iter()
            .find(|l| l.is_supported())
            .unwrap_or(Level::Scalar)
    }

    /// `Ok(self)` when the CPU can run the level, else an error naming what it lacks.
    pub fn check(self) -> Result<Level, PerceptionError> {
        let missing = self.missing_features();
        if missing.is_empty() {
            Ok(self)
        } else {
            Err(PerceptionError::InvalidArgument(format!(
                "SIMD level {} needs CPU features this CPU lacks: {}",
                self.name(),
                missing.join(", ")
            )))
        }
    }

    /// The witness of this level, for building an evaluation plan (errors as [`Level::check`]).
    pub(in crate::model) fn kernel(self) -> Result<Kernel, PerceptionError> {
        self.check()?;
        Ok(match self {
            #[cfg(target_arch = "x86_64")]
            Level::Avx512 => Kernel::Avx512(avx512::Avx512::new().expect("checked above")),
            #[cfg(target_arch = "x86_64")]
            Level::Avx2 => Kernel::Avx2(avx2::Avx2::new().expect("checked above")),
            #[cfg(not(target_arch = "x86_64"))]
            Level::Avx512 | Level::Avx2 => unreachable!("checked above: not supported here"),
            Level::Portable => Kernel::Portable,
            Level::Scalar => Kernel::Scalar,
        })
    }
}

impl std::fmt::Display for Level {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(self.name())
    }
}

/// A level together with its witness: what an evaluation plan dispatches on.
#[derive(Debug, Clone, Copy)]
pub(in crate::model) enum Kernel {
    #[cfg(target_arch = "x86_64")]
    Avx512(avx512::Avx512),
    #[cfg(target_arch = "x86_64")]
    Avx2(avx2::Avx2),
    Portable,
    Scalar,
}

impl Kernel {
    pub(in crate::model) fn level(self) -> Level {
        match self {
            #[cfg(target_arch = "x86_64")]
            Kernel::Avx512(_) => Level::Avx512,
            #[cfg(target_arch = "x86_64")]
            Kernel::Avx2(_) => Level::Avx2,
            Kernel::Portable => Level::Portable,
            Kernel::Scalar => Level::Scalar,
        }
    }

    /// Runs `f` compiled for this level's instruction set (the closure is inlined into a
    /// function with the level's target features; portable and scalar run it as it is).
    /// Pass the closure as `#[inline(always)] || …`: one the inliner declines (a large body)
    /// stays a function of its own, compiled for the baseline target — the binning of the
    /// AVX2 and AVX-512 levels ran as SSE2 code until its closure was marked so.
    #[inline(always)]
    pub(in crate::model) fn vectorize<R>(self, f: impl FnOnce() -> R) -> R {
        match self {
            #[cfg(target_arch = "x86_64")]
            Kernel::Avx512(t) => t.vectorize(f),
            #[cfg(target_arch = "x86_64")]
            Kernel::Avx2(t) => t.vectorize(f),
            Kernel::Portable | Kernel::Scalar => f(),
        }
    }
}

/// The process-wide level: `Ok` once chosen, or the reason `ACTIVETOUCH_SIMD` was refused.
static CHOSEN: OnceLock<Result<Level, String>> = OnceLock::new();

fn choose(forced: Option<Level>) -> Result<Level, String> {
    match std::env::var(ENV_VAR) {
        Ok(name) => Level::parse(&name)
            .and_then(Level::check)
            .map_err(|e| match e {
                PerceptionError::InvalidArgument(m) => format!("{ENV_VAR}={name}: {m}"),
                other => format!("{ENV_VAR}={name}: {other}"),
            }),
        Err(std::env::VarError::NotUnicode(_)) => Err(format!("{ENV_VAR} is not valid UTF-8")),
        Err(std::env::VarError::NotPresent) => match forced {
            Some(level) => level.check().map_err(|e| match e {
                PerceptionError::InvalidArgument(m) => m,
                other => other.to_string(),
            }),
            None => Ok(Level::detect()),
        },
    }
}

/// The level models are built for: chosen once, at the first call (see the module docs).
/// Errors when `ACTIVETOUCH_SIMD` names an unknown level or one this CPU lacks.
pub fn current() -> Result<Level, PerceptionError> {
    CHOSEN
        .get_or_init(|| choose(None))
        .clone()
        .map_err(PerceptionError::InvalidArgument)
}

/// Chooses `level` for the process, if nothing has chosen one yet (`ACTIVETOUCH_SIMD` still
/// wins when it is set). Errors: a level the CPU lacks (named), or a different level already
/// chosen.
pub fn force(level: Level) -> Result<Level, PerceptionError> {
    level.check()?;
    let chosen = CHOSEN.get_or_init(|| choose(Some(level))).clone();
    match chosen {
        Ok(l) if l == level => Ok(l),
        Ok(l) => Err(PerceptionError::InvalidArgument(format!(
            "SIMD level {l} was already chosen for this process; {level} cannot replace it \
             (evaluate one model at another level with HistogramModel::with_level)"
        ))),
        Err(e) => Err(PerceptionError::InvalidArgument(e)),
    }
}
