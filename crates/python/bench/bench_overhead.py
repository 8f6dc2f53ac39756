#!/usr/bin/env python3
"""Python overhead of HistogramModel.log_likelihood over the Rust call, on simulated TacTip data.

Usage (after `pip install ./crates/python`, a release build):
    python3 crates/python/bench/bench_overhead.py [--rounds 7] [--sensor tactip-edge]

* single tap: the Python call `model.log_likelihood(tap)` (array checks, the copy into a tap,
  GIL release, a fresh numpy output) against the Rust call `HistogramModel::log_likelihood` on a
  tap built once, timed inside the extension (`rust_likelihood_seconds`); budget ≤ 10 µs.
* batch: `model.log_likelihood(taps)` on the whole test set against the Rust batch
  `log_likelihood_batch` on the same taps; budget: within 5 %.

Rounds are interleaved (Python, then Rust, each round) and each side keeps its fastest, as
timeit reports, so a busy spell of a shared machine hits both. Prints the CPU and SIMD level.
"""

import argparse
import os
import platform
import time

import numpy as np

import activetouch as at


def cpu_name():
    try:
        with open("/proc/cpuinfo") as f:
            text = f.read()
        name = next(l.split(":", 1)[1].strip() for l in text.splitlines() if l.startswith("model name"))
        flags = next(l.split(":", 1)[1].split() for l in text.splitlines() if l.startswith("flags"))
        simd = "AVX-512" if "avx512f" in flags else "AVX2" if "avx2" in flags else "SSE"
        return f"{name} ({simd})"
    except (OSError, StopIteration):
        return platform.processor() or "unknown CPU"


def best_per_call(fn, calls):
    t0 = time.perf_counter()
    for _ in range(calls):
        fn()
    return (time.perf_counter() - t0) / calls


def main():
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--rounds", type=int, default=7)
    ap.add_argument("--sensor", default="tactip-edge")
    ap.add_argument("--single-calls", type=int, default=2000)
    args = ap.parse_args()

    model = at.default_edge_model(args.sensor)
    test = at.simulate_dataset(args.sensor, "test", seed=2024)
    taps = test["taps"]
    tap = np.ascontiguousarray(taps[len(taps) // 2])
    n = len(taps)
    level = os.environ.get("ACTIVETOUCH_SIMD", "the best the CPU has")
    print(f"{cpu_name()}, SIMD level {level}; {args.sensor}: {model.n_locations * model.n_identities} classes, "
          f"{model.n_samples} samples × {model.n_dims} dims, {n} test taps")

    py_single, rust_single, py_batch, rust_batch = [], [], [], []
    model.log_likelihood(tap)
    for _ in range(args.rounds):
        py_single.append(best_per_call(lambda: model.log_likelihood(tap), args.single_calls))
        t0 = time.perf_counter()
        out = model.log_likelihood(taps)
        t1 = time.perf_counter()
        # freed outside the timing, as the Rust side's output is
        del out
        py_batch.append((t1 - t0) / n)
        single, batch = at._activetouch.rust_likelihood_seconds(model, tap, taps, args.single_calls)
        rust_single.append(single)
        rust_batch.append(batch)
    ps, rs, pb, rb = (min(v) * 1e6 for v in (py_single, rust_single, py_batch, rust_batch))
    print(f"single tap: Python {ps:.2f} µs, Rust {rs:.2f} µs: overhead {ps - rs:.2f} µs (budget 10 µs)")
    print(f"batch per tap: Python {pb:.2f} µs, Rust {rb:.2f} µs: ratio {pb / rb:.3f} (budget 1.05)")


if __name__ == "__main__":
    main()
