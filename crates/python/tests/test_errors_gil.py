"""Bad input raises ValueError/OSError with the Rust message; the GIL is released in Rust."""

import sys
import threading
import time

import numpy as np
import pytest

import activetouch as at


def test_bad_shapes_and_dtypes_are_value_errors(icub_model):
    s, d = icub_model.n_samples, icub_model.n_dims
    with pytest.raises(ValueError, match=f"has {d + 1} dims.*trained on {d}"):
        icub_model.log_likelihood(np.zeros((s, d + 1), np.float32))
    with pytest.raises(ValueError, match="one tap .* or a batch"):
        icub_model.log_likelihood(np.zeros(d, np.float32))
    with pytest.raises(ValueError, match="float32 or float64.*int64"):
        icub_model.log_likelihood(np.zeros((s, d), np.int64))
    with pytest.raises(ValueError, match="numpy array"):
        icub_model.log_likelihood([[0.0] * d] * s)
    with pytest.raises(ValueError, match="not finite"):
        icub_model.log_likelihood(np.full((s, d), np.nan, np.float32))
    with pytest.raises(ValueError, match=r"tap 1, sample 0, dim 0 is not finite"):
        bad = np.zeros((3, s, d), np.float32)
        bad[1, 0, 0] = np.inf
        icub_model.log_likelihood(bad)
    with pytest.raises(ValueError, match="at least one entry"):
        icub_model.log_likelihood(np.zeros((0, s, d), np.float32))


def test_bad_training_input_names_the_argument(icub_data):
    t = icub_data["train"]
    args = [t["taps"], t["location_index"], t["identity_index"], t["locations_mm"], t["identities_deg"]]
    with pytest.raises(ValueError, match="location_index.*integer"):
        at.HistogramModel.train(args[0], args[1].astype(float), *args[2:])
    with pytest.raises(ValueError, match="labels"):
        at.HistogramModel.train(args[0], args[1][:-1], *args[2:])
    with pytest.raises(ValueError, match="epsilon"):
        at.HistogramModel.train(*args, epsilon=-1.0)
    with pytest.raises(ValueError, match="outside the grid"):
        at.HistogramModel.train(args[0], args[1] + 1000, *args[2:])


def test_missing_files_are_os_errors(tmp_path):
    with pytest.raises(OSError, match="nothing.npz"):
        at.load_dataset(tmp_path / "nothing.npz")
    with pytest.raises(OSError, match="nothing.bin"):
        at.HistogramModel.load(tmp_path / "nothing.bin")
    (tmp_path / "junk.bin").write_bytes(b"not a model")
    with pytest.raises((OSError, ValueError), match="junk.bin|magic|model"):
        at.HistogramModel.load(tmp_path / "junk.bin")


def test_belief_operations_and_their_errors(icub_model, icub_data):
    b = at.Belief.uniform(icub_model)
    assert np.isclose(b.probabilities.sum(), 1.0)
    assert b.decided(0.99) is None
    taps = icub_data["test"]["taps"]
    for k in range(6):
        b.update(icub_model.log_likelihood(taps[k * 0]))
    p = b.probabilities
    assert p.shape == (icub_model.n_locations, icub_model.n_identities) and np.isclose(p.sum(), 1.0)
    assert b.map() == np.unravel_index(np.argmax(p), p.shape)
    assert np.allclose(b.location_marginal(), p.sum(axis=1))
    assert np.allclose(b.identity_marginal(), p.sum(axis=0))
    decision = b.decided(0.05)
    assert decision is not None and decision["probability"] > 0.05
    lost = b.shift(1, "uniform")
    assert 0.0 <= lost <= 1.0 and np.isclose(b.probabilities.sum(), 1.0)
    flat = at.Belief.power_law(b, 0.0)
    assert np.allclose(flat.probabilities, 1.0 / p.size)
    v = at.Belief.visual_gaussian(icub_model, location_mm=float(icub_model.locations_mm[0]),
                                  angle_deg=float(icub_model.identities_deg[2]), sigma=0.05)
    assert v.map() == (0, 2)
    with pytest.raises(ValueError, match="shape"):
        b.update(np.zeros(3))
    with pytest.raises(ValueError, match="float64"):
        b.update(np.zeros(p.shape, np.float32))
    with pytest.raises(ValueError, match="fill"):
        b.shift(1, "sideways")
    with pytest.raises(ValueError, match="sigma"):
        at.Belief.visual_gaussian(icub_model, location_mm=0.0, angle_deg=0.0, sigma=0.0)
    with pytest.raises(ValueError, match="threshold"):
        b.decided(1.5)


def test_the_gil_is_released_while_rust_evaluates(tactip_model, tactip_data):
    """A second Python thread runs while the first is inside one Rust call. With the GIL held
    it could run only in the switch intervals at the call's two ends; so it must have run in
    the middle of the call, well away from both ends."""
    base = tactip_data["test"]["taps"]
    stamps = []
    stop = threading.Event()

    def spin():
        while not stop.is_set():
            stamps.append(time.perf_counter())

    old_interval = sys.getswitchinterval()
    sys.setswitchinterval(0.001)
    worker = threading.Thread(target=spin)
    worker.start()
    try:
        reps = 1
        while True:
            taps = np.repeat(base, reps, axis=0)
            t0 = time.perf_counter()
            tactip_model.log_likelihood(taps)
            t1 = time.perf_counter()
            if t1 - t0 > 0.3 or reps * len(base) >= 64000:
                break
            reps *= 2
    finally:
        stop.set()
        worker.join()
        sys.setswitchinterval(old_interval)
    assert t1 - t0 > 0.3, "the call was too short to tell"
    margin = 0.075
    inside = [t for t in stamps if t0 + margin < t < t1 - margin]
    assert len(inside) > 10, (len(inside), t1 - t0)
