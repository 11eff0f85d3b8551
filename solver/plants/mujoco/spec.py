"""The settings of the ``mujoco`` plant, as a task file's ``plant`` gives them
(every one optional):

    "plant": {"type": "mujoco", "timestep": 0.0005, "servo_kp": 3600, "welds": ["talos/left_sole_link"]}
"""

from __future__ import annotations

from typing import Literal

from pydantic import Field

from ...spec.plant import PlantSpec


class MujocoPlantSpec(PlantSpec):
    """Rigid-body physics (MuJoCo): the robots from their URDFs' collision geometry and inertias, joint
    stops, torque limits, friction, and each force constraint's surface mounted on a spring of the
    constraint's stiffness."""

    type: Literal["mujoco"]
    timestep: float = Field(1e-3, gt=0, le=0.01, description="longest physics step [s]: control.dt is split into "
                                                            "equal steps no longer than this")
    servo_kp: float = Field(1e4, gt=0, le=1e6, description="joint servo stiffness [1/s^2] (velocity and "
                                                             "acceleration modes: tau = M (qddot_ref + kp e + kd "
                                                             "edot) + h)")
    servo_kd: float = Field(200.0, ge=0, le=1e4, description="joint servo damping [1/s]")
    tracking_limit: float = Field(0.05, gt=0, le=1.0, description="[rad, m] the servo's reference stays within "
                                                                 "this of the measured joint (no wind-up at a stop)")
    surface_mass: float = Field(0.2, gt=0, le=1e3, description="[kg] mass of each spring-mounted contact surface, "
                                                               "and of the tool on a compliant contact's mount")
    contact_timeconst: float = Field(0.01, gt=0, le=0.1, description="[s] time constant of the probe-surface "
                                                                      "contacts (MuJoCo's solref; at least two "
                                                                      "physics steps)")
    surface_damping: float = Field(0.7, ge=0, le=10, description="damping ratio of each surface's spring "
                                                                "(c = 2 zeta sqrt(k m)), and of each compliant "
                                                                "mount's joint")
    surface_extent: float = Field(0.5, gt=0, le=10, description="[m] half-size of a flat contact surface around "
                                                               "f1 (the kinematic plant's is unbounded)")
    probe_radius: float = Field(1e-3, gt=0, le=0.05, description="[m] the sphere at each force constraint's f2 "
                                                                "that touches its surface")
    welds: list[str] | None = Field(None, description="robot frames held to the world at their initial pose "
                                                      "('<robot>/<frame>'); default: for a free-flyer robot, the "
                                                      "frames the task holds fixed in the world in all six "
                                                      "coordinates (the feet of a standing humanoid), else its "
                                                      "root")
    gravity: bool = True


__all__ = ["MujocoPlantSpec"]
