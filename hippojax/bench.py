"""``hippojax bench``: throughput benchmarks; prints a table and writes JSON.

Suites live in ``hippojax._bench.<suite>`` and each provides ``run(sizes, steps=,
repeats=) -> rows``. Not a timed test: run it on the machine whose numbers you want.
"""

from __future__ import annotations

import argparse
import datetime as _dt
import importlib
import json
import platform
import sys
from pathlib import Path
from typing import Any

SUITES = ("core", "swarm", "multibody", "log", "viewer")
_DEFAULT_SIZES = {"cpu": [1, 1000, 10000, 100000], "gpu": [1, 1000, 100000, 1000000]}


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--suite", default="core", help=f"comma-separated subset of {','.join(SUITES)}, or 'all'")
    parser.add_argument("--sizes", default=None, help="comma-separated batch sizes (default depends on the device)")
    parser.add_argument("--steps", type=int, default=200, help="steps per rollout in the XLA rows")
    parser.add_argument("--repeats", type=int, default=3, help="timed repeats after the compile run (median)")
    parser.add_argument("--out", default=None, help="JSON path (default benchmarks/results/<suite>-<platform>.json)")
    parser.add_argument("--no-grad", action="store_true", help="skip the forward+backward rows")


def format_table(rows: list[dict[str, Any]]) -> str:
    head = f"{'suite':<10} {'name':<28} {'batch':>9} {'steps':>6} {'wall s':>9} {'steps/s':>11}  note"
    lines = [head, "-" * len(head)]
    for r in rows:
        rate = next((v for k, v in r.items() if k.endswith("steps_per_s") and "roofline" not in k), None)
        note = r.get("error", "")
        if "fraction_of_compute_roofline" in r:
            note = f"{100 * r['fraction_of_compute_roofline']:.1f}% of FP32 compute roofline"
        elif "fraction_of_sim" in r:
            note = f"{100 * r['fraction_of_sim']:.1f}% of simulation wall time"
        wall = f"{r['wall_s']:.4g}" if "wall_s" in r else "-"
        rate_s = f"{rate:.3e}" if rate is not None else "-"
        lines.append(f"{r.get('suite', ''):<10} {r['name']:<28} {r.get('batch', 1):>9} {r.get('steps', 0):>6} "
                     f"{wall:>9} {rate_s:>11}  {note}")
    return "\n".join(lines)


def run(args: argparse.Namespace) -> int:
    import jax
    from tqdm import tqdm

    from hippojax._bench._timing import device_info

    suites = SUITES if args.suite == "all" else tuple(s.strip() for s in args.suite.split(","))
    unknown = [s for s in suites if s not in SUITES]
    if unknown:
        print(f"hippojax bench: unknown suite(s) {unknown}; choose from {SUITES}", file=sys.stderr)
        return 2
    info = device_info()
    sizes = ([int(float(s)) for s in args.sizes.split(",")] if args.sizes
             else _DEFAULT_SIZES.get(info["platform"], _DEFAULT_SIZES["cpu"]))
    rows: list[dict[str, Any]] = []
    with tqdm(desc="bench", unit="row", file=sys.stderr) as bar:
        for suite in suites:
            try:
                mod = importlib.import_module(f"hippojax._bench.{suite}")
            except ImportError as e:
                rows.append({"suite": suite, "name": "(unavailable)", "error": str(e)})
                continue

            def progress(row, suite=suite):
                bar.update(1)
                bar.set_postfix_str(f"{suite}:{row.get('name')}@{row.get('batch')}")

            kwargs: dict[str, Any] = {"steps": args.steps, "repeats": args.repeats}
            if suite == "core":
                kwargs.update(grad=not args.no_grad, progress=progress)
            for r in mod.run(sizes, **kwargs):
                rows.append({"suite": suite, **r})
                if suite != "core":
                    progress(r)
    print(format_table(rows))
    out = Path(args.out) if args.out else Path("benchmarks/results") / f"{'-'.join(suites)}-{info['platform']}.json"
    out.parent.mkdir(parents=True, exist_ok=True)
    meta = {"device": info, "host": platform.node(), "python": platform.python_version(), "jax": jax.__version__,
            "date": _dt.datetime.now(_dt.UTC).isoformat(timespec="seconds"), "command": " ".join(sys.argv)}
    out.write_text(json.dumps({"meta": meta, "rows": rows}, indent=1, default=float))
    print(f"wrote {out}")
    return 0
