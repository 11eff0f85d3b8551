"""Poses and shapes of the task document.

A pose is a rigid transform: ``xyz`` [m] and either roll-pitch-yaw ``rpy``
[rad] (URDF's fixed axes X, then Y, then Z) or a unit quaternion
``quat_xyzw``. Shapes are the objects' geometry: box, plane, cylinder,
sphere, mesh (a file under assets/).
"""

from __future__ import annotations

import math
from typing import Annotated, Literal, Union

from pydantic import Field, field_validator, model_validator

from .assets import check_project_path
from .base import Size, Value, _Model

# --------------------------------------------------------------------------- poses


class Pose(_Model):
    """A rigid transform: translation ``xyz`` [m] and either roll-pitch-yaw
    ``rpy`` [rad] (fixed axes X, then Y, then Z, as in URDF) or a unit
    quaternion ``quat_xyzw``. Omitted rotation means identity."""

    xyz: tuple[Value, Value, Value] = (0.0, 0.0, 0.0)
    rpy: tuple[Value, Value, Value] | None = None
    quat_xyzw: tuple[float, float, float, float] | None = None

    @field_validator("xyz", "rpy", "quat_xyzw")
    @classmethod
    def _finite(cls, v):
        if v is not None and not all(math.isfinite(x) for x in v):
            raise ValueError("must be finite numbers")
        return v

    @model_validator(mode="after")
    def _one_rotation(self):
        if self.rpy is not None and self.quat_xyzw is not None:
            raise ValueError("give either rpy or quat_xyzw, not both")
        if self.quat_xyzw is not None:
            n = math.sqrt(sum(x * x for x in self.quat_xyzw))
            if abs(n - 1.0) > 1e-6:
                raise ValueError(f"quat_xyzw must have unit norm (norm is {n:.6g})")
        return self


IDENTITY = Pose()

class Box(_Model):
    """A box centred on the object's origin, edges along its axes."""

    type: Literal["box"]
    size: tuple[Size, Size, Size] = Field(description="edge lengths [m]")


class Plane(_Model):
    """A plane through the object origin, normal +z; ``size`` only for drawing."""

    type: Literal["plane"]
    size: tuple[Size, Size] = (0.4, 0.4)


class Cylinder(_Model):
    """Axis along the object's z."""

    type: Literal["cylinder"]
    radius: Size
    length: Size


class Sphere(_Model):
    """A sphere centred on the object's origin."""

    type: Literal["sphere"]
    radius: Size


class Mesh(_Model):
    """A triangle mesh from a file under assets/ (any format trimesh reads), scaled by ``scale``."""

    type: Literal["mesh"]
    file: str = Field(description="path relative to the project, under assets/")
    scale: Size = 1.0

    @field_validator("file")
    @classmethod
    def _file(cls, v: str):
        check_project_path(v)
        return v


Shape = Annotated[Union[Box, Plane, Cylinder, Sphere, Mesh], Field(discriminator="type")]

SHAPE_TAGS = frozenset({"box", "plane", "cylinder", "sphere", "mesh"})
