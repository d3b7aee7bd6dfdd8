"""``eps-sim report``: seed 000's Fig. 1 and Figs. 2–8 reproduced from recorded runs, with a
computed verdict on each of the paper's claims (report.html + PNGs + report.json).

* :mod:`.seed000` -- the paper's figures and claims as data; the Fig. 1 analytic values;
* :mod:`.runs` -- the scenarios (config/scenarios/seed000_*.yaml) through the ROS nodes;
* :mod:`.claims`, :mod:`.sensitivity` -- the verdicts; :mod:`.figures`, :mod:`.html` -- the page;
* :func:`run_report` (:mod:`.build`); :func:`.cli.add_report_parser`.
"""
from .build import run_report  # noqa: F401
from .seed000 import CLAIMS, Fig1Analytic, fig1_analytic  # noqa: F401
