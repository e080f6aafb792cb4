"""The start library: every entry is still the optimum it claims to be, a solve without
a guess starts there, and the same command gives the same answer twice and on 1 or 2
threads."""

from __future__ import annotations

import io

import numpy as np
import pytest

from mjgait.costs import make_cost
from mjgait.model import load_gait
from mjgait.ocp import MultipleShooting, Solution
from mjgait.starts import LIBRARY, default_problem, library_start, meshes
from mjgait.studies.jobs import WalkingJob, predict
from mjgait.variants import GAIT_VARIANTS
from mjgait.walking import walking_problem
from mjgait.weights import resolve_weights

ENTRIES = sorted(LIBRARY.glob("*.npz"))


def test_the_default_variant_has_a_library_gait():
    assert 25 in meshes("compliant")


@pytest.mark.parametrize("path", ENTRIES, ids=[p.stem for p in ENTRIES])
def test_a_library_entry_is_still_a_solution_of_its_problem(path):
    """Each entry, evaluated on the model and default problem as they are now, has the J
    it was saved with and no defects: a change to the model, the cost or the weights
    that moves the optimum fails here (then run scripts/build_starts.py)."""
    sol = Solution.load(path)
    variant, n = path.stem.rsplit("_", 1)
    info = sol.meta["start"]
    assert sol.success and sol.n_intervals == int(n)
    assert info["kept"] in [c["name"] for c in info["candidates"]]
    best = min((c for c in info["candidates"] if c["success"]), key=lambda c: c["cost"])
    assert best["cost"] == pytest.approx(sol.cost, rel=1e-12)  # the lowest J of every start tried is the one kept
    model = load_gait(edits=GAIT_VARIANTS[variant])
    p = default_problem(variant)
    assert {k: info[k] for k in p} == p
    weights, _ = resolve_weights(p["cost"], variant, None)
    assert list(weights) == pytest.approx(info["weights"], rel=1e-12)
    prob = walking_problem(model, make_cost(p["cost"], weights or None), speed=p["speed"], n_intervals=int(n),
                           symmetric=p["stride"] == "half")
    ms = MultipleShooting(prob, nthread=2)
    y = ms.initial_point(sol.as_guess())
    assert ms.objective(y) == pytest.approx(sol.cost, rel=1e-6)
    assert np.abs(ms.defects(y) / ms.sx).max() < 1e-3
    ms.close()


def test_library_start_is_the_nearest_entry_on_its_own_mesh_and_refuses_a_model_it_does_not_fit():
    from mjgait.errors import ModelError

    model = load_gait(edits=GAIT_VARIANTS["compliant"])
    guess, info = library_start(model, "compliant", 10)
    assert info["n_intervals"] == 25 and "candidates" in info  # the nearest entry
    # as it is, steps and multipliers included: a solve on 10 intervals carries it over (test_remesh.py)
    assert guess.U.shape[0] == 25 and guess.multipliers is not None and guess.steps.shape == (151, model.nx)
    assert library_start(model, "compliant", 60)[1]["n_intervals"] == 50
    assert library_start(model, "no-such-variant", 25) is None
    with pytest.raises(ModelError, match="build_starts"):
        library_start(load_gait(edits=GAIT_VARIANTS["rigid"]), "compliant", 25)


def _solve(tmp_path, name, nthread):
    job = WalkingJob(out=tmp_path / name, n_intervals=25, nthread=nthread, print_every=0, max_iter=4)
    sol, summary = predict(job, stream=io.StringIO())
    return sol, summary


def test_the_same_command_gives_the_same_answer_twice_and_on_one_or_two_threads(tmp_path):
    a, summary = _solve(tmp_path, "a", 2)
    b, _ = _solve(tmp_path, "b", 2)
    c, _ = _solve(tmp_path, "c", 1)
    assert summary["start"]["file"] == "compliant_25.npz" and summary["guess"].startswith("start library")
    assert a.iterations == b.iterations == c.iterations > 0
    assert a.cost == b.cost == c.cost  # to the last bit
    np.testing.assert_array_equal(a.X, b.X)
    np.testing.assert_array_equal(a.X, c.X)
