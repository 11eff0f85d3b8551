"""The relation of a constraint to its target, as the small integers the
tick compares (in the laws' batch set-up, never per row and tick):

    EQ     z = z_d(t)                 rows of the least-squares objective
    LE     z <= upper(t)              inequality rows
    GE     z >= lower(t)
    RANGE  lower(t) <= z <= upper(t)

``RELATIONS`` maps the task file's ``relation`` ("=", "<=", ">=", "range") to them.
"""

from __future__ import annotations

EQ, LE, GE, RANGE = 0, 1, 2, 3
RELATIONS = {"=": EQ, "<=": LE, ">=": GE, "range": RANGE}

__all__ = ["EQ", "GE", "LE", "RANGE", "RELATIONS"]
