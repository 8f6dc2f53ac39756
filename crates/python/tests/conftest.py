"""Shared fixtures: the repository root, the CLI binary, and small simulated datasets."""

import os
import pathlib
import subprocess

import numpy as np
import pytest

import activetouch as at


def _repo_root() -> pathlib.Path:
    here = pathlib.Path(__file__).resolve()
    for parent in here.parents:
        if (parent / "crates" / "perception").is_dir() and (parent / "Cargo.toml").is_file():
            return parent
    raise RuntimeError(f"no repository root above {here}")


REPO = _repo_root()


@pytest.fixture(scope="session")
def repo() -> pathlib.Path:
    return REPO


@pytest.fixture(scope="session")
def cli() -> pathlib.Path:
    """The `activetouch` CLI: $ACTIVETOUCH_CLI, or target/debug/activetouch, built if missing."""
    given = os.environ.get("ACTIVETOUCH_CLI")
    if given:
        return pathlib.Path(given)
    target = pathlib.Path(os.environ.get("CARGO_TARGET_DIR", REPO / "target"))
    binary = target / "debug" / "activetouch"
    if not binary.exists():
        subprocess.run(["cargo", "build", "-p", "activetouch"], cwd=REPO, check=True)
    return binary


def run_cli(cli, *args, ok_codes=(0,)):
    """Runs the CLI; `ok_codes` are the exit statuses that count as success (docs/exit-codes.md:
    3 is a run that completed without closing, e.g. a spent tap budget)."""
    done = subprocess.run([str(cli), *map(str, args)], capture_output=True, text=True)
    assert done.returncode in ok_codes, (
        f"activetouch {' '.join(map(str, args))} exited {done.returncode}:\n{done.stderr}"
    )
    return done.stdout


SMALL = dict(angles=8, location_stride=4, repeats=2)


@pytest.fixture(scope="session")
def icub_data(tmp_path_factory):
    """A small simulated iCub train/test pair as dicts and as .npz files."""
    d = tmp_path_factory.mktemp("icub")
    train = at.simulate_dataset("icub-edge", "train", seed=3, **SMALL)
    test = at.simulate_dataset("icub-edge", "test", seed=3, **SMALL)
    at.save_dataset(d / "train.npz", train)
    at.save_dataset(d / "test.npz", test)
    return dict(train=train, test=test, train_npz=d / "train.npz", test_npz=d / "test.npz", dir=d)


@pytest.fixture(scope="session")
def tactip_data(tmp_path_factory):
    """A small simulated TacTip train/test pair (the coded-kernel path with many columns)."""
    d = tmp_path_factory.mktemp("tactip")
    train = at.simulate_dataset("tactip-edge", "train", seed=5, angles=6, location_stride=5, repeats=2)
    test = at.simulate_dataset("tactip-edge", "test", seed=5, angles=6, location_stride=5, repeats=1)
    at.save_dataset(d / "train.npz", train)
    at.save_dataset(d / "test.npz", test)
    return dict(train=train, test=test, train_npz=d / "train.npz", test_npz=d / "test.npz", dir=d)


def train_model(data, **kw):
    t = data["train"]
    return at.HistogramModel.train(
        t["taps"], t["location_index"], t["identity_index"], t["locations_mm"], t["identities_deg"], **kw
    )


@pytest.fixture(scope="session")
def icub_model(icub_data):
    return train_model(icub_data, epsilon=1e-9)


@pytest.fixture(scope="session")
def tactip_model(tactip_data):
    return train_model(tactip_data)


def same_bits(a, b):
    return a.shape == b.shape and a.dtype == b.dtype and np.array_equal(a.view(np.uint64), b.view(np.uint64))
