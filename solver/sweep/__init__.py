"""Monte-Carlo sweeps of a task: many runs over drawn parameters, truths, noise and plants, on all
cores (``local``) or a Ray cluster (``ray``), reduced to a table, case files and a report.

    from taskspec.solver.sweep import make_sweep, run_sweep
    sw = make_sweep("saved_tasks/templates/peg_in_hole.json",
                    [("offset_x", "normal(0, 0.003)"), ("search_radius", "grid(0.01, 0.015, 0.02)")],
                    runs=20, seed=1)
    result = run_sweep(sw, "out/peg_sweep")      # runs.csv, report.html, cases/

:mod:`.dists` (the distributions), :mod:`.definition` (a sweep bound to its task; how run i's task
is built), :mod:`.worker` and :mod:`.kpis` (one run to one row), :mod:`.engines` (local, ray),
:mod:`.store` (the folder), :mod:`.study` (the whole sweep), :mod:`.report`, :mod:`.sweepfile`
(sweeps as files of their own), :mod:`.reopen` (a sweep's folder read back: any run's task again).
"""

from .definition import Quantity, Sweep, SweepError, make_sweep
from .dists import Dist, DistError, parse_dist
from .reopen import SweepFolder, is_sweep_folder, open_sweep
from .report import wilson_interval
from .study import SweepResult, prepare, run_sweep
from .sweepfile import is_sweep_file, load_sweeps

__all__ = ["Dist", "DistError", "Quantity", "Sweep", "SweepError", "SweepFolder", "SweepResult", "is_sweep_file",
           "is_sweep_folder", "load_sweeps", "make_sweep", "open_sweep", "parse_dist", "prepare", "run_sweep",
           "wilson_interval"]
