"""``all``: fires when every monitor of ``of`` fires (each is evaluated every tick, so their
dwell clocks run)."""

from __future__ import annotations

from typing import Literal

from pydantic import Field

from ....spec.phases import MonitorSpec
from .base import Combinator, register_monitor


class AllOf(MonitorSpec):
    """Fires when every monitor of ``of`` fires."""

    type: Literal["all"]
    of: list[MonitorSpec] = Field(min_length=1, description="monitors of any type")


@register_monitor
class All(Combinator):
    type = "all"
    spec = AllOf
    every = True


__all__ = ["All", "AllOf"]
