"""Files the package ships (config/, config/models/): found in the installed share directory
(``share/elm_footstep`` through the ament index) or, in a source checkout, next to the code."""
from __future__ import annotations

from pathlib import Path

PACKAGE = "elm_footstep"


def share_candidates(relative: str) -> list[Path]:
    """Where ``relative`` (e.g. ``config/trainer.yaml``) may be, in the order they are tried: the files
    next to the code that runs first when that code is a source checkout (``package.xml`` beside the
    package), so an edited checkout never picks up an older installed copy; else the installed share
    directory, then the source tree."""
    source = Path(__file__).resolve().parents[1]
    if (source / "package.xml").is_file():
        return [source / relative]
    out = []
    try:
        from ament_index_python.packages import get_package_share_directory

        out.append(Path(get_package_share_directory(PACKAGE)) / relative)
    except (ImportError, LookupError, OSError, ValueError):
        # not installed, not in the index, or AMENT_PREFIX_PATH unset (OSError): the source tree
        pass
    out.append(source / relative)
    return out


def share_file(relative: str) -> Path | None:
    """The first existing candidate of :func:`share_candidates`, or None."""
    return next((p for p in share_candidates(relative) if p.is_file()), None)
