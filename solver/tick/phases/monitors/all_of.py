"""``all``: fires when every monitor of ``of`` fires (each is evaluated
every tick, so their dwell clocks run)."""

from __future__ import annotations

from typing import Literal

from pydantic import Field

from ....spec.phases import MonitorSpec
from .base import MonitorKind, describe, register_monitor


class AllOf(MonitorSpec):
    """Fires when every monitor of ``of`` fires."""

    type: Literal["all"]
    of: list[MonitorSpec] = Field(min_length=1, description="monitors of any type")


@register_monitor
class All(MonitorKind):
    type = "all"
    spec = AllOf
    nested = ("of",)

    def describe(self, m):
        return " all ".join(f"({describe(s)})" for s in m.of)

    def check(self, m, path, task):
        return [i for j, s in enumerate(m.of) for i in task.check(s, f"{path}.of[{j}]")]

    def build(self, m, env):
        subs = [env.build(s) for s in m.of]

        def check(ctx):
            ok = True
            for s in subs:  # every one evaluated (no short cut): their dwell clocks run
                if not s(ctx):
                    ok = False
            return ok
        return check


__all__ = ["All", "AllOf"]
