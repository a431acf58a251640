"""Figures out of commands: one flat JSON object per benchmark or evaluation, and a printed table."""
from __future__ import annotations

import json
import math
import os
from pathlib import Path
from typing import Any, Mapping

Scalar = (int, float, str, bool, type(None))


def _clean(value: Any) -> Any:
    if hasattr(value, "item"):  # numpy scalar
        value = value.item()
    if isinstance(value, float) and not math.isfinite(value):
        return None  # JSON has no NaN/inf; null says "not measured"
    return value


def write_json(path: str | os.PathLike[str] | None, figures: Mapping[str, Any]) -> None:
    """Write ``figures`` as one flat JSON object (scalar values only) to ``path``, atomically."""
    if path is None:
        return
    flat = {}
    for key, value in figures.items():
        value = _clean(value)
        if not isinstance(value, Scalar):
            raise TypeError(f"figure {key!r} is not a scalar ({type(value).__name__}); the JSON must be flat")
        flat[key] = value
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_name(path.name + ".tmp")
    tmp.write_text(json.dumps(flat, indent=2, sort_keys=False) + "\n")
    os.replace(tmp, path)


def format_table(rows: list[tuple[str, ...]], header: tuple[str, ...]) -> str:
    """A plain-text (markdown) table."""
    widths = [max(len(str(r[i])) for r in [header, *rows]) for i in range(len(header))]
    def line(r: tuple[str, ...]) -> str:
        return "| " + " | ".join(str(c).ljust(w) for c, w in zip(r, widths)) + " |"
    sep = "|" + "|".join("-" * (w + 2) for w in widths) + "|"
    return "\n".join([line(header), sep, *[line(r) for r in rows]])
