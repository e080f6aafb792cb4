"""Which weights a cost is solved with: the seed's, a file of identified weights, or given numbers."""

from __future__ import annotations

import json
import math

import pytest

from mjgait.cli import main
from mjgait.costs import SEED_J11_WEIGHTS, cost_spec
from mjgait.errors import ConfigError
from mjgait.studies.identify import run_weights, weights_at_bounds
from mjgait.weights import (
    FORMAT,
    PACKAGED,
    make_record,
    packaged_file,
    read_weights_file,
    resolve_weights,
    write_weights_file,
)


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


PACKAGED_FILES = sorted(PACKAGED.glob("*.json"))


@pytest.mark.parametrize("path", PACKAGED_FILES, ids=lambda p: p.name)
def test_the_packaged_file_says_where_its_weights_come_from(path):
    raw = json.loads(path.read_text())
    cost, variant = raw["cost"], raw["model_variant"]
    assert path == packaged_file(cost, variant)  # found by the name resolve_weights looks for
    w, data = read_weights_file(path, cost, variant)
    assert data["data_file"].endswith(".csv") and data["sd_policy"] == "group_sd"
    assert data["parameters"] == list(cost_spec(cost).parameters)
    for key in ("e", "E_kinematics_sd", "E_grf_sd", "e_data_sd", "E_kinematics_sd_data_sd", "E_grf_sd_data_sd"):
        assert math.isfinite(data[key]) and data[key] > 0, key
    assert data["E_kinematics_sd_data_sd"] > data["E_kinematics_sd"]  # the data's own SDs are the smaller ones
    assert isinstance(data["identification"]["converged"], bool) and data["identification"]["status"]
    assert data["command"].startswith("mjgait bilevel experimental") and data["environment"]["mujoco"]
    assert resolve_weights(cost, variant)[0] == w
    source = resolve_weights(cost, variant)[1]
    assert source.startswith(f"identified ({path.name}")
    assert ("not yet converged" in source) == (not data["identification"]["converged"])
    if data["identification"]["converged"]:  # a converged estimate the box did not stop
        lo, hi = cost_spec(cost).bounds
        assert weights_at_bounds(w, lo, hi, names=data["parameters"]) == {}


def test_j11_is_shipped_for_the_default_model():
    assert packaged_file("J11", "compliant") in PACKAGED_FILES


def _run_folder(tmp_path, finished: bool):
    """An identification run's folder as `mjgait bilevel experimental` leaves it."""
    run = tmp_path / "run"
    run.mkdir()
    (run / "lower_level.json").write_text(json.dumps({"variant": "compliant", "sd_policy": "group_sd",
                                                      "n_intervals": 25, "speed": 1.3}))
    rows = [{"generation": 1, "index": 0, "w": [1.0, 2.0, 3.0, 4.0], "e": 2.0, "success": True},
            {"generation": 2, "index": 1, "w": [5.0, 6.0, 7.0, 8.0], "e": 1.5, "success": True},
            {"generation": 2, "index": 2, "w": [9.0, 9.0, 9.0, 9.0], "e": 0.1, "success": False}]
    (run / "evaluations.jsonl").write_text("".join(json.dumps(r) + "\n" for r in rows))
    (run / "progress.log").write_text(
        "start: 4 weights\ngen    1  best_e 2.0e+00  sigma 2.0e+00  evals     8  fails    0  elapsed 1 s\n"
        "gen    2  best_e 1.5e+00  sigma 1.2e+00  evals    16  fails    1  elapsed 2 s\n")
    if finished:
        (run / "summary.json").write_text(json.dumps({
            "w": [5.5, 6.5, 7.5, 8.5], "e": 1.4, "success": True, "converged": True, "message": "tolx=0.01", "estimate": "distribution mean",
            "generations": 2, "evaluations": 16, "wall_s": 2.0}))
    return run


CHECK = {"e": 1.4, "E_kinematics_sd": 0.9, "E_grf_sd": 0.7, "e_data_sd": 9.0, "E_kinematics_sd_data_sd": 3.0,
         "E_grf_sd_data_sd": 1.3, "reference": "/some/where/data.csv"}


def test_a_run_in_progress_exports_its_best_evaluation_marked_not_converged(tmp_path):
    run = _run_folder(tmp_path, finished=False)
    record = run_weights(run, {**CHECK, "weights": [5.0, 6.0, 7.0, 8.0]}, "mjgait bilevel experimental ...")
    assert record["weights"] == [5.0, 6.0, 7.0, 8.0]  # the best successful one, not the failed e = 0.1
    ident = record["identification"]
    assert ident["converged"] is False and ident["generations"] == 2 and ident["sigma"] == 1.2
    assert ident["best_generation"] == 2 and ident["e_search"] == 1.5 and ident["evaluations"] == 3
    assert record["data_file"] == "data.csv" and record["E_grf_sd_data_sd"] == 1.3
    path = write_weights_file(tmp_path / "w.json", record)
    assert read_weights_file(path, "J11", "compliant")[0] == (5.0, 6.0, 7.0, 8.0)
    with pytest.raises(ConfigError, match="check solve used weights"):
        run_weights(run, {**CHECK, "weights": [1.0, 2.0, 3.0, 4.0]}, "x")
    chosen = run_weights(run, {**CHECK, "weights": [1.0, 2.0, 3.0, 4.0]}, "x", (1, 0), "lowest e from the built-in start")
    assert chosen["weights"] == [1.0, 2.0, 3.0, 4.0] and chosen["identification"]["rank_in_search"] == 2
    assert chosen["identification"]["selection"] == "lowest e from the built-in start"
    with pytest.raises(ConfigError, match="no successful evaluation 2:2"):  # that one failed
        run_weights(run, CHECK, "x", (2, 2))


def test_a_finished_run_exports_its_estimate(tmp_path):
    run = _run_folder(tmp_path, finished=True)
    record = run_weights(run, {**CHECK, "weights": [5.5, 6.5, 7.5, 8.5]}, "x")
    assert record["weights"] == [5.5, 6.5, 7.5, 8.5]
    assert record["identification"]["converged"] is True and record["identification"]["status"] == "tolx=0.01"
    with pytest.raises(ConfigError, match="not an identification run"):
        run_weights(tmp_path, CHECK, "x")
    with pytest.raises(ConfigError, match="converged"):
        make_record("J11", "compliant", [1, 2, 3, 4], data_file="d.csv", sd_policy="group_sd", quality=CHECK,
                    identification={}, command="x", environment={})


def test_a_local_search_run_exports_its_intervals_and_the_source_says_which_weights_are_loose(tmp_path, monkeypatch):
    run = _run_folder(tmp_path, finished=True)
    summary = json.loads((run / "summary.json").read_text())
    intervals = [{"name": n, "w": w, "determined": d} for n, w, d in
                 zip(("w1_com_bos", "w2_head_bos", "w3_jerk_x", "w4_jerk_z"), summary["w"], (False, True, False, True))]
    directions = {"n": 4, "determined": 1, "delta_e": 0.1, "level": 0.95, "directions": []}
    summary.update(intervals=intervals, directions=directions, bounds=[[0.1] * 4, [2000.0] * 4], strategy="cma+local")
    (run / "summary.json").write_text(json.dumps(summary))
    record = run_weights(run, {**CHECK, "weights": summary["w"]}, "x")
    ident = record["identification"]
    assert ident["intervals"] == intervals and ident["bounds"] == [[0.1] * 4, [2000.0] * 4]
    assert ident["strategy"] == "cma+local" and ident["directions"] == directions
    path = tmp_path / "j11_compliant.json"
    path.write_text(json.dumps(record))
    import mjgait.weights as weights_module

    monkeypatch.setattr(weights_module, "packaged_file", lambda cost, variant: path)
    w, source = weights_module.resolve_weights("J11", "compliant")
    assert list(w) == summary["w"]
    assert source == ("identified (j11_compliant.json; not determined by the data: w1_com_bos, w3_jerk_x; "
                      "1 of 4 combinations determined)")


def test_weights_identified_on_an_older_model_say_so(tmp_path, monkeypatch):
    """A record carries the model revision it was identified on; a packaged file from an
    older revision (or one written before revisions, taken as 1) says so in its source."""
    import mjgait.weights as weights_module
    from mjgait.variants import MODEL_REVISION

    run = _run_folder(tmp_path, finished=True)
    record = run_weights(run, {**CHECK, "weights": [5.5, 6.5, 7.5, 8.5]}, "x")
    assert record["model_revision"] == MODEL_REVISION
    path = tmp_path / "j11_compliant.json"
    monkeypatch.setattr(weights_module, "packaged_file", lambda cost, variant: path)
    path.write_text(json.dumps(record))
    assert "model revision" not in weights_module.resolve_weights("J11", "compliant")[1]
    old = {k: v for k, v in record.items() if k != "model_revision"}
    path.write_text(json.dumps(old))
    assert weights_module.resolve_weights("J11", "compliant")[1] == (
        f"identified (j11_compliant.json; identified on model revision 1, the model is now {MODEL_REVISION})")
