"""GUI soak (issue 9) and GUI speed (issue 10): the GUI server playing a shipped
task at speed 1 with headless Chromium tabs connected.

The server (:class:`taskspec.app.TaskspecApp` on a free port) runs in this
process, the tabs in Debian's ``/usr/bin/chromium`` driven by Playwright
(its driver and the browser are processes of their own, so this process's
CPU time is the server's; they run at a lower priority, as a page drawn by a
GPU would leave the CPU to the server). The task loops: when the run pauses
(``control.duration``, a final phase) it is Reset and played again. The
first tab shows the Analysis tab (the live analysis on, as by default).

Every ``--interval`` seconds it samples the server's RSS (VmRSS), its CPU
share of one core (process CPU time / wall time over the interval), the
scene update rate (frames per second in which the simulation moved), the
cores other processes used (``others``: other work on the machine) and,
per tab, the simulated time its status line shows (read in the page: a tab
whose time stops moving is no longer receiving updates). At the end: a
table and a verdict

- RSS growth after the warm-up (``--warmup``, default 2 min) <= 5 MB,
- the scene rate over the last interval >= 30 Hz,
- every tab's status line still moving.

Usage::

    .venv/bin/python bench/soak_gui.py [--minutes 30] [--warmup 120] [--interval 10] [--tabs 2]
                                       [--task saved_tasks/seam_following.json] [--json OUT]
    .venv/bin/python bench/soak_gui.py --speed-only [--seconds 30]   # CPU and scene rate only (issue 10)

``--speed-only`` connects the tabs, lets them settle (``--settle``), Resets
and Plays, and measures the CPU share and the scene rate over simulated
time [1, 1 + ``--seconds``] s (verdict: <= 30 % of one core, >= 30 Hz);
``--threads`` adds the CPU share of each thread. The CPU the browser and
other processes used over the same time are printed too (``browser_cores``,
``other_work_cores``): on a machine busy with other work the figures mean
little. Exit code 1 if a check fails.
"""

from __future__ import annotations

import argparse
import json
import os
import re
import socket
import sys
import threading
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
CHROMIUM = "/usr/bin/chromium"
ARGS = ["--headless", "--no-sandbox", "--disable-gpu", "--disable-quic", "--no-first-run",
        "--disable-background-networking", "--disable-component-update", "--disable-sync"]
sys.path.insert(0, str(Path(__file__).resolve().parent))  # (run as a script or loaded by path)
from procstat import children_yield, cpu_seconds, machine_busy, rss_mb, thread_cpu, tree_cpu  # noqa: E402

T_RE = re.compile(r"t = (\d+\.\d{3}) s")
RSS_TOL_MB = 5.0
MIN_SCENE_HZ = 30.0
MAX_CPU = 0.30


def free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def wait_for(predicate, timeout: float, what: str, poll: float = 0.1):
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        value = predicate()
        if value:
            return value
        time.sleep(poll)
    raise RuntimeError(f"timed out after {timeout:.0f} s waiting for {what}")


class Tab:
    """One headless Chromium tab on the GUI."""

    def __init__(self, browser, url: str, app, *, width: int, height: int):
        before = set(app.sessions.values())
        self.page = browser.new_page(viewport={"width": width, "height": height})
        self.page.goto(url)
        self.page.get_by_role("tab", name="Task", exact=True).wait_for(timeout=60_000)
        self.session = wait_for(lambda: next((s for s in app.sessions.values() if s.client is not None
                                              and s not in before), None), 60, "the tab's session")

    def sim_time(self) -> float | None:
        """The simulated time the tab's status line shows."""
        try:
            m = T_RE.search(self.page.get_by_text(T_RE).first.inner_text(timeout=5_000))
        except Exception:
            return None
        return float(m.group(1)) if m else None


class Looper(threading.Thread):
    """Reset and Play when the run paused at control.duration (the soak plays for ever)."""

    def __init__(self, state):
        super().__init__(name="soak-looper", daemon=True)
        self.state = state
        self.stop = threading.Event()
        self.loops = 0

    def run(self) -> None:
        st = self.state
        while not self.stop.wait(0.5):
            with st.lock:
                if not st.playing:
                    st.reset()
                    st.set_playing(True)
                    self.loops += 1


def start(task: Path, tabs: int):
    import viser
    from playwright.sync_api import sync_playwright

    from taskspec.app import TaskspecApp

    port = free_port()
    server = viser.ViserServer(host="127.0.0.1", port=port, verbose=False)
    import tempfile

    folder = Path(tempfile.mkdtemp(prefix="soak_gui_"))  # (removed by stop())
    app = TaskspecApp(server, task, folder)
    app.soak_folder = folder
    url = f"http://127.0.0.1:{port}/"
    pw = sync_playwright().start()
    browser = pw.chromium.launch(executable_path=CHROMIUM, args=ARGS)
    pages = [Tab(browser, url, app, width=1100 if i == 0 else 800, height=760 if i == 0 else 560)
             for i in range(tabs)]
    if pages:
        pages[0].page.get_by_role("tab", name="Analysis", exact=True).click(timeout=120_000)
    children_yield()
    app.state.set_speed(1.0)
    app.state.set_playing(True)
    return server, app, pw, browser, pages


def stop(server, app, pw, browser, pages) -> None:
    for p in pages:
        try:
            p.page.close()
        except Exception:
            pass
    browser.close()
    pw.stop()
    app.stop()
    server.stop()
    import shutil

    folder = getattr(app, "soak_folder", None)
    if folder is not None:
        shutil.rmtree(folder, ignore_errors=True)


def sample(app, pages, last: dict) -> dict:
    tab_t = [p.sim_time() for p in pages]
    now, cpu, updates, t = time.monotonic(), cpu_seconds(), app.scene.updates, app.state.sim.t
    busy, ours = machine_busy(), tree_cpu()
    span = now - last["now"]
    row = {"wall_s": now - last["start"], "rss_mb": rss_mb(), "cpu": (cpu - last["cpu"]) / span,
           "scene_hz": (updates - last["updates"]) / span, "sim_t": t, "tab_t": tab_t,
           "others": max(0.0, (busy - last["busy"]) - (ours - last["ours"])) / span}
    last.update(now=now, cpu=cpu, updates=updates, busy=busy, ours=ours)
    return row


def speed_only(app, pages, seconds: float, settle: float, threads: bool) -> dict:
    """The figures over sim time [1, 1 + seconds] s of a run from t = 0 (Reset and Play after the
    tabs' first renders: every measurement sees the same part of the task, as the browser test's)."""
    st = app.state
    time.sleep(settle)
    st.set_playing(False)
    st.reset()
    time.sleep(0.5)
    st.set_playing(True)
    time.sleep(1.0)
    load0 = os.getloadavg()[0]
    c0, w0, u0, s0, th0 = cpu_seconds(), time.monotonic(), app.scene.updates, app.state.sim.t, thread_cpu()
    m0, o0 = machine_busy(), tree_cpu()
    time.sleep(seconds)
    c1, w1, u1, s1, th1 = cpu_seconds(), time.monotonic(), app.scene.updates, app.state.sim.t, thread_cpu()
    m1, o1 = machine_busy(), tree_cpu()
    wall = w1 - w0
    out = {"seconds": round(wall, 1), "server_cpu_share_of_one_core": round((c1 - c0) / wall, 3),
           "scene_updates_per_s": round((u1 - u0) / wall, 1),
           "sim_seconds_per_second": round((s1 - s0) / wall, 3), "tabs": len(pages),
           "browser_cores": round(((o1 - o0) - (c1 - c0)) / wall, 2),
           "other_work_cores": round(max(0.0, (m1 - m0) - (o1 - o0)) / wall, 2),
           "machine_load": [round(load0, 2), round(os.getloadavg()[0], 2)]}
    if threads:
        out["threads"] = {k: round((v - th0.get(k, 0.0)) / wall, 3) for k, v in sorted(th1.items())
                          if v - th0.get(k, 0.0) > 0.002}
    out["ok"] = out["server_cpu_share_of_one_core"] <= MAX_CPU and out["scene_updates_per_s"] >= MIN_SCENE_HZ
    return out


def soak(app, pages, minutes: float, warmup: float, interval: float) -> dict:
    looper = Looper(app.state)
    looper.start()
    t0 = time.monotonic()
    last = {"start": t0, "now": t0, "cpu": cpu_seconds(), "updates": app.scene.updates, "busy": machine_busy(),
            "ours": tree_cpu()}
    rows = []
    print(f"{'wall [s]':>8} {'RSS [MB]':>9} {'CPU':>6} {'scene [Hz]':>10} {'others':>6} {'sim t [s]':>9}  tabs' t [s]",
          flush=True)
    end = t0 + 60.0 * minutes
    while time.monotonic() < end:
        time.sleep(max(0.0, min(interval, end - time.monotonic())))
        row = sample(app, pages, last)
        rows.append(row)
        tabs = " ".join("-" if x is None else f"{x:8.3f}" for x in row["tab_t"])
        print(f"{row['wall_s']:8.0f} {row['rss_mb']:9.1f} {row['cpu']:6.1%} {row['scene_hz']:10.1f} "
              f"{row['others']:6.2f} {row['sim_t']:9.3f}  {tabs}", flush=True)
    looper.stop.set()
    after = [r for r in rows if r["wall_s"] >= warmup] or rows[-1:]
    base = after[0]["rss_mb"]
    growth = rows[-1]["rss_mb"] - base
    # a tab receives updates if its shown time moved between the last two samples (or the run looped)
    moving = []
    for i in range(len(pages)):
        a, b = (rows[-2]["tab_t"][i] if len(rows) > 1 else None), rows[-1]["tab_t"][i]
        moving.append(a is not None and b is not None and b != a)
    out = {"minutes": minutes, "warmup_s": warmup, "interval_s": interval, "tabs": len(pages),
           "rss_after_warmup_mb": round(base, 1), "rss_end_mb": round(rows[-1]["rss_mb"], 1),
           "rss_growth_mb": round(growth, 2), "rss_max_mb": round(max(r["rss_mb"] for r in after), 1),
           "scene_hz_end": round(rows[-1]["scene_hz"], 1),
           "scene_hz_min": round(min(r["scene_hz"] for r in rows[1:] or rows), 1),
           "cpu_mean": round(sum(r["cpu"] for r in after) / len(after), 3),
           "cpu_max": round(max(r["cpu"] for r in after), 3),
           "tabs_receiving": moving, "loops": looper.loops, "rows": rows}
    out["checks"] = {"rss_growth_le_5mb": growth <= RSS_TOL_MB, "scene_ge_30hz_at_end": out["scene_hz_end"] >= MIN_SCENE_HZ,
                     "all_tabs_receiving": all(moving)}
    out["ok"] = all(out["checks"].values())
    return out


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--minutes", type=float, default=30.0)
    ap.add_argument("--warmup", type=float, default=120.0, help="[s] before the RSS reference sample")
    ap.add_argument("--interval", type=float, default=10.0, help="[s] between samples")
    ap.add_argument("--tabs", type=int, default=2)
    ap.add_argument("--task", default=str(ROOT / "saved_tasks" / "seam_following.json"))
    ap.add_argument("--json", help="write the figures here")
    ap.add_argument("--speed-only", action="store_true", help="measure CPU and scene rate only")
    ap.add_argument("--seconds", type=float, default=30.0, help="[s] of measurement with --speed-only")
    ap.add_argument("--settle", type=float, default=8.0, help="[s] before measuring with --speed-only")
    ap.add_argument("--threads", action="store_true", help="CPU share per thread (--speed-only)")
    args = ap.parse_args(argv)
    if not Path(CHROMIUM).exists():
        print(f"needs Debian's chromium at {CHROMIUM}", file=sys.stderr)
        return 2
    parts = start(Path(args.task), args.tabs)
    app, pages = parts[1], parts[4]
    try:
        if args.speed_only:
            out = speed_only(app, pages, args.seconds, args.settle, args.threads)
            print(json.dumps(out, indent=2))
        else:
            out = soak(app, pages, args.minutes, args.warmup, args.interval)
            print(f"\nRSS after {args.warmup:.0f} s warm-up {out['rss_after_warmup_mb']} MB, at the end "
                  f"{out['rss_end_mb']} MB: growth {out['rss_growth_mb']:+.2f} MB (<= {RSS_TOL_MB} MB)")
            print(f"scene {out['scene_hz_end']} Hz at the end (min {out['scene_hz_min']} Hz; >= {MIN_SCENE_HZ}), "
                  f"CPU mean {out['cpu_mean']:.1%} max {out['cpu_max']:.1%} of one core, "
                  f"tabs receiving updates: {out['tabs_receiving']}, task looped {out['loops']} times")
            print("verdict:", "PASS" if out["ok"] else "FAIL " + ", ".join(k for k, v in out["checks"].items() if not v))
        if args.json:
            Path(args.json).write_text(json.dumps(out, indent=2) + "\n")
    finally:
        stop(*parts)
    return 0 if out["ok"] else 1


if __name__ == "__main__":
    raise SystemExit(main())
