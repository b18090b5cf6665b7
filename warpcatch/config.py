"""Physical constants and the paper's throw ranges, as typed dataclasses.

Every default is the paper's value (section IV-B) unless its comment says otherwise.
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np

from warpcatch.configs import Config, spec
from warpcatch.geometry import euler_xyz_to_quat

# --- rates -------------------------------------------------------------------------------
PHYSICS_DT = 0.002  # s; 500 Hz physics (ours; why: docs/architecture.md)
CONTROL_HZ = 50  # reaching, grasping, gating policies (paper III)
ESTIMATOR_HZ = 100  # object state predictor and pose quality network (paper III)
CONTROL_DECIMATION = round(1.0 / (CONTROL_HZ * PHYSICS_DT))  # physics steps per control step
ESTIMATOR_DECIMATION = round(1.0 / (ESTIMATOR_HZ * PHYSICS_DT))

# --- the object --------------------------------------------------------------------------
OBJECT_MASS = 0.3  # kg, every object (paper IV-B)
# Linear damping on the object's linear and angular velocity (paper III-A: Stokes drag).
# The paper ran PyBullet, whose default damping of 0.04 scales velocity by (1 - 0.04) per
# second; as a continuous rate that is -ln(0.96) = 0.0408 1/s. We use that rate for both.
LINEAR_DAMPING_RATE = -math.log(1.0 - 0.04)  # 1/s: dv/dt = g - rate * v
ANGULAR_DAMPING_RATE = -math.log(1.0 - 0.04)  # 1/s: dw/dt = -rate * w (about the principal axes)
GRAVITY = (0.0, 0.0, -9.81)


@dataclasses.dataclass(frozen=True)
class ThrowConfig(Config):
    """Throw ranges, centre ± half-width per axis (paper IV-B).

    The bounds are ours, so a config cannot throw from beyond the scene or faster than
    anything the paper considers by an order of magnitude.
    """

    pos_center: tuple = spec((2.75, -0.50, 0.80), lo=-10.0, hi=10.0, length=3, help="m")
    pos_half: tuple = spec((0.25, 0.10, 0.10), lo=0.0, hi=5.0, length=3)
    euler_center: tuple = spec((0.0, 0.0, 0.0), lo=-2 * math.pi, hi=2 * math.pi, length=3,
                               help="rad, extrinsic x-y-z (roll, pitch, yaw; the convention is ours)")
    euler_half: tuple = spec((math.pi / 4, math.pi, math.pi / 4), lo=0.0, hi=math.pi, length=3)
    linvel_center: tuple = spec((-4.5, 0.0, 3.0), lo=-50.0, hi=50.0, length=3, help="m/s")
    linvel_half: tuple = spec((0.5, 0.0, 0.5), lo=0.0, hi=20.0, length=3)
    angvel_center: tuple = spec((0.0, 0.0, 0.0), lo=-100.0, hi=100.0, length=3,
                                help="rad/s, world frame (the frame is ours)")
    angvel_half: tuple = spec((2.0, 10.0, 0.0), lo=0.0, hi=100.0, length=3)

    def sample(self, rng: np.random.Generator, n: int) -> dict[str, np.ndarray]:
        """Draw ``n`` throws uniformly in the ranges: pos, quat (w, x, y, z), linvel, angvel."""

        def u(c, h):
            c, h = np.asarray(c, float), np.asarray(h, float)
            return c + h * rng.uniform(-1.0, 1.0, size=(n, 3))

        pos = u(self.pos_center, self.pos_half)
        euler = u(self.euler_center, self.euler_half)
        lin = u(self.linvel_center, self.linvel_half)
        ang = u(self.angvel_center, self.angvel_half)
        return {"pos": pos, "quat": euler_xyz_to_quat(euler), "linvel": lin, "angvel": ang}

    def mean(self) -> dict[str, np.ndarray]:
        """The centre throw (what 'the paper's mean throw' means in tests and the demo)."""
        return {
            "pos": np.asarray([self.pos_center], float),
            "quat": euler_xyz_to_quat(np.asarray([self.euler_center], float)),
            "linvel": np.asarray([self.linvel_center], float),
            "angvel": np.asarray([self.angvel_center], float),
        }
