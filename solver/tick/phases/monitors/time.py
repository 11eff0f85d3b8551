"""``time``: fires ``after`` seconds in the phase."""

from __future__ import annotations

from typing import Literal

from pydantic import Field

from ....spec.phases import MonitorSpec
from .base import EPS_T, MonitorKind, register_monitor


class TimeMonitor(MonitorSpec):
    """Fires ``after`` seconds in the phase."""

    type: Literal["time"]
    after: float = Field(ge=0, description="[s]")


@register_monitor
class Time(MonitorKind):
    type = "time"
    spec = TimeMonitor

    def describe(self, m):
        return f"time in phase >= {m.after:g} s"

    def build(self, m, env):
        clock, after = env.clock, m.after - EPS_T  # subtracted once: the same double every tick

        def check(ctx):
            return ctx.t - clock.t_entry >= after
        return check


__all__ = ["Time", "TimeMonitor"]
