"""Measurement errors of the wrist force/torque sensor and the joint encoders (ROS-free).

The plant node and the in-process runner both read the sensors through this model, once per
control period, so a run over DDS and one in-process see the same numbers for the same seed.
The wrist reading is built from the true wrench in the sensor frame (``ee``) in this order:

1. first-order low-pass of ``bandwidth`` [Hz] (the sensor's mechanical/electrical filter),
   discretized exactly for a zero-order-hold input over one period;
2. plus the bias: constant ``wrench_bias`` plus a random walk of ``bias_drift_std``
   [N/sqrt(s), N m/sqrt(s)] (temperature drift);
3. plus white noise of ``force_noise_std``/``torque_noise_std`` per axis;
4. quantized to ``force_resolution``/``torque_resolution`` and clipped at
   ``force_range``/``torque_range`` (0 = no quantization, no range);
5. delayed by ``delay_periods`` control periods (transport, bus, driver).

Encoders: white noise and resolution on the joint angles and rates. Every error is off by
default (the ideal sensor).
"""

from __future__ import annotations

from collections import deque
from dataclasses import dataclass, fields

import numpy as np
import pinocchio as pin

from .frames import twist_to_child
from .kernels import kernel


@kernel
def _quantize(x: float, step: float) -> float:
    """x rounded to a multiple of ``step`` (0 = as is)."""
    return step * np.round(x / step) if step > 0 else x


@kernel
def _encoder_reading(
    values: np.ndarray, noise_std: float, normals: np.ndarray, resolution: float
) -> np.ndarray:
    """values + noise_std normals, quantized to ``resolution``."""
    out = np.empty(len(values))
    for i in range(len(values)):
        out[i] = _quantize(values[i] + noise_std * normals[i], resolution)
    return out


@kernel
def _wrench_reading(
    filtered: np.ndarray,
    bias: np.ndarray,
    drift: np.ndarray,
    noise_std: np.ndarray,
    normals: np.ndarray,
    resolution: np.ndarray,
    limit: np.ndarray,
) -> np.ndarray:
    """Steps 2-4 of the module docstring per axis: filtered + bias + drift + noise_std
    normals, quantized to ``resolution``, clipped at +-``limit`` (as numpy.clip: NaN stays)."""
    out = np.empty(len(filtered))
    for i in range(len(filtered)):
        x = filtered[i] + bias[i] + drift[i] + noise_std[i] * normals[i]
        x = _quantize(x, resolution[i])
        if x < -limit[i]:
            x = -limit[i]
        elif x > limit[i]:
            x = limit[i]
        out[i] = x
    return out


@kernel
def _blend(keep: float, output: np.ndarray, value: np.ndarray) -> np.ndarray:
    """keep output + (1 - keep) value, element by element as numpy would (one call)."""
    return keep * output + (1.0 - keep) * value


class FirstOrderLowPass:
    """``y' = 2 pi f (u - y)`` sampled exactly for an input held over each period; the first
    sample passes through. ``bandwidth`` 0 = no filter. The sensor model, its replica in the
    controller and the inertia estimator all filter with this one discretization."""

    def __init__(self, bandwidth: float) -> None:
        self.bandwidth = float(bandwidth)
        self.output: np.ndarray | None = None
        self._keep = (None, 0.0)  # (period, its factor): the period rarely changes

    def reset(self) -> None:
        self.output = None

    def __call__(self, value: np.ndarray, period: float) -> np.ndarray:
        value = np.asarray(value, dtype=float)
        if self.bandwidth > 0 and period > 0 and self.output is not None:
            if self._keep[0] != period:
                self._keep = (period, np.exp(-2.0 * np.pi * self.bandwidth * period))
            self.output = _blend(self._keep[1], self.output, value)
        else:
            self.output = value.copy()
        return self.output

    @property
    def memory(self) -> np.ndarray:
        """What the next call carries over from this one: the output (empty without a
        filter), for the stability report's linearization."""
        if self.bandwidth <= 0 or self.output is None:
            return np.empty(0)
        return self.output.copy()

    def set_memory(self, values: np.ndarray) -> None:
        if self.bandwidth > 0:
            self.output = np.array(values, dtype=float) if len(values) else None


class DelayLine:
    """The value of ``periods`` calls ago (the oldest one until the line has filled)."""

    def __init__(self, periods: int) -> None:
        self.periods = int(periods)
        self._line: deque[np.ndarray] = deque()

    def reset(self) -> None:
        self._line.clear()

    def __call__(self, value: np.ndarray) -> np.ndarray:
        if self.periods == 0:
            return np.array(value, dtype=float)
        self._line.append(np.array(value, dtype=float))
        if len(self._line) > self.periods + 1:
            self._line.popleft()
        return self._line[0].copy()

    @property
    def memory(self) -> np.ndarray:
        """The last ``periods`` values, oldest first, the line padded with its oldest value
        as a call would see it (empty without a delay)."""
        if self.periods == 0 or not self._line:
            return np.empty(0)
        pad = [self._line[0]] * (self.periods + 1 - len(self._line))
        return np.concatenate((pad + list(self._line))[1:])

    def set_memory(self, values: np.ndarray) -> None:
        if self.periods == 0:
            return
        if len(values) == 0:
            self._line.clear()
            return
        parts = list(np.reshape(np.array(values, dtype=float), (self.periods, -1)))
        # a first entry that the next call drops, as after a full line
        self._line = deque([parts[0], *parts])


@dataclass
class SensorModel:
    """The wrist force/torque sensor and the joint encoders.

    Attributes:
        force_noise_std, torque_noise_std: white noise per axis [N, N m].
        wrench_bias: (6,) constant offset of the reading, sensor frame [N, N m].
        force_drift_std, torque_drift_std: random walk of the bias [N/sqrt(s), N m/sqrt(s)].
        bandwidth: cut-off of the first-order filter [Hz]; 0 = none.
        delay_periods: transport delay [control periods], >= 0.
        force_resolution, torque_resolution: quantization step [N, N m]; 0 = none.
        force_range, torque_range: saturation [N, N m]; 0 = none.
        joint_position_noise_std, joint_velocity_noise_std: [rad, rad/s].
        joint_position_resolution, joint_velocity_resolution: [rad, rad/s]; 0 = none.
        base_attitude_noise_std: white noise of the base attitude per axis, a rotation in
            base axes (star tracker class) [rad].
        base_rate_noise_std, base_rate_bias: white noise per axis and (3,) constant bias of
            the base's angular velocity, base axes (gyro class) [rad/s].
        base_position_noise_std, base_velocity_noise_std: white noise per axis of the base
            origin's position and velocity, world axes (relative navigation) [m, m/s].
        dead: the wrist reads its bias and nothing else, its tare value: no load reaches the
            controller (a control for studies; the noise is drawn all the same, so the
            other sensors read as in a live run).
        seed: seed of the generator, for reproducible runs.
    """

    force_noise_std: float = 0.0
    torque_noise_std: float = 0.0
    wrench_bias: tuple[float, ...] = (0.0,) * 6
    force_drift_std: float = 0.0
    torque_drift_std: float = 0.0
    bandwidth: float = 0.0
    delay_periods: int = 0
    force_resolution: float = 0.0
    torque_resolution: float = 0.0
    force_range: float = 0.0
    torque_range: float = 0.0
    joint_position_noise_std: float = 0.0
    joint_velocity_noise_std: float = 0.0
    joint_position_resolution: float = 0.0
    joint_velocity_resolution: float = 0.0
    base_attitude_noise_std: float = 0.0
    base_rate_noise_std: float = 0.0
    base_rate_bias: tuple[float, ...] = (0.0,) * 3
    base_position_noise_std: float = 0.0
    base_velocity_noise_std: float = 0.0
    dead: bool = False
    seed: int = 0

    def __post_init__(self) -> None:
        for name, value in vars(self).items():
            if name in ("wrench_bias", "base_rate_bias", "seed", "delay_periods", "dead"):
                continue
            if not (np.isfinite(value) and value >= 0):
                raise ValueError(f"SensorModel.{name} must be finite and >= 0, got {value!r}")
        if len(self.wrench_bias) != 6 or not np.all(np.isfinite(self.wrench_bias)):
            raise ValueError(
                f"SensorModel.wrench_bias must be 6 finite values, got {self.wrench_bias!r}"
            )
        if len(self.base_rate_bias) != 3 or not np.all(np.isfinite(self.base_rate_bias)):
            raise ValueError(
                f"SensorModel.base_rate_bias must be 3 finite values, got {self.base_rate_bias!r}"
            )
        if int(self.delay_periods) != self.delay_periods or self.delay_periods < 0:
            raise ValueError(
                "SensorModel.delay_periods must be a whole number >= 0, got "
                f"{self.delay_periods!r}"
            )
        self.reset()

    @property
    def ideal(self) -> bool:
        """No error at all: the reading is the true wrench, the encoders exact."""
        return all(
            np.all(np.asarray(getattr(self, f.name)) == f.default)
            for f in fields(self)
            if f.name != "seed"
        )

    def reset(self) -> None:
        """Back to the start: the generator re-seeded, filter, drift and delay line empty."""
        self._rng = np.random.default_rng(self.seed)
        self._filter = FirstOrderLowPass(self.bandwidth)
        self._drift = np.zeros(6)
        self._line = DelayLine(self.delay_periods)
        # per axis (force x3, torque x3), once
        per_axis = {
            "noise": (self.force_noise_std, self.torque_noise_std),
            "drift": (self.force_drift_std, self.torque_drift_std),
            "resolution": (self.force_resolution, self.torque_resolution),
            "range": (self.force_range, self.torque_range),
        }
        self._axes = {name: np.repeat(pair, 3).astype(float) for name, pair in per_axis.items()}
        self._range = np.where(self._axes["range"] > 0, self._axes["range"], np.inf)
        self._bias = np.asarray(self.wrench_bias, dtype=float)
        self._drifts = bool(self._axes["drift"].any())
        self._encoders = tuple(
            (float(std), float(step))
            for std, step in (
                (self.joint_position_noise_std, self.joint_position_resolution),
                (self.joint_velocity_noise_std, self.joint_velocity_resolution),
            )
        )
        self._navigation = np.repeat(
            [
                self.base_attitude_noise_std,
                self.base_rate_noise_std,
                self.base_position_noise_std,
                self.base_velocity_noise_std,
            ],
            3,
        ).astype(float)
        self._rate_bias = np.asarray(self.base_rate_bias, dtype=float)
        self._navigates = bool(self._navigation.any() or self._rate_bias.any())

    def wrench(self, true_wrench: np.ndarray, period: float = 0.0) -> np.ndarray:
        """The reading for this control period of length ``period`` [s] from the true
        wrench on the end-effector, sensor frame (force, torque about its origin)."""
        axes = self._axes
        filtered = self._filter(true_wrench, period)
        if period > 0 and self._drifts:
            self._drift = self._drift + np.sqrt(period) * axes["drift"] * (
                self._rng.standard_normal(6)
            )
        # the noise is drawn even when it is zero, so the encoders' draws keep their place
        normals = self._rng.standard_normal(6)
        if self.dead:
            return self._bias.copy()
        return self._line(
            _wrench_reading(
                filtered,
                self._bias,
                self._drift,
                axes["noise"],
                normals,
                axes["resolution"],
                self._range,
            )
        )

    @property
    def memory(self) -> np.ndarray:
        """The filter's and the delay line's state (the drift is an input, not a state)."""
        return np.concatenate([self._filter.memory, self._line.memory])

    def set_memory(self, values: np.ndarray) -> None:
        size = 6 if self.bandwidth > 0 else 0
        self._filter.set_memory(values[:size])
        self._line.set_memory(values[size:])

    def joints(
        self, positions: np.ndarray, velocities: np.ndarray
    ) -> tuple[np.ndarray, np.ndarray]:
        n, rng = len(positions), self._rng
        (position_std, position_step), (velocity_std, velocity_step) = self._encoders
        return (
            _encoder_reading(
                np.asarray(positions, dtype=float),
                position_std,
                rng.standard_normal(n),
                position_step,
            ),
            _encoder_reading(
                np.asarray(velocities, dtype=float),
                velocity_std,
                rng.standard_normal(n),
                velocity_step,
            ),
        )

    def base(
        self, position: np.ndarray, orientation: np.ndarray, twist: np.ndarray
    ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """The base's navigation solution from the true state (position and quaternion
        (x, y, z, w) in ``world``, twist in ``world``): position, quaternion and the twist
        in the base's own axes (as an odometry carries it, REP 105). Its twelve normals are
        drawn every period, zero or not, so that the wrist's keep their place."""
        normals = self._rng.standard_normal(12) * self._navigation
        if not self._navigates:
            return position, orientation, twist_to_child(orientation, twist)
        attitude, rate, offset, velocity = normals.reshape(4, 3)
        true = pin.Quaternion(np.asarray(orientation, dtype=float))
        measured = (true * pin.Quaternion(pin.exp3(attitude))).normalized().coeffs().copy()
        measured_twist = np.concatenate(
            [twist[:3] + velocity, twist[3:] + true.toRotationMatrix() @ (self._rate_bias + rate)]
        )
        return position + offset, measured, twist_to_child(measured, measured_twist)
