"""What runs one index of a sweep, in any process: build its task, run it, reduce it to a row.

A worker is made once per process (the pool's initializer, a Ray actor): it builds run 0's task
once, which loads and caches the robot models (:mod:`taskspec.solver.compile.robots`), so every
later run compiles its task in milliseconds instead of loading URDFs again. The run itself is
:func:`taskspec.solver.simulate`, the same as ``taskspec run``: there is no second runner.
"""

from __future__ import annotations

from ..compile.task import compile_task
from ..run.runner import simulate
from ..run.summary import json_safe
from ..spec.errors import TaskError
from .definition import Sweep
from .dists import DistError
from .kpis import apply_requirements, invalid_row, row_of


class Worker:
    """Runs indices of one sweep; holds nothing between runs but the robot-model cache."""

    def __init__(self, sweep: Sweep):
        self.sweep = sweep
        try:
            compile_task(sweep.spec(0)[1])  # the robot models, once per worker
        except (TaskError, DistError):
            pass  # run 0 is checked before any worker starts; a later draw's problem is that run's row

    def run(self, index: int) -> dict:
        """The row of run ``index`` (JSON-safe: no NaN); a run interrupted by a signal raises
        KeyboardInterrupt instead (its row would be a lie)."""
        sw = self.sweep
        cell, rep = divmod(index, sw.runs)
        head = {"run": index, "cell": cell, "rep": rep}
        try:
            values, _, _ = sw.draws(index)
        except DistError as e:
            return json_safe({**head, **invalid_row({}, str(e))})
        try:
            _, spec = sw.spec(index)
            task = compile_task(spec)
        except (TaskError, DistError) as e:
            why = "; ".join(str(i) for i in e.issues[:3]) if isinstance(e, TaskError) else str(e)
            return json_safe({**head, **apply_requirements(invalid_row(values, why), sw.require)})
        log = simulate(task, progress=False)
        if log.outcome == "interrupted":
            raise KeyboardInterrupt
        return json_safe({**head, **apply_requirements(row_of(log, values), sw.require)})


__all__ = ["Worker"]
