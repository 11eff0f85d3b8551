"""Velocity-resolved control (paper IV.A, eqs. 13-15): the QP solves for
joint velocities qdot [rad/s, m/s]; an ideal inner velocity loop tracks
them, so the simulation integrates ``q <- q (+) qdot dt`` (``pin.integrate``).

Gain check: the discrete first-order loop e <- (1 - K_P dt) e overshoots for
K_P dt >= 1 (refused for constraints) and diverges for K dt >= 2 (refused for
the posture, and for a force row whose simulated contact is stiffer than its
model: its loop gain is K_PF dt k_real / k)."""

from __future__ import annotations

import pinocchio as pin

from ..limits import JointLimits
from .base import Mode, first_order_issue, gain_settings, register_mode


@register_mode
class VelocityMode(Mode):
    name = "velocity"
    order = 1

    def __init__(self, task):
        super().__init__(task)
        self.limits = JointLimits(task)

    @classmethod
    def check_gains(cls, spec):
        dt = spec.control.dt
        out = super().check_gains(spec)
        for path, c, kp, _ in gain_settings(spec):
            issue = first_order_issue(path, kp, dt, 1.0, "the discrete loop would overshoot")
            if issue is None and c.force is not None:  # a force row (only force laws take force settings)
                # the loop gain of a force row is K_PF dt k_real / k: the simulated
                # contact may be stiffer than the model
                sim = spec.simulation.contacts.get(c.name)
                k = c.force.stiffness if c.force is not None else None
                ks = k if isinstance(k, list) else [k]
                if sim is not None and sim.stiffness and ks and all(isinstance(x, (int, float)) and x > 0 for x in ks):
                    ratio = sim.stiffness / min(ks)
                    issue = first_order_issue(path, kp * ratio, dt, 2.0,
                                              f"with the simulated contact {ratio:.3g} times stiffer than the "
                                              "model (simulation.contacts), the force loop would diverge")
            if issue is not None:
                out.append(issue)
        post = first_order_issue("posture.gain", spec.posture.gain, dt, 2.0,
                                 "the discrete posture loop e <- (1 - K dt) e would diverge")
        return out + ([post] if post else [])

    def bounds(self, q, qdot):
        return self.limits.velocity_bounds(q)

    def compiled_bounds(self) -> tuple | None:
        """What the compiled tick needs to compute :meth:`bounds` (:meth:`JointLimits.compiled`), or None
        (a subclass with bounds of its own keeps them in Python)."""
        if type(self).bounds is not VelocityMode.bounds:
            return None
        return self.limits.compiled()

    def integrate(self, q, qdot, x, tau):
        return pin.integrate(self.task.model, q, x * self.task.dt), x, x, None
