"""Sensing tab, the uncertainties: an object's uncertainty coordinates chi_u
(any of x y z roll pitch yaw in its own modelled frame, radius for a
cylinder or sphere), the Gaussian prior, the process model (a dropdown of
the core's registry, ``kinds("process_model")``) and its noise; the prior
of the rates where the process model estimates them (its ``has_rate``).

Per-coordinate numbers (sigma, mean, process noise, rate sigma and rate
mean) are text fields: ``0.01`` for all coordinates, ``0.01, 0.02`` one
each. Toggling a coordinate carries such lists along (the entries of the
kept coordinates stay, a new one gets the first entry), so that the common
edit is never refused for a length.
"""

from __future__ import annotations

from taskspec.solver import TaskSpec
from taskspec.solver.inspect import kinds
from taskspec.solver.model import UncertaintySpec

from .. import edits
from ..binding import set_options
from .common import NONE, ItemPanel
from .fields import show

UNCERTAINTY_COORDS = ("x", "y", "z", "roll", "pitch", "yaw", "radius")
ANGULAR = frozenset({"roll", "pitch", "yaw", "alpha", "beta", "gamma"})
"""coordinates in rad (the others in m)"""
_LISTS = ("sigma", "mean", "process_noise", "rate_sigma", "rate_mean")
"""the per-coordinate fields"""


def process_models() -> tuple[str, ...]:
    """Every registered process model."""
    return tuple(kinds("process_model"))


def _models_hint() -> str:
    return "; ".join(f"{n}: {m.description or n}" for n, m in kinds("process_model").items())


def set_uncertainty_coords(u: dict, coords: list[str]) -> None:
    """An uncertainty's coordinates (in chi's order) and every per-coordinate list with them."""
    new = [c for c in UNCERTAINTY_COORDS if c in coords]
    edits.carry_lists(u, _LISTS, list(u.get("coords") or []), new)
    u["coords"] = new


def rename_uncertainty(d: dict, old: str, new: str) -> None:
    edits.find(d["uncertainties"], old)["name"] = new
    for e in d["estimators"]:
        e["uncertainties"] = [new if n == old else n for n in e["uncertainties"]]


class UncertaintiesPanel(ItemPanel):
    """An object's uncertainty coordinates chi_u (any of x y z roll pitch
    yaw in its own modelled frame, radius for a cylinder or sphere), the
    Gaussian prior, the process model and its noise."""

    kind = "uncertainty"
    key = "uncertainties"

    def __init__(self, gui, state, binder, refresh_all):
        super().__init__(gui, state, binder, refresh_all)
        self.add = gui.add_button("Add uncertainty", hint="x, y, z of the first world object without one")
        self.add_rename_remove(rename_uncertainty, lambda d, n: edits.remove(d["uncertainties"], n))
        gui.add_divider()
        b, item, udict, put = binder, self.item, self.item_dict, self.put

        self.object = b.bind(gui.add_dropdown("object", (NONE,), hint="a world-anchored object (or one on it)"),
                             "uncertainty object", lambda s: item(s).object, put("object"))
        self.coords: dict[str, object] = {}
        with gui.add_folder("coordinates chi_u (object's modelled frame)"):
            for x in UNCERTAINTY_COORDS:
                unit = "rad" if x in ANGULAR else "m"
                hint = "real minus modelled radius (cylinders, spheres)" if x == "radius" else \
                    f"T_real = T_model * Delta(chi): the {x} of Delta"
                self.coords[x] = b.bind(
                    gui.add_checkbox(f"{x} [{unit}]", False, hint=hint), f"uncertainty coordinate {x}",
                    lambda s, x=x: x in item(s).coords,
                    lambda d, v, x=x: set_uncertainty_coords(
                        udict(d), edits.toggle(udict(d)["coords"], x, v, UNCERTAINTY_COORDS)))
        self.model = b.bind(gui.add_dropdown("process model", process_models(), hint=_models_hint()),
                            "uncertainty model", lambda s: item(s).model, put("model"))
        scal = b.bind_scalars
        self.sigma = scal(gui.add_text("prior sigma [m, rad]", "0.01"), "uncertainty sigma",
                          lambda s: item(s).sigma, put("sigma"))
        self.mean = scal(gui.add_text("prior mean [m, rad]", "0", hint="where the controller starts"),
                         "uncertainty mean", lambda s: item(s).mean, put("mean"))
        self.process_noise = scal(
            gui.add_text("process noise", "0", hint=UncertaintySpec.model_fields["process_noise"].description),
            "uncertainty process_noise", lambda s: item(s).process_noise, put("process_noise"))
        self.rate_sigma = scal(gui.add_text("rate prior sigma [m/s, rad/s]", "0.1"), "uncertainty rate_sigma",
                               lambda s: item(s).rate_sigma, put("rate_sigma"))
        self.rate_mean = scal(gui.add_text("rate prior mean [m/s, rad/s]", "0"), "uncertainty rate_mean",
                              lambda s: item(s).rate_mean, put("rate_mean"))
        self.add_extra_fields({"name", "object", "coords", "model", *_LISTS})

        def do_add(_):
            spec = state.spec
            taken = {u.object for u in spec.uncertainties}
            free = [o.name for o in spec.objects if o.parent == "world" and o.name not in taken] or \
                   [o.name for o in spec.objects] or [""]
            name = edits.unique_name([u.name for u in spec.uncertainties], f"{free[0]}_pose" if free[0] else
                                     "uncertainty")
            new = {"name": name, "object": free[0], "coords": ["x", "y", "z"], "sigma": 0.01}
            if binder.edit(f"add uncertainty {name}", lambda d: d["uncertainties"].append(new)):
                self.choose(name)

        self.add.on_click(do_add)

    def refresh(self, spec: TaskSpec) -> None:
        self.refresh_common(spec)
        set_options(self.object, [o.name for o in spec.objects] or [NONE])
        set_options(self.model, process_models())
        try:
            u = self.item(spec)
        except LookupError:
            u = None
        rates = u is not None and u.has_rate  # its process model estimates the rates too
        show(self.rate_sigma, rates)
        show(self.rate_mean, rates)
        for h in (self.object, self.model, self.sigma, self.mean, self.process_noise, self.rename, self.remove,
                  *self.coords.values()):
            h.disabled = u is None
