"""python -m bench [--out PATH] [--quick] [--only NAME,...]: measure, print a table, write JSON.

Figures (docs/performance.md): plant, offline, accuracy, setup, scaling, realtime, lockstep,
profile, bags, bag_stream, sweep, reproduce, lyapunov, viz, viz_rt (the live view's effect on the loop).
Figures that start ROS nodes need DDS confined to this machine: when the
environment does not show scripts/private-net's settings, the bench re-runs itself through
scripts/private-net (``make bench`` already does).
"""
from __future__ import annotations

import os

# The in-process figures time single-threaded numpy/numba code on a shared 2-core machine,
# where OpenBLAS's worker threads only add noise (and, under load, seconds of setup; see the
# `setup` figure). Must be set before numpy is imported. Child processes (tlfm up, tlfm play,
# the setup probes) get the environment the bench was started with (common.ORIGINAL_ENV).
_ORIGINAL_ENV = dict(os.environ)
os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")

from bench import common as C  # noqa: E402  (imports numpy)

C.ORIGINAL_ENV = _ORIGINAL_ENV

import argparse  # noqa: E402
import importlib  # noqa: E402
import sys  # noqa: E402
import time  # noqa: E402
import traceback  # noqa: E402
from pathlib import Path  # noqa: E402

# name: (function, starts ROS nodes, worst-case seconds of a full run on a loaded machine)
FIGURES = {
    "plant": ("bench.plant", False, 25),
    "offline": ("bench.offline", False, 45),
    "accuracy": ("bench.offline:run_accuracy", False, 8),
    "setup": ("bench.offline:run_setup", False, 25),
    "scaling": ("bench.offline:run_scaling", False, 25),
    "realtime": ("bench.graph:run_realtime", True, 240),
    "lockstep": ("bench.graph:run_lockstep", True, 150),
    "profile": ("bench.graph:run_profile", True, 60),
    "bags": ("bench.bags", True, 80),
    "bag_stream": ("bench.bag_stream", True, 300),
    "sweep": ("bench.sweep", False, 90),
    "reproduce": ("bench.reproduce", False, 120),
    "lyapunov": ("bench.lyapunov", False, 15),
    "viz": ("bench.viz", True, 300),
    "viz_rt": ("bench.viz:run_rt", True, 300),
}
ALIASES = {"graph": ("realtime", "lockstep")}


def parse_args(argv=None):
    p = argparse.ArgumentParser(prog="python -m bench", description=__doc__,
                                formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--out", type=Path, default=Path("bench/results/latest.json"),
                   help="JSON results file (default bench/results/latest.json)")
    p.add_argument("--quick", action="store_true",
                   help="smoke run: few reps, short durations (numbers are not meaningful)")
    p.add_argument("--only", default="",
                   help="comma-separated figures: " + ", ".join(FIGURES) + " (graph = realtime,lockstep)")
    p.add_argument("--show", type=Path, default=None, metavar="JSON",
                   help="print the table of an earlier results file and exit (runs nothing)")
    p.add_argument("--markdown", action="store_true", help="print the table as Markdown")
    p.add_argument("--budget", type=float, default=1200.0, metavar="S",
                   help="skip a figure when the time so far plus its worst case would pass this "
                        "many seconds (default 1200; 0 = no limit)")
    return p.parse_args(argv)


def selected(only: str) -> list[str]:
    if not only:
        return list(FIGURES)
    names = []
    for raw in only.split(","):
        name = raw.strip()
        if not name:
            continue
        for n in ALIASES.get(name, (name,)):
            if n not in FIGURES:
                raise SystemExit(f"bench: unknown figure {n!r}; choose from {', '.join(FIGURES)}")
            if n not in names:
                names.append(n)
    return names


def resolve(spec: str):
    module, _, func = spec.partition(":")
    return getattr(importlib.import_module(module), func or "run")


def fmt(v) -> str:
    if v is None:
        return "-"
    if isinstance(v, bool):
        return "yes" if v else "NO"
    a = abs(v)
    if a == 0:
        return "0"
    if a >= 1e4 or a < 1e-2:
        return f"{v:.3g}"
    return f"{v:.4g}" if a < 100 else f"{v:.0f}"


def table(results: list[dict], markdown: bool = False) -> str:
    rows = [("name", "median", "spread", "unit", "reps", "target", "met")]
    for e in results:
        spr = e["spread"]
        spread = f"{fmt(spr['lo'])}..{fmt(spr['hi'])} ({'IQR' if spr['kind'] == 'p25/p75' else 'min/max'})" if spr else ""
        tgt = f"{e['target']['op']} {fmt(e['target']['value'])}" if e["target"] else ""
        med = fmt(e["median"]) if e["status"] == "ok" else e["status"]
        rows.append((e["name"], med, spread, e["unit"], str(e["reps"]), tgt, fmt(e["met"])))
    if markdown:
        lines = ["| " + " | ".join(r) + " |" for r in rows]
        lines.insert(1, "|" + "---|" * len(rows[0]))
        return "\n".join(lines).replace("<=", "≤").replace(">=", "≥")
    widths = [max(len(r[i]) for r in rows) for i in range(len(rows[0]))]
    lines = ["  ".join(c.ljust(w) for c, w in zip(r, widths)).rstrip() for r in rows]
    lines.insert(1, "  ".join("-" * w for w in widths))
    return "\n".join(lines)


def reexec_isolated(argv) -> None:
    script = C.REPO / "scripts" / "private-net"
    C.log(f"ROS figures need an isolated DDS: re-running through {script}")
    os.execv(str(script), [str(script), sys.executable, "-m", "bench", *argv])


def main(argv=None) -> int:
    argv = list(sys.argv[1:] if argv is None else argv)
    args = parse_args(argv)
    if args.show:
        import json
        doc = json.loads(args.show.read_text())
        C.validate(doc)
        print(table(doc["results"], args.markdown))
        return 0
    names = selected(args.only)
    needs_ros = any(FIGURES[n][1] for n in names)
    if needs_ros and not C.isolated():
        reexec_isolated(argv)
    started = time.monotonic()
    doc = {"schema": C.SCHEMA_VERSION, "created": C.now_iso(), "command": ["python", "-m", "bench", *argv],
           "quick": args.quick, "machine": C.machine_info(), "figures": {}, "results": []}
    C.log(f"{doc['machine']['cpu_model']}, {doc['machine']['cores']} cores, "
          f"load {doc['machine']['loadavg_start']}; figures: {', '.join(names)}")
    ctx = {"quick": args.quick, "out_dir": args.out.parent, "cache": {}}
    for name in names:
        t0 = time.monotonic()
        worst = 0 if args.quick else FIGURES[name][2]
        if args.budget and t0 - started + worst > args.budget:
            why = (f"time budget: {t0 - started:.0f} s had passed and this figure may take "
                   f"{worst} s (--budget {args.budget:g})")
            C.log(f"{name}: skipped, {why}")
            doc["figures"][name] = {"status": "skipped", "seconds": 0.0, "reason": why}
            doc["results"].append(C.skipped(f"{name}_figure", "-", why, name))
            continue
        C.log(f"{name} ...")
        try:
            entries = resolve(FIGURES[name][0])(ctx)
            status, err = "ok", None
        except Exception as exc:  # noqa: BLE001 - one broken figure must not lose the others
            traceback.print_exc()
            entries = [C.failed(f"{name}_figure", "-", f"{type(exc).__name__}: {exc}", name)]
            status, err = "failed", f"{type(exc).__name__}: {exc}"
        for e in entries:
            e.setdefault("figure", name)
            if not e["figure"]:
                e["figure"] = name
        if entries and all(e["status"] == "skipped" for e in entries):
            status = "skipped"
        dt = time.monotonic() - t0
        doc["figures"][name] = {"status": status, "seconds": round(dt, 2), "load_1min_after": os.getloadavg()[0],
                                **({"error": err} if err else {})}
        doc["results"].extend(entries)
        C.log(f"{name}: {status} in {dt:.1f} s")
    doc["wall_s"] = round(time.monotonic() - started, 2)
    doc["machine"]["load_1min_end"] = os.getloadavg()[0]
    doc["artifacts"] = ctx.get("artifacts", {})
    C.validate(C._plain(doc))
    C.dump(args.out, doc)
    print(table(doc["results"], args.markdown))
    print(f"\n{len(doc['results'])} entries, {doc['wall_s']:.0f} s, load "
          f"{doc['machine']['load_1min_start']:.2f} -> {doc['machine']['load_1min_end']:.2f}; "
          f"wrote {args.out}")
    return 0 if all(f["status"] != "failed" for f in doc["figures"].values()) else 1


if __name__ == "__main__":
    sys.exit(main())
