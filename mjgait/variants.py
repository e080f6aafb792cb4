"""Model variants of the gait model as functions that edit an ``MjSpec``.

Each function takes a spec and changes it in place; pass them to
:func:`mjgait.model.load_gait` as ``edits``.  Keeping variants as edits (instead of
extra model files) means one source model and every difference stated in code.
"""

from __future__ import annotations

import mujoco
import numpy as np

from .errors import ConfigError, ModelError
from .model import MUSCLE_GROUPS, SpecEdit

# Tendon slack lengths (m) of the muscles the seed tuned to measured fibre lengths,
# re-fitted to this model's (gait10dof18musc) muscle paths by
# scripts/fit_slack_lengths.py: the longest normalised fibre length over a measured gait
# cycle equals the OpenSim reference muscle's.  Table S-1: RF 0.389, GAS 0.403, SOL 0.270.
REFIT_SLACK_LENGTHS = {"rf": 0.4253, "gas": 0.3884, "sol": 0.2554}


def set_slack_lengths(spec: mujoco.MjSpec, slack: dict[str, float]) -> None:
    """Set tendon slack lengths (muscle group -> m, both sides) keeping F0 and L0."""
    found = set()
    for act in spec.actuators:
        group = act.name.rsplit("_", 1)[0]
        if group not in slack:
            continue
        r0, r1 = act.gainprm[0], act.gainprm[1]
        l0 = (act.lengthrange[1] - act.lengthrange[0]) / (r1 - r0)
        act.lengthrange = [slack[group] + r0 * l0, slack[group] + r1 * l0]
        found.add(group)
    missing = set(slack) - found
    if missing:
        raise ModelError(f"no muscles named {sorted(missing)} to set slack lengths on")


def set_muscle_parameters(spec: mujoco.MjSpec, table: dict[str, tuple[float, ...]]) -> None:
    """Set F0, L0 and LTS (muscle group -> (F0 N, L0 m, LTS m, ...), both sides) of MuJoCo
    ``<muscle>`` actuators (a rigid tendon has no pennation: a fourth entry is ignored)."""
    found = set()
    for act in spec.actuators:
        group = act.name.rsplit("_", 1)[0]
        if group not in table or act.dyntype != mujoco.mjtDyn.mjDYN_MUSCLE:
            continue
        F0, L0, LTS = (float(v) for v in table[group][:3])
        r0, r1 = act.gainprm[0], act.gainprm[1]
        gain = list(act.gainprm)
        gain[2] = F0
        act.gainprm = gain
        bias = list(act.biasprm)
        bias[2] = F0
        act.biasprm = bias
        act.lengthrange = [LTS + r0 * L0, LTS + r1 * L0]
        found.add(group)
    missing = set(table) - found
    if missing:
        raise ModelError(f"no muscles named {sorted(missing)} to set parameters on")


def set_osim_muscles(spec: mujoco.MjSpec) -> None:
    """MuJoCo muscles with gait10dof18musc's F0, L0 and LTS (see OSIM_MUSCLES)."""
    set_muscle_parameters(spec, OSIM_MUSCLES)


def refit_slack_lengths(spec: mujoco.MjSpec) -> None:
    """RF, GAS and SOL slack lengths re-fitted to this geometry (see REFIT_SLACK_LENGTHS).

    With Table S-1's values on these paths the rigid-tendon RF reaches 1.7 L0 in swing
    (passive ~0.9 F0) and GAS/SOL shorten to 0.1-0.2 L0 at push-off; predictive solves
    then avoid swing knee flexion.  The seed itself tuned exactly these three muscles'
    slack lengths to measured fibre lengths on its own paths.
    """
    set_slack_lengths(spec, REFIT_SLACK_LENGTHS)


# ---------------------------------------------------------------- ankle exoskeleton (ch. 4)
EXO_MASS = 0.83  # kg added at each assisted ankle (seed ch. 4)


EXO_RANGE_DEG = (-30.0, 20.0)
"""The device's range of motion (seed ch. 4, after Witte et al. 2015): 30 deg
plantarflexion to 20 deg dorsiflexion (ankle_angle: + = dorsiflexion)."""
EXO_STOP_STIFFNESS = 1000.0
"""N m/rad of the device's end stops (damped limits), ~3x the anatomical limit's: a
device torque of 77 N m then passes the stop by ~4 deg.  Stiffer stops need a shorter
physics step than the walking problem's ~3.7 ms (the foot alone would oscillate at
omega*dt ~ 2 for 3000 N m/rad)."""


def ankle_exoskeleton(sides: tuple[str, ...] = ("r", "l"), torque_per_kg: float = 1.0,
                      mass: float = EXO_MASS, body_mass: float = 76.8,
                      range_deg: tuple[float, float] | None = EXO_RANGE_DEG) -> SpecEdit:
    """An ideal ankle-plantarflexion torque in parallel with each listed ankle (seed ch. 4).

    Adds a motor actuator ``exo_<side>`` on ``ankle_angle_<side>`` with control in [0, 1]
    and torque -ctrl * torque_per_kg * body_mass (negative = plantarflexion), and the
    device mass as a small welded body on the distal tibia, 5 cm above the ankle centre.
    ``range_deg`` moves the assisted ankle's passive limits to the device's range (None:
    the model's own); the model must have them (damped limits or limit spring tendons).
    """
    if not sides or any(s not in ("r", "l") for s in sides):
        raise ConfigError(f"exoskeleton sides must be 'r' and/or 'l', got {sides}")
    if not (np.isfinite(torque_per_kg) and torque_per_kg > 0):
        raise ConfigError(f"exoskeleton torque limit must be positive, got {torque_per_kg}")
    limit = torque_per_kg * body_mass
    if range_deg is not None and not (len(range_deg) == 2 and range_deg[0] < 0 < range_deg[1]):
        raise ConfigError(f"exoskeleton range must be (plantarflexion < 0, dorsiflexion > 0) deg, got {range_deg}")

    def edit(spec: mujoco.MjSpec) -> None:
        for side in sides:
            if range_deg is not None:
                _set_joint_range_limit(spec, f"ankle_angle_{side}", *np.radians(range_deg))
            talus = spec.body(f"talus_{side}")
            tibia = spec.body(f"tibia_{side}")
            if talus is None or tibia is None:
                raise ModelError(f"no ankle on side '{side}' for the exoskeleton")
            pos = np.asarray(talus.pos, dtype=float) + np.array([0.0, 0.0, 0.05])
            body = tibia.add_body(name=f"exo_{side}", pos=pos)
            r = 0.04  # treat the device as a solid sphere of 4 cm radius
            body.mass = mass
            body.ipos = [0.0, 0.0, 0.0]
            body.inertia = [0.4 * mass * r * r] * 3
            body.add_geom(type=mujoco.mjtGeom.mjGEOM_SPHERE, size=[r, 0, 0], contype=0, conaffinity=0,
                          group=1, rgba=[0.3, 0.3, 0.35, 1.0])
            # every field set: the model's default actuator class is a muscle
            spec.add_actuator(name=f"exo_{side}", target=f"ankle_angle_{side}",
                              trntype=mujoco.mjtTrn.mjTRN_JOINT, gear=[-limit, 0, 0, 0, 0, 0],
                              dyntype=mujoco.mjtDyn.mjDYN_NONE, gaintype=mujoco.mjtGain.mjGAIN_FIXED,
                              biastype=mujoco.mjtBias.mjBIAS_NONE, gainprm=[1.0] + [0.0] * 9,
                              biasprm=[0.0] * 10, dynprm=[1.0] + [0.0] * 9, ctrllimited=True,
                              ctrlrange=[0.0, 1.0], lengthrange=[0.0, 0.0])

    edit.__name__ = f"ankle_exoskeleton_{''.join(sides)}_{torque_per_kg:g}Nm_per_kg" + (
        "" if range_deg is None else f"_range_{range_deg[0]:g}_{range_deg[1]:g}deg")
    return edit


def _set_joint_range_limit(spec: mujoco.MjSpec, joint: str, lo: float, hi: float) -> None:
    """Move the passive limits of ``joint`` (rad) to a device's end stops: its damped-limit
    actuator's range (stiffened to EXO_STOP_STIFFNESS), or its limit spring tendon's dead band."""
    from .limits import PREFIX  # noqa: PLC0415

    for act in spec.actuators:
        if act.name == PREFIX + joint:
            prm = np.array(act.gainprm, dtype=float)
            prm[1], prm[2] = lo, hi
            prm[3] = prm[4] = max(prm[3], EXO_STOP_STIFFNESS)
            act.gainprm = prm
            return
    for t in spec.tendons:
        if t.name == PREFIX + joint:
            t.springlength = [lo, hi]
            return
    raise ModelError(f"no passive limit on '{joint}' to set the exoskeleton's range on")


# ---------------------------------------------------------------- tendon compliance
OSIM_MUSCLES = {
    "ham": (2700.0, 0.123631, 0.369759, 0.0),
    "bfsh": (804.0, 0.191445, 0.098489, 23.0),
    "gmax": (1944.0, 0.170851, 0.079817, 0.0),
    "il": (2342.0, 0.105173, 0.168276, 8.0),
    "rf": (1169.0, 0.130462, 0.354766, 5.0),
    "vas": (5000.0, 0.124679, 0.135166, 3.0),
    "gas": (2500.0, 0.090129, 0.360515, 17.0),
    "sol": (5137.0, 0.050289, 0.251444, 25.0),
    "dor": (3000.0, 0.097913, 0.222801, 5.0),
}
"""F0 (N), optimal fibre length (m), tendon slack length (m) and pennation (deg) of the
Millard muscles of OpenSim's gait10dof18musc (subject01), the model whose paths gait2d
has: a muscle set made for these paths with compliant tendons."""
LONG_TENDON_GROUPS = ("ham", "bfsh", "il", "rf", "vas", "gas", "sol", "dor")
"""Muscles whose tendon slack length exceeds the optimal fibre length (Table S-1): all but GMAX."""


def compliant_tendons(groups: tuple[str, ...] = LONG_TENDON_GROUPS, **options) -> SpecEdit:
    """Elastic tendons for the listed muscle groups, both sides (mjgait.muscles.make_compliant;
    ``options``: curves, vmax, damping, tendon_strain, pennation_deg)."""
    from .muscles import make_compliant  # noqa: PLC0415

    groups = tuple(groups)

    def edit(spec: mujoco.MjSpec) -> None:
        make_compliant(spec, groups, **options)

    extra = "".join(f"_{k}_{v:g}" if isinstance(v, float) else f"_{k}_{v}" for k, v in sorted(options.items())
                    if isinstance(v, (float, str)))
    edit.__name__ = "compliant_tendons_" + "_".join(groups) + extra
    return edit


def damped_limits(spec: mujoco.MjSpec) -> None:
    """Passive joint limits with damping beyond the limits (mjgait.limits) instead of the
    model's lossless dead-band springs."""
    from .limits import damp_tendon_limits  # noqa: PLC0415

    damp_tendon_limits(spec)


# Named variants a user can select on the command line.
GAIT_VARIANTS = {
    "compliant": (compliant_tendons(MUSCLE_GROUPS, parameters=OSIM_MUSCLES), damped_limits),
    "rigid": (refit_slack_lengths,),
    "table-s1": (),
}
DEFAULT_GAIT_VARIANT = "compliant"
