"""Trajectory planning: CasADi dynamics, the optimal-control problem and its result."""

from .trajectory import Trajectory

__all__ = ["Trajectory"]
