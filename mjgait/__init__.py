"""mjgait: predictive simulation of human movement with MuJoCo.

Data flows one way: ``model`` (MJCF + MjSpec edits) -> ``dynamics`` (batched rollouts
and sensitivities) -> ``ocp`` (multiple-shooting NLP, IPOPT) -> ``bilevel`` (CMA-ES over
cost weights) -> ``studies`` (the jobs and chapter studies) -> the ``mjgait`` command line.
"""

import os as _os

if "DISPLAY" not in _os.environ and "WAYLAND_DISPLAY" not in _os.environ:
    # Headless: MuJoCo picks its OpenGL platform when first imported; offscreen EGL is the
    # one that works without a display (mjgait render).  A user's own MUJOCO_GL wins.
    _os.environ.setdefault("MUJOCO_GL", "egl")

from .errors import ConfigError, MjgaitError, ModelError, ReferenceDataError
from .model import Model, load_gait, load_model

__version__ = "0.1.0"

__all__ = ["ConfigError", "MjgaitError", "Model", "ModelError", "ReferenceDataError",
           "load_gait", "load_model", "__version__"]
