"""Compare a MuJoCo model's muscle geometry with an OpenSim reference model.

For each muscle and each joint it crosses, one joint is swept over its range with the
other coordinates at zero, and MTU length and moment arm are compared.  The ``opensim``
package (the ``dev`` extra) is imported only when a comparison runs.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from .errors import ModelError
from .model import Model, moment_arms, mtu_lengths


@dataclass(frozen=True)
class Sweep:
    """Joint swept in the comparison; ``neutral`` sets the other coordinates (rad or m)."""

    joint: str
    lo_deg: float
    hi_deg: float
    n: int = 19

    @property
    def values(self) -> np.ndarray:
        return np.radians(np.linspace(self.lo_deg, self.hi_deg, self.n))


@dataclass(frozen=True)
class Comparison:
    muscle: str
    joint: str
    q: np.ndarray
    length_mj: np.ndarray
    length_os: np.ndarray
    arm_mj: np.ndarray
    arm_os: np.ndarray

    @property
    def arm_rms(self) -> float:
        return float(np.sqrt(np.mean((self.arm_mj - self.arm_os) ** 2)))

    @property
    def length_rms(self) -> float:
        return float(np.sqrt(np.mean((self.length_mj - self.length_os) ** 2)))


def _import_opensim():
    try:
        import opensim  # noqa: PLC0415
    except ImportError as exc:  # pragma: no cover - depends on the environment
        raise ModelError("the comparison needs the 'opensim' package (pip install opensim)") from exc
    opensim.Logger.setLevelString("error")
    return opensim


def compare_with_opensim(model: Model, osim_path: str | Path, muscles: Mapping[str, str],
                         sweeps: Sequence[Sweep], neutral: Mapping[str, float] | None = None,
                         min_arm: float = 1e-4) -> list[Comparison]:
    """Sweep each joint of ``sweeps``; compare every muscle (mjgait name -> OpenSim name)
    whose OpenSim moment arm about that joint exceeds ``min_arm`` somewhere."""
    osim = _import_opensim()
    osim_path = Path(osim_path)
    if not osim_path.is_file():
        raise ModelError(f"OpenSim model not found: {osim_path}")
    om = osim.Model(str(osim_path))
    state = om.initSystem()
    coords = om.getCoordinateSet()
    neutral = dict(neutral or {})
    results = []
    for sweep in sweeps:
        q = sweep.values
        base = np.zeros(model.nq)
        for name, val in neutral.items():
            base[model.qpos_index(name)] = val
        qi = model.qpos_index(sweep.joint)
        dof = model.dof_index(sweep.joint)
        lengths_mj, arms_mj = [], []
        for v in q:
            qpos = base.copy()
            qpos[qi] = v
            lengths_mj.append(mtu_lengths(model, qpos))
            arms_mj.append(moment_arms(model, qpos)[:, dof])
        lengths_mj, arms_mj = np.array(lengths_mj), np.array(arms_mj)
        for ours, theirs in muscles.items():
            muscle = om.getMuscles().get(theirs)
            lo, ao = [], []
            for v in q:
                for c in range(coords.getSize()):
                    coord = coords.get(c)
                    coord.setValue(state, neutral.get(coord.getName(), 0.0), False)
                coords.get(sweep.joint).setValue(state, float(v))
                om.realizePosition(state)
                lo.append(muscle.getLength(state))
                ao.append(muscle.computeMomentArm(state, coords.get(sweep.joint)))
            ao = np.array(ao)
            if np.max(np.abs(ao)) < min_arm:
                continue
            k = model.muscle_names.index(ours)
            results.append(Comparison(ours, sweep.joint, q, lengths_mj[:, k], np.array(lo),
                                      arms_mj[:, k], ao))
    return results


def _osim_pose(osim, om, state, values: Mapping[str, float]) -> None:
    coords = om.getCoordinateSet()
    for c in range(coords.getSize()):
        coord = coords.get(c)
        coord.setValue(state, float(values.get(coord.getName(), 0.0)), False)
        coord.setSpeedValue(state, 0.0)
    om.realizePosition(state)


def _mj_equilibrium(model: Model, qpos: np.ndarray, activation: float) -> tuple[np.ndarray, np.ndarray]:
    """Tendon force (N, pulling > 0) and normalised fibre length of every compliant muscle
    at static equilibrium in a posture (muscle order; NaN for rigid muscles' lengths)."""
    import mujoco  # noqa: PLC0415

    from .muscles import compliant_mask, equilibrium_fibre_lengths  # noqa: PLC0415

    ids = np.asarray(model.muscle_ids)
    comp = compliant_mask(model.mj)[ids]
    lmt = mtu_lengths(model, qpos)
    d = mujoco.MjData(model.mj)
    d.qpos[:] = qpos
    fibre = np.full(len(ids), np.nan)
    if comp.any():
        fibre[comp] = equilibrium_fibre_lengths(model.mj, ids[comp], lmt[comp][None], np.full((1, comp.sum()),
                                                activation))[0]
    for k, i in enumerate(ids):
        adr = model.mj.actuator_actadr[i]
        d.act[adr] = activation
        if comp[k]:
            d.act[adr + 1] = fibre[k]
    mujoco.mj_forward(model.mj, d)
    return -d.actuator_force[ids].copy(), fibre


@dataclass(frozen=True)
class ForceComparison:
    muscle: str
    joint: str
    activation: float
    q: np.ndarray
    force_mj: np.ndarray
    force_os: np.ndarray
    max_isometric_force: float

    @property
    def max_error_f0(self) -> float:
        """Largest |difference| over the sweep in units of F0."""
        return float(np.max(np.abs(self.force_mj - self.force_os)) / self.max_isometric_force)


def compare_forces_with_opensim(model: Model, osim_path: str | Path, muscles: Mapping[str, str],
                                sweeps: Sequence[Sweep], neutral: Mapping[str, float] | None = None,
                                activations: Sequence[float] = (0.01, 1.0)) -> list[ForceComparison]:
    """Tendon force at static equilibrium over each joint sweep, at each activation (0.01 is
    OpenSim's floor, "zero"), for the muscles that cross the swept joint."""
    osim = _import_opensim()
    om = osim.Model(str(osim_path))
    state = om.initSystem()
    neutral = dict(neutral or {})
    crossing = {(c.muscle, c.joint) for c in compare_with_opensim(model, osim_path, muscles, sweeps, neutral)}
    out = []
    for sweep in sweeps:
        for a in activations:
            fm, fo = [], []
            for v in sweep.values:
                qpos = np.zeros(model.nq)
                for name, val in neutral.items():
                    qpos[model.qpos_index(name)] = val
                qpos[model.qpos_index(sweep.joint)] = v
                fm.append(_mj_equilibrium(model, qpos, a)[0])
                _osim_pose(osim, om, state, {**neutral, sweep.joint: v})
                row = []
                for theirs in muscles.values():
                    om.getMuscles().get(theirs).setActivation(state, a)
                om.equilibrateMuscles(state)
                om.realizeDynamics(state)
                row = [om.getMuscles().get(theirs).getTendonForce(state) for theirs in muscles.values()]
                fo.append(row)
            fm, fo = np.array(fm), np.array(fo)
            for j, ours in enumerate(muscles):
                if (ours, sweep.joint) not in crossing:
                    continue
                k = model.muscle_names.index(ours)
                out.append(ForceComparison(ours, sweep.joint, a, sweep.values, fm[:, k], fo[:, j],
                                           float(model.muscle_params.max_isometric_force[k])))
    return out


def compare_fibre_lengths_over_cycle(model: Model, osim_path: str | Path, muscles: Mapping[str, str],
                                     angles: Mapping[str, np.ndarray], activation: float = 0.01,
                                     neutral: Mapping[str, float] | None = None) -> dict[str, np.ndarray]:
    """Normalised fibre lengths at static equilibrium along a sequence of postures
    (``angles``: coordinate -> rad per sample): {muscle: (K, 2) [ours, OpenSim]}."""
    osim = _import_opensim()
    om = osim.Model(str(osim_path))
    state = om.initSystem()
    neutral = dict(neutral or {})
    n = len(next(iter(angles.values())))
    ours, theirs = [], []
    for i in range(n):
        pose = {**neutral, **{k: float(v[i]) for k, v in angles.items()}}
        qpos = np.zeros(model.nq)
        for name, val in pose.items():
            qpos[model.qpos_index(name)] = val
        ours.append(_mj_equilibrium(model, qpos, activation)[1])
        _osim_pose(osim, om, state, pose)
        for name in muscles.values():
            om.getMuscles().get(name).setActivation(state, activation)
        om.equilibrateMuscles(state)
        om.realizeDynamics(state)
        theirs.append([om.getMuscles().get(name).getNormalizedFiberLength(state) for name in muscles.values()])
    ours, theirs = np.array(ours), np.array(theirs)
    return {m: np.column_stack([ours[:, model.muscle_names.index(m)], theirs[:, j]])
            for j, m in enumerate(muscles)}


# ---------------------------------------------------------------- model configurations
GAIT_OPENSIM_MUSCLES = {
    "ham_r": "hamstrings_r", "bfsh_r": "bifemsh_r", "gmax_r": "glut_max_r",
    "il_r": "iliopsoas_r", "rf_r": "rect_fem_r", "vas_r": "vasti_r",
    "gas_r": "gastroc_r", "sol_r": "soleus_r", "dor_r": "tib_ant_r",
}
GAIT_SWEEPS = (
    Sweep("hip_flexion_r", -30.0, 50.0, 17),
    Sweep("knee_angle_r", -90.0, 0.0, 19),
    Sweep("ankle_angle_r", -30.0, 25.0, 12),
)
# the reference's pelvis height does not matter for muscle geometry; ours neither
GAIT_NEUTRAL = {"pelvis_ty": 1.0}

# arm26 (chapter 6): the MJCF muscles keep the reference's names.
ARM_OPENSIM_MUSCLES = {m: m for m in ("TRIlong", "TRIlat", "TRImed", "BIClong", "BICshort", "BRA")}
# Inside the reference ranges (shoulder -90..180, elbow 0..130 deg).  The shoulder sweep
# stops at 120 deg: above it the reference's own TRIlong path jumps between wraps.
ARM_SWEEPS = (
    Sweep("r_shoulder_elev", -30.0, 120.0, 31),
    Sweep("r_elbow_flex", 0.0, 130.0, 27),
)
# arm hanging, elbow extended: the reference's default pose
ARM_NEUTRAL = {"r_shoulder_elev": 0.0, "r_elbow_flex": 0.0}
