"""What the runner writes about sensing and estimation: ``summary.json``
entries, CSV columns and one plot per estimator.

Summary, per estimator E (``estimation.<E>``): the final estimate error per
coordinate (estimate - truth, [m, rad]; rates too for constant velocity),
its final standard deviations, the status counts, and the filter's NEES
(normalised estimation error squared, e^T P^-1 e against the truth) over
the ticks it fused readings:

- ``mean``: the time average, for ``dof`` = the state dimension n;
- ``interval_95``: its 95% interval chi2(0.025 / 0.975, n N_eff) / N_eff, with
  N_eff = N / tau the effective number of independent samples of the NEES
  series (tau: the integrated autocorrelation time, Geyer's initial positive
  sequence): consecutive NEES values of a filter are strongly correlated,
  and the interval of N independent ones would be far too narrow;
- ``interval_95_iid`` (that naive interval) and ``inside``.

The plot ``estimator_<E>.png``: per coordinate the estimate, the truth and
the +-3 sigma band over time.
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np

from ..sensing.layout import sensing_layout

STATUS_LABELS = {0: "ok", 1: "rejected", 2: "diverged", 3: "error", 4: "disabled"}


def integrated_autocorrelation(x: np.ndarray) -> float:
    """tau = 1 + 2 sum_k rho_k, summed in pairs while the pair sums stay positive (Geyer)."""
    n = len(x)
    if n < 4:
        return 1.0
    xc = x - x.mean()
    v = float(xc @ xc)
    if v <= 0.0:
        return 1.0
    f = np.fft.rfft(xc, 2 * n)
    ac = np.fft.irfft(f * np.conj(f))[:n] / v
    tau = 1.0
    for k in range(1, n - 1, 2):
        s = ac[k] + ac[k + 1]
        if s <= 0.0:
            break
        tau += 2.0 * s
    return max(tau, 1.0)


def nees_statistics(nees: np.ndarray, dof: int) -> dict:
    from scipy import stats

    x = nees[np.isfinite(nees)]
    if not len(x):
        return {"samples": 0, "dof": dof}
    N = len(x)
    tau = integrated_autocorrelation(x)
    ess = N / tau
    mean = float(x.mean())
    lo, hi = stats.chi2.ppf(0.025, ess * dof) / ess, stats.chi2.ppf(0.975, ess * dof) / ess
    lo_iid, hi_iid = stats.chi2.ppf(0.025, N * dof) / N, stats.chi2.ppf(0.975, N * dof) / N
    return {"mean": mean, "dof": dof, "samples": N, "tau": float(tau), "effective_samples": float(ess),
            "interval_95": [float(lo), float(hi)], "interval_95_iid": [float(lo_iid), float(hi_iid)],
            "inside": bool(lo <= mean <= hi)}


def summarize_sensing(log) -> dict | None:
    """The ``estimation`` and ``sensors`` entries of summary.json (None: no sensing)."""
    task, a = log.task, log.arrays
    lay = sensing_layout(task.spec)
    if lay is None:
        return None
    spec = task.spec
    out: dict = {"estimators": {}, "sensors": {}}
    units = {u.name: u for u in spec.uncertainties}
    for e in spec.estimators:
        entry: dict = {"uncertainties": {}}
        n_state = 0
        for name in e.uncertainties:
            u = units[name]
            est, tru, sd = a[f"U/{name}/estimate"], a[f"U/{name}/truth"], a[f"U/{name}/sigma"]
            err = est[-1] - tru[-1]
            ue = {"coords": list(u.coords), "final_error": err.tolist(), "final_abs_error": np.abs(err).tolist(),
                  "final_sigma": sd[-1].tolist(), "final_estimate": est[-1].tolist(), "truth": tru[-1].tolist()}
            n_state += len(u.coords)
            if u.has_rate:
                rerr = a[f"U/{name}/rate"][-1] - a[f"U/{name}/rate_truth"][-1]
                ue["final_rate_error"] = rerr.tolist()
                ue["final_rate_sigma"] = a[f"U/{name}/rate_sigma"][-1].tolist()
                n_state += len(u.coords)
            entry["uncertainties"][name] = ue
        st = a[f"E/{e.name}/status"]
        entry["status_counts"] = {STATUS_LABELS.get(int(s), str(int(s))): int(np.count_nonzero(st == s))
                                  for s in np.unique(st)}
        rows = a[f"E/{e.name}/rows"]
        entry["update_ticks"] = int(np.count_nonzero(rows > 0))
        entry["nees"] = nees_statistics(a[f"E/{e.name}/nees"][rows > 0], n_state)
        nis = a[f"E/{e.name}/nis"][rows > 0]
        nis = nis[np.isfinite(nis)]
        if len(nis):
            entry["nis_mean"] = float(nis.mean())
        entry["feedforward"] = bool(e.feedforward)
        entry["enabled"] = bool(e.enabled)
        out["estimators"][e.name] = entry
    for s in spec.sensors:
        y = a[f"S/{s.name}/y"]
        out["sensors"][s.name] = {"kind": s.kind, "readings": int(np.count_nonzero(np.isfinite(y).all(axis=1))),
                                  "labels": lay.sensor(s.name).labels}
    return out


def csv_columns(log) -> tuple[list[np.ndarray], list[str]]:
    """The sensing columns of log.csv (every U/, S/, E/ and z_true key)."""
    cols, names = [], []
    a = log.arrays
    for key in sorted(k for k in a if k.startswith(("U/", "S/", "E/")) or k.endswith("/z_true")):
        v = np.asarray(a[key], dtype=float)
        if v.ndim == 1:
            cols.append(v[:, None])
            names.append(key)
        else:
            cols.append(v)
            names += [f"{key}[{i}]" for i in range(v.shape[1])]
    return cols, names


def estimator_plots(log, out: Path, plt, finish, names: dict[str, str] | None = None) -> list[Path]:
    """One figure per estimator: estimate and truth with a +-3 sigma band per coordinate, in
    ``out / names[E]`` (default ``estimator_<E>.png``)."""
    a, spec = log.arrays, log.task.spec
    t = a["t"]
    files = []
    units = {u.name: u for u in spec.uncertainties}
    for e in spec.estimators:
        panels = [(name, i, c) for name in e.uncertainties for i, c in enumerate(units[name].coords)]
        if not panels:
            continue
        fig, axes = plt.subplots(len(panels), 1, figsize=(8, 1.2 + 2.0 * len(panels)), sharex=True, squeeze=False)
        for ax, (name, i, c) in zip(axes[:, 0], panels):
            est, tru, sd = a[f"U/{name}/estimate"][:, i], a[f"U/{name}/truth"][:, i], a[f"U/{name}/sigma"][:, i]
            angular = c in ("roll", "pitch", "yaw")
            k = 180.0 / math.pi if angular else 1e3
            ax.fill_between(t, (est - 3 * sd) * k, (est + 3 * sd) * k, color="C0", alpha=0.2, lw=0,
                            label="+-3 sigma")
            ax.plot(t, est * k, color="C0", lw=1.2, label="estimate")
            ax.plot(t, tru * k, "--", color="C3", lw=1.0, label="truth")
            late = t >= t[0] + 0.1 * (t[-1] - t[0])  # the prior's sigma would squash the rest
            vals = np.concatenate([tru * k, est[late] * k])
            lo, hi = np.nanmin(vals), np.nanmax(vals)
            pad = max(0.15 * (hi - lo), 0.5 if not angular else 0.05)
            ax.set_ylim(lo - pad, hi + pad)
            ax.set_ylabel(f"{name}.{c} [{'deg' if angular else 'mm'}]")
            ax.grid(alpha=0.3)
        files.append(finish(plt, fig, axes, f"{spec.name}: estimator {e.name}", "upper right",
                            out / (names or {}).get(e.name, f"estimator_{e.name}.png")))
    return files


__all__ = ["csv_columns", "estimator_plots", "integrated_autocorrelation", "nees_statistics", "summarize_sensing"]
