"""Measurement errors of the wrist force/torque sensor and the joint encoders (ROS-free).

The plant node and the in-process runner both read the sensor through this model, so a
run over DDS and one in-process see the same numbers for the same seed.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np


@dataclass
class SensorModel:
    """Optional measurement errors, all off by default.

    Attributes:
        force_noise_std, torque_noise_std: white noise on the wrist wrench [N, N m].
        wrench_bias: (6,) constant offset of the wrist wrench, sensor frame.
        joint_position_noise_std, joint_velocity_noise_std: [rad, rad/s].
        seed: seed of the noise generator, for reproducible runs.
    """

    force_noise_std: float = 0.0
    torque_noise_std: float = 0.0
    wrench_bias: tuple[float, ...] = (0.0,) * 6
    joint_position_noise_std: float = 0.0
    joint_velocity_noise_std: float = 0.0
    seed: int = 0

    def __post_init__(self) -> None:
        for name in (
            "force_noise_std",
            "torque_noise_std",
            "joint_position_noise_std",
            "joint_velocity_noise_std",
        ):
            value = getattr(self, name)
            if not (np.isfinite(value) and value >= 0):
                raise ValueError(f"SensorModel.{name} must be finite and >= 0, got {value!r}")
        if len(self.wrench_bias) != 6 or not np.all(np.isfinite(self.wrench_bias)):
            raise ValueError(
                f"SensorModel.wrench_bias must be 6 finite values, got {self.wrench_bias!r}"
            )
        self.reset()

    def reset(self) -> None:
        self._rng = np.random.default_rng(self.seed)

    def wrench(self, wrench: np.ndarray) -> np.ndarray:
        noise = np.r_[
            self.force_noise_std * self._rng.standard_normal(3),
            self.torque_noise_std * self._rng.standard_normal(3),
        ]
        return wrench + np.asarray(self.wrench_bias) + noise

    def joints(
        self, positions: np.ndarray, velocities: np.ndarray
    ) -> tuple[np.ndarray, np.ndarray]:
        n = len(positions)
        return (
            positions + self.joint_position_noise_std * self._rng.standard_normal(n),
            velocities + self.joint_velocity_noise_std * self._rng.standard_normal(n),
        )
