"""Inverse kinematics: damped least squares with a nullspace posture term, joint limits and
restarts (:mod:`.solver`), its iterations compiled once (:mod:`.kernels`)."""

from __future__ import annotations

from .solver import IKBatchResult, IKOptions, IKResult, IKSolver, solve_ik

__all__ = ["IKBatchResult", "IKOptions", "IKResult", "IKSolver", "solve_ik"]
