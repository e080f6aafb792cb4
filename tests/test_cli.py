"""Command-line behaviour on bad input: one clear line, non-zero exit, nothing written."""

from __future__ import annotations

import numpy as np
import pytest

from mjgait.cli import main


def _run(capsys, *argv):
    rc = main(list(argv))
    err = capsys.readouterr().err.strip().splitlines()
    return rc, err


@pytest.mark.parametrize("argv, message", [
    (["predict", "--cost", "J99"], "unknown cost"),
    (["predict", "--weights", "1,2"], "takes 4 weights"),
    (["predict", "--speed", "9"], "--speed must be within"),
    (["predict", "--intervals", "2"], "--intervals must be at least 4"),
    (["predict", "--guess", "/nonexistent/solution.npz"], "--guess: solution file not found"),
    (["predict", "--reference", "/nonexistent.csv"], "--reference: gait-cycle CSV not found"),
    (["track"], "needs --reference"),
    (["bilevel", "synthetic", "--lower", "1,2"], "--lower takes 4 values"),
    (["bilevel", "synthetic", "--lower", "5,5,5,5", "--upper", "1,1,1,1"], "--lower must be below --upper"),
    (["bilevel", "synthetic", "--true-weights", "1,2,3"], "--true-weights takes 4 values"),
    (["bilevel", "synthetic", "--true-weights", "1000,1,1,1"], "outside the search box"),
    (["bilevel", "experimental", "--reference", "/nonexistent.csv"], "not found"),
])
def test_bad_input_fails_cleanly(tmp_path, capsys, argv, message):
    out = tmp_path / "out"
    rc, err = _run(capsys, *argv, "--out", str(out))
    assert rc != 0
    assert len(err) == 1 and err[0].startswith("mjgait: ") and message in err[0], err
    assert not out.exists()


def test_reference_without_needed_columns(tmp_path, capsys):
    bad = tmp_path / "ref.csv"
    bad.write_text("gait_cycle_pct,hip_flexion_deg_mean\n0,1\n50,2\n")
    out = tmp_path / "out"
    rc, err = _run(capsys, "predict", "--reference", str(bad), "--out", str(out))
    assert rc != 0 and "knee_angle" in err[0]
    assert not out.exists()


def test_nan_guess_is_rejected(tmp_path, capsys, gait):
    from mjgait.costs import j11
    from mjgait.ocp import MultipleShooting
    from mjgait.ocp.solver import package
    from mjgait.walking import parametric_guess, walking_problem

    prob = walking_problem(gait, j11(), n_intervals=4, substeps=1)
    ms = MultipleShooting(prob)
    sol = package(ms, ms.initial_point(parametric_guess(gait, 4)), status=-1, message="x", iterations=0, wall_s=0)
    sol.X[1, 2] = np.nan
    path = sol.save(tmp_path / "guess.npz")
    out = tmp_path / "out"
    rc, err = _run(capsys, "predict", "--guess", str(path), "--intervals", "4", "--out", str(out))
    assert rc != 0 and "NaN" in err[0]
    assert not out.exists()


def test_existing_checkpoint_is_not_overwritten(tmp_path, capsys):
    out = tmp_path / "run"
    out.mkdir()
    (out / "checkpoint.pkl").write_bytes(b"previous run")
    rc, err = _run(capsys, "bilevel", "synthetic", "--out", str(out))
    assert rc != 0 and "--resume" in err[0]
    assert (out / "checkpoint.pkl").read_bytes() == b"previous run"


def test_info_prints_table_s1(capsys):
    assert main(["info", "gait2d"]) == 0
    text = capsys.readouterr().out
    assert "vas_r" in text and "8573.1" in text


def test_bilevel_bounds_default_per_problem():
    """Problem 3's default box is wider (its weights ran into 200); --upper overrides it."""
    from mjgait.cli import _bounds, build_parser

    p = build_parser()
    ref = ["--reference", "x.csv", "--out", "o"]
    assert _bounds(p.parse_args(["bilevel", "synthetic", "--out", "o"]))[1] == (200.0,) * 4
    assert _bounds(p.parse_args(["bilevel", "experimental", *ref]), experimental=True)[1] == (2000.0,) * 4
    args = p.parse_args(["bilevel", "experimental", *ref, "--upper", "50,50,50,50"])
    assert _bounds(args, experimental=True)[1] == (50.0,) * 4


def test_bilevel_starts_option_offers_the_studies_choices_and_defaults_per_problem():
    import argparse
    import inspect

    from mjgait.cli import _add_bilevel_common, build_parser
    from mjgait.studies import identify

    p = build_parser()
    args = p.parse_args(["bilevel", "synthetic", "--out", "o", "--starts", "both"])
    assert args.starts == "both" and p.parse_args(["bilevel", "synthetic", "--out", "o"]).starts is None
    q = argparse.ArgumentParser()
    _add_bilevel_common(q, experimental=True)
    assert tuple(next(a for a in q._actions if a.dest == "starts").choices) == identify.LOWER_LEVEL_STARTS
    # left unset, each study uses its own default
    assert inspect.signature(identify.run_synthetic).parameters["starts"].default == "reference"
    assert inspect.signature(identify.run_experimental).parameters["starts"].default == "nearest"
    # the command line's defaults are each problem's own (Problem 3: CMA-ES then the local search,
    # no IPOP restart, on the prediction's 25 intervals)
    for problem, fn, extra in (("synthetic", identify.run_synthetic, []),
                               ("experimental", identify.run_experimental, ["--reference", "r.csv"])):
        args = p.parse_args(["bilevel", problem, "--out", "o", *extra])
        sig = inspect.signature(fn).parameters
        assert args.intervals == sig["n_intervals"].default and args.restarts == sig["restarts"].default
    assert inspect.signature(identify.run_experimental).parameters["strategy"].default == "cma+local"
    assert p.parse_args(["bilevel", "experimental", "--out", "o", "--reference", "r.csv"]).intervals == 25


def test_bilevel_synthetic_passes_refine_generations_and_its_help_states_the_default(monkeypatch, capsys):
    import inspect

    from mjgait import cli
    from mjgait.studies import identify

    default = inspect.signature(identify.run_synthetic).parameters["refine_generations"].default
    assert default == identify.REFINE_GENERATIONS
    seen = {}

    def fake_run(out, **kw):
        seen.update(kw)
        raise identify.ConfigError("stop here")

    monkeypatch.setattr(identify, "run_synthetic", fake_run)
    assert cli.main(["bilevel", "synthetic", "--out", "o", "--refine-generations", "0"]) != 0
    assert seen["refine_generations"] == 0
    seen.clear()
    cli.main(["bilevel", "synthetic", "--out", "o"])
    assert "refine_generations" not in seen  # unset: the study's own default
    action = next(a for a in cli.build_parser()._subparsers._group_actions[0].choices["bilevel"]
                  ._subparsers._group_actions[0].choices["synthetic"]._actions if a.dest == "refine_generations")
    assert f"default {default}" in action.help
