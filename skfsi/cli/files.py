"""Output files and folders: checked while the flags are parsed, before anything is
computed; written with a failure kept as the command's error.
"""

from __future__ import annotations

import argparse
import os
from collections.abc import Callable, Sequence

from .output import Result


def _writable(path: str) -> str:
    folder = os.path.dirname(os.path.abspath(path))
    if os.path.isdir(path):
        raise argparse.ArgumentTypeError(f"{path!r} is a directory, not a file")
    if not os.path.isdir(folder):
        raise argparse.ArgumentTypeError(f"directory {folder!r} of {path!r} does not exist")
    if not os.access(folder, os.W_OK) or (os.path.exists(path) and not os.access(path, os.W_OK)):
        raise argparse.ArgumentTypeError(f"{path!r} is not writable")
    return path


def plot_file(path: str) -> str:
    """A writable figure path whose suffix matplotlib can write (PNG, PDF, SVG, ...)."""
    return _writable(figure_name(path))


def figure_name(path: str) -> str:
    """``path`` if its suffix names a figure format matplotlib writes."""
    from matplotlib.backend_bases import FigureCanvasBase  # only when --plot is given

    kinds = sorted(FigureCanvasBase.get_supported_filetypes())
    suffix = os.path.splitext(path)[1].lower().lstrip(".")
    if suffix not in kinds:
        raise argparse.ArgumentTypeError(
            f"{path!r}: the suffix must name a figure format ({', '.join(kinds)})"
        )
    return path


def vtu_file(path: str) -> str:
    """``--vtu`` of every command: a writable ``.vtu`` file (the format
    :func:`skfsi.mesh.read_vtu` reads back), or a folder for the command's files (made, with
    its missing parents, as ``--out`` is: an output folder, where a file's folder, as
    ``--plot``'s, must exist). :func:`vtu_names` names the files written."""
    suffix = os.path.splitext(path)[1].lower()
    if suffix == ".vtu":
        return _writable(path)
    if suffix and not os.path.isdir(path):
        raise argparse.ArgumentTypeError(
            f"{path!r}: the suffix must be .vtu (a file), or none (a folder for the files)"
        )
    return out_dir(path)


def vtu_names(path: str, command: str, parts: Sequence[str]) -> list[str]:
    """The files ``--vtu path`` writes, one per part (``snap``: ``level1`` ...): in a folder
    ``path/<command>-<part>.vtu`` (``<command>.vtu`` for one unnamed part ``""``); a
    ``.vtu`` file ``path`` itself for one part, ``<stem>-<part>.vtu`` beside it for more."""
    if os.path.splitext(path)[1].lower() == ".vtu" and not os.path.isdir(path):
        if len(parts) == 1:
            return [path]
        stem = os.path.splitext(path)[0]
        return [f"{stem}-{part}.vtu" for part in parts]
    names = [f"{command}-{part}.vtu" if part else f"{command}.vtu" for part in parts]
    return [os.path.join(path, name) for name in names]


def _write(
    kind: str, path: str, write: Callable[[], None], out: Result, many: bool = False
) -> None:
    """Write an output file and note it in ``out[kind]`` (a list with ``many``). A failure
    (disk full, ...) keeps the result but is an error: ``main`` prints it and exits 1."""
    try:
        write()
    except OSError as exc:
        _FAILED_WRITES.append(f"the {kind} {path!r} was not written: {exc}")
    else:
        if many:
            out.setdefault(kind, []).append(path)
        else:
            out[kind] = path


#: The output files that failed to write during the current command (``main`` resets it).
_FAILED_WRITES: list[str] = []


def out_dir(path: str) -> str:
    """``--out``: a directory, or a new one (its missing parents created, as ``mkdir -p``
    would) under an existing, writable directory."""
    path = os.fspath(path)
    if os.path.exists(path) and not os.path.isdir(path):
        raise argparse.ArgumentTypeError(f"{path!r} exists and is not a directory")
    target = os.path.abspath(path)
    while not os.path.exists(target):
        target = os.path.dirname(target)
    if not os.path.isdir(target):
        raise argparse.ArgumentTypeError(f"{target!r} in {path!r} is not a directory")
    if not os.access(target, os.W_OK):
        raise argparse.ArgumentTypeError(f"{target!r} is not writable")
    return path
