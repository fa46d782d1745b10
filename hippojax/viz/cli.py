"""``hippojax view RUN.mcap``: open a run in the browser viewer, or export it as a static site.

Heavy imports (viser, the MCAP reader) happen inside ``run`` so ``hippojax --help`` stays fast.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("run_path", metavar="RUN.mcap", help="the run's MCAP file")
    parser.add_argument("--host", default="127.0.0.1", help="interface to bind (default 127.0.0.1)")
    parser.add_argument("--port", type=int, default=None, help="port (default: a free one, printed)")
    parser.add_argument(
        "--export", metavar="DIR", default=None, help="write a static .viser site to DIR instead of serving"
    )
    parser.add_argument("--follow", action="store_true", help="keep re-reading the file while it grows (live runs)")


def _fail(msg: str) -> int:
    print(f"hippojax view: error: {msg}", file=sys.stderr)
    return 2


def run(args: argparse.Namespace) -> int:
    path = Path(args.run_path)
    if not path.is_file():
        return _fail(f"{path}: no such file")
    if args.port is not None and not 0 <= args.port <= 65535:
        return _fail(f"--port {args.port}: must be in 0..65535")
    try:
        from hippojax.log import read_run
    except ImportError as e:
        return _fail(f"the MCAP reader hippojax.log.read_run is not available ({e})")
    try:
        records = read_run(path)
    except Exception as e:  # a corrupt or foreign file: one line, not a traceback
        return _fail(f"{path}: cannot read run: {type(e).__name__}: {_one_line(e)}")
    from . import _viewer, export_static, serve

    try:
        records = _viewer.as_records(records)
    except (TypeError, ValueError) as e:
        return _fail(f"{path}: {_one_line(e)}")
    if args.export:
        out = export_static(records, args.export)
        print(f"static viewer written to {out}; serve it with: python -m http.server --bind 127.0.0.1 -d {out}")
        return 0
    serve(records, host=args.host, port=args.port, follow=path if args.follow else None)
    return 0


def _one_line(e: BaseException) -> str:
    return " ".join(str(e).split()) or type(e).__name__


if __name__ == "__main__":  # ``python -m hippojax.viz.cli RUN.mcap``, the same as ``hippojax view``
    _parser = argparse.ArgumentParser(prog="hippojax view", description=__doc__.splitlines()[0])
    add_arguments(_parser)
    try:
        sys.exit(run(_parser.parse_args()))
    except KeyboardInterrupt:
        sys.exit(0)
