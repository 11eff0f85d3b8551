"""The sweep's HTML report: the Wilson interval against known values, and
report.html with its PNGs on synthetic sweeps, ordinary and degenerate."""

from __future__ import annotations

import re

import numpy as np
import pytest

from taskspec.solver.sweep.report import wilson_interval, write_report

VARY = [
    {"name": "mass", "dist": "grid", "args": [0.5, 1.0, 2.0], "grid": True},
    {"name": "friction", "dist": "grid", "args": [0.2, 0.8], "grid": True},
    {"name": "offset_x", "dist": "normal", "args": [0.0, 0.01], "grid": False},
]


def make_rows(n: int = 60, *, seed: int = 0, all_fail: bool = False) -> list[dict]:
    """``n`` runs over a 3x2 grid of mass x friction and a normal offset; a run fails when the mass is 2.0 and
    the friction 0.2, or when the offset is beyond 0.012."""
    rng = np.random.default_rng(seed)
    rows = []
    for i in range(n):
        cell = i % 6
        mass, fric = VARY[0]["args"][cell // 2], VARY[1]["args"][cell % 2]
        off = float(rng.normal(0.0, 0.01))
        ok = not all_fail and not (mass == 2.0 and fric == 0.2) and abs(off) < 0.012
        rows.append({
            "run": i, "cell": cell, "rep": i // 6, "success": ok, "outcome": "ok" if ok else "failure",
            "final_phase": "place" if ok else "grasp", "error_phase": None if ok else "grasp",
            "exit_code": 0 if ok else 1, "message": "" if ok else f"slipped <at> {i}", "ticks": 500,
            "duration_s": 1.0, "time_to_success": 0.8 if ok else None, "non_optimal_ticks": 0, "wall_s": 0.2,
            "mass": mass, "friction": fric, "offset_x": off,
            "peak_force.contact": 10.0 * mass + (0 if ok else 30.0), "rms_force.contact": 5.0 * mass,
            "max_error.reach": abs(off) * 2, "final_error.reach": abs(off), "nees.ekf": 1.0 + 0.1 * i,
            "status.optimal": 500, "case": f"cases/run_{i:06d}.json" if not ok else None,
        })
    return rows


def make_meta(rows: list[dict], **extra) -> dict:
    worst = [r["run"] for r in sorted(rows, key=lambda r: -(r["peak_force.contact"] or 0))[:5]]
    meta = {"name": "pick", "task": "pick.json", "seed": 7, "runs_per_cell": 10, "cells": 6, "total": 60,
            "done": len(rows), "complete": len(rows) == 60, "vary": VARY, "kpis": [], "worst_by": "peak_force.contact",
            "worst": worst if rows else [], "engine": "kinematic", "workers": 4, "elapsed_s": 12.0,
            "table": "runs.csv"}
    meta.update(extra)
    return meta


def images(page: str) -> list[str]:
    return re.findall(r'<img src="([^"]+)"', page)


# -- Wilson ---------------------------------------------------------------------------------------------------

def test_wilson_known_values():
    lo, hi = wilson_interval(0, 10)
    assert lo == 0.0 and hi == pytest.approx(0.2775, abs=1e-4)
    assert wilson_interval(5, 10) == pytest.approx((0.2366, 0.7634), abs=1e-3)
    lo, hi = wilson_interval(10, 10)
    assert hi == 1.0 and lo == pytest.approx(0.7225, abs=1e-4)
    assert wilson_interval(0, 0) == (0.0, 1.0)
    # k = 0: the upper end is z^2 / (n + z^2)
    z = 1.959963984540054
    assert wilson_interval(0, 37)[1] == pytest.approx(z * z / (37 + z * z), rel=1e-12)


def test_wilson_contains_estimate_and_shrinks():
    for n in (1, 2, 3, 7, 10, 50, 1000, 10**6):
        for k in sorted({0, 1, n // 3, n // 2, n - 1, n}):
            if not 0 <= k <= n:
                continue
            lo, hi = wilson_interval(k, n)
            assert 0.0 <= lo <= k / n <= hi <= 1.0, (k, n, lo, hi)
    assert np.diff([wilson_interval(n // 2, n)[1] - wilson_interval(n // 2, n)[0] for n in (10, 100, 1000)]).max() < 0
    # a wider z gives a wider interval
    assert wilson_interval(3, 10, z=3.0)[0] < wilson_interval(3, 10)[0]
    with pytest.raises(ValueError):
        wilson_interval(11, 10)


# -- the report -----------------------------------------------------------------------------------------------

def test_report_ordinary(tmp_path):
    rows = make_rows()
    meta = make_meta(rows)
    written = write_report(tmp_path, meta, rows)
    assert "report.html" in written
    page = (tmp_path / "report.html").read_text()
    for f in written:
        assert (tmp_path / f).is_file() and (f == "report.html" or f.startswith("report_") and f.endswith(".png"))
    imgs = images(page)
    assert imgs and set(imgs) == {f for f in written if f.endswith(".png")}
    for src in imgs:
        assert (tmp_path / src).read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    # one histogram per KPI but status.*, one plot per varied quantity, one surface
    assert sum("_kpi_" in f for f in imgs) == 5
    assert sum("_vary_" in f for f in imgs) == 3
    assert sum("_surface_" in f for f in imgs) == 1
    assert "peak_force.contact [N]" in page and "max_error.reach [m or rad]" in page
    assert "status.optimal [" not in page

    k = sum(r["success"] for r in rows)
    assert 0 < k < len(rows)
    assert f"{k}/{len(rows)} = {100 * k / len(rows):.1f}%" in page
    lo, hi = wilson_interval(k, len(rows))
    assert f"{100 * lo:.1f}% – {100 * hi:.1f}%" in page
    assert "partial" not in page.lower()
    assert "5 runs/s" in page  # 60 runs in 12 s

    # the worst runs with their case links, and how to reproduce one
    worst_table = page.split("Worst runs", 1)[1].split("Failed runs", 1)[0]
    for i in meta["worst"]:
        case = rows[i]["case"]
        if case:
            assert f'<a href="{case}">' in worst_table
    assert "taskspec run cases/run_" in page
    failed = [r for r in rows if not r["success"]]
    assert f"Failed runs: {len(failed)}" in page
    assert all(f'href="{r["case"]}"' in page for r in failed)
    # the messages are escaped
    assert "slipped &lt;at&gt;" in page and "slipped <at>" not in page
    assert not list(tmp_path.glob(".*"))


def test_surface_cells_and_marginalising(tmp_path):
    rows = make_rows()
    vary = VARY[:2] + [{"name": "tool", "dist": "grid", "args": ["a", "b"], "grid": True}] + VARY[2:]
    for r in rows:
        r["tool"] = "ab"[r["run"] % 2]
    write_report(tmp_path, make_meta(rows, vary=vary), rows)
    page = (tmp_path / "report.html").read_text()
    assert "marginalising over tool" in page
    assert "Success-rate surface: mass × friction" in page
    # the categorical quantity gets a bar per value with k/n in its table
    for v in "ab":
        sub = [r for r in rows if r["tool"] == v]
        assert f"<td>{v}</td><td>{sum(r['success'] for r in sub)}/{len(sub)}</td>" in page


def test_escaping_and_safe_file_names(tmp_path):
    rows = make_rows(12)
    for r in rows:
        r["<b>x"] = r.pop("offset_x")
    vary = VARY[:2] + [{"name": "<b>x", "dist": "normal", "args": [0, 0.01], "grid": False}]
    written = write_report(tmp_path, make_meta(rows, name="<b>x", task="a&b.json", vary=vary, total=60), rows)
    page = (tmp_path / "report.html").read_text()
    assert "<b>x" not in page
    assert "&lt;b&gt;x" in page and "a&amp;b.json" in page
    assert all(re.fullmatch(r"[A-Za-z0-9_.-]+", f) for f in written)
    assert set(images(page)) <= set(written)
    # 12 of 60 planned: partial
    assert "Partial sweep" in page and "12 / 60 (partial)" in page


def test_no_rows(tmp_path):
    written = write_report(tmp_path, make_meta([], complete=False, done=0), [])
    assert written == ["report.html"]
    page = (tmp_path / "report.html").read_text()
    assert "No finished runs" in page and "0/0" in page and not images(page)


def test_one_row(tmp_path):
    rows = make_rows(1)
    written = write_report(tmp_path, make_meta(rows), rows)
    page = (tmp_path / "report.html").read_text()
    assert "Only one run" in page and "1/1 = 100.0%" in page
    assert all((tmp_path / s).is_file() for s in images(page))
    assert "report.html" in written


def test_every_run_failed(tmp_path):
    rows = make_rows(30, all_fail=True)
    write_report(tmp_path, make_meta(rows), rows)
    page = (tmp_path / "report.html").read_text()
    assert "Every run failed" in page and "0/30 = 0.0%" in page
    assert "Failed runs: 30" in page
    assert all((tmp_path / s).is_file() for s in images(page))


def test_kpi_all_none_and_nan(tmp_path):
    rows = make_rows(20)
    for r in rows:
        r["peak_force.contact"] = None
        r["nees.ekf"] = float("nan")
    written = write_report(tmp_path, make_meta(rows), rows)
    page = (tmp_path / "report.html").read_text()
    assert "No value of peak_force.contact in any run" in page
    assert "No value of nees.ekf in any run" in page
    assert not any("peak_force" in f or "nees" in f for f in written)
    assert "no run has a value of peak_force.contact" in page  # the scatter against worst_by
    assert all((tmp_path / s).is_file() for s in images(page))


def test_many_failures_listed_at_most_50(tmp_path):
    rows = make_rows(80, all_fail=True)
    write_report(tmp_path, make_meta(rows, total=80), rows)
    page = (tmp_path / "report.html").read_text()
    assert page.count("<li>run ") == 50 and "and 30 more" in page


def test_chosen_kpis_only_and_stale_pngs_removed(tmp_path):
    rows = make_rows()
    (tmp_path / "report_kpi_old.png").write_bytes(b"x")
    (tmp_path / "other.png").write_bytes(b"x")
    written = write_report(tmp_path, make_meta(rows, kpis=["rms_force.contact"], worst_by=""), rows)
    assert [f for f in written if "_kpi_" in f] == ["report_kpi_rms_force.contact.png"]
    assert not (tmp_path / "report_kpi_old.png").exists() and (tmp_path / "other.png").exists()
    page = (tmp_path / "report.html").read_text()
    assert "Worst runs</h2>" in page
    # rewriting replaces the files in place, leaves no temporaries
    assert write_report(tmp_path, make_meta(rows), rows)
    assert not [p for p in tmp_path.iterdir() if p.name.startswith(".") or p.suffix == ".tmp"]


def test_odd_values_do_not_raise(tmp_path):
    rows = make_rows(10)
    rows[0]["mass"] = None
    rows[1]["offset_x"] = float("inf")
    rows[2]["success"] = False
    rows[3]["case"] = "javascript:alert(1)"
    meta = make_meta(rows, worst=[3, 999, "x"], elapsed_s=0.0)
    meta.pop("engine")
    write_report(tmp_path / "new" / "dir", meta, rows)
    page = (tmp_path / "new" / "dir" / "report.html").read_text()
    assert 'href="javascript' not in page
    assert "runs without a value" in page  # mass None, offset inf
