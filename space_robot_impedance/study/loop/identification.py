"""How far the identified body is from the truth: what a study reports of the estimate
(``GraspedInertiaEstimator``) against the simulated target, which only a study knows."""

from __future__ import annotations

from dataclasses import asdict, dataclass

import numpy as np
import pinocchio as pin

#: the goals the identification is held to (docs/design.md, "Identification")
MASS_GOAL, COM_GOAL, MOMENT_GOAL = 0.05, 0.02, 0.10


@dataclass(frozen=True)
class IdentificationError:
    """The estimate against the truth.

    Attributes:
        mass: the estimate's mass [kg]; ``mass_error`` relative to the truth's.
        com_error: distance of the centre of mass from the truth's [m].
        moment_errors: (3,) relative errors of the principal moments about the centre of
            mass, each sorted ascending.
        nees: normalized estimation error squared of the ten dynamic parameters (chi-square
            with 10 degrees of freedom when the covariance is consistent); NaN without one.
    """

    mass: float
    mass_error: float
    com_error: float
    moment_errors: tuple[float, float, float]
    nees: float

    @property
    def within_goals(self) -> bool:
        return bool(
            abs(self.mass_error) <= MASS_GOAL
            and self.com_error <= COM_GOAL
            and max(abs(e) for e in self.moment_errors) <= MOMENT_GOAL
        )

    def as_dict(self) -> dict:
        return {**asdict(self), "moment_errors": list(self.moment_errors)}


def identification_error(
    parameters: np.ndarray, covariance: np.ndarray | None, truth: pin.Inertia
) -> IdentificationError:
    """The error of the dynamic parameters ``parameters`` (about the ee origin, ee axes),
    with their (10, 10) ``covariance`` if known, against the true body ``truth`` (ee)."""
    estimate = pin.Inertia.FromDynamicParameters(np.asarray(parameters, dtype=float))
    moments = np.linalg.eigvalsh(estimate.inertia)
    true_moments = np.linalg.eigvalsh(truth.inertia)
    error = np.asarray(parameters, dtype=float) - truth.toDynamicParameters()
    nees = np.nan if covariance is None else float(error @ np.linalg.solve(covariance, error))
    return IdentificationError(
        mass=float(estimate.mass),
        mass_error=float(estimate.mass / truth.mass - 1),
        com_error=float(np.linalg.norm(estimate.lever - truth.lever)),
        moment_errors=tuple(float(x) for x in moments / true_moments - 1),
        nees=nees,
    )
