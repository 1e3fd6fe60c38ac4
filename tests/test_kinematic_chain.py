"""The compiled chain reproduces Pinocchio's FK and LOCAL_WORLD_ALIGNED Jacobian."""

from __future__ import annotations

import numpy as np
import pytest

from kinodyn.errors import FrameNotFoundError
from kinodyn.kinematic_chain import KinematicChain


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
