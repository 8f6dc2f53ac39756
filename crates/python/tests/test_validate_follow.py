"""validate equals the CLI for the same seed; follow on the simulated world closes a disk."""

import json
import subprocess

import numpy as np
import pytest

import activetouch as at
from conftest import run_cli


@pytest.mark.parametrize("mode", ["passive", "active"])
def test_validate_equals_the_cli_for_the_same_seed(mode, cli, icub_model, icub_data, tmp_path):
    icub_model.save(tmp_path / "m.bin")
    thresholds = [0.3, 0.6, 0.9]
    out = tmp_path / "v.json"
    run_cli(
        cli, "validate", "--model", tmp_path / "m.bin", "--data", icub_data["test_npz"], "--mode", mode,
        "--thresholds", ",".join(map(str, thresholds)), "--iterations", 300, "--seed", 11, "--out", out,
    )
    expected = json.loads(out.read_text())
    got = at.validate(icub_model, icub_data["test_npz"], mode, thresholds, 300, 11)
    assert got == expected
    # The dataset as a dict and the model as a path give the same numbers.
    assert at.validate(tmp_path / "m.bin", icub_data["test"], mode, thresholds, 300, 11) == expected
    # Another seed draws other trials.
    assert at.validate(icub_model, icub_data["test"], mode, thresholds, 300, 12) != expected


def test_follow_on_sim_closes_a_disk():
    run = at.follow("disk:radius=20", robot="sim", sensor="tactip-edge", seed=1)
    assert run["status"] == "closed", run["reason"]
    assert run["robot"] == "sim" and run["object"].startswith("disk")
    assert run["summary"]["n_decisions"] > 5
    positions = np.array([d["sensor_mm"] for d in run["decisions"]])
    radii = np.hypot(positions[:, 0], positions[:, 1])
    assert np.all(np.abs(radii - 20.0) < 6.0), radii
    # The traced path goes all the way round.
    angles = np.unwrap(np.arctan2(positions[:, 1], positions[:, 0]))
    assert abs(angles[-1] - angles[0]) > 1.8 * np.pi


def test_follow_matches_the_cli_run_log(cli, tmp_path):
    out = tmp_path / "run.json"
    # 60 taps do not close the disk: the CLI exits 3 (budget spent) and still writes the log
    run_cli(cli, "follow", "--object", "disk:radius=20", "--seed", 2, "--max-taps", 60, "--out", out,
            ok_codes=(0, 3))
    expected = json.loads(out.read_text())
    got = at.follow("disk:radius=20", seed=2, max_taps=60)
    assert got == expected


def test_follow_rejects_bad_arguments():
    with pytest.raises(ValueError, match="robot"):
        at.follow("disk:radius=20", robot="ftp://nowhere")
    with pytest.raises(ValueError, match="sensor"):
        at.follow("disk:radius=20", sensor="nose")
    with pytest.raises(OSError, match="no-such-shape.json"):
        at.follow("no-such-shape.json")


def test_follow_over_rapid_against_the_virtual_controller(cli):
    """`robot="rapid://…"` drives the CLI's virtual ABB controller (`activetouch abb serve`)."""
    server = subprocess.Popen(
        [str(cli), "abb", "serve", "--rapid", "127.0.0.1:0", "--time-scale", "100"],
        stdout=subprocess.PIPE, stderr=subprocess.DEVNULL, text=True,
    )
    try:
        ready = json.loads(server.stdout.readline())
        run = at.follow("disk:radius=20", robot=f"rapid://{ready['rapid']}", seed=1)
    finally:
        server.kill()
        server.wait()
    assert run["status"] == "closed", run["reason"]
    assert run["robot"].startswith("rapid://") and run["error"] is None
    # the simulated TacTip settles about 2.5 mm outside the disk (its train/use depth mismatch)
    assert run["summary"]["mean_position_error_mm"] < 3.0
