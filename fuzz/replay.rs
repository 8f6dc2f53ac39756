//! The stable driver of the fuzz targets in `fuzz/targets/`: each crate's `tests/fuzz_replay.rs`
//! includes this file and the targets of its decoders, so `cargo test` on the stable toolchain
//! runs every target on
//!
//! - the seeds the test builds with the crate's own encoders (valid messages and files),
//! - the checked-in corpus `fuzz/corpus/<target>/` (seeds plus inputs a coverage-guided run
//!   found interesting) and the crash regressions `fuzz/regressions/<target>/`,
//! - a fixed number of deterministic mutations of all of them (bit flips, interesting bytes and
//!   lengths, cuts, repeats, splices), so CI without nightly still explores a little.
//!
//! A panicking input is written to `target/fuzz-replay-failures/<target>/` and named in the
//! failure. `ACTIVETOUCH_WRITE_FUZZ_SEEDS=1` writes the built seeds into the corpus directory
//! (how `fuzz/corpus/` was made). Also checks that decoding time grows about linearly with the
//! input ([`assert_linear_time`]).
#![allow(dead_code)]

use std::panic::{catch_unwind, AssertUnwindSafe};
use std::path::{Path, PathBuf};
use std::time::{Duration, Instant};

/// Mutations per target on top of the corpus (each a full decode); `ACTIVETOUCH_FUZZ_MUTATIONS`
/// runs more (a long mutation run on stable, without coverage guidance).
pub const MUTATIONS: usize = 3000;

fn mutations() -> usize {
    std::env::var("ACTIVETOUCH_FUZZ_MUTATIONS")
        .ok()
        .and_then(|s| s.parse().ok())
        .unwrap_or(MUTATIONS)
}

/// `fuzz/` of this repository, from the including crate's manifest directory.
pub fn fuzz_dir() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../../fuzz")
}

/// The shared real fixtures (`ACTIVETOUCH_SHARED`, else the first `shared/` found walking up
/// from the crate), if present.
pub fn shared_dir() -> Option<PathBuf> {
    if let Some(dir) = std::env::var_os("ACTIVETOUCH_SHARED") {
        return Some(PathBuf::from(dir));
    }
    let mut dir = Some(Path::new(env!("CARGO_MANIFEST_DIR")));
    while let Some(d) = dir {
        let shared = d.join("shared");
        if shared.join("fixtures").is_dir() {
            return Some(shared);
        }
        let sibling = d.join("../shared");
        if sibling.join("fixtures").is_dir() {
            return Some(sibling);
        }
        dir = d.parent();
    }
    None
}

fn files_in(dir: &Path) -> Vec<(String, Vec<u8>)> {
    let Ok(entries) = std::fs::read_dir(dir) else {
        return Vec::new();
    };
    let mut files: Vec<PathBuf> = entries
        .filter_map(|e| e.ok().map(|e| e.path()))
        .filter(|p| p.is_file())
        .collect();
    files.sort();
    files
        .into_iter()
        .map(|p| {
            let bytes = std::fs::read(&p).expect("corpus file reads");
            (p.display().to_string(), bytes)
        })
        .collect()
}

/// A small deterministic generator (xorshift64*), so a failure replays exactly.
struct Rng(u64);

impl Rng {
    fn next(&mut self) -> u64 {
        self.0 ^= self.0 >> 12;
        self.0 ^= self.0 << 25;
        self.0 ^= self.0 >> 27;
        self.0.wrapping_mul(0x2545_F491_4F6C_DD1D)
    }
    fn below(&mut self, n: usize) -> usize {
        (self.next() % n.max(1) as u64) as usize
    }
}

const INTERESTING: [u64; 10] = [
    0,
    1,
    0x7F,
    0x80,
    0xFF,
    0x7FFF,
    0xFFFF,
    0x7FFF_FFFF,
    0xFFFF_FFFF,
    u64::MAX,
];

fn mutate(rng: &mut Rng, input: &[u8], other: &[u8]) -> Vec<u8> {
    let mut out = input.to_vec();
    for _ in 0..1 + rng.below(4) {
        let len = out.len();
        match rng.below(8) {
            0 if len > 0 => {
                let i = rng.below(len);
                out[i] ^= 1 << rng.below(8);
            }
            1 if len > 0 => {
                let i = rng.below(len);
                out[i] = rng.next() as u8;
            }
            2 if len > 0 => {
                // an interesting value, 1, 2, 4 or 8 bytes wide, either byte order
                let v = INTERESTING[rng.below(INTERESTING.len())];
                let width = 1 << rng.below(4);
                let bytes = if rng.below(2) == 0 {
                    v.to_le_bytes()
                } else {
                    v.to_be_bytes()
                };
                let i = rng.below(len);
                for (k, b) in bytes[8 - width..].iter().enumerate() {
                    if let Some(slot) = out.get_mut(i + k) {
                        *slot = *b;
                    }
                }
            }
            3 if len > 0 => out.truncate(rng.below(len)),
            4 if len > 0 => {
                // repeat a slice in place
                let a = rng.below(len);
                let b = (a + 1 + rng.below(64)).min(len);
                let piece = out[a..b].to_vec();
                let at = rng.below(len + 1);
                out.splice(at..at, piece);
            }
            5 if len > 0 => {
                let a = rng.below(len);
                let b = (a + 1 + rng.below(16)).min(len);
                out.drain(a..b);
            }
            6 if !other.is_empty() => {
                // splice the tail of another input
                let cut = rng.below(len + 1);
                let from = rng.below(other.len());
                out.truncate(cut);
                out.extend_from_slice(&other[from..]);
            }
            _ => {
                // a digit string, for text formats
                let at = rng.below(len + 1);
                let digits = format!("{}", INTERESTING[rng.below(INTERESTING.len())]);
                out.splice(at..at, digits.into_bytes());
            }
        }
    }
    out
}

fn run_one(target: &str, run: fn(&[u8]), what: &str, input: &[u8]) {
    let result = catch_unwind(AssertUnwindSafe(|| run(input)));
    if result.is_err() {
        let dir = Path::new(env!("CARGO_MANIFEST_DIR"))
            .join("../../target/fuzz-replay-failures")
            .join(target);
        let _ = std::fs::create_dir_all(&dir);
        let file = dir.join(format!("crash-{:016x}", fnv(input)));
        let _ = std::fs::write(&file, input);
        panic!(
            "fuzz target `{target}` panicked on {what} ({} bytes), saved as {}; keep it in \
             fuzz/regressions/{target}/ once fixed",
            input.len(),
            file.display()
        );
    }
}

fn fnv(bytes: &[u8]) -> u64 {
    bytes.iter().fold(0xcbf2_9ce4_8422_2325, |h, &b| {
        (h ^ u64::from(b)).wrapping_mul(0x100_0000_01b3)
    })
}

/// Runs `run` on the seeds, the checked-in corpus and regressions of `target`, and
/// [`MUTATIONS`] mutations of them; fails naming the first input that panics. Returns how many
/// inputs ran.
pub fn replay(target: &str, run: fn(&[u8]), seeds: &[Vec<u8>]) -> usize {
    let corpus_dir = fuzz_dir().join("corpus").join(target);
    if std::env::var_os("ACTIVETOUCH_WRITE_FUZZ_SEEDS").is_some() {
        std::fs::create_dir_all(&corpus_dir).expect("corpus directory");
        for (i, seed) in seeds.iter().enumerate() {
            std::fs::write(corpus_dir.join(format!("seed-{i:02}")), seed).expect("seed written");
        }
    }
    let mut inputs: Vec<(String, Vec<u8>)> = seeds
        .iter()
        .enumerate()
        .map(|(i, s)| (format!("built seed {i}"), s.clone()))
        .collect();
    let corpus = files_in(&corpus_dir);
    assert!(
        !corpus.is_empty(),
        "no checked-in corpus for `{target}` in {}",
        corpus_dir.display()
    );
    inputs.extend(corpus);
    inputs.extend(files_in(&fuzz_dir().join("regressions").join(target)));
    for (what, input) in &inputs {
        run_one(target, run, what, input);
    }
    let mut rng = Rng(0x9E37_79B9_7F4A_7C15 ^ fnv(target.as_bytes()));
    let mutations = mutations();
    let started = Instant::now();
    for m in 0..mutations {
        let (_, base) = &inputs[rng.below(inputs.len())];
        let (_, other) = &inputs[rng.below(inputs.len())];
        let input = mutate(&mut rng, base, other);
        run_one(target, run, &format!("mutation {m}"), &input);
    }
    if mutations > MUTATIONS {
        println!(
            "fuzz target `{target}`: {} inputs and {mutations} mutations in {:.1} s, no panic",
            inputs.len(),
            started.elapsed().as_secs_f64()
        );
    }
    inputs.len() + mutations
}

/// CPU time this thread has run (Linux `schedstat`, in ns), so that waiting for the CPU on a
/// shared machine does not count; wall time where it cannot be read.
fn thread_time() -> Duration {
    static START: std::sync::OnceLock<Instant> = std::sync::OnceLock::new();
    std::fs::read_to_string("/proc/thread-self/schedstat")
        .ok()
        .and_then(|s| s.split_whitespace().next()?.parse::<u64>().ok())
        .map(Duration::from_nanos)
        .unwrap_or_else(|| START.get_or_init(Instant::now).elapsed())
}

fn fastest(run: &dyn Fn(), rounds: usize) -> Duration {
    (0..rounds)
        .map(|_| {
            let t = thread_time();
            run();
            thread_time().saturating_sub(t)
        })
        .min()
        .expect("at least one round")
}

/// Decoding an input `make(8 · n)` must take at most 40 × as long as `make(n)` (linear: 8 ×;
/// quadratic: 64 ×), each timed in CPU time as the fastest of a few rounds of repeated decodes. `make(n)`
/// builds a valid-looking input of about `n` units; `n` is grown until the small input holds
/// 64 KB, so both inputs stay in the caches and the check needs no absolute threshold.
pub fn assert_linear_time(what: &str, make: impl Fn(usize) -> Vec<u8>, decode: impl Fn(&[u8])) {
    let mut n = 16;
    let mut small = make(n);
    while small.len() < 1 << 16 && n < 1 << 22 {
        n *= 2;
        small = make(n);
    }
    let large = make(8 * n);
    let timed = |input: &[u8], reps: usize| {
        fastest(
            &|| {
                for _ in 0..reps {
                    decode(input);
                }
            },
            3,
        )
    };
    // enough repeats for the small input to run ≥ 30 ms of CPU (the clock advances in ticks)
    let mut reps = 1;
    let mut t_small = timed(&small, reps);
    while t_small < Duration::from_millis(30) && reps < 1 << 20 {
        reps *= 2;
        t_small = timed(&small, reps);
    }
    let t_large = timed(&large, reps);
    let ratio = t_large.as_secs_f64() / t_small.as_secs_f64().max(1e-9);
    assert!(
        ratio < 40.0,
        "{what}: decoding {} bytes took {ratio:.1} × as long as {} bytes (8 × the input; \
         linear would be ≈ 8 ×)",
        large.len(),
        small.len()
    );
}
