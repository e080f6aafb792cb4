"""The muscle models of mjgait and what the rest of the package asks of them.

* **Rigid tendon**: MuJoCo's ``<muscle>`` (no pennation; curves fitted to Millard's).  The
  fibre length is (l_MTU - LTS) / L0 and the fibre velocity the MTU velocity.
* **Compliant tendon**: Millard et al. (2013)'s damped-equilibrium Hill muscle with
  OpenSim's default Millard 2012 curves, a constant-thickness pennation angle and an
  elastic tendon (4.9 % strain at F0), computed inside MuJoCo's step by native callbacks
  (``mjgait._native``).  Its state is ``[a, l~]`` (actdim 2): activation and fibre
  length / L0; ``a:<muscle>`` and ``l:<muscle>`` in a model's state labels.

A compliant muscle is a MuJoCo ``<general>`` actuator on the muscle's tendon with
dyntype and biastype *user*, a zero fixed gain, and its parameters in

    dynprm  = [tau_act, tau_deact, tausmooth, 0, 0, 0, 0, 0, 0, MARKER]
    gainprm = [0, F0, L0, LTS, sin(alpha0), vmax, damping, e0, 0, 0]

(e0: tendon strain at F0, OpenSim's default 0.049).

:func:`make_compliant` turns the listed ``<muscle>`` actuators of a spec into such
actuators with the same F0, L0, LTS and activation dynamics.
"""

from __future__ import annotations

import math
from collections.abc import Iterable

import mujoco
import numpy as np

from .errors import ModelError

MARKER = 7091.0  # the value mjgait._native looks for in dynprm[9]; kept in step with it
CURVES = {"millard": 0.0, "mujoco": 1.0}
DAMPING = 0.05  # fibre damping, in F0 per (L0 vmax); Millard 2012's default 0.1 heated the damper with
# ~40 W on the default gait, 0.05 halves that and integrates as well (docs/model.md)
TENDON_STRAIN = 0.049  # tendon strain at F0 (OpenSim's TendonForceLengthCurve default)
PENNATION_DEG = {"ham": 13.0, "bfsh": 15.0, "gmax": 21.0, "il": 14.0, "rf": 12.0, "vas": 15.0,
                 "gas": 10.0, "sol": 22.0, "dor": 12.0}
"""Optimal-length pennation angles of the walking model's muscles (seed Table S-1)."""

_USER_DYN = int(mujoco.mjtDyn.mjDYN_USER)
_MUSCLE_DYN = int(mujoco.mjtDyn.mjDYN_MUSCLE)
_MUSCLE_GAIN = int(mujoco.mjtGain.mjGAIN_MUSCLE)


def compliant_mask(mj: mujoco.MjModel) -> np.ndarray:
    """Per actuator: True for an mjgait compliant-tendon muscle (state [a, l~])."""
    return (mj.actuator_dyntype == _USER_DYN) & (mj.actuator_dynprm[:, 9] == MARKER) & (mj.actuator_actnum == 2)


def rigid_mask(mj: mujoco.MjModel) -> np.ndarray:
    """Per actuator: True for a MuJoCo ``<muscle>``."""
    return (mj.actuator_dyntype == _MUSCLE_DYN) & (mj.actuator_gaintype == _MUSCLE_GAIN)


INTEGRATORS = {int(mujoco.mjtIntegrator.mjINT_EULER): "Euler", int(mujoco.mjtIntegrator.mjINT_IMPLICITFAST): "implicitfast"}
"""The integrators a compliant muscle runs under: its fibre update is one semi-implicit
step of the model's timestep, taken when MuJoCo evaluates the actuator, which only these
do exactly once per step (RK4 evaluates it at its stages, implicit differentiates it)."""


def check_integrator(mj: mujoco.MjModel) -> None:
    """ModelError unless a model with compliant muscles uses one of :data:`INTEGRATORS`."""
    if compliant_mask(mj).any() and int(mj.opt.integrator) not in INTEGRATORS:
        name = mujoco.mjtIntegrator(mj.opt.integrator).name.removeprefix("mjINT_").lower()
        raise ModelError(f"the compliant-tendon muscle runs only under MuJoCo's "
                         f"{' or '.join(INTEGRATORS.values())} integrator; this model uses {name}")


def ensure_native(mj: mujoco.MjModel) -> None:
    """Install the native callbacks if this model has compliant muscles or passive limits
    (and refuse an integrator the compliant muscle cannot run under)."""
    from .limits import limit_mask  # noqa: PLC0415

    check_integrator(mj)
    if compliant_mask(mj).any() or limit_mask(mj).any():
        from . import _native  # noqa: PLC0415 - compiled on a machine's first import (~15 s), then cached
        from .limits import LIMIT  # noqa: PLC0415

        if (_native.MARKER, _native.MUJOCO, _native.LIMIT) != (MARKER, CURVES["mujoco"], LIMIT):  # pragma: no cover
            raise ModelError("mjgait._native and mjgait.muscles disagree on the muscle marker")
        _native.install()


def _group(name: str) -> str:
    return name.rsplit("_", 1)[0]


def make_compliant(spec: mujoco.MjSpec, groups: Iterable[str], *, curves: str = "millard", vmax: float = 10.0,
                   damping: float = DAMPING, tendon_strain: float = TENDON_STRAIN,
                   pennation_deg: dict[str, float] | None = None,
                   parameters: dict[str, tuple[float, float, float, float]] | None = None) -> list[str]:
    """Replace the ``<muscle>`` actuators of the listed groups ('gas', 'sol', ...; both
    sides) by compliant-tendon muscles.  ``curves``: 'millard' (OpenSim's) or 'mujoco'
    (the replaced muscle's own MuJoCo curves, for comparisons).  ``parameters`` (group ->
    F0 N, L0 m, LTS m, pennation deg) replaces the muscle's own F0, L0, LTS and
    ``pennation_deg``'s angle.  Returns the names changed."""
    if curves not in CURVES:
        raise ModelError(f"unknown muscle curves '{curves}'; use one of {tuple(CURVES)}")
    groups = set(groups)
    pen = PENNATION_DEG if pennation_deg is None else pennation_deg
    unknown = groups - {_group(a.name) for a in spec.actuators}
    if unknown:
        raise ModelError(f"no muscles named {sorted(unknown)} to give compliant tendons")
    if not all(math.isfinite(v) and v > 0 for v in (vmax, damping, tendon_strain)):
        raise ModelError(f"compliant muscles need vmax, damping and tendon strain > 0, got "
                         f"{vmax}, {damping}, {tendon_strain}")
    changed = []
    for act in spec.actuators:
        group = _group(act.name)
        if group not in groups:
            continue
        if act.dyntype != mujoco.mjtDyn.mjDYN_MUSCLE:
            raise ModelError(f"actuator '{act.name}' is not a MuJoCo muscle")
        r0, r1 = act.gainprm[0], act.gainprm[1]
        L0 = (act.lengthrange[1] - act.lengthrange[0]) / (r1 - r0)
        LTS = act.lengthrange[0] - r0 * L0
        F0 = act.gainprm[2]
        alpha = math.radians(pen.get(group, 0.0))
        if parameters and group in parameters:
            F0, L0, LTS, alpha_deg = (float(v) for v in parameters[group])
            alpha = math.radians(alpha_deg)
        if not (F0 > 0 and L0 > 0 and LTS > 0 and 0 <= alpha < math.pi / 2):
            raise ModelError(f"muscle '{act.name}' needs F0, L0, LTS > 0 and a pennation in [0, 90) deg, "
                             f"got {F0}, {L0}, {LTS}, {math.degrees(alpha)}")
        tau = list(act.dynprm[:3])
        # MuJoCo's gainprm: range0, range1, force, scale, lmin, lmax, vmax, fpmax, fvmax;
        # biasprm repeats them except that its lmax is the passive curve's (index 5)
        mj_shape = [act.gainprm[4], act.gainprm[5], act.gainprm[7], act.gainprm[8], act.biasprm[5]]
        act.dyntype = mujoco.mjtDyn.mjDYN_USER
        act.gaintype = mujoco.mjtGain.mjGAIN_FIXED
        act.biastype = mujoco.mjtBias.mjBIAS_USER
        act.actdim = 2
        act.actlimited = False
        act.dynprm = tau + [0.0] * 6 + [MARKER]
        act.gainprm = [0.0, F0, L0, LTS, math.sin(alpha), vmax, damping, tendon_strain, 0.0, 0.0]
        act.biasprm = [CURVES[curves], *mj_shape, 0.0, 0.0, 0.0, 0.0]
        act.lengthrange = [0.0, 0.0]
        changed.append(act.name)
    if changed:  # room for the fibre velocity's cache of every actuator, and of some added later
        from ._native import CACHE  # noqa: PLC0415

        spec.nuserdata = max(spec.nuserdata, CACHE * (len(spec.actuators) + 32))
    return changed


# ---------------------------------------------------------------- parameters
def compliant_parameters(mj: mujoco.MjModel, ids: np.ndarray) -> dict[str, np.ndarray]:
    """F0, L0, LTS, h = sin(alpha0), vmax, damping, e0 and the curve ``shape`` (n, 6) of
    the given compliant actuators."""
    ids = np.asarray(ids, dtype=int)
    g = mj.actuator_gainprm[ids]
    return {"F0": g[:, 1].copy(), "L0": g[:, 2].copy(), "LTS": g[:, 3].copy(), "h": g[:, 4].copy(),
            "vmax": g[:, 5].copy(), "damping": g[:, 6].copy(), "e0": g[:, 7].copy(),
            "shape": np.ascontiguousarray(mj.actuator_biasprm[ids, :6])}


def _shapes(shape: np.ndarray, array_shape: tuple[int, ...]) -> np.ndarray:
    """Per-muscle curve shapes (n, 6) repeated for arrays of shape (..., n), flattened."""
    return np.ascontiguousarray(np.broadcast_to(shape, (*array_shape, 6)).reshape(-1, 6))


def equilibrium_fibre_lengths(mj: mujoco.MjModel, ids: np.ndarray, mtu_length: np.ndarray,
                              activation: np.ndarray) -> np.ndarray:
    """Static (zero fibre velocity) normalised fibre lengths, arrays (..., len(ids))."""
    from . import _native  # noqa: PLC0415

    p = compliant_parameters(mj, ids)
    lmt, a = np.broadcast_arrays(np.asarray(mtu_length, float), np.asarray(activation, float))
    shape = lmt.shape
    n = len(ids)
    flat = lambda x: np.ascontiguousarray(np.broadcast_to(x, shape).reshape(-1))  # noqa: E731
    rep = lambda k: np.ascontiguousarray(np.broadcast_to(p[k], shape).reshape(-1))  # noqa: E731
    if shape[-1:] != (n,):
        raise ModelError(f"expected {n} muscles on the last axis, got shape {shape}")
    out = _native.equilibrium_lengths(flat(a), flat(lmt), rep("L0"), rep("LTS"), rep("h"), rep("e0"),
                                      _shapes(p["shape"], shape))
    return out.reshape(shape)


def compliant_fibre_states(mj: mujoco.MjModel, ids: np.ndarray, activation: np.ndarray, fibre: np.ndarray,
                           mtu_length: np.ndarray, mtu_velocity: np.ndarray, dt: float) -> dict[str, np.ndarray]:
    """What each step of a compliant muscle did, from its sampled inputs (arrays (K, n)):
    end-of-step fibre length ``length`` (L0), fibre velocity ``velocity`` (m/s, +
    lengthening), the curve values ``f_active``, ``f_velocity``, ``f_passive`` and
    ``cos_alpha`` — the same computation as inside the step."""
    from . import _native  # noqa: PLC0415

    p = compliant_parameters(mj, ids)
    shape = np.shape(activation)
    rep = lambda k: np.ascontiguousarray(np.broadcast_to(p[k], shape).reshape(-1))  # noqa: E731
    flat = lambda x: np.ascontiguousarray(np.asarray(x, float).reshape(-1))  # noqa: E731
    s = _native.fibre_states(flat(activation), flat(fibre), flat(mtu_length), flat(mtu_velocity), float(dt),
                             rep("L0"), rep("LTS"), rep("h"), rep("vmax"), rep("damping"), rep("e0"),
                             _shapes(p["shape"], shape))
    s = s.reshape((6, *shape))
    return {"length": s[0], "velocity": s[1] * p["vmax"] * p["L0"], "f_active": s[2], "f_velocity": s[3],
            "f_passive": s[4], "cos_alpha": s[5]}
