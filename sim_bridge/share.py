"""Files the package ships (config/, config/models/): found next to the code in a source checkout,
else in the share directory of the prefix the code is installed in (``share/elm_footstep`` beside the
``lib/`` holding this package: a venv, a colcon install space, /usr), whatever ``AMENT_PREFIX_PATH``
holds (a venv's activation does not add it; a sourced ROS may name another elm_footstep), then
through the ament index, then the source tree.

A command that needs one that is missing says so in one line (:class:`ShareFileNotFound`, caught by
``elm-footstep``'s main)."""
from __future__ import annotations

from pathlib import Path

PACKAGE = "elm_footstep"


class ShareFileNotFound(FileNotFoundError):
    """A file the package ships is in none of the places it is looked for; the message names them."""


def install_prefix_share(code_dir: Path) -> Path | None:
    """``PREFIX/share/elm_footstep`` of the prefix a package at ``code_dir`` is installed in
    (``PREFIX/lib[64]/pythonX.Y/site-packages/<package>`` or ``PREFIX/lib/python3/dist-packages/...``)."""
    for ancestor in code_dir.parents:
        if ancestor.name in ("lib", "lib64"):
            return ancestor.parent / "share" / PACKAGE
    return None


def share_candidates(relative: str) -> list[Path]:
    """Where ``relative`` (e.g. ``config/trainer.yaml``) may be, in the order they are tried: the files
    next to the code that runs first when that code is a source checkout (``package.xml`` beside the
    package), so an edited checkout never picks up an older installed copy; else the share directory
    of the code's own install prefix, the share directory of the ament index, then the source tree."""
    source = Path(__file__).resolve().parents[1]
    if (source / "package.xml").is_file():
        return [source / relative]
    out = []
    own = install_prefix_share(Path(__file__).resolve().parent)
    if own is not None:
        out.append(own / relative)
    try:
        from ament_index_python.packages import get_package_share_directory

        out.append(Path(get_package_share_directory(PACKAGE)) / relative)
    except (ImportError, LookupError, OSError, ValueError):
        # not installed, not in the index, or AMENT_PREFIX_PATH unset (OSError): the source tree
        pass
    out.append(source / relative)
    return list(dict.fromkeys(out))


def share_file(relative: str) -> Path | None:
    """The first existing candidate of :func:`share_candidates`, or None."""
    return next((p for p in share_candidates(relative) if p.is_file()), None)


def share_folder(relative: str) -> Path | None:
    """The first candidate of :func:`share_candidates` that is a directory (``config/robots``), or None."""
    return next((p for p in share_candidates(relative) if p.is_dir()), None)


def require_share_file(relative: str) -> Path:
    """:func:`share_file`, or ShareFileNotFound naming where it was looked for."""
    path = share_file(relative)
    if path is None:
        raise ShareFileNotFound(f"{relative} of package {PACKAGE} is not installed (looked in "
                                f"{', '.join(map(str, share_candidates(relative)))}); reinstall the package "
                                f"(pip install . or colcon build), or give the file's path")
    return path
