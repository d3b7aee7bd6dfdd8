"""``eps-sim report``: seed 000's Fig. 1 and Figs. 2–8 reproduced from recorded runs, with a
computed verdict on each of the paper's claims (report.html + PNGs + report.json).

* :mod:`.seed000` -- the paper's figures and claims as data; the Fig. 1 analytic values;
* :mod:`.runs` -- the scenarios (config/scenarios/seed000_*.yaml) through the ROS nodes;
* :mod:`.claims`, :mod:`.sensitivity` -- the verdicts; :mod:`.figures`, :mod:`.html` -- the page;
* :func:`run_report` (:mod:`.build`); :func:`.cli.add_report_parser`.
"""
from importlib import import_module

#: the package's API, imported on first use (the report's modules pull in the analysis and
#: scipy, which the CLI's argument parser, eps_sim.report.cli, must not pay)
_API = {"run_report": ".build", "CLAIMS": ".seed000", "Fig1Analytic": ".seed000", "fig1_analytic": ".seed000"}
__all__ = list(_API)


def __getattr__(name: str):
    if name in _API:
        return getattr(import_module(_API[name], __name__), name)
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
