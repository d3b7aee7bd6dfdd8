"""Axle tyre models: linear (000 eq. 11–12, 24, 29), brush / Fiala (001 §1.2), Magic Formula 5.2 and 6.1,
and the constant-coefficient B, C, D, E Magic Formula.

Every model implements :class:`AxleTyre` (base.py): ``lateral(alpha, F_z, gamma) -> (F_y, M_z)``
of one whole axle in eps_sim's signs, and ``cornering_stiffness(F_z)``.
"""
from __future__ import annotations

import dataclasses
from pathlib import Path
from typing import Any

from ...params.vehicle import VehicleParams
from .base import AxleTyre
from .brush import BrushAxleTyre
from .linear import LinearAxleTyre
from .simple_magic_formula import SimpleMagicFormulaAxleTyre
from .magic_formula_61 import MagicFormula61AxleTyre, MagicFormula61Coefficients
from .magic_formula import (MagicFormulaAxleTyre, MagicFormulaCoefficients, load_magic_formula,
                            load_tyre_coefficients, read_tir)


def magic_formula_path(vehicle: VehicleParams, config_dir: Path) -> Path:
    """The vehicle's Magic Formula file: ``tyres.magic_formula_file``, which ``load_vehicle`` has resolved
    (next to the vehicle file, then config/); a relative name left in a hand-built vehicle is under ``config_dir``."""
    path = Path(vehicle.tyres.magic_formula_file)
    return path if path.is_absolute() else Path(config_dir) / path


def make_axle_tyres(vehicle: VehicleParams, config_dir: Path, stiffness_scale: tuple[float, float] = (1.0, 1.0),
                    ) -> tuple[AxleTyre, AxleTyre]:
    """The (front, rear) axle tyres of ``vehicle`` per ``vehicle.tyres.model``, each axle's cornering
    stiffness times its ``stiffness_scale`` (front, rear; a tyre fault, eps_sim.faults): the linear and
    brush tyres' C_alpha, the Magic Formula's LKY, the simple Magic Formula's B (its C D, the friction
    limit, unchanged).

    * ``linear``: :class:`LinearAxleTyre` with the axle's cornering and camber stiffness and the
      common ``pneumatic_trail``.
    * ``brush``: :class:`BrushAxleTyre` with the axle's cornering and camber stiffness,
      ``friction_coefficient`` and ``contact_half_length``.
    * ``magic_formula``: :class:`MagicFormulaAxleTyre` (MF 5.2) or :class:`MagicFormula61AxleTyre`
      (MF 6.1: a FITTYP 61 .tir), two tyres per axle, on both axles, from
      ``tyres.magic_formula_file`` (YAML, or a ``.tir`` file) resolved against ``config_dir``.
      The tyre then comes entirely from its coefficients: the vehicle's cornering and camber
      stiffness, friction coefficient, contact half-length and pneumatic trail are NOT used
      (the linear models of the same car still use the vehicle's cornering stiffness).
    * ``simple_magic_formula``: :class:`SimpleMagicFormulaAxleTyre` with each axle's B, C, D, E
      (``tyres.front_simple_magic_formula``, ``rear_...``), the axle's camber stiffness and the
      common ``pneumatic_trail``.

    Raises :class:`~eps_sim.params.ParameterError` for an unreadable or invalid coefficient file.
    """
    tyres = vehicle.tyres
    front_scale, rear_scale = stiffness_scale
    if tyres.model == "linear":
        return (LinearAxleTyre(tyres.front_cornering_stiffness * front_scale, tyres.front_camber_stiffness,
                               tyres.pneumatic_trail),
                LinearAxleTyre(tyres.rear_cornering_stiffness * rear_scale, tyres.rear_camber_stiffness,
                               tyres.pneumatic_trail))
    if tyres.model == "brush":
        return (BrushAxleTyre(tyres.front_cornering_stiffness * front_scale, tyres.friction_coefficient,
                              tyres.contact_half_length, tyres.front_camber_stiffness),
                BrushAxleTyre(tyres.rear_cornering_stiffness * rear_scale, tyres.friction_coefficient,
                              tyres.contact_half_length, tyres.rear_camber_stiffness))
    if tyres.model == "magic_formula":
        coefficients = load_tyre_coefficients(magic_formula_path(vehicle, config_dir))
        return (magic_formula_axle_tyre(_stiffness_scaled(coefficients, front_scale)),
                magic_formula_axle_tyre(_stiffness_scaled(coefficients, rear_scale)))
    if tyres.model == "simple_magic_formula":
        if tyres.front_simple_magic_formula is None or tyres.rear_simple_magic_formula is None:
            raise ValueError("tyre model simple_magic_formula needs tyres.front_simple_magic_formula and "
                             "tyres.rear_simple_magic_formula")
        front, rear = tyres.front_simple_magic_formula, tyres.rear_simple_magic_formula
        return (SimpleMagicFormulaAxleTyre(front.B * front_scale, front.C, front.D, front.E,
                                           tyres.front_camber_stiffness, tyres.pneumatic_trail),
                SimpleMagicFormulaAxleTyre(rear.B * rear_scale, rear.C, rear.D, rear.E, tyres.rear_camber_stiffness,
                                           tyres.pneumatic_trail))
    raise ValueError(f"unknown tyre model {tyres.model!r}")


def magic_formula_axle_tyre(coefficients: MagicFormulaCoefficients | MagicFormula61Coefficients,
                            ) -> MagicFormulaAxleTyre | MagicFormula61AxleTyre:
    """The axle tyre of a coefficient set: MF 6.1 for :class:`MagicFormula61Coefficients`, else MF 5.2."""
    if isinstance(coefficients, MagicFormula61Coefficients):
        return MagicFormula61AxleTyre(coefficients)
    return MagicFormulaAxleTyre(coefficients)


def _stiffness_scaled(coefficients: Any, scale: float) -> Any:
    """The coefficients with the cornering stiffness scale LKY times ``scale`` (the same object at 1)."""
    if scale == 1.0:
        return coefficients
    scaling = dataclasses.replace(coefficients.scaling, LKY=coefficients.scaling.LKY * scale)
    return dataclasses.replace(coefficients, scaling=scaling)


__all__ = [
    "AxleTyre", "BrushAxleTyre", "LinearAxleTyre", "MagicFormula61AxleTyre", "MagicFormula61Coefficients",
    "MagicFormulaAxleTyre", "MagicFormulaCoefficients", "magic_formula_axle_tyre",
    "SimpleMagicFormulaAxleTyre",
    "load_magic_formula", "load_tyre_coefficients", "magic_formula_path", "make_axle_tyres", "read_tir",
]
