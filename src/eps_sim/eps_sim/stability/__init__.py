"""Linear stability of the coupled car (vehicle + tyres + column EPS + assist controller).

``eps-sim stability`` and its library: linearise the full model about straight-line driving at a
given speed, get eigenvalues versus speed, the critical speed (brentq on the spectral abscissa)
with the mode that goes unstable, stability maps over speed x (assist gain | handwheel damping
B_h | torsion-bar stiffness K_s), and two Lyapunov tests: seed 001 §2's V = ½ Σ x² (sufficient,
unit-dependent) and the exact quadratic one (A^T P + P A = -Q). docs/STABILITY.md has the
equations, the choices and the seed-001 numbers.

Main entry points: :func:`analyse_stability` -> :class:`StabilityReport`, :func:`critical_speed`,
:func:`linear_model`, :class:`StabilityOptions`, :class:`StabilityError`; the CLI sub-command is
registered by :func:`eps_sim.stability.cli.add_stability_parser`.
"""
from .analysis import (MAP_PARAMETERS, CriticalSpeed, SpeedPoint, StabilityMap, analyse_stability, critical_speed,
                       critical_speeds, linear_model, spectral_abscissa, stability_map)
from .assemble import assemble_analytic
from .discrete import assemble_discrete
from .errors import StabilityError
from .gains import ControllerGains, controller_gains
from .jacobian import assemble_numerical, coupled_rates_function, numerical_jacobian
from .lyapunov import exact_lyapunov_test, seed_lyapunov_test
from .model import LinearModel
from .modes import Mode, modes_of
from .options import StabilityOptions
from .report import StabilityReport
from .seed001 import PAPER_CRITICAL_SPEED, printed_system

__all__ = [
    "ControllerGains", "CriticalSpeed", "LinearModel", "MAP_PARAMETERS", "Mode", "PAPER_CRITICAL_SPEED", "SpeedPoint",
    "StabilityError",
    "StabilityMap", "StabilityOptions", "StabilityReport", "analyse_stability", "assemble_analytic",
    "assemble_discrete", "assemble_numerical", "controller_gains", "coupled_rates_function", "critical_speed",
    "critical_speeds", "exact_lyapunov_test", "linear_model", "modes_of", "numerical_jacobian", "printed_system",
    "seed_lyapunov_test",
    "spectral_abscissa", "stability_map",
]
