"""Cost terms: small composable objects, combined as J = sum_i w_i J_i.

``base`` has the frame (Trajectory, CostGrad, Residuals, CostTerm, WeightedCost); the
terms live by kind in ``effort``, ``stability``, ``metabolic``, ``tracking`` and
``regularisers``; ``library`` has the seed's named cost functions and their registry.
"""

from .base import CostGrad, CostTerm, Residuals, Trajectory, WeightedCost, check_weights, muscle_weight_vector
from .effort import (
    HAM_WEIGHT,
    MUSCLE_WEIGHT_GROUPS,
    Effort,
    MuscleMeanEffort,
    ScaleFreeEffort,
    SquaredActivation,
    Stress,
    group_weights,
)
from .library import (
    COSTS,
    SEED_J4_EXPONENT,
    SEED_J5_WEIGHTS,
    SEED_J6_WEIGHTS,
    SEED_J7_WEIGHTS,
    SEED_J8_WEIGHTS,
    SEED_J9_WEIGHTS,
    SEED_J10_WEIGHTS,
    SEED_J11_WEIGHTS,
    SEED_J12_WEIGHTS,
    SEED_J13_WEIGHTS,
    SEED_JA4_WEIGHTS,
    SEED_JA5_WEIGHTS,
    CostSpec,
    cost_spec,
    j1,
    j2,
    j3,
    j4,
    j4n,
    j5,
    j6,
    j7,
    j8,
    j9,
    j10,
    j11,
    j12,
    j13,
    ja4,
    ja5,
    make_cost,
)
from .metabolic import Metabolic
from .regularisers import ControlChange, DeviceControl, SwingContact, smooth_step
from .socket import SocketLoad, SocketOverload, socket_column
from .stability import BaseOfSupport, ComJerk, GrfRate, smooth_max
from .tracking import AngleTracking, Track

__all__ = [
    "COSTS", "HAM_WEIGHT", "MUSCLE_WEIGHT_GROUPS", "SEED_J4_EXPONENT", "SEED_J5_WEIGHTS", "SEED_J6_WEIGHTS",
    "SEED_J7_WEIGHTS", "SEED_J8_WEIGHTS", "SEED_J9_WEIGHTS", "SEED_J10_WEIGHTS", "SEED_J11_WEIGHTS",
    "SEED_J12_WEIGHTS", "SEED_J13_WEIGHTS", "SEED_JA4_WEIGHTS", "SEED_JA5_WEIGHTS", "AngleTracking", "BaseOfSupport", "ComJerk", "ControlChange",
    "CostGrad", "CostSpec", "CostTerm", "DeviceControl", "Effort", "GrfRate", "Metabolic", "MuscleMeanEffort",
    "Residuals", "ScaleFreeEffort", "SocketLoad", "SocketOverload", "SquaredActivation", "Stress", "SwingContact", "Track", "Trajectory", "WeightedCost",
    "check_weights", "cost_spec", "group_weights", "j1", "j2", "j3", "j4", "j4n", "j5", "j6", "j7", "j8", "j9", "j10",
    "j11", "j12", "j13", "ja4", "ja5", "make_cost", "socket_column", "muscle_weight_vector", "smooth_max", "smooth_step",
]
