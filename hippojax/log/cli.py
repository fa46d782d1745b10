"""``hippojax log``: look into and rescue MCAP run logs.

    hippojax log info FILE        topics, message types and counts, duration
    hippojax log salvage IN OUT   rescue a file cut short into a new, indexed file

Bad input (a missing file, not an MCAP, a damaged file) prints one line on stderr and exits 2.
"""

from __future__ import annotations

import argparse
import sys


def add_arguments(parser: argparse.ArgumentParser) -> None:
    sub = parser.add_subparsers(dest="log_command", metavar="ACTION")
    p = sub.add_parser("info", help="topics, counts and duration of an MCAP file")
    p.add_argument("file")
    p = sub.add_parser("salvage", help="rescue an MCAP file cut short into a new indexed file")
    p.add_argument("input")
    p.add_argument("output")


def _info(path: str) -> int:
    from collections import Counter

    from hippojax.log._reader import has_summary, iter_messages

    counts: Counter[str] = Counter()
    types: dict[str, str] = {}
    t0, t1 = None, None
    complete = has_summary(path)
    if complete:
        from mcap.reader import make_reader

        with open(path, "rb") as f:
            reader = make_reader(f)
            summary = reader.get_summary()
            if summary is not None and summary.statistics is not None:
                st = summary.statistics
                for cid, ch in summary.channels.items():
                    counts[ch.topic] += st.channel_message_counts.get(cid, 0)
                    sch = summary.schemas.get(ch.schema_id)
                    types[ch.topic] = sch.name if sch else ""
                t0, t1 = st.message_start_time, st.message_end_time
    if not counts:
        for schema, channel, message in iter_messages(path):
            counts[channel.topic] += 1
            types[channel.topic] = schema.name if schema else ""
            t0 = message.log_time if t0 is None else min(t0, message.log_time)
            t1 = message.log_time if t1 is None else max(t1, message.log_time)
    total = sum(counts.values())
    dur = (t1 - t0) * 1e-9 if total else 0.0
    print(f"{path}: {'complete' if complete else 'no summary (cut short or still being written)'}, "
          f"{total} messages, {len(counts)} topics, {dur:.3f} s")
    width = max((len(t) for t in counts), default=0)
    for topic in sorted(counts):
        print(f"  {topic:<{width}}  {counts[topic]:>9}  {types[topic]}")
    return 0


def run(args: argparse.Namespace) -> int:
    try:
        if args.log_command == "info":
            return _info(args.file)
        if args.log_command == "salvage":
            from hippojax.log._salvage import salvage

            c = salvage(args.input, args.output)
            tail = "complete input" if c["complete"] else f"stopped at: {c['error'] or 'end of file'}"
            span = ""
            if c["messages"]:
                span = f", log times {c['first_log_time_ns'] * 1e-9:.3f}-{c['last_log_time_ns'] * 1e-9:.3f} s"
            print(f"salvaged {c['messages']} messages on {c['channels']} channels into {args.output}{span} ({tail})")
            return 0
        print("usage: hippojax log {info FILE | salvage IN OUT}", file=sys.stderr)
        return 2
    except Exception as e:  # noqa: BLE001 - the CLI's promise: one line, no traceback
        msg = str(e).splitlines()[0] if str(e) else type(e).__name__
        print(f"hippojax log: error: {msg}", file=sys.stderr)
        return 2
