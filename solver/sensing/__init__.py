"""Sensing (the paper's Fig. 1: sensors feeding the controller and the
estimators): the tree of objects and the world displaced by uncertainty
coordinates (:mod:`.frames`, :mod:`.scene`, :mod:`.view`), ray casting
(:mod:`.raycast`), the sensor kinds (:mod:`.force`, :mod:`.distance`,
:mod:`.pose` on :mod:`.base` with :mod:`.noise`), and their pipeline stages
(:mod:`.stages`, :mod:`.system`), logs, reports and what viewers draw
(:mod:`.layout`, :mod:`.log`, :mod:`.report`, :mod:`.display`). The truth is :mod:`taskspec.solver.sensing.truth`, the estimators
:mod:`taskspec.solver.estimation`."""
