"""The HTML report of a sweep: ``report.html`` and its ``report_*.png`` in the sweep's folder.

It shows where a task fails: the success rate with its 95% Wilson interval,
the outcome counts, a histogram per KPI (successful and failed runs stacked),
the outcome against each varied quantity, a success-rate surface over two
grid quantities, the worst runs and the failed runs with links to their saved
cases (``taskspec run <case>`` reproduces one).

Wilson score interval of k successes in n trials, z = 1.96 for 95%:
p̂ = k/n, centre c = (p̂ + z²/2n) / (1 + z²/n),
half width h = z·sqrt(p̂(1-p̂)/n + z²/4n²) / (1 + z²/n), interval [c - h, c + h].
Unlike p̂ ± z·sqrt(p̂(1-p̂)/n) it stays inside [0, 1] and is not empty at k = 0
or k = n (at k = 0 its upper end is z²/(n + z²), 0.2775 for n = 10).

Figures are ``matplotlib.figure.Figure`` (no pyplot: thread-safe, no backend
switch); every file is written to a temporary name and renamed. Stale
``report_*.png`` of an earlier report (e.g. of the partial sweep) that this
one does not use are removed. Odd data (no rows, one run, every run failed,
a KPI never available) never raises: the page says what it could not show.
"""

from __future__ import annotations

import html
import math
import re
from collections import Counter
from pathlib import Path

import numpy as np
from matplotlib.figure import Figure

from ..run.outputs import atomic_write

Z95 = 1.959963984540054
MAX_FAILED = 50  # failed runs listed by name
MAX_CATEGORIES = 12  # a grid/choice with at most this many values is drawn per value
OK_C, FAIL_C = "#2a9d46", "#d1495b"
OUTCOMES = ("ok", "failure", "error", "interrupted", "invalid")
BASE_KEYS = {"run", "cell", "rep", "success", "outcome", "final_phase", "error_phase", "exit_code", "message",
             "ticks", "duration_s", "time_to_success", "non_optimal_ticks", "wall_s", "case"}
CSS = ("body{font-family:sans-serif;max-width:1100px;margin:1em auto;padding:0 1em;color:#222}"
       "table{border-collapse:collapse;margin:.5em 0}td,th{border:1px solid #ccc;padding:2px 6px;"
       "text-align:left;font-size:90%}th{background:#f0f0f0}.warn{background:#fff3cd;padding:.5em;"
       "border:1px solid #e0c060}.note{color:#666}code{background:#f4f4f4;padding:0 3px}img{max-width:100%}")


def wilson_interval(successes: int, n: int, z: float = Z95) -> tuple[float, float]:
    """95% Wilson score interval of a binomial proportion; (0.0, 1.0) for n == 0 (see the module docstring).
    The ends are clamped to [0, 1] and to contain p̂ against rounding."""
    if n <= 0:
        return (0.0, 1.0)
    if not 0 <= successes <= n:
        raise ValueError(f"successes must be in [0, n={n}], got {successes}")
    p, z2 = successes / n, z * z
    d = 1.0 + z2 / n
    c = (p + z2 / (2 * n)) / d
    h = z * math.sqrt(p * (1 - p) / n + z2 / (4 * n * n)) / d
    return (min(max(0.0, c - h), p), max(min(1.0, c + h), p))


# -- small helpers --------------------------------------------------------------------------------------------

def _e(x) -> str:
    return html.escape(str(x), quote=True)


def _ok(r: dict) -> bool:
    v = r.get("success")
    return v is True or (not isinstance(v, str) and v == 1) or (isinstance(v, str) and v.lower() == "true")


def _num(v) -> float | None:
    """A finite float, or None (None, NaN, inf, bool, str are not numbers here)."""
    if isinstance(v, bool) or not isinstance(v, (int, float, np.integer, np.floating)):
        return None
    v = float(v)
    return v if math.isfinite(v) else None


def _fmt(v) -> str:
    if v is None or (isinstance(v, float) and math.isnan(v)):
        return "–"
    if isinstance(v, (float, np.floating)) and not isinstance(v, bool):
        return f"{float(v):.4g}"
    return str(v)


def _sort_key(v):
    n = _num(v)
    return (0, n, "") if n is not None else (1, 0.0, str(v)) if v is not None else (2, 0.0, "")


def _unit(kpi: str, units: dict | None = None) -> str:
    if units and kpi in units:  # the sweep knows: a force constraint's errors are in N
        return units[kpi]
    head = kpi.split(".", 1)[0]
    return {"peak_force": "N", "rms_force": "N", "final_error": "m or rad", "max_error": "m or rad",
            "nees": "dimensionless", "status": "ticks"}.get(head, "")


def _label(kpi: str, units: dict | None = None) -> str:
    u = _unit(kpi, units)
    return f"{kpi} [{u}]" if u else kpi


def _pct(x: float) -> str:
    return f"{100 * x:.1f}%"


def _rate(k: int, n: int) -> str:
    lo, hi = wilson_interval(k, n)
    return f"{k}/{n} = {_pct(k / n)} (95% Wilson interval {_pct(lo)} – {_pct(hi)})" if n else "0/0 (no runs)"


def _link(case) -> str:
    """A link to a saved case (a relative path under out/), or '–'."""
    if not isinstance(case, str) or not case or re.match(r"^[A-Za-z][A-Za-z0-9+.-]*:", case):
        return "–"
    return f'<a href="{_e(case)}">{_e(case)}</a>'


def _table(head: list[str], rows: list[list[str]]) -> str:
    """An HTML table; ``head`` is escaped here, cells must be HTML already."""
    h = "".join(f"<th>{_e(c)}</th>" for c in head)
    b = "".join("<tr>" + "".join(f"<td>{c}</td>" for c in r) + "</tr>" for r in rows)
    return f"<table><tr>{h}</tr>{b}</table>"


class _Files:
    """The PNGs of one report: unique, safe names (case-insensitively: not every file system tells A from a)."""

    def __init__(self, out: Path):
        self.out, self.written, self.taken = out, [], set()

    def name(self, kind: str, label: str) -> str:
        base = "report_" + kind + "_" + (re.sub(r"[^A-Za-z0-9_.-]+", "_", label).strip("._-")[:60] or "x")
        name, n = base + ".png", 2
        while name.lower() in self.taken:
            name, n = f"{base}_{n}.png", n + 1
        self.taken.add(name.lower())
        return name

    def save(self, fig: Figure, kind: str, label: str) -> str:
        """Write ``fig``; the <img> of it (or a note saying why it could not be drawn)."""
        name = self.name(kind, label)
        try:
            atomic_write(self.out / name, lambda f: fig.savefig(f, format="png", dpi=100))
        except Exception as exc:  # noqa: BLE001 - a report never fails on a figure
            return f'<p class="warn">Could not draw {_e(label)}: {_e(exc)}</p>'
        self.written.append(name)
        return f'<img src="{_e(name)}" alt="{_e(label)}">'


def _rates(groups: list[tuple[str, list[bool]]]) -> tuple[list[str], list[int], list[int]]:
    return [g for g, _ in groups], [sum(s) for _, s in groups], [len(s) for _, s in groups]


def _bars(ax, labels: list[str], ks: list[int], ns: list[int], x=None, width=0.8) -> None:
    """Success rate per group as bars with Wilson error bars and k/n above each."""
    x = np.arange(len(labels)) if x is None else np.asarray(x)
    p = np.array([k / n for k, n in zip(ks, ns)])
    ci = np.array([wilson_interval(k, n) for k, n in zip(ks, ns)]).reshape(-1, 2)
    ax.bar(x, p, width=width, color=OK_C, alpha=0.6)
    ax.errorbar(x, p, yerr=np.abs(np.vstack([p - ci[:, 0], ci[:, 1] - p])), fmt="none", ecolor="k", capsize=3)
    for xi, k, n, hi in zip(x, ks, ns, ci[:, 1]):
        ax.text(xi, min(hi + 0.02, 1.02), f"{k}/{n}", ha="center", va="bottom", fontsize=7)
    ax.set_ylim(0, 1.12)
    ax.set_ylabel("success rate")


def _rate_rows(labels, ks, ns) -> list[list[str]]:
    out = []
    for g, k, n in zip(labels, ks, ns):
        lo, hi = wilson_interval(k, n)
        out.append([_e(g), f"{k}/{n}", _pct(k / n), f"{_pct(lo)} – {_pct(hi)}"])
    return out


# -- sections -------------------------------------------------------------------------------------------------

def _kpi_section(files: _Files, meta: dict, rows: list[dict], vary_names: set[str]) -> str:
    keys = list(meta.get("kpis") or [])
    if not keys:
        seen = dict.fromkeys(k for r in rows for k in r)
        keys = [k for k in seen if "." in k and k not in vary_names and k not in BASE_KEYS
                and not k.startswith("status.")]
    if not keys:
        return "<h2>KPIs</h2><p>No KPI in the runs.</p>"
    parts = ["<h2>KPIs</h2>"]
    for k in keys:
        good = [v for r in rows if _ok(r) and (v := _num(r.get(k))) is not None]
        bad = [v for r in rows if not _ok(r) and (v := _num(r.get(k))) is not None]
        missing = len(rows) - len(good) - len(bad)
        parts.append(f"<h3>{_e(_label(k, meta.get('units')))}</h3>")
        if not good and not bad:
            parts.append(f"<p>No value of {_e(k)} in any run (not available).</p>")
            continue
        allv = np.array(good + bad)
        fig = Figure(figsize=(6, 3))
        ax = fig.add_subplot()
        lo, hi = float(allv.min()), float(allv.max())
        bins = np.linspace(lo, hi, min(30, max(5, int(math.sqrt(len(allv))) + 1))) if hi > lo else \
            np.array([lo - 0.5, lo + 0.5]) if lo == 0 else np.array([lo - abs(lo) * 0.05, lo + abs(lo) * 0.05])
        ax.hist([good, bad], bins=bins, stacked=True, color=[OK_C, FAIL_C],
                label=[f"successful ({len(good)})", f"failed ({len(bad)})"])
        ax.set_xlabel(_label(k, meta.get("units")))
        ax.set_ylabel("runs")
        ax.legend(fontsize=8)
        fig.tight_layout()
        parts.append(files.save(fig, "kpi", k))
        parts.append(f"<p class='note'>{len(allv)} values, median {_fmt(float(np.median(allv)))}, "
                     f"max {_fmt(hi)}" + (f"; {missing} runs without a value" if missing else "") + "</p>")
    return "".join(parts)


def _values(rows: list[dict], name: str) -> list:
    """The values of a varied quantity per run; None where absent, NaN or infinite."""
    return [None if v is None or (isinstance(v, float) and not math.isfinite(v)) else v
            for v in (r.get(name) for r in rows)]


def _is_categorical(q: dict, vals: list) -> bool:
    present = [v for v in vals if v is not None]
    if any(isinstance(v, (str, bool)) for v in present) or any(_num(v) is None for v in present):
        return True
    few = len(set(present)) <= MAX_CATEGORIES
    return few and (bool(q.get("grid")) or q.get("dist") in ("grid", "choice", "linspace", "fixed"))


def _vary_section(files: _Files, meta: dict, rows: list[dict]) -> str:
    vary = [q for q in meta.get("vary") or [] if isinstance(q, dict) and "name" in q]
    if not vary:
        return "<h2>Outcome against the varied quantities</h2><p>Nothing was varied.</p>"
    worst_by = meta.get("worst_by") or ""
    parts = ["<h2>Outcome against the varied quantities</h2>"]
    for q in vary:
        name = str(q["name"])
        args = ", ".join(_fmt(a) for a in q.get("args") or [])
        parts.append(f"<h3>{_e(name)}</h3><p class='note'>{_e(q.get('dist', '?'))}({_e(args)})"
                     + (" — grid" if q.get("grid") else "") + "</p>")
        vals = _values(rows, name)
        distinct = sorted({v for v in vals if v is not None}, key=_sort_key)
        if not distinct:
            parts.append("<p>No run has a value of it.</p>")
            continue
        if len(distinct) == 1:
            parts.append(f"<p>Every run has the one value {_e(_fmt(distinct[0]))}: no plot.</p>")
            continue
        if _is_categorical(q, vals):
            groups = [(_fmt(d), [_ok(r) for r, v in zip(rows, vals) if v == d and type(v) is type(d)])
                      for d in distinct]
            labels, ks, ns = _rates(groups)
            fig = Figure(figsize=(min(12, 2 + 0.6 * len(labels)), 3))
            ax = fig.add_subplot()
            _bars(ax, labels, ks, ns)
            ax.set_xticks(np.arange(len(labels)), labels, rotation=30 if len(labels) > 6 else 0, fontsize=8)
            ax.set_xlabel(name)
            fig.tight_layout()
            parts.append(files.save(fig, "vary", name))
            parts.append(_table([name, "k/n", "rate", "95% interval"], _rate_rows(labels, ks, ns)))
            continue
        pts = [(x, _ok(r), r) for r, v in zip(rows, vals) if (x := _num(v)) is not None]
        xs = np.array([p[0] for p in pts])
        lo, hi = float(xs.min()), float(xs.max())
        nb = max(2, min(10, int(round(math.sqrt(len(xs))))))
        edges = np.linspace(lo, hi, nb + 1)
        idx = np.clip(np.searchsorted(edges, xs, side="right") - 1, 0, nb - 1)
        used = [b for b in range(nb) if np.any(idx == b)]
        ks = [sum(1 for (_, s, _), i in zip(pts, idx) if i == b and s) for b in used]
        ns = [int(np.sum(idx == b)) for b in used]
        labels = [f"[{_fmt(edges[b])}, {_fmt(edges[b + 1])}{']' if b == nb - 1 else ')'}" for b in used]
        fig = Figure(figsize=(6, 5))
        ax, ax2 = fig.subplots(2, 1, sharex=True)
        _bars(ax, labels, ks, ns, x=[(edges[b] + edges[b + 1]) / 2 for b in used], width=(hi - lo) / nb * 0.9)
        ax.set_title(f"success rate per bin of {name}", fontsize=9)
        ok = np.array([s for _, s, _ in pts])
        if worst_by:
            ys = np.array([_num(r.get(worst_by)) if _num(r.get(worst_by)) is not None else np.nan for *_, r in pts])
            ax2.set_ylabel(_label(worst_by, meta.get("units")), fontsize=8)
        else:
            ys = ok.astype(float) + np.random.default_rng(0).uniform(-0.08, 0.08, len(ok))
            ax2.set_yticks([0, 1], ["failed", "ok"])
        for m, c, lab in ((ok, OK_C, "successful"), (~ok, FAIL_C, "failed")):
            ax2.scatter(xs[m], ys[m], s=10, color=c, label=lab, alpha=0.8)
        ax2.set_xlabel(name)
        ax2.legend(fontsize=7)
        fig.tight_layout()
        parts.append(files.save(fig, "vary", name))
        note = f"; {len(rows) - len(pts)} runs without a value" if len(pts) < len(rows) else ""
        if worst_by and np.all(np.isnan(ys)):
            note += f"; no run has a value of {worst_by}"
        parts.append(_table(["bin", "k/n", "rate", "95% interval"], _rate_rows(labels, ks, ns))
                     + (f"<p class='note'>{_e(note[2:])}</p>" if note else ""))
    return "".join(parts)


def _surface_section(files: _Files, meta: dict, rows: list[dict]) -> str:
    grids = [str(q["name"]) for q in meta.get("vary") or [] if isinstance(q, dict) and q.get("grid") and "name" in q]
    if len(grids) < 2:
        return ""
    a, b = grids[:2]
    parts = [f"<h2>Success-rate surface: {_e(a)} × {_e(b)}</h2>"]
    if len(grids) > 2:
        parts.append(f"<p>{len(grids)} grid quantities: this is the first two, marginalising over "
                     f"{_e(', '.join(grids[2:]))} (every run of a cell counts).</p>")
    va, vb = _values(rows, a), _values(rows, b)
    xa = sorted({v for v in va if v is not None}, key=_sort_key)
    yb = sorted({v for v in vb if v is not None}, key=_sort_key)
    if not xa or not yb:
        return "".join(parts) + "<p>No run has values of both.</p>"
    k = np.zeros((len(yb), len(xa)), int)
    n = np.zeros_like(k)
    ia, ib = {(type(v), v): i for i, v in enumerate(xa)}, {(type(v), v): i for i, v in enumerate(yb)}
    for r, x, y in zip(rows, va, vb):
        i, j = ib.get((type(y), y)), ia.get((type(x), x))
        if i is not None and j is not None:
            n[i, j] += 1
            k[i, j] += _ok(r)
    rate = np.where(n > 0, k / np.maximum(n, 1), np.nan)
    fig = Figure(figsize=(min(12, 2.5 + 0.7 * len(xa)), min(10, 1.8 + 0.45 * len(yb))))
    ax = fig.add_subplot()
    im = ax.imshow(np.ma.masked_invalid(rate), cmap="RdYlGn", vmin=0, vmax=1, origin="lower", aspect="auto")
    fs = 8 if len(xa) * len(yb) <= 100 else 6
    for i in range(len(yb)):
        for j in range(len(xa)):
            ax.text(j, i, f"{k[i, j]}/{n[i, j]}" if n[i, j] else "–", ha="center", va="center", fontsize=fs)
    ax.set_xticks(range(len(xa)), [_fmt(v) for v in xa], fontsize=8, rotation=30 if len(xa) > 8 else 0)
    ax.set_yticks(range(len(yb)), [_fmt(v) for v in yb], fontsize=8)
    ax.set_xlabel(a)
    ax.set_ylabel(b)
    fig.colorbar(im, ax=ax, label="success rate")
    fig.tight_layout()
    parts.append(files.save(fig, "surface", f"{a}_x_{b}"))
    return "".join(parts)


def _runs_sections(meta: dict, rows: list[dict]) -> str:
    names = [str(q["name"]) for q in meta.get("vary") or [] if isinstance(q, dict) and "name" in q]
    by_run = {r.get("run"): r for r in rows}
    worst_by = meta.get("worst_by") or ""
    parts = ["<h2>Worst runs" + (f" (by {_e(worst_by)})" if worst_by else "") + "</h2>"]
    worst = [by_run[i] for i in meta.get("worst") or []
             if isinstance(i, (int, np.integer)) and i in by_run]
    if worst:
        head = ["run", *names, "outcome", *([worst_by] if worst_by else []), "message", "case"]
        body = [[_e(r.get("run")), *(_e(_fmt(r.get(q))) for q in names), _e(r.get("outcome")),
                 *([_e(_fmt(r.get(worst_by)))] if worst_by else []), _e(str(r.get("message") or "")[:300]),
                 _link(r.get("case"))] for r in worst]
        parts.append(_table(head, body))
    else:
        parts.append("<p>No worst runs were chosen.</p>")
    case = next((r["case"] for r in worst + rows if _link(r.get("case")) != "–"), None)
    if case:
        parts.append(f"<p>To reproduce a run, from this report's folder: <code>taskspec run {_e(case)}</code></p>")
    failed = [r for r in rows if not _ok(r)]
    parts.append(f"<h2>Failed runs: {len(failed)}</h2>")
    if failed:
        items = "".join(f"<li>run {_e(r.get('run'))} — {_e(r.get('outcome'))}"
                        + (f", phase {_e(r.get('error_phase') or r.get('final_phase'))}"
                           if r.get("error_phase") or r.get("final_phase") else "")
                        + f": {_link(r.get('case'))} {_e(str(r.get('message') or '')[:200])}</li>"
                        for r in failed[:MAX_FAILED])
        more = f"<p>… and {len(failed) - MAX_FAILED} more (see the table).</p>" if len(failed) > MAX_FAILED else ""
        parts.append(f"<ul>{items}</ul>{more}")
    return "".join(parts)


def _header(meta: dict, rows: list[dict]) -> str:
    done, total = meta.get("done", len(rows)), meta.get("total", "?")
    el = _num(meta.get("elapsed_s")) or 0.0
    tput = f"{done / el:.3g} runs/s" if el > 0 and _num(done) is not None else "–"
    info = [("task", meta.get("task", "?")), ("seed", meta.get("seed", "?")),
            ("runs", f"{done} / {total}" + ("" if meta.get("complete") else " (partial)")),
            ("cells × runs per cell", f"{meta.get('cells', '?')} × {meta.get('runs_per_cell', '?')}"),
            ("engine", meta.get("engine", "?")), ("workers", meta.get("workers", "?")),
            ("elapsed", f"{el:.1f} s" + (f" ({int(el // 3600)}:{int(el % 3600 // 60):02d}:{int(el % 60):02d})"
                                         if el >= 60 else "")), ("throughput", tput), ("table", meta.get("table", "runs.csv"))]
    out = f"<h1>Sweep {_e(meta.get('name', ''))}</h1>" + _table(["", ""], [[_e(a), _e(b)] for a, b in info])
    if not meta.get("complete"):
        out += (f"<p class='warn'><b>Partial sweep</b>: {_e(done)} of {_e(total)} planned runs done; "
                "everything below covers the finished runs only.</p>")
    return out


def _outcome_section(rows: list[dict]) -> str:
    k, n = sum(_ok(r) for r in rows), len(rows)
    parts = [f"<h2>Success</h2><p><b>Success rate: {_e(_rate(k, n))}</b></p>"]
    if not n:
        return "".join(parts) + "<p class='warn'>No finished runs: nothing to report yet.</p>"
    if n == 1:
        parts.append("<p class='warn'>Only one run: the interval is wide and the plots say little.</p>")
    if k == 0:
        parts.append("<p class='warn'>Every run failed.</p>")
    for key, title in (("outcome", "outcome"), ("final_phase", "final phase"), ("error_phase", "error phase")):
        c = Counter(_fmt(r.get(key)) for r in rows)
        order = [o for o in OUTCOMES if o in c] if key == "outcome" else []
        order += [o for o, _ in c.most_common() if o not in order]
        parts.append(_table([title, "runs"], [[_e(o), str(c[o])] for o in order]))
    return "".join(parts)


def write_report(out: Path, meta: dict, rows: list[dict]) -> list[str]:
    """Write out/report.html and its PNGs (into out/, names prefixed 'report_'); return the file names written
    (relative to out, PNGs first, report.html last). Written atomically (temp file + os.replace) each. Never
    raises on odd data (no rows, all NaN KPI, one run, every run failed): it says so in the page."""
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    meta = dict(meta or {})
    rows = [r for r in rows or [] if isinstance(r, dict)]
    files = _Files(out)
    body = [_header(meta, rows), _outcome_section(rows)]
    if rows:
        names = {str(q.get("name")) for q in meta.get("vary") or [] if isinstance(q, dict)}
        for section in (lambda: _kpi_section(files, meta, rows, names), lambda: _vary_section(files, meta, rows),
                        lambda: _surface_section(files, meta, rows)):
            try:
                body.append(section())
            except Exception as exc:  # noqa: BLE001 - a report never fails on odd data
                body.append(f"<p class='warn'>Could not draw this section: {_e(type(exc).__name__)}: {_e(exc)}</p>")
    body.append(_runs_sections(meta, rows))
    page = (f"<!DOCTYPE html><html><head><meta charset='utf-8'><title>Sweep {_e(meta.get('name', ''))}</title>"
            f"<style>{CSS}</style></head><body>{''.join(body)}</body></html>\n")
    atomic_write(out / "report.html", lambda f: f.write(page.encode("utf-8")))
    for stale in out.glob("report_*.png"):
        if stale.name not in files.written:
            stale.unlink(missing_ok=True)
    return [*files.written, "report.html"]
