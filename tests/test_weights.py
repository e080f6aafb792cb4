"""Which weights a cost is solved with: the seed's, a file of identified weights, or given numbers."""

from __future__ import annotations

import json

import pytest

from mjgait.cli import main
from mjgait.costs import SEED_J11_WEIGHTS
from mjgait.errors import ConfigError
from mjgait.weights import FORMAT, packaged_file, read_weights_file, resolve_weights


def _file(tmp_path, **changes):
    data = {"format": FORMAT, "cost": "J11", "model_variant": "compliant", "weights": [50.0, 10.0, 4.0, 20.0],
            "data_file": "falisse2019_subject1_gait_cycle.csv", "sd_policy": "group_sd", "e": 1.2}
    data.update(changes)
    path = tmp_path / "w.json"
    path.write_text(json.dumps(data))
    return path


def test_default_and_seed_and_numbers():
    w, source = resolve_weights("J11", "compliant")
    if packaged_file("J11", "compliant").is_file():
        assert source.startswith("identified") and w != tuple(SEED_J11_WEIGHTS)
    else:
        assert (w, source) == (tuple(SEED_J11_WEIGHTS), "seed")
    assert resolve_weights("j11", "rigid", "seed") == (tuple(SEED_J11_WEIGHTS), "seed")
    assert resolve_weights("J11", "rigid", [1, 2, 3, 4]) == ((1.0, 2.0, 3.0, 4.0), "given")


def test_a_file_loads_and_is_what_predict_reports(tmp_path, capsys):
    path = _file(tmp_path)
    assert read_weights_file(path, "J11", "compliant")[0] == (50.0, 10.0, 4.0, 20.0)
    out = tmp_path / "walk"
    main(["predict", "--weights", str(path), "--intervals", "4", "--substeps", "3", "--max-iter", "1",
          "--out", str(out), "--quiet"])
    summary = json.loads((out / "summary.json").read_text())
    assert summary["weights"] == [50.0, 10.0, 4.0, 20.0] and summary["weights_source"] == f"file {path}"


@pytest.mark.parametrize(("changes", "message"), [
    ({"weights": [1.0, 2.0]}, "needs 4 weights"),
    ({"weights": [1.0, float("nan"), 1.0, 1.0]}, "finite positive"),
    ({"weights": [1.0, -2.0, 1.0, 1.0]}, "finite positive"),
    ({"model_variant": "rigid"}, "identified for model variant 'rigid'"),
    ({"cost": "J13"}, "not of J11"),
    ({"format": 99}, "not an mjgait weights file"),
])
def test_a_bad_file_is_one_error_naming_it(tmp_path, capsys, changes, message):
    path = _file(tmp_path, **changes)
    with pytest.raises(ConfigError, match=message):
        read_weights_file(path, "J11", "compliant")
    assert main(["predict", "--weights", str(path), "--out", str(tmp_path / "o")]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and str(path) in err[0] and message.split("'")[0] in err[0]
    assert not (tmp_path / "o").exists()


def test_an_unreadable_file_is_refused(tmp_path):
    path = tmp_path / "w.json"
    path.write_text("{not json")
    with pytest.raises(ConfigError, match="not readable JSON"):
        read_weights_file(path, "J11", "compliant")
    with pytest.raises(ConfigError, match="not found"):
        read_weights_file(tmp_path / "none.json", "J11", "compliant")
