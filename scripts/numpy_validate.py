#!/usr/bin/env python3
"""Independent, vectorised numpy implementation of `activetouch validate` (Monte Carlo validation).

Trains the histogram model with `numpy_likelihood.py` (beside this script) on a training .npz,
evaluates every test tap once, then runs the offline Monte Carlo validation of the angle/position
paper (section III-B/C), written from the papers, not from the Rust code:

  * a trial draws a random true class (uniform over the grid) and starts from a uniform belief;
  * each tap is a random test tap of the current true class (uniform, with replacement); the
    belief is updated by Bayes' rule (angle/position eqs. 3-4) and its marginals formed (eqs. 5-6);
  * the trial decides when the largest angle (identity) marginal exceeds the threshold (eq. 7;
    for location-only grids the location marginal), or at --max-taps by MAP; it records the
    circular angle error of the angle MAP, the position error of the position MAP (against the
    current true location) and the reaction time (taps);
  * passive: the sensor stays put. Active: after every tap that does not decide, the sensor moves
    by delta = x_target - x_MAP location classes (eqs. 8-9, x_MAP the position marginal's MAP,
    x_target the grid's centre location unless --target-location-mm), so the true location
    changes by delta (clamped to the grid), and the belief is shifted by delta with the entering
    classes set to 1/N before renormalising (exploration paper eq. 6).

Every threshold runs its own independent trials here (activetouch shares one trajectory between
thresholds: the same statistics, other random numbers), so the two agree in distribution, not
bit for bit.

Usage:
  python3 scripts/numpy_validate.py --train train.npz --test test.npz [--bins 100] [--epsilon 0.01]
      --mode passive|active --thresholds 0.5,0.8 --iterations 10000 [--target-location-mm X]
      [--max-taps 200] --seed S --out R.json [--loglik L.npz] [--compare activetouch.json [--z 4]]
With --loglik, uses the `loglik` of `activetouch likelihood` instead of its own evaluation (to
check the Monte Carlo part alone). With --compare, checks the `results` of
`activetouch validate --out activetouch.json` (same data, model settings, mode and thresholds):
each mean must lie within --z standard errors of the difference of this one's (from both sides'
standard deviations; this side's alone for a file without them), and exits non-zero naming the
first that does not.
"""
import argparse
import json
import math
import os
import sys

import numpy as np

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
import numpy_likelihood  # noqa: E402


def wrapped_abs_deg(d):
    """|d| wrapped to [0, 180]."""
    return np.abs((d + 180.0) % 360.0 - 180.0)


def shift_locations(p, delta):
    """Shifts each trial's belief p[i] ([L, M]) by delta[i] location classes; entering rows 1/N."""
    m, n_loc, n_id = p.shape
    src = np.arange(n_loc)[None, :] - delta[:, None]
    inside = (src >= 0) & (src < n_loc)
    out = p[np.arange(m)[:, None], np.clip(src, 0, n_loc - 1)]
    out[~inside] = 1.0 / (n_loc * n_id)
    return out / out.sum(axis=(1, 2))[:, None, None]


def run_threshold(lik, pool, pool_size, grid, threshold, iterations, target, max_taps, rng):
    """Means and standard deviations of angle error, position error and reaction time."""
    n_loc, n_id, loc_mm, id_deg = grid
    n_classes = n_loc * n_id
    start = rng.integers(0, n_classes, iterations)
    true_loc, true_id = start // n_id, start % n_id
    post = np.full((iterations, n_loc, n_id), 1.0 / n_classes)
    open_ = np.ones(iterations, dtype=bool)
    angle_err = np.zeros(iterations)
    pos_err = np.zeros(iterations)
    taps = np.zeros(iterations)
    capped = np.zeros(iterations, dtype=bool)
    for t in range(1, max_taps + 1):
        idx = np.flatnonzero(open_)
        cls = true_loc[idx] * n_id + true_id[idx]
        tap = pool[cls, rng.integers(0, pool_size[cls])]
        prev = post[idx]
        p = prev * lik[tap]
        z = p.sum(axis=(1, 2))
        ok = z > 0  # every class with mass impossible: keep the previous belief
        p[ok] /= z[ok][:, None, None]
        p[~ok] = prev[~ok]
        angle_marg, loc_marg = p.sum(axis=1), p.sum(axis=2)
        id_map, loc_map = angle_marg.argmax(axis=1), loc_marg.argmax(axis=1)
        best = angle_marg.max(axis=1) if n_id > 1 else loc_marg.max(axis=1)
        crossed = best > threshold
        done = crossed | (t == max_taps)
        d = idx[done]
        taps[d] = t
        angle_err[d] = wrapped_abs_deg(id_deg[id_map[done]] - id_deg[true_id[d]])
        pos_err[d] = np.abs(loc_mm[loc_map[done]] - loc_mm[true_loc[d]])
        capped[d] = ~crossed[done]
        open_[d] = False
        keep = ~done
        p = p[keep]
        if target is not None and keep.any():
            moving = idx[keep]
            delta = target - loc_map[keep]
            true_loc[moving] = np.clip(true_loc[moving] + delta, 0, n_loc - 1)
            p = shift_locations(p, delta)
        post[idx[keep]] = p
        if not open_.any():
            break
    stats = {}
    for name, v in [("angle_error_deg", angle_err), ("position_error_mm", pos_err),
                    ("reaction_time_taps", taps)]:
        stats["mean_" + name] = float(v.mean())
        stats["std_" + name] = float(v.std(ddof=1)) if iterations > 1 else 0.0
    stats["capped_trials"] = int(capped.sum())
    return stats


def main():
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--train", required=True)
    ap.add_argument("--test", required=True)
    ap.add_argument("--bins", type=int, default=100)
    ap.add_argument("--epsilon", type=float, default=0.01)
    ap.add_argument("--mode", choices=["passive", "active"], required=True)
    ap.add_argument("--thresholds", required=True, help="comma-separated, each in (0, 1]")
    ap.add_argument("--iterations", type=int, default=10000)
    ap.add_argument("--target-location-mm", type=float)
    ap.add_argument("--max-taps", type=int, default=200)
    ap.add_argument("--seed", type=int, required=True)
    ap.add_argument("--out", required=True)
    ap.add_argument("--loglik", help="`activetouch likelihood` output to use instead of numpy's own")
    ap.add_argument("--compare", help="`activetouch validate` output to check against these results")
    ap.add_argument("--z", type=float, default=4.0,
                    help="combined standard errors a compared mean may differ by (default 4)")
    a = ap.parse_args()
    try:
        thresholds = [float(x) for x in a.thresholds.split(",")]
    except ValueError:
        ap.error(f"--thresholds: {a.thresholds!r} is not a comma-separated list of numbers")
    if not thresholds or any(not (0.0 < t <= 1.0) for t in thresholds):
        ap.error("--thresholds: every threshold must be in (0, 1]")
    if a.iterations < 1 or a.max_taps < 1:
        ap.error("--iterations and --max-taps must be at least 1")

    tr, te = np.load(a.train), np.load(a.test)
    loc_mm = te["locations_mm"].astype(np.float64)
    id_deg = te["identities_deg"].astype(np.float64)
    n_loc, n_id = len(loc_mm), len(id_deg)
    if a.loglik:
        ll = np.load(a.loglik)["loglik"].astype(np.float64)
    else:
        mins, maxs, table, _ = numpy_likelihood.train(tr, a.bins, a.epsilon)
        ll = numpy_likelihood.loglik(te["taps"], mins, maxs, table, a.bins)
    ll = ll.reshape(len(te["taps"]), n_loc, n_id)
    lik = np.exp(ll - ll.max(axis=(1, 2), keepdims=True))

    cls = te["location_index"].astype(np.int64) * n_id + te["identity_index"].astype(np.int64)
    members = [np.flatnonzero(cls == c) for c in range(n_loc * n_id)]
    empty = [c for c, m in enumerate(members) if len(m) == 0]
    if empty:
        sys.exit(f"class {empty[0]} has no test taps")
    pool_size = np.array([len(m) for m in members])
    pool = np.zeros((len(members), pool_size.max()), dtype=np.int64)
    for c, m in enumerate(members):
        pool[c, :len(m)] = m

    if a.mode == "passive":
        target = None
    elif a.target_location_mm is None:
        target = int(np.argmin(np.abs(loc_mm - 0.5 * (loc_mm[0] + loc_mm[-1]))))
    else:
        target = int(np.argmin(np.abs(loc_mm - a.target_location_mm)))
    rng = np.random.default_rng(a.seed)
    results = []
    for th in thresholds:
        r = run_threshold(lik, pool, pool_size, (n_loc, n_id, loc_mm, id_deg), th, a.iterations,
                          target, a.max_taps, rng)
        results.append({"threshold": th, "iterations": a.iterations, **r})
    doc = {"mode": a.mode, "seed": a.seed, "iterations": a.iterations, "max_taps": a.max_taps,
           "target_location_mm": None if target is None else float(loc_mm[target]),
           "results": results}
    with open(a.out, "w") as f:
        json.dump(doc, f, indent=2)
    print("threshold  angle_err_deg  position_err_mm  reaction_taps  capped")
    for r in results:
        print(f"{r['threshold']:9.3f}  {r['mean_angle_error_deg']:13.3f}  "
              f"{r['mean_position_error_mm']:15.3f}  {r['mean_reaction_time_taps']:13.3f}  "
              f"{r['capped_trials']:6d}")

    if a.compare:
        theirs = json.load(open(a.compare))
        if theirs.get("mode") != a.mode:
            sys.exit(f"compare: {a.compare} is a {theirs.get('mode')} run, this is {a.mode}")
        if theirs.get("target_location_mm") != doc["target_location_mm"]:
            sys.exit(f"compare: target {theirs.get('target_location_mm')} mm != {doc['target_location_mm']} mm")
        by_threshold = {r["threshold"]: r for r in theirs["results"]}
        worst = 0.0
        for mine in results:
            other = by_threshold.get(mine["threshold"])
            if other is None:
                sys.exit(f"compare: {a.compare} has no threshold {mine['threshold']}")
            for name in ["angle_error_deg", "position_error_mm", "reaction_time_taps"]:
                theirs_std = other.get("std_" + name, mine["std_" + name])
                se = math.sqrt(mine["std_" + name] ** 2 / mine["iterations"]
                               + theirs_std ** 2 / other["iterations"])
                diff = abs(other["mean_" + name] - mine["mean_" + name])
                z = diff / se if se > 0 else (0.0 if diff < 1e-12 else math.inf)
                worst = max(worst, z)
                if z > a.z:
                    sys.exit(f"compare: threshold {mine['threshold']}: mean {name} "
                             f"{other['mean_' + name]:.4f} (activetouch) vs {mine['mean_' + name]:.4f} "
                             f"(numpy), {z:.1f} standard errors apart (allowed {a.z})")
        print(f"compare: every mean within {worst:.2f} standard errors (allowed {a.z})")


if __name__ == "__main__":
    main()
