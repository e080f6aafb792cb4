"""Loading models and the bookkeeping every other layer needs.

A :class:`Model` wraps a compiled ``MjModel`` with name -> index maps (joints, muscles,
sensors), the layout of the optimisation state ``x = [qpos, qvel, act]``, the left/right
mirror permutation, and the muscle parameters recovered from the compiled model.
Variants (devices, amputation) are functions that edit an ``MjSpec`` before the single
compile; pass them as ``edits``.
"""

from __future__ import annotations

from collections.abc import Callable, Iterable, Sequence
from dataclasses import dataclass, field
from functools import cached_property
from pathlib import Path

import mujoco
import numpy as np

from . import muscles as _muscles
from .errors import ModelError
from .limits import limit_mask as _limit_mask

SpecEdit = Callable[[mujoco.MjSpec], None]

GAIT_JOINTS = (
    "pelvis_tx", "pelvis_ty", "pelvis_tilt",
    "hip_flexion_r", "knee_angle_r", "ankle_angle_r", "mtp_angle_r",
    "hip_flexion_l", "knee_angle_l", "ankle_angle_l", "mtp_angle_l",
)
MUSCLE_GROUPS = ("ham", "bfsh", "gmax", "il", "rf", "vas", "gas", "sol", "dor")
GAIT_MUSCLES = tuple(f"{m}_{s}" for s in ("r", "l") for m in MUSCLE_GROUPS)

# Muscle mass for the metabolic model: PCSA = F0 / sigma, V = PCSA * L0, m = rho * V.
SPECIFIC_TENSION = 60e4  # N/m^2 (60 N/cm^2, seed appendix A)
MUSCLE_DENSITY = 1059.7  # kg/m^3


def models_dir() -> Path:
    """Folder holding the bundled MJCF files (repository ``models/`` or the wheel copy)."""
    here = Path(__file__).resolve().parent
    for candidate in (here.parent / "models", here / "_models"):
        if candidate.is_dir():
            return candidate
    raise ModelError("cannot find the bundled models folder (models/ next to mjgait/)")


def resolve_model_path(source: str | Path) -> Path:
    """A bundled model name ('gait2d', 'arm26') or a path to an MJCF file."""
    path = Path(source)
    if path.suffix == "" and not path.exists():
        path = models_dir() / f"{source}.xml"
    if not path.is_file():
        raise ModelError(f"model file not found: {path}")
    return path


def load_spec(source: str | Path) -> mujoco.MjSpec:
    """Parse an MJCF file into an editable spec, with a clear error when it is bad."""
    path = resolve_model_path(source)
    try:
        return mujoco.MjSpec.from_file(str(path))
    except Exception as exc:  # MuJoCo raises ValueError with the parser's message
        raise ModelError(f"cannot parse model {path}: {exc}") from exc


def compile_spec(spec: mujoco.MjSpec, label: str = "model") -> mujoco.MjModel:
    try:
        return spec.compile()
    except Exception as exc:
        raise ModelError(f"cannot compile {label}: {exc}") from exc


@dataclass(frozen=True)
class MuscleParams:
    """Per-muscle parameters in actuator order (SI units).  ``compliant`` marks the
    compliant-tendon muscles (mjgait.muscles); MuJoCo muscles have no pennation here."""

    names: tuple[str, ...]
    max_isometric_force: np.ndarray  # F0, N
    optimal_fiber_length: np.ndarray  # L0, m
    tendon_slack_length: np.ndarray  # LTS, m
    mass: np.ndarray  # kg, from F0, L0, specific tension and density
    compliant: np.ndarray | None = None  # bool per muscle: elastic tendon (state [a, l~])
    pennation: np.ndarray | None = None  # rad at L0 (0 for MuJoCo muscles)

    @property
    def pcsa(self) -> np.ndarray:
        return self.max_isometric_force / SPECIFIC_TENSION


@dataclass(frozen=True)
class Mirror:
    """Left/right permutations: ``x_mirrored = x[perm]`` for each vector kind."""

    qpos: np.ndarray
    qvel: np.ndarray
    act: np.ndarray
    ctrl: np.ndarray

    @property
    def state(self) -> np.ndarray:
        nq, nv = len(self.qpos), len(self.qvel)
        return np.concatenate([self.qpos, nq + self.qvel, nq + nv + self.act])


def swap_side(name: str) -> str:
    """The twin name on the other side (``knee_angle_r`` <-> ``knee_angle_l``)."""
    if name.endswith("_r"):
        return name[:-2] + "_l"
    if name.endswith("_l"):
        return name[:-2] + "_r"
    return name


def _mirror_perm(names: Sequence[str], what: str) -> np.ndarray:
    index = {n: i for i, n in enumerate(names)}
    perm = []
    for n in names:
        twin = swap_side(n)
        if twin not in index:
            raise ModelError(f"{what} '{n}' has no mirror twin '{twin}'")
        perm.append(index[twin])
    return np.asarray(perm, dtype=int)


@dataclass(frozen=True)
class Model:
    """A compiled model and its name maps.  Build with :func:`load_model`."""

    mj: mujoco.MjModel
    name: str
    source: Path | None = None
    edits: tuple[str, ...] = field(default=())

    def __post_init__(self):
        _muscles.ensure_native(self.mj)  # compliant muscles need their callbacks in this process

    def __setstate__(self, state):  # unpickled in a worker process: the same guarantee
        self.__dict__.update(state)
        _muscles.ensure_native(self.mj)

    # ------------------------------------------------------------------ names
    def _names(self, objtype: mujoco.mjtObj, count: int) -> tuple[str, ...]:
        return tuple(mujoco.mj_id2name(self.mj, objtype, i) or "" for i in range(count))

    @cached_property
    def joint_names(self) -> tuple[str, ...]:
        return self._names(mujoco.mjtObj.mjOBJ_JOINT, self.mj.njnt)

    @cached_property
    def actuator_names(self) -> tuple[str, ...]:
        return self._names(mujoco.mjtObj.mjOBJ_ACTUATOR, self.mj.nu)

    @cached_property
    def muscle_ids(self) -> np.ndarray:
        """Actuators that are muscles: MuJoCo muscles and compliant-tendon muscles."""
        return np.flatnonzero(_muscles.rigid_mask(self.mj) | _muscles.compliant_mask(self.mj))

    @cached_property
    def compliant_ids(self) -> np.ndarray:
        """Actuators that are compliant-tendon muscles (state [a, l~])."""
        return np.flatnonzero(_muscles.compliant_mask(self.mj))

    @cached_property
    def muscle_names(self) -> tuple[str, ...]:
        return tuple(self.actuator_names[i] for i in self.muscle_ids)

    @cached_property
    def limit_ids(self) -> np.ndarray:
        """Passive joint-limit actuators (mjgait.limits; no control)."""
        return np.flatnonzero(_limit_mask(self.mj))

    @cached_property
    def device_ids(self) -> np.ndarray:
        """Actuators that are neither muscles nor passive limits (exoskeletons, motors)."""
        return np.setdiff1d(np.arange(self.mj.nu), np.concatenate([self.muscle_ids, self.limit_ids]))

    @cached_property
    def sensor_slices(self) -> dict[str, slice]:
        out = {}
        for i in range(self.mj.nsensor):
            name = mujoco.mj_id2name(self.mj, mujoco.mjtObj.mjOBJ_SENSOR, i)
            adr, dim = int(self.mj.sensor_adr[i]), int(self.mj.sensor_dim[i])
            out[name or f"sensor{i}"] = slice(adr, adr + dim)
        return out

    def joint_id(self, name: str) -> int:
        i = mujoco.mj_name2id(self.mj, mujoco.mjtObj.mjOBJ_JOINT, name)
        if i < 0:
            raise ModelError(f"model '{self.name}' has no joint '{name}'")
        return i

    def qpos_index(self, joint: str) -> int:
        return int(self.mj.jnt_qposadr[self.joint_id(joint)])

    def dof_index(self, joint: str) -> int:
        return int(self.mj.jnt_dofadr[self.joint_id(joint)])

    def actuator_id(self, name: str) -> int:
        i = mujoco.mj_name2id(self.mj, mujoco.mjtObj.mjOBJ_ACTUATOR, name)
        if i < 0:
            raise ModelError(f"model '{self.name}' has no actuator '{name}'")
        return i

    def sensor(self, name: str) -> slice:
        try:
            return self.sensor_slices[name]
        except KeyError:
            raise ModelError(f"model '{self.name}' has no sensor '{name}'") from None

    # ------------------------------------------------------------------ state layout
    @property
    def nq(self) -> int:
        return self.mj.nq

    @property
    def nv(self) -> int:
        return self.mj.nv

    @property
    def na(self) -> int:
        return self.mj.na

    @property
    def nu(self) -> int:
        return self.mj.nu

    @property
    def nx(self) -> int:
        """Size of the optimisation state [qpos, qvel, act]."""
        return self.mj.nq + self.mj.nv + self.mj.na

    def state_index(self, kind: str, joint_or_actuator: str) -> int:
        """Index in x of 'qpos'/'qvel' of a joint or 'act' of an actuator."""
        if kind == "qpos":
            return self.qpos_index(joint_or_actuator)
        if kind == "qvel":
            return self.nq + self.dof_index(joint_or_actuator)
        if kind in ("act", "fibre"):
            i = self.actuator_id(joint_or_actuator)
            adr = int(self.mj.actuator_actadr[i])
            if adr < 0:
                raise ModelError(f"actuator '{joint_or_actuator}' has no activation state")
            if kind == "fibre":
                if i not in self.compliant_ids:
                    raise ModelError(f"actuator '{joint_or_actuator}' has no fibre-length state")
                adr += 1
            return self.nq + self.nv + adr
        raise ValueError(f"unknown state kind '{kind}'")

    @cached_property
    def state_labels(self) -> tuple[str, ...]:
        """Readable labels of x: 'q:<joint>', 'v:<joint>', 'a:<actuator>' and, for
        compliant-tendon muscles, 'l:<muscle>' (fibre length / L0)."""
        labels = [""] * self.nx
        for j, name in enumerate(self.joint_names):
            labels[int(self.mj.jnt_qposadr[j])] = f"q:{name}"
            labels[self.nq + int(self.mj.jnt_dofadr[j])] = f"v:{name}"
        compliant = set(self.compliant_ids.tolist())
        for a, name in enumerate(self.actuator_names):
            adr = int(self.mj.actuator_actadr[a])
            if adr >= 0:
                labels[self.nq + self.nv + adr] = f"a:{name}"
                if a in compliant:
                    labels[self.nq + self.nv + adr + 1] = f"l:{name}"
        return tuple(labels)

    @cached_property
    def fibre_indices(self) -> np.ndarray:
        """Indices in x of the compliant muscles' fibre lengths (their 'l:' labels)."""
        return np.array([i for i, lab in enumerate(self.state_labels) if lab.startswith("l:")], dtype=int)

    @cached_property
    def activation_indices(self) -> np.ndarray:
        """Indices in x of every actuator activation state ('a:' labels)."""
        return np.array([i for i, lab in enumerate(self.state_labels) if lab.startswith("a:")], dtype=int)

    def get_state(self, data: mujoco.MjData) -> np.ndarray:
        return np.concatenate([data.qpos, data.qvel, data.act])

    def set_state(self, data: mujoco.MjData, x: np.ndarray) -> None:
        nq, nv = self.nq, self.nv
        data.qpos[:] = x[:nq]
        data.qvel[:] = x[nq:nq + nv]
        data.act[:] = x[nq + nv:]

    # ------------------------------------------------------------------ symmetry
    @cached_property
    def mirror(self) -> Mirror:
        """Left/right permutation of qpos, qvel, act and ctrl (an involution)."""
        joints = self.joint_names
        qpos = np.empty(self.nq, dtype=int)
        qvel = np.empty(self.nv, dtype=int)
        jperm = _mirror_perm(joints, "joint")
        for j, k in enumerate(jperm):
            if int(self.mj.jnt_type[j]) not in (int(mujoco.mjtJoint.mjJNT_HINGE), int(mujoco.mjtJoint.mjJNT_SLIDE)):
                raise ModelError("mirroring supports hinge and slide joints only")
            qpos[self.mj.jnt_qposadr[j]] = self.mj.jnt_qposadr[k]
            qvel[self.mj.jnt_dofadr[j]] = self.mj.jnt_dofadr[k]
        ctrl = _mirror_perm(self.actuator_names, "actuator")
        act = np.empty(self.na, dtype=int)
        for a, b in enumerate(ctrl):
            adr_a, adr_b = self.mj.actuator_actadr[a], self.mj.actuator_actadr[b]
            num = self.mj.actuator_actnum[a]
            if num != self.mj.actuator_actnum[b]:
                raise ModelError(f"actuators '{self.actuator_names[a]}' and twin differ in activation size")
            for k in range(num):
                act[adr_a + k] = adr_b + k
        return Mirror(qpos=qpos, qvel=qvel, act=act, ctrl=ctrl)

    # ------------------------------------------------------------------ muscles
    @cached_property
    def muscle_params(self) -> MuscleParams:
        """F0, L0 and tendon slack recovered from the compiled muscle actuators."""
        ids = self.muscle_ids
        gain = self.mj.actuator_gainprm[ids]
        lr = self.mj.actuator_lengthrange[ids]
        compliant = np.isin(ids, self.compliant_ids)
        with np.errstate(divide="ignore", invalid="ignore"):
            r0, r1 = gain[:, 0], gain[:, 1]
            f0 = gain[:, 2].copy()
            if np.any((f0 < 0) & ~compliant):  # MuJoCo: negative force means scale / acc0
                f0 = np.where(f0 < 0, gain[:, 3] / self.mj.actuator_acc0[ids], f0)
            l0 = (lr[:, 1] - lr[:, 0]) / (r1 - r0)
            lts = lr[:, 0] - r0 * l0
        # compliant muscles keep F0, L0, LTS, sin(alpha0) in gainprm[1:5]
        f0 = np.where(compliant, gain[:, 1], f0)
        l0 = np.where(compliant, gain[:, 2], l0)
        lts = np.where(compliant, gain[:, 3], lts)
        pennation = np.where(compliant, np.arcsin(np.clip(gain[:, 4], 0.0, 1.0)), 0.0)
        mass = MUSCLE_DENSITY * (f0 / SPECIFIC_TENSION) * l0
        return MuscleParams(self.muscle_names, f0, l0, lts, mass, compliant=compliant, pennation=pennation)

    @property
    def total_mass(self) -> float:
        return float(np.sum(self.mj.body_mass))

    @property
    def weight(self) -> float:
        """Body weight in N (for %BW conversions)."""
        return self.total_mass * float(np.linalg.norm(self.mj.opt.gravity))

    def require(self, joints: Iterable[str] = (), actuators: Iterable[str] = (),
                sensors: Iterable[str] = ()) -> None:
        """Raise ModelError naming every required joint/actuator/sensor that is absent."""
        missing = [f"joint '{j}'" for j in joints if j not in self.joint_names]
        missing += [f"actuator '{a}'" for a in actuators if a not in self.actuator_names]
        missing += [f"sensor '{s}'" for s in sensors if s not in self.sensor_slices]
        if missing:
            raise ModelError(f"model '{self.name}' lacks " + ", ".join(missing))


def load_model(source: str | Path = "gait2d", edits: Sequence[SpecEdit] = (), *,
               require_joints: Iterable[str] = (), require_actuators: Iterable[str] = (),
               require_sensors: Iterable[str] = ()) -> Model:
    """Load a bundled model name or MJCF path, apply spec edits, compile and check names."""
    spec = load_spec(source)
    for edit in edits:
        edit(spec)
    path = resolve_model_path(source)
    label = getattr(spec, "modelname", "") or path.stem
    model = Model(mj=compile_spec(spec, label), name=label, source=path,
                  edits=tuple(getattr(e, "__name__", repr(e)) for e in edits))
    model.require(require_joints, require_actuators, require_sensors)
    return model


GAIT_SENSORS = ("grf_r", "grf_l", "com", "com_vel", "head", "heel_r", "toe_r", "heel_l", "toe_l")


def load_gait(source: str | Path = "gait2d", edits: Sequence[SpecEdit] = (), *,
              muscles: Iterable[str] | None = None) -> Model:
    """Load the walking model and check that it has the 11 DOF, muscles and sensors,
    less what the edits remove: an edit may declare ``edit.removes = (actuators, joints)``
    (an amputation removes muscles and a joint)."""
    gone_act, gone_jnt = set(), set()
    for edit in edits:
        acts, joints = getattr(edit, "removes", ((), ()))
        gone_act.update(acts)
        gone_jnt.update(joints)
    required = GAIT_MUSCLES if muscles is None else tuple(muscles)
    return load_model(source, edits, require_joints=[j for j in GAIT_JOINTS if j not in gone_jnt],
                      require_actuators=[a for a in required if a not in gone_act],
                      require_sensors=GAIT_SENSORS)


def moment_arms(model: Model, qpos: np.ndarray) -> np.ndarray:
    """Muscle moment arms (m or m/m) at a posture, OpenSim sign (+ = moves joint +).

    Shape (n_muscles, nv); ``-actuator_moment``, since a MuJoCo muscle pulls with
    negative force.
    """
    data = mujoco.MjData(model.mj)
    data.qpos[:] = qpos
    mujoco.mj_fwdPosition(model.mj, data)
    dense = np.zeros((model.nu, model.nv))
    mujoco.mju_sparse2dense(dense, data.actuator_moment, data.moment_rownnz,
                            data.moment_rowadr, data.moment_colind)
    return -dense[model.muscle_ids]


def mtu_lengths(model: Model, qpos: np.ndarray) -> np.ndarray:
    """Muscle-tendon lengths (m) at a posture, muscle order."""
    data = mujoco.MjData(model.mj)
    data.qpos[:] = qpos
    mujoco.mj_fwdPosition(model.mj, data)
    return data.actuator_length[model.muscle_ids].copy()
