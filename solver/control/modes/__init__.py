"""Control modes (paper IV): velocity, acceleration, torque (see
:mod:`.base`); the built-in ones register themselves on import."""

from . import acceleration, torque, velocity  # noqa: F401  (they register themselves)
from .base import (MODES, Mode, first_order_issue, free_joint_issues, gain_settings, get_mode,
                   register_mode, second_order_issue, target_range_issues, timing_issues)

__all__ = ["MODES", "Mode", "first_order_issue", "free_joint_issues", "gain_settings", "get_mode",
           "register_mode", "second_order_issue", "target_range_issues", "timing_issues"]
