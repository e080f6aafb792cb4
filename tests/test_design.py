"""Device design by bilevel optimisation: bad input fails before any solve, and a small
prosthesis design (2 generations, coarse mesh) resumes bit for bit."""

from __future__ import annotations

import json
import shutil

import numpy as np
import pytest

from mjgait.errors import ConfigError
from mjgait.studies.design import design, exo_mass


@pytest.mark.parametrize("device, kwargs, match", [
    ("prosthesis", {"objective": "comfort"}, "objective"),
    ("exo", {"objective": "socket"}, "exo design can minimise metabolic"),
    ("prosthesis", {"lower": (800.0, 100.0), "upper": (400.0, 1500.0)}, "lower < upper"),
    ("prosthesis", {"lower": (-1.0, 100.0)}, "--lower"),
    ("prosthesis", {"upper": (float("nan"), 1500.0)}, "--upper"),
    ("knee", {}, "device"),
])
def test_bad_design_input(tmp_path, device, kwargs, match):
    with pytest.raises(ConfigError, match=match):
        design(device, tmp_path / "d", **kwargs)
    assert not (tmp_path / "d").exists()


def test_exo_mass_model():
    assert exo_mass(1.0) == pytest.approx(0.83)  # the seed's device at 1 N m/kg
    assert exo_mass(2.0) > exo_mass(1.0)


@pytest.mark.slow
def test_prosthesis_design_resumes_bit_for_bit(tmp_path):
    # short lower levels (some end unconverged, ranked as failures) on the amputee library's own mesh (30 intervals
    # of 10 physics steps: the start, no coarsening, converges in ~70 iterations; from the library gait coarsened
    # to 15 intervals the test took 1.7x as long): resuming must reproduce those too
    kw = {"n_intervals": 30, "substeps": 10, "popsize": 2, "seed": 3, "sweep_points": 0, "nthread": 2, "max_iter": 4}
    full = tmp_path / "full"
    a = design("prosthesis", full, maxiter=2, **kw)
    part = tmp_path / "part"
    part.mkdir()
    shutil.copytree(full / "start", part / "start")  # the same fixed start, not solved again
    design("prosthesis", part, maxiter=1, **kw)
    with pytest.raises(ConfigError, match="--resume"):
        design("prosthesis", part, maxiter=2, **kw)
    b = design("prosthesis", part, maxiter=2, resume=True, **kw)
    assert a["evaluations"] == b["evaluations"] == 4
    assert a["failures"] == b["failures"]
    assert a["w"] == b["w"] and (a["value"] == b["value"] or (a["value"] != a["value"] and b["value"] != b["value"]))

    def rows(folder):
        return [json.loads(line) for line in (folder / "search" / "evaluations.jsonl").read_text().splitlines()]

    ra, rb = rows(full), rows(part)
    assert [r["w"] for r in ra] == [r["w"] for r in rb]
    assert [r["e"] for r in ra] == [r["e"] for r in rb]
    lo, hi = np.array([100.0, 100.0]), np.array([1500.0, 1500.0])
    assert all(np.all((lo <= np.array(r["w"])) & (np.array(r["w"]) <= hi)) for r in ra)
    assert (full / "design.png").stat().st_size > 10_000
    # the default design is scored by its lower-J gait of the two starts, both listed
    cands = a["default_candidates"]
    assert cands[0]["from"] == "built-in start" and len(cands) in (1, 2)
    best = min(cands, key=lambda c: c["J"])
    assert a["default_value"] == best["value"] and a["default_value_from"] == best["from"]


def test_force_over_another_devices_design_removes_its_start(tmp_path, monkeypatch):
    """--force on a folder holding a finished prosthesis design: its start (a prosthesis
    gait) must not start the exoskeleton's search, and its design.json must not stay."""
    from mjgait.studies import design as design_mod

    out = tmp_path / "d"
    (out / "start").mkdir(parents=True)
    (out / "start" / "solution.npz").write_bytes(b"the prosthesis's start")
    (out / "design.json").write_text(json.dumps({"device": "prosthesis", "objective": "metabolic"}))

    class Reached(Exception):
        pass

    def solve_start(device, model, w0, cost_name, speed, n_intervals, path, *args, **kw):
        raise Reached(device, path.exists(), (out / "design.json").exists())

    monkeypatch.setattr(design_mod, "_solve_start", solve_start)
    monkeypatch.setattr(design_mod, "exo_model", lambda w: None)
    monkeypatch.setitem(design_mod.DEVICES, "exo", (lambda w: None, "J11", 1.3, "compliant"))
    with pytest.raises(Reached) as got:
        design("exo", out, force=True)
    assert got.value.args == ("exo", False, False)  # solved anew, the old files gone
