"""The compiled chain reproduces Pinocchio's FK and LOCAL_WORLD_ALIGNED Jacobian."""

from __future__ import annotations

import numpy as np
import pytest

from kinodyn.errors import FrameNotFoundError
from kinodyn.model.chain import KinematicChain


def test_chain_matches_pinocchio(robot, rng):
    chain = KinematicChain.from_model(robot)
    for q in robot.random_configurations(rng, 500):
        X, J = chain.pose_jacobian(q)
        assert np.abs(X - robot.pose(q)).max() <= 1e-12
        assert np.abs(J - robot.jacobian(q)).max() <= 1e-12


def test_chain_for_another_frame(robot, rng):
    chain = KinematicChain.from_model(robot, "panda_link8")
    q = robot.random_configurations(rng, 1)[0]
    np.testing.assert_allclose(chain.pose_jacobian(q)[0], robot.pose(q, "panda_link8"), atol=1e-12)
    with pytest.raises(FrameNotFoundError):
        KinematicChain.from_model(robot, "nope")


def test_compiled_dynamics_equal_pinocchios(robot, rng):
    """RNEA, G, M and the tip's J̇q̇ of the compiled chain (the compiled loop's dynamics)."""
    import pinocchio as pin

    from kinodyn.model.chain import (
        mass_matrix,
        mass_matrix_rnea_and_tip_bias,
        rnea_and_tip_bias,
        tip_bias_acceleration,
    )

    chain = KinematicChain.from_model(robot)
    model, data, fid = robot.model, robot.model.createData(), robot.frame_id()
    M, bias = np.empty((robot.nq, robot.nq)), np.empty(6)
    for q in robot.random_configurations(rng, 30):
        dq, ddq = rng.normal(0, 1.5, robot.nq), rng.normal(0, 3.0, robot.nq)
        tau = pin.rnea(model, data, q, dq, ddq)
        np.testing.assert_allclose(chain.inverse_dynamics(q, dq, ddq), tau, atol=1e-11)
        np.testing.assert_allclose(chain.gravity_torque(q), robot.gravity(q), atol=1e-11)
        mass_matrix(q, chain.dynamics, M)
        np.testing.assert_allclose(M, robot.mass_matrix(q), atol=1e-12)
        tip_bias_acceleration(q, dq, chain.dynamics, bias)
        pin.forwardKinematics(model, data, q, dq, np.zeros(robot.nq))
        a = pin.getFrameClassicalAcceleration(model, data, fid, pin.LOCAL_WORLD_ALIGNED)
        np.testing.assert_allclose(bias, np.concatenate([a.linear, a.angular]), atol=1e-11)
        h, bias_too = np.empty(robot.nq), np.empty(6)  # both from one pass, with gravity
        rnea_and_tip_bias(q, dq, chain.dynamics, chain.gravity, h, bias_too)
        np.testing.assert_allclose(h, pin.nonLinearEffects(model, data, q, dq), atol=1e-11)
        np.testing.assert_allclose(bias_too, bias, atol=1e-11)
        M3, h3, bias3 = np.empty_like(M), np.empty(robot.nq), np.empty(6)  # all three at once
        mass_matrix_rnea_and_tip_bias(q, dq, chain.dynamics, chain.gravity, M3, h3, bias3)
        np.testing.assert_array_equal(M3, M)
        np.testing.assert_array_equal(h3, h)
        np.testing.assert_array_equal(bias3, bias_too)
