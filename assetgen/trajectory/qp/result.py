"""What every QP backend returns: a status shared by all of them and the answer with its multipliers."""
from __future__ import annotations

import enum
from dataclasses import dataclass

import numpy as np


class Status(str, enum.Enum):
    OPTIMAL = "optimal"
    INFEASIBLE = "infeasible"
    MAX_ITERATIONS = "max_iterations"
    NUMERICAL_ERROR = "numerical_error"


@dataclass(frozen=True)
class QPResult:
    """y and the multipliers (≥ 0) of the lower and upper sides of the rows and of the box."""

    y: np.ndarray | None
    status: Status
    native: str
    z_lower: np.ndarray | None = None
    z_upper: np.ndarray | None = None
    zb_lower: np.ndarray | None = None
    zb_upper: np.ndarray | None = None
