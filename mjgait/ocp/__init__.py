"""Optimal control: problem statement, multiple-shooting transcription, IPOPT, Solution."""

from .problem import Guess, NodeBounds, Periodicity, Problem, SignalBound, default_state_scale, substeps_for
from .solution import Solution
from .solver import DEFAULT_OPTIONS, PROFILES, WARM_OPTIONS, options, solve
from .transcription import MultipleShooting

__all__ = ["DEFAULT_OPTIONS", "PROFILES", "WARM_OPTIONS", "Guess", "MultipleShooting", "NodeBounds", "Periodicity",
           "Problem", "SignalBound", "Solution", "default_state_scale", "options", "solve", "substeps_for"]
