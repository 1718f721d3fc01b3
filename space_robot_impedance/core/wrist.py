"""The controller's side of the wrist force/torque sensor (docs/design.md, "Wrist sensor").

* :class:`WristTare`: the sensor's zero, the mean reading while nothing is grasped (the
  pre-contact phase, or on request), as practice on real arms does.
* :class:`WrenchPredictor`: the causal-sensor remedy's wrench, ``F_used = F_hat(tau) + c``.
  ``F_hat(tau) = F_hat0 + W_hat tau`` is the wrench the estimated grasped body exerts under
  the torque being computed (from the inertia estimate and eq (4), no sensor); ``c`` is
  the slow part of what the sensor says the model misses: ``c = L (m - H D F_hat(tau_held))``
  with m the tared reading, H and D the sensor's low-pass and delay as the controller knows
  them (``wrist_sensor.*``), L a low-pass of ``wrench_correction_bandwidth`` (0 = no
  correction: the sensor only tares and feeds the estimate).

  Why not the reading itself: with force feedback the closed loop reads
  ``Lambda_d x_tilde_ddot + D_d x_tilde_dot + K_d x_tilde = Lambda_d G (F_e - F_used)``,
  so a reading error delta acts on the impedance as ``Lambda_d G delta``: Lambda_d against
  the arm's own inertia at the end-effector (G^-1), about 6000 for the wrist torque with
  Table III's gains. The sensor's noise and its drift after the tare then move the
  end-effector by centimetres; L keeps them out of the torque above its bandwidth.
"""

from __future__ import annotations

import numpy as np

from .sensor import DelayLine, FirstOrderLowPass


class WristTare:
    """The wrist sensor's zero [sensor frame]: the mean of the unloaded readings added."""

    def __init__(self) -> None:
        self.reset()

    def reset(self) -> None:
        self.offset = np.zeros(6)
        self.samples = 0

    def add(self, reading: np.ndarray) -> None:
        """One reading taken with nothing on the sensor (running mean)."""
        reading = np.asarray(reading, dtype=float)
        if reading.shape != (6,) or not np.all(np.isfinite(reading)):
            raise ValueError(f"tare: reading {reading!r} must be 6 finite numbers")
        self.samples += 1
        self.offset = self.offset + (reading - self.offset) / self.samples

    @property
    def done(self) -> bool:
        return self.samples > 0


class WrenchPredictor:
    """``c = L (m - H D p)``: the correction of the model wrench by the reading (sensor frame).

    Args:
        sensor_bandwidth, sensor_delay_periods: the wrist sensor's low-pass [Hz] and delay
            [control periods] (its datasheet; 0 = none).
        correction_bandwidth: [Hz] of L; 0 = no correction (c = 0); a value far above the
            control rate passes the reading as it is.
    """

    def __init__(
        self, sensor_bandwidth: float, sensor_delay_periods: int, correction_bandwidth: float
    ) -> None:
        self._sensor = (FirstOrderLowPass(sensor_bandwidth), DelayLine(sensor_delay_periods))
        self.correction_bandwidth = float(correction_bandwidth)
        self._filter = FirstOrderLowPass(correction_bandwidth)

    def reset(self) -> None:
        for stage in (*self._sensor, self._filter):
            stage.reset()

    @property
    def memory(self) -> np.ndarray:
        """The replica's filter and delay line and L's output, after a first correction
        (empty before it, or when there is no correction); ``set_memory`` takes it back."""
        if self.correction_bandwidth == 0:
            return np.empty(0)
        return np.concatenate([stage.memory for stage in (*self._sensor, self._filter)])

    def set_memory(self, values: np.ndarray) -> None:
        if self.correction_bandwidth == 0:
            return
        low_pass, delay = self._sensor
        sizes = (6 if low_pass.bandwidth > 0 else 0, 6 * delay.periods)
        low_pass.set_memory(values[: sizes[0]])
        delay.set_memory(values[sizes[0] : sizes[0] + sizes[1]])
        self._filter.set_memory(values[sizes[0] + sizes[1] :])

    def correction(self, reading: np.ndarray, predicted: np.ndarray, period: float) -> np.ndarray:
        """c from the tared reading and ``predicted`` = F_hat(tau_held), the model's wrench
        under the torque the reading was taken with, both in the sensor frame."""
        if self.correction_bandwidth == 0:
            return np.zeros(6)
        low_pass, delay = self._sensor
        expected = delay(low_pass(predicted, period))
        return self._filter(np.asarray(reading, dtype=float) - expected, period).copy()
