"""The thesis' chapter 5 (de Bos 2011) reproduced on our simulator: ``slam-env reproduce``.

``chapter5`` holds the thesis' facts (datasets, parameter and results tables, experiments),
``mapping`` maps its parameters to ours and lists every configuration, ``results`` is what a
reproduction measured (:class:`Report`), ``figures`` draws figures 5.1-5.9 through
``slam_env.experiments.plots`` and ``report`` runs it all and writes the Markdown report.
"""

from slam_env.experiments.thesis.report import output_names, reproduce
from slam_env.experiments.thesis.results import Report

__all__ = ["Report", "output_names", "reproduce"]
