"""``python -m elm_footstep.bags info|salvage``: ``ros2 bag info`` and a ``reindex`` for pip installs.

``info BAG`` prints what the bag holds (reading the whole file, so damage is found and located);
``salvage BAG NEW`` copies every readable message of a damaged or unfinished bag into a finished one.
Exit status: 0 for a sound bag, 1 for a damaged one (its good part is still reported), 2 for an error.
"""
from __future__ import annotations

import argparse
import logging
import sys
from typing import Sequence

from .errors import BagError
from .reader import BagReader
from .salvage import salvage_bag


def _info(path: str) -> int:
    reader = BagReader(path, strict=False)
    counts: dict[str, int] = {}
    types: dict[str, str] = {}
    first = last = None
    for topic, type_name, stamp, _ in reader.messages(decode="raw"):
        counts[topic] = counts.get(topic, 0) + 1
        types[topic] = type_name
        first = stamp if first is None else min(first, stamp)
        last = stamp if last is None else max(last, stamp)
    total = sum(counts.values())
    lines = [
        f"Bag:        {reader.path}" + ("" if reader.finished else "  (unfinished: no metadata.yaml or .partial)"),
        f"Files:      {', '.join(str(f.name) for f in reader.files)}",
        f"Messages:   {total}",
        f"Duration:   {((last - first) * 1e-9) if total else 0.0:.3f} s",
        f"Start:      {first if total else '-'} ns",
        "Topics:",
    ]
    width = max((len(t) for t in counts), default=0)
    for topic in sorted(counts):
        lines.append(f"  {topic.ljust(width)}  {counts[topic]:8d}  {types[topic]}")
    if reader.damage is not None:
        lines.append(f"Damage:     {reader.damage}")
    lines += [f"Unverified: {note}" for note in reader.unverified]
    if reader.info is not None and reader.info.message_count != total and reader.damage is None:
        lines.append(f"Note:       metadata.yaml counts {reader.info.message_count} messages, the file holds {total}")
    sys.stdout.write("\n".join(lines) + "\n")
    return 1 if reader.damage is not None else 0


def main(argv: Sequence[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="python -m elm_footstep.bags", description=__doc__.split("\n")[0])
    sub = parser.add_subparsers(dest="command", required=True)
    info = sub.add_parser("info", help="topics, counts, duration and any damage of a bag")
    info.add_argument("bag")
    salvage = sub.add_parser("salvage", help="copy the readable part of a damaged bag into a finished one")
    salvage.add_argument("bag")
    salvage.add_argument("new")
    salvage.add_argument("--overwrite", action="store_true")
    args = parser.parse_args(argv)
    logging.getLogger("elm_footstep.bags").setLevel(logging.ERROR)  # damage is part of the report
    try:
        if args.command == "info":
            return _info(args.bag)
        target, copied, damage = salvage_bag(args.bag, args.new, overwrite=args.overwrite)
        sys.stdout.write(f"wrote {target}: {copied} messages" + (f"; lost from: {damage}" if damage else "") + "\n")
        return 0
    except BagError as exc:
        sys.stderr.write(f"error: {exc}\n")
        return 2


if __name__ == "__main__":
    raise SystemExit(main())
