"""log_likelihood equals the CLI bit for bit, agrees with scripts/numpy_likelihood.py, and reads
any float32/float64 layout to the same numbers."""

import importlib.util

import numpy as np
import pytest

import activetouch as at
from conftest import run_cli, same_bits, train_model


@pytest.mark.parametrize("which", ["icub", "tactip"])
def test_python_training_writes_the_cli_model_and_likelihoods_match_bit_for_bit(which, request, cli, tmp_path):
    data = request.getfixturevalue(f"{which}_data")
    eps = 1e-9 if which == "icub" else at.DEFAULT_EPSILON
    model = train_model(data, bins=100, epsilon=eps)
    model.save(tmp_path / "py.bin")
    run_cli(cli, "train", "--data", data["train_npz"], "--epsilon", eps, "--out", tmp_path / "cli.bin")
    assert (tmp_path / "py.bin").read_bytes() == (tmp_path / "cli.bin").read_bytes()

    run_cli(cli, "likelihood", "--model", tmp_path / "cli.bin", "--data", data["test_npz"], "--out", tmp_path / "ll.npz")
    cli_ll = np.load(tmp_path / "ll.npz")["loglik"]
    loaded = at.HistogramModel.load(tmp_path / "cli.bin")
    taps = data["test"]["taps"]
    batch = loaded.log_likelihood(taps)
    assert batch.shape == (len(taps), model.n_locations, model.n_identities)
    assert batch.dtype == np.float64
    assert same_bits(batch, cli_ll)
    for i in range(0, len(taps), max(1, len(taps) // 7)):
        single = model.log_likelihood(taps[i])
        assert single.shape == (model.n_locations, model.n_identities)
        np.testing.assert_allclose(single, cli_ll[i], rtol=0, atol=1e-9)


def test_agrees_with_the_independent_numpy_implementation(repo, icub_data, tactip_data):
    spec = importlib.util.spec_from_file_location("numpy_likelihood", repo / "scripts" / "numpy_likelihood.py")
    ref = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(ref)
    for data, eps in ((icub_data, 1e-9), (tactip_data, at.DEFAULT_EPSILON)):
        f = dict(np.load(data["train_npz"]))
        mins, maxs, table = ref.train(f, 100, eps)[:3]
        expected = ref.loglik(data["test"]["taps"], mins, maxs, table, 100)
        got = train_model(data, epsilon=eps).log_likelihood(data["test"]["taps"])
        assert np.allclose(got.reshape(expected.shape), expected)


def test_every_layout_and_float_dtype_gives_the_same_numbers(tactip_model, tactip_data):
    taps = np.ascontiguousarray(tactip_data["test"]["taps"][:12])
    reference = tactip_model.log_likelihood(taps)
    as_f64 = taps.astype(np.float64)
    fortran = np.asfortranarray(taps)
    assert not fortran.flags.c_contiguous
    strided = np.repeat(taps, 2, axis=0)[::2]
    assert not strided.flags.c_contiguous
    for variant in (as_f64, fortran, np.asfortranarray(as_f64), strided):
        assert same_bits(tactip_model.log_likelihood(variant), reference)
    one = tactip_model.log_likelihood(np.asfortranarray(taps[3]))
    assert same_bits(one, tactip_model.log_likelihood(taps[3]))


def test_a_model_round_trips_through_its_file(icub_model, icub_data, tmp_path):
    icub_model.save(tmp_path / "m.bin")
    again = at.HistogramModel.load(tmp_path / "m.bin")
    taps = icub_data["test"]["taps"][:5]
    assert same_bits(again.log_likelihood(taps), icub_model.log_likelihood(taps))
    assert (again.n_locations, again.n_identities, again.n_dims) == (
        icub_model.n_locations,
        icub_model.n_identities,
        icub_model.n_dims,
    )


def test_datasets_round_trip_and_load_as_numpy_reads_them(icub_data, tmp_path):
    loaded = at.load_dataset(icub_data["train_npz"])
    raw = np.load(icub_data["train_npz"])
    for key in ("taps", "location_index", "identity_index", "locations_mm", "identities_deg"):
        assert np.array_equal(loaded[key], raw[key]), key
        assert loaded[key].dtype == raw[key].dtype, key
    assert loaded["taps"].dtype == np.float32
    assert loaded["metadata"]["sensor"] == "icub-edge"
