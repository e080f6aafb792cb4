"""Model variants of the gait model as functions that edit an ``MjSpec``.

Each function takes a spec and changes it in place; pass them to
:func:`mjgait.model.load_gait` as ``edits``.  Keeping variants as edits (instead of
extra model files) means one source model and every difference stated in code.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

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
EXO_STOP_SOLREF = (0.004, 1.0)
"""MuJoCo ``solref`` (time constant s, damping ratio) of the device's end stops.  MuJoCo
raises a time constant below twice the physics step to that (its ``refsafe`` rule): in the
walking problems (~3.7 ms steps) the stop acts as a critically damped constraint of ~7 ms."""
EXO_STOP_SOLIMP = (0.0001, 0.99, float(np.radians(1.0)), 0.5, 2.0)
"""MuJoCo ``solimp`` of the end stops: the constraint's impedance rises from ~0 to 0.99 over
the first degree past the stop, so its moment sets in smoothly (no jump for the
finite-difference sensitivities) and a sustained load holds the ankle within about that
degree."""


def ankle_exoskeleton(sides: tuple[str, ...] = ("r", "l"), torque_per_kg: float = 1.0,
                      mass: float = EXO_MASS, body_mass: float = 76.8,
                      range_deg: tuple[float, float] | None = EXO_RANGE_DEG) -> SpecEdit:
    """An ideal ankle-plantarflexion torque in parallel with each listed ankle (seed ch. 4).

    Adds a motor actuator ``exo_<side>`` on ``ankle_angle_<side>`` with control in [0, 1]
    and torque -ctrl * torque_per_kg * body_mass (negative = plantarflexion), and the
    device mass as a small welded body on the distal tibia, 5 cm above the ankle centre.
    ``range_deg`` gives the assisted ankle the device's end stops (None: none), MuJoCo joint
    limits solved as constraints (:data:`EXO_STOP_SOLREF`, :data:`EXO_STOP_SOLIMP`) on top of
    the ankle's own passive limits.  A constraint, unlike a stiff passive spring, stays
    stable at the walking problems' physics step (docs/model.md).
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
                _add_end_stops(spec, f"ankle_angle_{side}", *np.radians(range_deg))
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


def _add_end_stops(spec: mujoco.MjSpec, joint: str, lo: float, hi: float) -> None:
    """Hard end stops at [lo, hi] (rad) on ``joint``: a MuJoCo joint limit with the device's
    solref/solimp; the joint's passive limit moments, if any, stay as they are."""
    j = spec.joint(joint)
    if j is None:
        raise ModelError(f"no joint '{joint}' to put the exoskeleton's end stops on")
    j.range = [lo, hi]
    j.limited = mujoco.mjtLimited.mjLIMITED_TRUE
    j.solref_limit = list(EXO_STOP_SOLREF)
    j.solimp_limit = list(EXO_STOP_SOLIMP)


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
SLACK_CALIBRATION = {"gas": 0.97, "sol": 0.97}
"""The default model's tendon slack lengths relative to gait10dof18musc's, where they differ:
the calf's 3 % shorter.  Slack lengths of scaled models are scaled, not measured, and they
are the muscle parameters predictions are most sensitive to, the long calf tendons above
all; with OpenSim's values the calf works short of its optimal length at push-off and the
predicted ankle pushes off 10 deg against the data's 19 (ablation in docs/realism.md)."""
GAIT_MUSCLES = {group: (F0, L0, LTS * SLACK_CALIBRATION.get(group, 1.0), alpha)
                for group, (F0, L0, LTS, alpha) in OSIM_MUSCLES.items()}
"""F0, L0, tendon slack and pennation of the default (compliant) model's muscles:
:data:`OSIM_MUSCLES` with :data:`SLACK_CALIBRATION`."""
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




# ---------------------------------------------------------------- transtibial amputee (ch. 5)
AMPUTATED_MUSCLES = ("gas", "sol", "dor")
"""Muscles removed below the amputation (seed ch. 5): 15 muscles remain."""


FOOT_REACH = (0.21, 0.075)
"""m: the intact foot's sole reaches this far ahead of and behind the ankle (models/gait2d.xml:
toe spheres' front, heel spheres' back), the longest keel and heel a prosthetic foot may have."""
KEEL_STATIONS = 8
"""Contact-sphere pairs along the roll-over arc (every 3-4 cm on the default sole)."""
KEEL_SPHERE = 0.015  # m, radius of the keel's contact spheres (the intact forefoot's)


@dataclass(frozen=True)
class Prosthesis:
    """A passive prosthetic foot on a rigid socket (seed ch. 5).  The seed names its
    prosthesis (LaPrè et al. 2014) but gives no numbers: these are assumptions from open
    amputee models and the prosthetic-foot literature, stated in docs/model.md and meant
    to be swept.  Angles rad, moments N m/rad, masses kg, inertia kg m^2 about the ankle."""

    dorsiflexion_stiffness: float = 500.0  # forefoot keel, + ankle_angle
    plantarflexion_stiffness: float = 100.0  # heel, - ankle_angle
    damping: float = 2.0  # N m s/rad, everywhere
    stop_deg: float = 20.0  # end stops at +-20 deg, as passive moments
    stop_stiffness: float = 1000.0  # added beyond the stops (as the exoskeleton's)
    foot_mass: float = 0.6
    foot_inertia: float = 0.003
    pylon_mass: float = 0.18
    socket_mass: float = 0.81
    residual_fraction: float = 0.5  # residual shank: this share of the intact shank's length and mass
    # the keel's sole: contact spheres on a circular arc (a roll-over shape), None: the intact foot's flat sole
    rollover_radius: float | None = 0.285  # m: 0.3 leg length (Hansen et al. 2004; Adamczyk et al. 2006)
    rollover_centre: float = 0.03  # m ahead of the ankle: where the arc touches the flat sole
    keel_length: float = 0.19  # m, the sole's reach ahead of the ankle (intact foot's toe: 0.21)
    heel_length: float = 0.05  # m, the sole's reach behind the ankle

    def __post_init__(self):
        for name in ("dorsiflexion_stiffness", "plantarflexion_stiffness", "damping", "stop_deg", "stop_stiffness",
                     "foot_mass", "foot_inertia", "pylon_mass", "socket_mass", "residual_fraction"):
            v = getattr(self, name)
            if not (isinstance(v, (int, float)) and np.isfinite(v) and v >= 0):
                raise ConfigError(f"prosthesis {name.replace('_', ' ')} must be a finite number >= 0, got {v}")
        if self.dorsiflexion_stiffness <= 0 or self.plantarflexion_stiffness <= 0:
            raise ConfigError("prosthesis ankle stiffnesses must be positive, got "
                              f"{self.dorsiflexion_stiffness} / {self.plantarflexion_stiffness} N m/rad")
        if not 0 < self.stop_deg < 60:
            raise ConfigError(f"prosthesis end stops must lie within 0..60 deg, got {self.stop_deg}")
        if not 0.2 <= self.residual_fraction <= 0.8:
            raise ConfigError(f"residual shank fraction must be within 0.2..0.8, got {self.residual_fraction}")
        if min(self.foot_mass, self.foot_inertia, self.socket_mass) <= 0:
            raise ConfigError("prosthesis foot mass, foot inertia and socket mass must be positive")
        for name in ("rollover_centre", "keel_length", "heel_length"):
            v = getattr(self, name)
            if not (isinstance(v, (int, float)) and np.isfinite(v)):
                raise ConfigError(f"prosthesis {name.replace('_', ' ')} must be a finite number (m), got {v}")
        if self.rollover_radius is not None:
            r = self.rollover_radius
            if not (isinstance(r, (int, float)) and np.isfinite(r) and r >= 0.1):
                raise ConfigError(f"prosthesis rollover radius must be >= 0.1 m (or None: a flat sole), got {r}")
            if not 0.05 <= self.keel_length <= FOOT_REACH[0]:
                raise ConfigError(f"prosthesis keel length {self.keel_length} m must lie within 0.05..{FOOT_REACH[0]} "
                                  "m (the foot's reach ahead of the ankle)")
            if not 0.0 < self.heel_length <= FOOT_REACH[1]:
                raise ConfigError(f"prosthesis heel length {self.heel_length} m must lie within 0..{FOOT_REACH[1]} "
                                  "m (the foot's reach behind the ankle)")
            if not -self.heel_length <= self.rollover_centre <= self.keel_length:
                raise ConfigError(f"prosthesis rollover centre {self.rollover_centre} m must lie on the sole, "
                                  f"-{self.heel_length}..{self.keel_length} m from the ankle")


@dataclass(frozen=True)
class ResidualLimb:
    """Strength of the amputated side's remaining muscles, as factors of the intact side's
    maximum isometric force F0 (the muscle's mass, which the metabolic models take from F0,
    shrinks with it: an atrophied muscle).  The defaults are the deficits reported for
    unilateral transtibial users (sources in docs/model.md); 1.0 is full strength."""

    strength: tuple[tuple[str, float], ...] = ()

    def __post_init__(self):
        known = set(MUSCLE_GROUPS) - set(AMPUTATED_MUSCLES)
        for group, factor in self.strength:
            if group not in known:
                raise ConfigError(f"residual-limb strength: unknown muscle group {group!r}; "
                                  f"the residual limb has {', '.join(sorted(known))}")
            if not (isinstance(factor, (int, float)) and np.isfinite(factor) and 0 < factor <= 1):
                raise ConfigError(f"residual-limb strength of {group} must be in (0, 1], got {factor}")

    def factors(self) -> dict[str, float]:
        return {group: float(f) for group, f in self.strength}


def residual_limb_strength(side: str, limb: ResidualLimb) -> SpecEdit:
    """Scale the F0 of ``side``'s muscles by ``limb``'s factors (compliant muscles: F0 is
    their gainprm[1]; MuJoCo muscles: gainprm[2]).  Apply it after the muscle edits."""
    from .muscles import MARKER  # noqa: PLC0415

    factors = limb.factors()

    def edit(spec: mujoco.MjSpec) -> None:
        for act in spec.actuators:
            group, _, act_side = act.name.rpartition("_")
            if act_side != side or group not in factors:
                continue
            compliant = act.dyntype == mujoco.mjtDyn.mjDYN_USER and act.dynprm[9] == MARKER
            if not compliant and act.dyntype != mujoco.mjtDyn.mjDYN_MUSCLE:
                raise ModelError(f"actuator '{act.name}' is not a muscle: its strength cannot be scaled")
            prm = np.array(act.gainprm, dtype=float)
            prm[1 if compliant else 2] *= factors[group]
            act.gainprm = prm

    edit.__name__ = "residual_limb_" + side + "_" + "_".join(f"{g}{f:g}" for g, f in sorted(factors.items()))
    return edit


RESIDUAL_LIMB = ResidualLimb(strength=(("vas", 0.66), ("rf", 0.66), ("ham", 0.80), ("bfsh", 0.80)))
"""The residual limb of the ``amputee`` variant: quadriceps at 66 % and hamstrings at 80 % of
the intact side's F0, the thigh muscles' cross-sectional areas of Renström et al. (1983, CT,
10 transtibial users; strength taken proportional to area); hip muscles at full strength
(Nolan 2009; Sawers & Fatone 2023: not weaker).  Sources and certainty in docs/model.md."""

SOCKET_SENSORS = ("socket_force", "socket_torque")
"""Sensors at the socket (site ``socket_<side>``, frame of the shank): the force and the
moment the residual limb exerts on the prosthesis, 3 components each."""


def transtibial_amputation(side: str = "r", prosthesis: Prosthesis | None = None) -> SpecEdit:
    """A transtibial amputation of one leg with a passive prosthesis (seed ch. 5).

    GAS, SOL and DOR of that side are removed (15 muscles).  The talus body becomes the
    rigid socket and pylon, welded to the residual shank, and carries the site
    ``socket_<side>`` at the residual limb's end with a force and a torque sensor
    (:data:`SOCKET_SENSORS`: the load the socket transmits, as MuJoCo's interaction force
    of the welded prosthesis with the shank).  The prosthetic "ankle" is a new hinge
    ``ankle_angle_<side>`` on the foot about the same axis, with the springs, damping and
    end stops of ``prosthesis``; the MTP joint of that side is welded (10 DOF).  Apply it
    after the muscle and limit edits of a gait variant.
    """
    if side not in ("r", "l"):
        raise ConfigError(f"amputation side must be 'r' or 'l', got {side!r}")
    pros = prosthesis or Prosthesis()

    def edit(spec: mujoco.MjSpec) -> None:
        _amputate(spec, side, pros)

    edit.__name__ = f"transtibial_amputation_{side}_k{pros.dorsiflexion_stiffness:g}_{pros.plantarflexion_stiffness:g}"
    edit.removes = (tuple(f"{g}_{side}" for g in AMPUTATED_MUSCLES), (f"mtp_angle_{side}",))
    return edit


def _amputate(spec: mujoco.MjSpec, side: str, pros: Prosthesis) -> None:
    from .limits import PREFIX, add_limit  # noqa: PLC0415

    gone = {f"{g}_{side}" for g in AMPUTATED_MUSCLES}
    mtp, ankle = f"mtp_angle_{side}", f"ankle_angle_{side}"
    for act in list(spec.actuators):
        if act.name in gone or act.name == PREFIX + mtp:
            spec.delete(act)
    for s in list(spec.sensors):
        if s.name.split("_", 1)[-1] in gone:
            spec.delete(s)
    for t in list(spec.tendons):
        if t.name in gone or t.name in (PREFIX + mtp, "spring_" + mtp):
            spec.delete(t)
    for site in list(spec.sites):
        if site.name.rsplit("_p", 1)[0] in gone:
            spec.delete(site)
    tibia, talus, calcn, toes = (spec.body(f"{b}_{side}") for b in ("tibia", "talus", "calcn", "toes"))
    if None in (tibia, talus, calcn, toes) or spec.joint(ankle) is None or spec.joint(mtp) is None:
        raise ModelError(f"no shank, foot, ankle and MTP joint on side '{side}' to amputate")
    length = float(np.linalg.norm(talus.pos))  # knee centre to ankle centre along the shank
    residual = pros.residual_fraction * length
    # residual shank: the upper part of the shank, scaled in mass and (m L^2) inertia
    f = pros.residual_fraction
    tibia.mass = f * tibia.mass
    tibia.ipos = np.asarray(tibia.ipos) * f
    tibia.inertia = np.asarray(tibia.inertia) * f ** 3
    # socket (at the residual end) and pylon (halfway down to the ankle), in the talus frame
    # whose origin is the ankle centre; the talus is welded: its joint moves to the foot
    socket_z, pylon_z = length - residual, 0.5 * (length - residual)
    m = pros.socket_mass + pros.pylon_mass
    com = (pros.socket_mass * socket_z + pros.pylon_mass * pylon_z) / m
    i_yy = (pros.socket_mass * (socket_z - com) ** 2 + pros.pylon_mass * (pylon_z - com) ** 2
            + pros.pylon_mass * (length - residual) ** 2 / 12.0 + pros.socket_mass * (0.5 * residual) ** 2 / 12.0)
    talus.mass, talus.ipos = m, [0.0, 0.0, com]
    talus.inertia = [i_yy, i_yy, max(1e-4, 0.02 * i_yy)]
    talus.add_site(name=f"socket_{side}", pos=[0.0, 0.0, socket_z], size=[0.02, 0, 0], group=1)
    talus.add_geom(type=mujoco.mjtGeom.mjGEOM_CAPSULE, fromto=[0, 0, 0, 0, 0, socket_z], size=[0.015, 0, 0],
                   contype=0, conaffinity=0, group=1, rgba=[0.55, 0.55, 0.6, 1.0], mass=0)
    old = spec.joint(ankle)
    rng, axis = list(old.range), list(old.axis)
    spec.delete(old)
    spec.delete(spec.joint(mtp))
    calcn.add_joint(name=ankle, type=mujoco.mjtJoint.mjJNT_HINGE, pos=-np.asarray(calcn.pos, dtype=float),
                    axis=axis, range=[max(rng[0], -2.0 * np.radians(pros.stop_deg)),
                                      min(rng[1], 2.0 * np.radians(pros.stop_deg))],
                    damping=pros.damping, armature=0.01)
    _prosthetic_foot_mass(calcn, toes, pros)
    if pros.rollover_radius is not None:
        _rollover_sole(spec, calcn, toes, pros)
    # the ankle's springs (one element, stiffer in dorsiflexion) and its end stops
    add_limit(spec, ankle, 0.0, 0.0, pros.plantarflexion_stiffness, 0.0, width=np.radians(0.25),
              stiffness_hi=pros.dorsiflexion_stiffness, name=f"prosthesis_{side}")
    stop = np.radians(pros.stop_deg)
    for act in spec.actuators:
        if act.name == PREFIX + ankle:
            prm = np.array(act.gainprm, dtype=float)
            prm[1], prm[2], prm[3], prm[4] = -stop, stop, pros.stop_stiffness, pros.stop_stiffness
            act.gainprm = prm
            break
    else:
        for t in spec.tendons:
            if t.name == PREFIX + ankle:
                t.springlength = [-stop, stop]
                t.stiffness = pros.stop_stiffness
                break
        else:
            add_limit(spec, ankle, -stop, stop, pros.stop_stiffness, 2.5)
    for name, kind in zip(SOCKET_SENSORS, (mujoco.mjtSensor.mjSENS_FORCE, mujoco.mjtSensor.mjSENS_TORQUE), strict=True):
        spec.add_sensor(name=f"{name}_{side}", type=kind, objtype=mujoco.mjtObj.mjOBJ_SITE, objname=f"socket_{side}")


def _rollover_sole(spec: mujoco.MjSpec, calcn, toes, pros: Prosthesis) -> None:
    """Replace the foot's contact spheres by :data:`KEEL_STATIONS` pairs (the intact foot's two
    lateral positions) whose
    lowest points lie on a circular arc of radius ``pros.rollover_radius`` in the foot's
    sagittal plane, from ``heel_length`` behind the ankle to ``keel_length`` ahead of it,
    touching the intact foot's sole plane ``rollover_centre`` ahead of the ankle: a rigid
    roll-over shape (Hansen et al. 2004), the ankle's springs adding their deflection."""
    old = [g for body in (calcn, toes) for g in body.geoms if g.classname.name == "foot"]
    if not old:
        raise ModelError("the prosthetic foot has no contact spheres (class 'foot') to reshape")
    template = old[0]
    sole = min(float(g.pos[2]) - float(g.size[0]) for g in calcn.geoms if g.classname.name == "foot")
    lateral = sorted({round(float(g.pos[1]), 4) for g in calcn.geoms if g.classname.name == "foot"})
    y = (lateral[0], lateral[-1])
    ankle_x = -float(calcn.pos[0])  # the ankle centre in the calcn frame
    cx, cz, radius = ankle_x + pros.rollover_centre, sole + pros.rollover_radius, pros.rollover_radius
    classdef = template.classname
    for g in old:
        spec.delete(g)
    for k, x in enumerate(np.linspace(ankle_x - pros.heel_length + KEEL_SPHERE, ankle_x + pros.keel_length
                                      - KEEL_SPHERE, KEEL_STATIONS)):
        dx = x - cx
        if abs(dx) >= radius - KEEL_SPHERE:
            raise ConfigError(f"prosthesis rollover radius {radius} m is too small for its sole "
                              f"(-{pros.heel_length}..{pros.keel_length} m from the ankle)")
        # the sphere's centre lies KEEL_SPHERE inside the arc, on the normal through the arc's point below x
        bottom_z = cz - math.sqrt(radius ** 2 - dx ** 2)
        n = np.array([cx - x, cz - bottom_z]) / radius
        centre = np.array([x, bottom_z]) + KEEL_SPHERE * n
        for j, yy in enumerate(y):
            calcn.add_geom(default=classdef, name=f"keel{k}_{j}_{calcn.name.rsplit('_', 1)[1]}",
                           type=mujoco.mjtGeom.mjGEOM_SPHERE, pos=[float(centre[0]), yy, float(centre[1])],
                           size=[KEEL_SPHERE, 0, 0])


def _prosthetic_foot_mass(calcn, toes, pros: Prosthesis) -> None:
    """Give the (now rigid) foot the prosthesis's mass and inertia about the ankle: 5 % of
    the mass in the toe segment (a prosthetic keel's mass sits near its ankle adapter),
    each part's own inertia scaled so that the whole foot's moment of inertia about the
    ankle axis equals ``pros.foot_inertia``."""
    ankle = -np.asarray(calcn.pos, dtype=float)  # ankle centre in the calcn frame
    parts = [(calcn, np.zeros(3), 0.95), (toes, np.asarray(toes.pos, dtype=float), 0.05)]
    point = 0.0
    own = 0.0
    for body, offset, share in parts:
        body.mass = pros.foot_mass * share
        r = offset + np.asarray(body.ipos, dtype=float) - ankle
        point += body.mass * (r[0] ** 2 + r[2] ** 2)
        own += float(np.asarray(body.inertia)[1])
    if point >= pros.foot_inertia:
        raise ConfigError(f"prosthetic foot inertia {pros.foot_inertia} kg m^2 is below its mass's "
                          f"{point:.4f} about the ankle")
    scale = (pros.foot_inertia - point) / own
    for body, _, _ in parts:
        body.inertia = np.asarray(body.inertia, dtype=float) * scale


def amputee_variant(prosthesis: Prosthesis | None = None, side: str = "r",
                    residual: ResidualLimb | None = None) -> tuple[SpecEdit, ...]:
    """The edits of the ``amputee`` variant: the default (compliant) model with a
    transtibial amputation of ``side``, ``prosthesis`` (default :class:`Prosthesis`) and the
    residual limb's strength (default :data:`RESIDUAL_LIMB`)."""
    residual = RESIDUAL_LIMB if residual is None else residual
    edits = (compliant_tendons(MUSCLE_GROUPS, parameters=GAIT_MUSCLES), damped_limits,
             transtibial_amputation(side, prosthesis))
    return edits + ((residual_limb_strength(side, residual),) if residual.strength else ())


MODEL_REVISION = 3
"""Revision of the gait models' parameters; identified-weights files record the one they were
identified on, and a weight's source says so where it is older.  1: hinge damping 0.5 N m s/rad
(1 at the MTP), fibre damping 0.1, gait10dof18musc's calf slack lengths; 2 (issue 30): hinge
damping 0.1 everywhere, fibre damping 0.05 and :data:`SLACK_CALIBRATION`; 3 (issue 30): the heel's
contact spheres 1.55 cm further back, their posterior surface at the heel marker."""

# Named variants a user can select on the command line.
GAIT_VARIANTS = {
    "compliant": (compliant_tendons(MUSCLE_GROUPS, parameters=GAIT_MUSCLES), damped_limits),
    "rigid": (refit_slack_lengths,),
    "table-s1": (),
    "amputee": amputee_variant(),
}
DEFAULT_GAIT_VARIANT = "compliant"
SYMMETRIC_BASE = {"amputee": "compliant"}
"""Asymmetric variants (full stride only) and the symmetric variant whose half-cycle gait
starts them (mapped by name onto the asymmetric model)."""
