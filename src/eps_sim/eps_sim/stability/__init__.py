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
from importlib import import_module

#: the package's API, imported on first use (scipy for the analysis: the CLI's argument parser,
#: eps_sim.stability.cli, must not pay it)
_API = {
    "ControllerGains": ".gains",
    "CriticalSpeed": ".analysis",
    "LinearModel": ".model",
    "MAP_PARAMETERS": ".options",
    "Mode": ".modes",
    "PAPER_CRITICAL_SPEED": ".seed001",
    "SpeedPoint": ".analysis",
    "StabilityError": ".errors",
    "StabilityMap": ".analysis",
    "StabilityOptions": ".options",
    "StabilityReport": ".report",
    "analyse_stability": ".analysis",
    "assemble_analytic": ".assemble",
    "assemble_discrete": ".discrete",
    "assemble_numerical": ".jacobian",
    "controller_gains": ".gains",
    "coupled_rates_function": ".jacobian",
    "critical_speed": ".analysis",
    "critical_speeds": ".analysis",
    "exact_lyapunov_test": ".lyapunov",
    "linear_model": ".analysis",
    "modes_of": ".modes",
    "numerical_jacobian": ".jacobian",
    "printed_system": ".seed001",
    "seed_lyapunov_test": ".lyapunov",
    "spectral_abscissa": ".analysis",
    "stability_map": ".analysis",
}
__all__ = sorted(_API)


def __getattr__(name: str):
    if name in _API:
        return getattr(import_module(_API[name], __name__), name)
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
