"""Robots: the catalogue of example-robot-data and the project's URDFs
(:mod:`.catalog`), and every robot of a task in one Pinocchio model
(:mod:`.system`, with its cache)."""

from .catalog import (ALIASES, CATALOG, EXTRA_ALIASES, PROJECT_ROOT, CatalogEntry, catalog, catalog_problems,
                      erd_robots_dir, project_file, resolve_source)
from .system import CACHE_SIZE, PLANAR_BASE_VELOCITY, RobotSystem, build_system, cache_info, clear_cache, joint_limits

__all__ = ["ALIASES", "CACHE_SIZE", "CATALOG", "CatalogEntry", "EXTRA_ALIASES", "PLANAR_BASE_VELOCITY", "PROJECT_ROOT",
           "RobotSystem", "build_system", "cache_info", "catalog", "catalog_problems", "clear_cache", "erd_robots_dir",
           "joint_limits", "project_file", "resolve_source"]
