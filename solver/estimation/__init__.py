"""On-line estimation of uncertain geometry (De Schutter et al., IJRR 2007):
process models of uncertainty coordinates (:mod:`.process`, a registry),
estimator algorithms (:mod:`.filter`, a registry; the EKF :mod:`.ekf`), one
task estimator with its measurement stacking, object placement and
feedforward (:mod:`.estimator`), and its status (:mod:`.status`)."""

from . import ekf  # noqa: F401  (the built-in algorithm registers itself)
from . import process  # noqa: F401  (and the built-in process models)
from .filter import Filter, register_estimator
from .process import ProcessModel, register_process_model

__all__ = ["Filter", "ProcessModel", "register_estimator", "register_process_model"]
