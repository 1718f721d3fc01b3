"""The paper's §IV: inverted chain (1)-(4) and forward chain (5)-(11) are the same dynamics.

Random states have non-zero base twist and joint rates, so the total momentum is non-zero.
"""

from __future__ import annotations

import numpy as np
import pinocchio as pin
import pytest
import urdf_samples
from helpers import assert_rel_close, random_state

from space_robot_impedance.core.dynamics import forward_chain, inverted_chain
from space_robot_impedance.core.frames import twist_transform
from space_robot_impedance.core.model import FreeFloatingRobot

N_STATES = 100
RTOL = 1e-9


def _states(robot, seed=0, n=N_STATES):
    rng = np.random.default_rng(seed)
    return [
        (
            random_state(rng, robot.n_joints),
            rng.normal(size=robot.n_joints) * 20,
            rng.normal(size=6) * 20,
        )
        for _ in range(n)
    ]


@pytest.fixture(scope="module")
def skewed(tmp_path_factory):
    return FreeFloatingRobot.from_urdf(
        urdf_samples.write(tmp_path_factory.mktemp("urdf"), urdf_samples.skewed_arm())
    )


@pytest.mark.parametrize("which", ["chaser", "skewed"])
def test_equalities_12_to_15_and_4_equals_11(which, robot, skewed):
    robot = robot if which == "chaser" else skewed
    for state, tau, F_e in _states(robot):
        inv, fwd = inverted_chain(robot, state), forward_chain(robot, state)
        assert np.linalg.norm(fwd.momentum_about_ee) > 1.0
        assert_rel_close(inv.H_e, fwd.Lambda_b, RTOL, "(12) H_e = Lambda_b")
        assert_rel_close(inv.Hm_hat, fwd.Hm_star, RTOL, "(13) Hm_hat = Hm_star")
        assert_rel_close(
            inv.generalized_jacobian, fwd.Jm_star, RTOL, "(14) -H_e^-1 H_em = Jm_star"
        )
        # (15): -H_e^-1 c_e is the drift of (9), i.e. mu without its first term
        drift = fwd.mu + fwd.Jm_star @ np.linalg.solve(fwd.Hm_star, fwd.cm_star)
        assert_rel_close(-np.linalg.solve(inv.H_e, inv.c_e), drift, RTOL, "(15)")
        assert_rel_close(
            inv.ee_acceleration(tau, F_e), fwd.ee_acceleration(tau, F_e), RTOL, "(4) = (11)"
        )
        assert_rel_close(
            inv.G,
            np.linalg.inv(fwd.Lambda) + np.linalg.inv(fwd.Lambda_b),
            RTOL,
            "coefficient of F_e in (4) and (11)",
        )
        assert_rel_close(
            inv.joint_acceleration(tau, F_e), fwd.joint_acceleration(tau, F_e), RTOL, "(2) = (5)"
        )


def _aba_accelerations(robot, state, tau, F_e):
    """Ground truth: Pinocchio's ABA on the forward model, F_e applied at the ee origin."""
    model, data = robot.model, robot.data
    q, v = robot.q_forward(state), robot.v_forward(state)
    pin.framesForwardKinematics(model, data, q)
    joint = model.frames[robot.ee_frame_id].parentJoint
    wrench_world_at_ee = pin.Force(F_e[:3], F_e[3:])
    ee_world_aligned = pin.SE3(np.eye(3), data.oMf[robot.ee_frame_id].translation)
    fext = [pin.Force.Zero() for _ in range(model.njoints)]
    fext[joint] = data.oMi[joint].actInv(ee_world_aligned.act(wrench_world_at_ee))
    a = pin.aba(model, data, q, v, np.r_[np.zeros(6), tau], fext)
    pin.forwardKinematics(model, data, q, v, a)
    x_e_ddot = pin.getFrameClassicalAcceleration(
        model, data, robot.ee_frame_id, pin.LOCAL_WORLD_ALIGNED
    ).vector
    return x_e_ddot, a[6:]


def test_inverted_chain_against_pinocchio_forward_dynamics(robot):
    for state, tau, F_e in _states(robot, seed=3, n=30):
        x_e_ddot, phi_ddot = _aba_accelerations(robot, state, tau, F_e)
        inv = inverted_chain(robot, state)
        assert_rel_close(inv.ee_acceleration(tau, F_e), x_e_ddot, RTOL, "(4) vs ABA")
        assert_rel_close(inv.joint_acceleration(tau, F_e), phi_ddot, RTOL, "(2) vs ABA")


def test_inverted_chain_is_a_change_of_coordinates_of_the_forward_model(robot):
    """With S: (x_b_dot, phi_dot) -> (x_e_dot, phi_dot), M_inv = S^-T M_fwd S^-1 and
    c_inv = S^-T (c_fwd - M_fwd S^-1 [J_dot q_dot; 0])."""
    n = robot.n_joints
    for state, _, _ in _states(robot, seed=4, n=30):
        fwd, inv = forward_chain(robot, state), inverted_chain(robot, state)
        M_fwd = np.block([[fwd.H_b, fwd.H_bm], [fwd.H_bm.T, fwd.H_m]])
        c_fwd = np.r_[fwd.c_b, fwd.c_m]
        S = np.eye(6 + n)
        S[:6, :6], S[:6, 6:] = fwd.J_b, fwd.J_m
        S_inv = np.linalg.inv(S)
        q, v = robot.q_forward(state), robot.v_forward(state)
        pin.forwardKinematics(
            robot.model, robot.data, q, v, np.r_[-np.cross(v[3:6], v[:3]), np.zeros(3 + n)]
        )
        pin.updateFramePlacements(robot.model, robot.data)
        J_dot_q_dot = pin.getFrameClassicalAcceleration(
            robot.model, robot.data, robot.ee_frame_id, pin.LOCAL_WORLD_ALIGNED
        ).vector
        M_inv = np.block([[inv.H_e, inv.H_em], [inv.H_em.T, inv.H_m]])
        assert_rel_close(M_inv, S_inv.T @ M_fwd @ S_inv, RTOL, "mass matrix")
        c_expected = S_inv.T @ (c_fwd - M_fwd @ S_inv @ np.r_[J_dot_q_dot, np.zeros(n)])
        assert_rel_close(np.r_[inv.c_e, inv.c_m], c_expected, RTOL, "bias")


def test_momentum_6_7_and_transformation_8(robot):
    for state, _, _ in _states(robot, seed=5, n=30):
        fwd, inv = forward_chain(robot, state), inverted_chain(robot, state)
        q, v = robot.q_forward(state), robot.v_forward(state)
        h_com = pin.computeCentroidalMomentum(robot.model, robot.data, q, v)
        com = robot.data.com[0]
        P = h_com.linear
        p_e = robot.ee_placement(state).translation
        L_base = h_com.angular + np.cross(com - state.base_position, P)
        L_ee = h_com.angular + np.cross(com - p_e, P)
        assert_rel_close(fwd.momentum_about_base, np.r_[P, L_base], RTOL, "(6)")
        assert_rel_close(inv.momentum, np.r_[P, L_ee], RTOL, "(7)")
        assert_rel_close(fwd.J_b.T @ inv.momentum, fwd.momentum_about_base, RTOL, "(8)")
        assert_rel_close(fwd.x_e_dot, robot.ee_twist(state), RTOL, "(9)")
        assert inv.ee_pose.isApprox(robot.ee_placement(state), 1e-12)
        # the inverted chain's base generalized Jacobian, the mirror image of (9)
        J_e = twist_transform(state.base_position - p_e)
        assert_rel_close(
            inv.Jm_hat @ state.joint_velocities + J_e @ np.linalg.solve(inv.H_e, inv.momentum),
            state.base_twist,
            RTOL,
            "base twist from Jm_hat",
        )


def _config_dependent(robot, state, h):
    """Jm_star and Lambda_b^-1 after moving the configuration for time h at constant velocity."""
    q = pin.integrate(robot.model, robot.q_forward(state), h * robot.v_forward(state))
    moved = robot.state_from_forward(q, robot.v_forward(state))
    moved.base_twist = state.base_twist  # the *world* twist is held constant
    fwd = forward_chain(robot, moved)
    return fwd.Jm_star, np.linalg.inv(fwd.Lambda_b)


def test_eq_10_needs_the_moving_point_term(robot):
    """Differentiating (9) by finite differences: the drift is Jm_star_dot phi_dot +
    d/dt(Lambda_b^-1) [P; L] + Lambda_b^-1 [0; -v_e x P]. The last term is absent from the
    paper's (10); it vanishes at P = 0 only."""
    h = 1e-6
    for state, _, _ in _states(robot, seed=6, n=10):
        fwd = forward_chain(robot, state)
        # constant world-frame base twist: the base moves with R(t) but v_b, w_b fixed
        q_plus = pin.integrate(robot.model, robot.q_forward(state), h * robot.v_forward(state))
        q_minus = pin.integrate(robot.model, robot.q_forward(state), -h * robot.v_forward(state))
        plus, minus = (
            robot.state_from_forward(q, np.zeros(robot.model.nv)) for q in (q_plus, q_minus)
        )
        for moved in (plus, minus):
            moved.base_twist, moved.joint_velocities = state.base_twist, state.joint_velocities
        f_plus, f_minus = forward_chain(robot, plus), forward_chain(robot, minus)
        Jm_star_dot = (f_plus.Jm_star - f_minus.Jm_star) / (2 * h)
        Lambda_b_inv_dot = (np.linalg.inv(f_plus.Lambda_b) - np.linalg.inv(f_minus.Lambda_b)) / (
            2 * h
        )
        h_e = fwd.momentum_about_ee
        v_e = fwd.x_e_dot[:3]
        printed = Jm_star_dot @ state.joint_velocities + Lambda_b_inv_dot @ h_e
        moving_point = np.linalg.solve(fwd.Lambda_b, np.r_[np.zeros(3), -np.cross(v_e, h_e[:3])])
        drift = fwd.mu + fwd.Jm_star @ np.linalg.solve(fwd.Hm_star, fwd.cm_star)
        assert_rel_close(printed + moving_point, drift, 1e-6, "drift of (9)")
        assert np.linalg.norm(moving_point) > 1e-3 * np.linalg.norm(drift)
