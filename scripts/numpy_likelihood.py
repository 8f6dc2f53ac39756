#!/usr/bin/env python3
"""Independent, vectorised numpy implementation of the activetouch histogram likelihood.

Trains the histogram model on a training dataset .npz (as written by `activetouch simulate` or
`Dataset::save_npz`) and evaluates a test dataset, writing `loglik` float64
[n_taps, n_locations, n_identities] like `activetouch likelihood`, so both can be compared.

Definition (crates/perception/src/model/mod.rs):
  per dim k: min_k, max_k over all training values; bin = floor((v - min_k) / (max_k - min_k) * n_bins)
  clamped to [0, n_bins - 1] (constant dim -> bin 0), in float64 from the float32 values;
  P_k(b|c) = (n_kc(b) + eps) / sum_b n_kc(b)   (manipulation paper eq. 3);
  loglik(tap, c) = mean over samples j and dims k of log P_k(b_k(j)|c)   (exploration paper eq. 7).

Usage:
  OPENBLAS_NUM_THREADS=1 python3 scripts/numpy_likelihood.py --train train.npz --test test.npz \
      [--bins 100] [--epsilon 0.01] --out loglik.npz [--compare rust.npz] [--repeat N] [--reuse-out]
      [--method bincount|gather]
`--blas-info` prints the BLAS numpy's matmul uses and, for OpenBLAS, the CPU kernels it chose.
Prints the evaluation time per test tap (training excluded; with --repeat N, the fastest of N
evaluations, as timeit reports). With --compare, also checks the
`loglik` of `activetouch likelihood --model M.bin --data test.npz --out rust.npz` (M.bin trained on
the same train.npz with the same --bins/--epsilon) with numpy.allclose (default tolerances) and
exits non-zero if it fails. activetouch stores the deltas ln(n+eps) - ln(eps) as float32, so it
differs from this float64 implementation by at most max_delta * 2**-24 (+1e-10), well inside
allclose for any realistic tap (crates/perception/src/model/mod.rs, HistogramModel::tolerance).
"""
import sys
import argparse
import time

import numpy as np


def bin_index(x, mins, maxs, n_bins):
    x = x.astype(np.float64)
    lo = mins.astype(np.float64)
    span = maxs.astype(np.float64) - lo
    safe = np.where(span > 0, span, 1.0)
    b = np.floor((x - lo) / safe * n_bins)
    b = np.where(span > 0, b, 0)
    return np.clip(b, 0, n_bins - 1).astype(np.int64)


def train(f, n_bins, eps):
    taps = f["taps"]
    n_loc, n_id = len(f["locations_mm"]), len(f["identities_deg"])
    n_classes = n_loc * n_id
    n_taps, n_samples, n_dims = taps.shape
    mins, maxs = taps.min(axis=(0, 1)), taps.max(axis=(0, 1))
    b = bin_index(taps, mins, maxs, n_bins)
    cls = f["location_index"].astype(np.int64) * n_id + f["identity_index"].astype(np.int64)
    counts = np.zeros((n_classes, n_dims, n_bins))
    np.add.at(
        counts,
        (np.broadcast_to(cls[:, None, None], b.shape), np.broadcast_to(np.arange(n_dims), b.shape), b),
        1.0,
    )
    total = counts.sum(axis=2, keepdims=True)
    if (total == 0).any():
        raise SystemExit("a class has no training taps")
    logp = np.log(counts + eps) - np.log(total)  # [class, dim, bin]
    table = logp.transpose(1, 2, 0).reshape(n_dims * n_bins, n_classes)  # [(dim, bin), class]
    return mins, maxs, table, (n_loc, n_id)


def loglik(taps, mins, maxs, table, n_bins, block=256, out=None):
    n_taps, n_samples, n_dims = taps.shape
    if out is None:
        out = np.empty((n_taps, table.shape[1]))
    cols_of_dim = np.arange(n_dims) * n_bins
    width = n_dims * n_bins
    for start in range(0, n_taps, block):
        t = taps[start:start + block]
        b = bin_index(t, mins, maxs, n_bins)  # [T, S, D]
        # per tap, the sample count of every (dim, bin) column: one bincount over the block
        # (each tap's columns offset by its row), faster than np.add.at
        cols = (b + cols_of_dim).reshape(len(t), -1) + (np.arange(len(t)) * width)[:, None]
        h = np.bincount(cols.ravel(), minlength=len(t) * width).reshape(len(t), width)
        rows = out[start:start + len(t)]
        np.matmul(h.astype(np.float64), table, out=rows)
        rows /= n_samples * n_dims
    return out


def loglik_gather(taps, mins, maxs, table, n_bins, block=16, out=None):
    """The other common vectorised formulation: gather every sample's log P row and average
    (no histograms, no matrix product; memory grows with block * samples * dims * classes)."""
    n_taps, n_samples, n_dims = taps.shape
    if out is None:
        out = np.empty((n_taps, table.shape[1]))
    logp = table.reshape(n_dims, n_bins, -1)  # [dim, bin, class]
    for start in range(0, n_taps, block):
        b = bin_index(taps[start:start + block], mins, maxs, n_bins)  # [T, S, D]
        out[start:start + len(b)] = logp[np.arange(n_dims), b].mean(axis=(1, 2))
    return out


def blas_core():
    """The BLAS numpy's matmul runs and, for OpenBLAS, the CPU kernels it chose (e.g. Haswell:
    AVX2; SkylakeX: AVX-512), read from the library numpy loaded; None where unknown."""
    import ctypes
    import glob
    import os
    libs = glob.glob(os.path.join(os.path.dirname(np.__file__) + ".libs", "lib*openblas*.so*"))
    for lib in libs:
        try:
            handle = ctypes.CDLL(lib)
        except OSError:
            continue
        for name in ("scipy_openblas_get_corename64_", "scipy_openblas_get_corename",
                     "openblas_get_corename64_", "openblas_get_corename"):
            if hasattr(handle, name):
                fn = getattr(handle, name)
                fn.restype = ctypes.c_char_p
                return f"OpenBLAS, core {fn().decode()}"
    return None


def main():
    if "--blas-info" in sys.argv[1:]:
        print(f"numpy {np.__version__}, BLAS: {blas_core() or 'unknown'}")
        return
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--blas-info", action="store_true",
                    help="print the BLAS numpy uses (and its chosen CPU kernels) and exit")
    ap.add_argument("--train", required=True)
    ap.add_argument("--test", required=True)
    ap.add_argument("--bins", type=int, default=100)
    ap.add_argument("--epsilon", type=float, default=0.01)
    ap.add_argument("--out", required=True)
    ap.add_argument("--compare", help="activetouch likelihood output to check with numpy.allclose")
    ap.add_argument("--repeat", type=int, default=1,
                    help="evaluate this many times and report the fastest (default 1)")
    ap.add_argument("--reuse-out", action="store_true",
                    help="evaluate into one output array allocated before the first evaluation "
                         "(with --repeat: steady-state time, no fresh output per evaluation)")
    ap.add_argument("--method", choices=["bincount", "gather"], default="bincount",
                    help="bincount: per-tap histograms times the table (np.matmul, BLAS; the "
                         "default and the fastest); gather: each sample's log P row gathered and "
                         "averaged (the formulation as the definition reads)")
    a = ap.parse_args()
    if a.repeat < 1:
        ap.error("--repeat must be at least 1")
    tr, te = np.load(a.train), np.load(a.test)
    mins, maxs, table, (n_loc, n_id) = train(tr, a.bins, a.epsilon)
    taps = te["taps"]
    dt = float("inf")
    reused = np.empty((len(taps), table.shape[1])) if a.reuse_out else None
    for _ in range(a.repeat):
        t0 = time.perf_counter()
        evaluate = loglik_gather if a.method == "gather" else loglik
        ll = evaluate(taps, mins, maxs, table, a.bins, out=reused)
        dt = min(dt, time.perf_counter() - t0)
    np.savez(a.out, loglik=ll.reshape(len(taps), n_loc, n_id),
             location_index=te["location_index"], identity_index=te["identity_index"])
    print(f"numpy ({a.method}): {len(taps)} taps x {n_loc * n_id} classes in {dt:.3f} s = {dt / len(taps) * 1e6:.1f} us per tap")
    if a.compare:
        rust = np.load(a.compare)["loglik"]
        mine = ll.reshape(len(taps), n_loc, n_id)
        if rust.shape != mine.shape:
            sys.exit(f"compare: shape {rust.shape} != {mine.shape}")
        ok = np.allclose(rust, mine)
        print(f"compare: max |activetouch - numpy| = {np.abs(rust - mine).max():.3g}, "
              f"numpy.allclose: {ok}")
        if not ok:
            sys.exit(1)


if __name__ == "__main__":
    main()
