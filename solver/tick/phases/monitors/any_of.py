"""``any``: fires when some monitor of ``of`` fires (each is evaluated every tick, so their
dwell clocks run)."""

from __future__ import annotations

from typing import Literal

from pydantic import Field

from ....spec.phases import MonitorSpec
from .base import Combinator, register_monitor


class AnyOf(MonitorSpec):
    """Fires when some monitor of ``of`` fires."""

    type: Literal["any"]
    of: list[MonitorSpec] = Field(min_length=1, description="monitors of any type")


@register_monitor
class Any_(Combinator):
    type = "any"
    spec = AnyOf
    every = False


__all__ = ["Any_", "AnyOf"]
