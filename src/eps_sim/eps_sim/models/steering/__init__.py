"""Steering system models: handwheel, torsion bar, column and assist motor (seed 001 §1.3–1.4)."""
from .column import (HANDWHEEL_MODES, MOTOR_MODES, ColumnConstants, SteeringColumn, column_derivatives,
                     continuous_matrices, default_friction_substeps)

__all__ = ["HANDWHEEL_MODES", "MOTOR_MODES", "ColumnConstants", "SteeringColumn", "column_derivatives",
           "continuous_matrices", "default_friction_substeps"]
