"""``remnant paper`` (host_tools/remnant/commands/paper.py, host_tools/remnant/study/), in-process."""
from __future__ import annotations

import json

import numpy as np
import pytest

from remnant import _sim as s
from remnant.cli import main

LAW_KEYS = {"baseline_0.1", "baseline_0.25", "baseline_0.45", "secant", "newton", "safe_secant"}


def _png(path):
    data = path.read_bytes()
    assert data[:8] == b"\x89PNG\r\n\x1a\n"
    assert len(data) > 10_000  # not an empty canvas
    return data


def test_paper_small_run(tmp_path, capsys):
    out = tmp_path / "tmp"
    rc = main(["paper", "--samples", "5", "--n", "200", "--out", str(out), "--no-progress"])
    assert rc == 0
    text = capsys.readouterr().out
    for label in ("baseline 0.1·λmax", "secant (paper)", "Newton", "safeguarded secant", "med it", "failures"):
        assert label in text
    assert "iterations = number of pulses applied and measured" in text
    _png(out / "histogram.png")
    _png(out / "transient.png")
    data = json.loads((out / "paper.json").read_text())
    assert data["config"]["samples"] == 5 and data["config"]["n"] == 200
    assert data["config"]["relays"] == 200 * 201 // 2
    assert set(data["summary"]) == LAW_KEYS
    assert set(data["per_sample"]) == LAW_KEYS
    for key in LAW_KEYS:
        per = data["per_sample"][key]
        assert len(per["iterations"]) == len(per["stop_reason"]) == len(per["final_error"]) == 5
        h = data["sample1"]["histories"][key]
        assert len(h["A"]) == len(h["y"]) == len(h["e"]) >= 1
    assert len(data["targets"]) == 5
    lam = [law["lam"] for law in data["gains"]["laws"] if law["kind"] == "BASELINE"]
    assert lam == pytest.approx([f * data["plant"]["lambda_max_V"] for f in (0.1, 0.25, 0.45)])
    # reachability: n = 200 levels are ~1e-2 apart, so most targets are farther than tol
    far = data["targets_farther_than_tol_from_every_level"]
    assert len(far) == sum(d > 1e-3 for d in data["distance_to_reachable"])
    for item in far:
        assert f"target #{item['sample'] + 1}" in text
        # no law claims convergence on them
        for key in LAW_KEYS:
            assert not data["per_sample"][key]["converged"][item["sample"]]


def test_paper_matches_direct_runs(tmp_path):
    """The JSON's iterations are what run_on_operator gives for the same plant and targets."""
    out = tmp_path / "o"
    assert main(["paper", "--samples", "3", "--n", "1000", "--out", str(out), "--no-progress", "--seed", "4"]) == 0
    data = json.loads((out / "paper.json").read_text())
    plant = s.FastPreisach(s.weights_uniform(1000), 400.0, thresholds="centres")
    plant.set_random_interface(4, 20)
    for i, y_d in enumerate(data["targets"]):
        r = s.run_on_operator(s.LawConfig(kind=s.LawKind.NEWTON), plant, plant, y_d)
        assert data["per_sample"]["newton"]["iterations"][i] == r.iterations
    # the paper's plant: every target is within tol of a level, and every law converges on most
    assert data["targets_farther_than_tol_from_every_level"] == []
    assert data["summary"]["safe_secant"]["failures"] == 0


def test_paper_with_noise_and_weight_file(tmp_path, capsys):
    n = 60
    W = np.asarray(s.weights_gaussian(n, 400.0, 100.0, 80.0, 150.0))
    path = tmp_path / "w.npy"
    np.save(path, W)
    out = tmp_path / "o"
    rc = main(["paper", "--samples", "4", "--n", str(n), "--weights", str(path), "--noise", "1e-3",
               "--tol", "5e-3", "--max-iter", "30", "--out", str(out), "--no-progress"])
    assert rc == 0
    data = json.loads((out / "paper.json").read_text())
    assert data["weights"]["kind"] == "file" and data["config"]["noise"] == 1e-3
    assert max(max(v["iterations"]) for v in data["per_sample"].values()) <= 30
    csv = tmp_path / "w.csv"
    np.savetxt(csv, W, delimiter=",")
    assert main(["paper", "--samples", "2", "--n", str(n), "--weights", str(csv), "--out", str(out),
                 "--no-progress"]) == 0


@pytest.mark.parametrize(
    "argv, code, message",
    [
        (["--weights", "missing.npy"], 1, "no such file"),  # runtime: the file is not there
        (["--samples", "0"], 2, "--samples"),
        (["--tol", "-1"], 2, "--tol"),
        (["--max-iter", "0"], 2, "--max-iter"),
        (["--noise", "-0.1"], 2, "--noise"),
        (["--n", "1"], 2, "--n"),
    ],
)
def test_paper_bad_options(tmp_path, capsys, argv, code, message):
    rc = main(["paper", "--out", str(tmp_path / "o"), "--no-progress", *argv])
    assert rc == code
    err = capsys.readouterr().err
    assert err.startswith("remnant: error:") and message in err


def test_paper_bad_weight_files(tmp_path, capsys):
    bad_shape = tmp_path / "shape.npy"
    np.save(bad_shape, np.ones((3, 4)))
    upper = tmp_path / "upper.npy"
    np.save(upper, np.ones((10, 10)))
    neg = tmp_path / "neg.npy"
    np.save(neg, -np.tril(np.ones((10, 10))))
    txt = tmp_path / "w.txt"
    txt.write_text("1,2\n")
    garbage = tmp_path / "garbage.npy"
    garbage.write_text("not numpy")
    for path, n, message in [(bad_shape, 10, "square"), (upper, 10, "above the diagonal"), (neg, 10, "negative"),
                             (txt, 10, "square"), (garbage, 10, "cannot read"),
                             (upper, 12, "(12, 12)")]:
        rc = main(["paper", "--weights", str(path), "--n", str(n), "--samples", "2", "--out", str(tmp_path / "o"),
                   "--no-progress"])
        assert rc == 2, path
        err = capsys.readouterr().err
        assert message in err, (path, err)


def test_paper_progress_bar_and_bad_out(tmp_path, capsys):
    out = tmp_path / "p"
    assert main(["paper", "--samples", "2", "--n", "50", "--out", str(out)]) == 0  # with the progress bar
    assert (out / "paper.json").exists()
    capsys.readouterr()
    afile = tmp_path / "file"
    afile.write_text("x")
    assert main(["paper", "--samples", "2", "--n", "50", "--out", str(afile), "--no-progress"]) == 1
    assert f"cannot write into {afile}: not a directory" in capsys.readouterr().err


def test_paper_model_mismatch(tmp_path):
    out = tmp_path / "m"
    assert main(["paper", "--samples", "4", "--n", "200", "--weights", "gaussian", "--model", "uniform",
                 "--out", str(out), "--no-progress"]) == 0
    data = json.loads((out / "paper.json").read_text())
    assert data["weights"]["kind"] == "gaussian" and data["model"]["kind"] == "uniform"
    # the gains come from the model: uniform n = 200 has lambda_max = 2 / (2 * 100 / 20100 / 4)
    assert data["plant"]["lambda_max_V"] == pytest.approx(2 / (2 * 100 / 20100 / 4.0))
    assert main(["paper", "--model", "nope.npy", "--out", str(out), "--no-progress"]) == 1
