"""Socket loads of a transtibial prosthesis (seed ch. 5, Eq. 5.6): the pistoning force
along the shank and the sagittal (flexion) moment the residual limb transmits to the
socket, read from the socket's force and torque sensors (mjgait.variants.SOCKET_SENSORS)."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..errors import ConfigError
from ..variants import SOCKET_SENSORS
from .base import CostGrad, CostTerm, Residuals

SOCKET_COMPONENTS = {"pistoning": (SOCKET_SENSORS[0], 2), "flexion": (SOCKET_SENSORS[1], 1)}
"""Load -> (sensor, component in the socket frame): the force along the shank axis (z)
and the moment about the sagittal axis (y; the model's hinges turn about -y)."""


def socket_column(load: str, side: str = "r") -> str:
    """The signal column of a socket load ('pistoning' or 'flexion')."""
    if load not in SOCKET_COMPONENTS:
        raise ConfigError(f"unknown socket load '{load}'; known: {', '.join(SOCKET_COMPONENTS)}")
    sensor, axis = SOCKET_COMPONENTS[load]
    return f"{sensor}_{side}:{axis}"


@dataclass
class SocketLoad(CostTerm):
    """scale * (1/T) integral L^2 dt, L the socket's pistoning force (N) or flexion
    moment (N m) on ``side``.  Squared, so the sensors' sign convention does not matter."""

    load: str = "pistoning"
    side: str = "r"
    scale: float = 1e-5
    name: str = ""

    def __post_init__(self):
        socket_column(self.load, self.side)  # validates the load's name
        if not self.name:
            self.name = f"socket_{self.load}"

    def check(self, model):
        sensor = SOCKET_COMPONENTS[self.load][0] + f"_{self.side}"
        if sensor not in model.sensor_slices:
            raise ConfigError(f"cost term '{self.name}' needs a prosthetic socket: model '{model.name}' has no "
                              f"sensor '{sensor}' (use the amputee variant)")

    def columns(self, model, layout):
        return {"col": layout.index(socket_column(self.load, self.side))}

    def value_grad(self, traj):
        col = self.cols(traj)["col"]
        x = traj.samples[:, col]
        g = np.zeros_like(traj.samples)
        g[:, col] = 2.0 * self.scale / traj.K * x
        return self.scale * float(np.mean(x ** 2)), CostGrad(samples=g)

    def residuals(self, traj):
        K = traj.K
        col = self.cols(traj)["col"]
        return Residuals(np.arange(K)[:, None], np.full((K, 1), col), np.ones((K, 1)),
                         np.full(K, 2.0 * self.scale / K))
