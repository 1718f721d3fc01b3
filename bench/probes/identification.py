"""What can the conservation of momentum identify of the grasped body, from what a chaser
measures?

    python bench/probes/identification.py [--duration 20] [--seed 1] [--sim KEY=VALUE ...]

Runs recommended/case1 with the realistic profile in-process (the nodes' sessions) and, over
windows of 0.5 s, collects the momentum relation the free-floating compound obeys: the
chaser's momentum about the end-effector (eq 7, from the measured state and the chaser's own
model) plus the grasped body's, ``Y_h(v_ee) pi`` rotated to world axes, equals the constant
total momentum (h0: linear L, angular about the world origin H_O) moved to the end-effector,
``(L, H_O - p_ee x L)``. It is linear in (h0, pi), velocities only, no acceleration and no
wrist sensor. It then fits the ten inertial parameters pi = (m, m c, I_o) in ``ee`` by least
squares and by instrumental variables (each window's regressor instrumented by the previous
window's, whose encoder noise is independent of it), and prints the Cramér-Rao bound of the
window-averaged data at the true trajectory. Nothing in the fit uses the true target; the
truth is printed beside it.
"""

from __future__ import annotations

import argparse

import numpy as np

from space_robot_impedance import Scenario, scenario_files
from space_robot_impedance.session.controller import ControllerSession
from space_robot_impedance.session.simulator import SimulatorSession

WINDOW = 500  # control periods a window


def skew(x: np.ndarray) -> np.ndarray:
    return np.array([[0.0, -x[2], x[1]], [x[2], 0.0, -x[0]], [-x[1], x[0], 0.0]])


def momentum_regressor(twist: np.ndarray) -> np.ndarray:
    """(6, 10) Y_h with ``h = Y_h(v) pi``: a rigid body's spatial momentum about its frame's
    origin, in the frame's axes, at the frame's twist v = (linear, angular), for Pinocchio's
    dynamic parameters pi = (m, m c, Ixx, Ixy, Iyy, Ixz, Iyz, Izz) about that origin."""
    linear, angular = twist[:3], twist[3:]
    wx, wy, wz = angular
    Y = np.zeros((6, 10))
    Y[:3, 0] = linear
    Y[:3, 1:4] = skew(angular)  # omega x (m c)
    Y[3:, 1:4] = -skew(linear)  # (m c) x v
    Y[3:, 4:] = [[wx, wy, 0, wz, 0, 0], [0, wx, wy, 0, wz, 0], [0, 0, 0, wx, wy, wz]]
    return Y


def momentum_terms(inverted) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(z, A, C) of ``z = C h0 - A pi`` at one state of the inverted chain."""
    R, p = inverted.R_world_ee, inverted.ee_placement[:3, 3]
    X = np.zeros((6, 6))
    X[:3, :3] = X[3:, 3:] = R
    twist_ee = np.concatenate([R.T @ inverted.x_e_dot[:3], R.T @ inverted.x_e_dot[3:]])
    C = np.eye(6)
    C[3:, :3] = -skew(p)
    return inverted.momentum, X @ momentum_regressor(twist_ee), C


def windows(samples: list) -> np.ndarray:
    x = np.array(samples)
    n = len(x) // WINDOW * WINDOW
    return x[:n].reshape(-1, WINDOW, *x.shape[1:]).mean(axis=1)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--duration", type=float, default=20.0, help="from the contact [s]")
    parser.add_argument("--seed", type=int, default=1, help="the sensor model's noise seed")
    parser.add_argument(
        "--sim", nargs="*", default=[], metavar="KEY=VALUE", help="simulator overrides (YAML)"
    )
    args = parser.parse_args()
    import yaml

    overrides = {"sensor.seed": args.seed}
    overrides.update({k: yaml.safe_load(v) for k, v in (kv.split("=", 1) for kv in args.sim)})
    scenario = Scenario.from_files(
        scenario_files("recommended", "case1", "realistic"), {}, overrides
    )
    contact = scenario.sim.values["grasp.contact_time"]
    simulator = SimulatorSession(scenario.plant, 1e-3, contact, scenario.sim.sensor)
    session = ControllerSession(scenario.controller, scenario.plan, contact, 1e-3)
    measured, true = [], []
    steps = simulator.contact_steps + int(round(args.duration * 1e3))
    while simulator.step_index < steps:
        reading, _ = simulator.measure()
        answer = session.step(
            simulator.sim_ns, reading.measured, reading.wrench, simulator.held_tau
        )
        if answer.out is not None:
            measured.append(momentum_terms(answer.out.law.inverted))
            law = scenario.controller.law(reading.state, answer.reference)
            true.append(momentum_terms(law.inverted))
        simulator.advance(answer.tau)
    z, A, C = (windows([m[i] for m in measured]) for i in range(3))
    z_true, A_true = (windows([t[i] for t in true]) for i in range(2))
    M = [np.hstack([c, -a]) for c, a in zip(C, A, strict=True)]
    truth = scenario.sim.target.inertia_in_ee().toDynamicParameters()
    # the windows' measurement error at the true parameters: the data's noise
    noise = (z + A @ truth) - (z_true + A_true @ truth)
    std = noise.std(axis=0)
    M_true = np.concatenate([np.hstack([c, -a]) for c, a in zip(C, A_true, strict=True)])
    information = M_true.T @ (np.tile(1 / std**2, len(C))[:, None] * M_true)
    bound = np.sqrt(np.diag(np.linalg.inv(information)))[6:]
    least_squares = np.linalg.lstsq(np.concatenate(M), np.concatenate(z), rcond=None)[0][6:]
    instruments, regressors = np.concatenate(M[:-1]), np.concatenate(M[1:])
    iv = np.linalg.lstsq(
        instruments.T @ regressors, instruments.T @ np.concatenate(z[1:]), rcond=None
    )[0][6:]

    def row(name: str, pi: np.ndarray) -> str:
        c = pi[1:4] / pi[0]
        return (
            f"| {name} | {pi[0]:.1f} | {c[0]:.3f}, {c[1]:.3f}, {c[2]:.3f} | "
            f"{pi[4]:.1f}, {pi[6]:.1f}, {pi[9]:.1f} |"
        )

    print(
        f"recommended/case1, realistic, seed {args.seed}, {args.duration:g} s, "
        f"{len(C)} windows of {WINDOW} periods; window noise std {np.round(std, 4).tolist()}"
    )
    print("| fit | mass [kg] | centre of mass in ee [m] | Ixx, Iyy, Izz about ee [kg m^2] |")
    print("|---|---:|---:|---:|")
    print(row("truth", truth))
    print(row("least squares", least_squares))
    print(row("instrumental variables", iv))
    print(
        f"Cramer-Rao std: mass {bound[0]:.2f} kg, m c {np.round(bound[1:4], 2).tolist()} "
        f"kg m, I {np.round(bound[[4, 6, 9]], 2).tolist()} kg m^2"
    )


if __name__ == "__main__":
    main()
