"""``any``: fires when some monitor of ``of`` fires (each is evaluated every
tick, so their dwell clocks run)."""

from __future__ import annotations

from typing import Literal

from pydantic import Field

from ....spec.phases import MonitorSpec
from .base import MonitorKind, describe, register_monitor


class AnyOf(MonitorSpec):
    """Fires when some monitor of ``of`` fires."""

    type: Literal["any"]
    of: list[MonitorSpec] = Field(min_length=1, description="monitors of any type")


@register_monitor
class Any_(MonitorKind):
    type = "any"
    spec = AnyOf
    nested = ("of",)

    def describe(self, m):
        return " any ".join(f"({describe(s)})" for s in m.of)

    def check(self, m, path, task):
        return [i for j, s in enumerate(m.of) for i in task.check(s, f"{path}.of[{j}]")]

    def build(self, m, env):
        subs = [env.build(s) for s in m.of]

        def check(ctx):
            ok = False
            for s in subs:
                if s(ctx):
                    ok = True
            return ok
        return check


__all__ = ["AnyOf", "Any_"]
