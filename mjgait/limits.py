"""Passive joint limits: moments that keep joints in their anatomical ranges.

Each limit is a stateless MuJoCo ``<general>`` actuator on its joint (gain 0, bias
*user*) whose moment the native callback computes (``mjgait._native.limit_moment``):
one-sided springs beyond [lo, hi] with a smooth onset, and a damping that acts only
beyond the limits — dissipative like OpenSim's CoordinateLimitForce, so a predicted gait
cannot store energy in a joint limit for free.  Its control is fixed at 0 (it has none).

    dynprm  = [0, ..., 0, LIMIT]
    gainprm = [0, lo, hi, k_lo, k_hi, damping, width, 0, 0, 0]
"""

from __future__ import annotations

import mujoco
import numpy as np

from .errors import ModelError

LIMIT = 7092.0  # dynprm[9] of a passive limit (kept in step with mjgait._native)
PREFIX = "limit_"
WIDTH = 0.0175  # rad (1 deg): the springs' onset


def limit_mask(mj: mujoco.MjModel) -> np.ndarray:
    """Per actuator: True for an mjgait passive joint limit."""
    return (mj.actuator_dyntype == int(mujoco.mjtDyn.mjDYN_NONE)) & (mj.actuator_dynprm[:, 9] == LIMIT)


def add_limit(spec: mujoco.MjSpec, joint: str, lo: float, hi: float, stiffness: float, damping: float,
              width: float = WIDTH, *, stiffness_hi: float | None = None, name: str | None = None) -> None:
    """A passive limit actuator ``limit_<joint>`` (or ``name``; moments in N m/rad and
    N m s/rad): ``stiffness`` below ``lo``, ``stiffness_hi`` (default the same) above
    ``hi``; ``lo == hi`` makes a two-sided spring about that angle whose stiffness
    changes there (e.g. a prosthetic ankle)."""
    k_hi = stiffness if stiffness_hi is None else stiffness_hi
    if not (lo <= hi and min(stiffness, k_hi, damping) >= 0 and width > 0):
        raise ModelError(f"limit on '{joint}' needs lo <= hi and stiffness, damping >= 0, width > 0")
    spec.add_actuator(name=name or PREFIX + joint, target=joint, trntype=mujoco.mjtTrn.mjTRN_JOINT,
                      gear=[1, 0, 0, 0, 0, 0], dyntype=mujoco.mjtDyn.mjDYN_NONE,
                      gaintype=mujoco.mjtGain.mjGAIN_FIXED, biastype=mujoco.mjtBias.mjBIAS_USER,
                      dynprm=[0.0] * 9 + [LIMIT],
                      gainprm=[0.0, lo, hi, stiffness, k_hi, damping, width, 0.0, 0.0, 0.0],
                      biasprm=[0.0] * 10, ctrllimited=True, ctrlrange=[0.0, 1.0], lengthrange=[0.0, 0.0],
                      group=5)


DAMPING = {"hip_flexion": 20.0, "knee_angle": 15.0, "ankle_angle": 2.5, "mtp_angle": 1.0}
"""Damping beyond each limit (N m s/rad), about half of critical for the spring on the
segments it moves (thigh-shank-foot at the hip, shank-foot at the knee, foot, toes)."""


def damp_tendon_limits(spec: mujoco.MjSpec, damping: dict[str, float] | None = None) -> list[str]:
    """Turn the model's dead-band spring tendons ``limit_<joint>`` (fixed tendons on one
    joint) into damped passive limits with the same range and stiffness; the tendons stay,
    without stiffness.  Returns the joints changed."""
    damping = DAMPING if damping is None else damping
    done = []
    for t in spec.tendons:
        if not t.name.startswith(PREFIX):
            continue
        joint = t.name[len(PREFIX):]
        base = joint.rsplit("_", 1)[0]
        lo, hi = (float(v) for v in t.springlength)
        k = float(np.atleast_1d(t.stiffness)[0])
        if k <= 0:
            continue
        stiff = np.zeros_like(np.atleast_1d(t.stiffness), dtype=float)
        t.stiffness = stiff if np.ndim(t.stiffness) else 0.0
        t.name = "spring_" + joint  # the actuator takes the name
        add_limit(spec, joint, lo, hi, k, float(damping.get(base, 0.0)))
        done.append(joint)
    if not done:
        raise ModelError("the model has no 'limit_<joint>' spring tendons to damp")
    return done
