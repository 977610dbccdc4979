"""The folders a loaded package is unpacked into, and those that killed processes leave behind.

AOTInductor's loader unpacks a package into a fresh ``<tmp>/aotinductor_XXXXXX`` folder (``TMPDIR``, else
``/tmp``; 2–4 MB for the paper's) and removes it when the loader is freed at the process's exit. A process
that is killed (SIGKILL, or a SIGTERM it does not handle, as a cluster's scheduler sends) leaves the folder,
so a sweep of many such jobs would fill the node's temporary space. A process therefore marks the folders of
the packages it has loaded with its pid (:func:`mark`, the folders found from the shared libraries it maps),
and before its first load removes the marked folders whose process has ended (:func:`sweep`). Folders
without a mark (other programs') and marks from another host or pid namespace are left alone. Both need
``/proc`` (Linux) and do nothing without it.
"""

from __future__ import annotations

import json
import os
import shutil
import socket
import tempfile
from pathlib import Path

__all__ = ["PREFIX", "MARK", "mapped", "mark", "sweep"]

PREFIX = "aotinductor_"  # the loader's folder name, then six random characters
MARK = ".drcc_torch_owner"  # in such a folder: {"pid", "host", "ns"} of the process that loaded it


def _namespace() -> str | None:
    """This process's pid namespace (a pid means a process only within it), or ``None`` without ``/proc``."""
    try:
        return os.readlink("/proc/self/ns/pid")
    except OSError:
        return None


def _owner() -> dict:
    return {"pid": os.getpid(), "host": socket.gethostname(), "ns": _namespace()}


def mapped(maps: str) -> set[Path]:
    """The unpacked folders that the files mapped in ``maps`` (the text of ``/proc/<pid>/maps``) lie in."""
    folders = set()
    for line in maps.splitlines():
        fields = line.split(maxsplit=5)
        if len(fields) == 6 and fields[5].startswith("/"):
            folders.update(p for p in Path(fields[5]).parents if p.name.startswith(PREFIX))
    return folders


def mark(maps: str | None = None) -> list[Path]:
    """Writes this process's mark into every unpacked folder it maps a file of (``maps``: the text of
    ``/proc/self/maps``, read by default) that has none yet; returns the folders marked."""
    if maps is None:
        try:
            maps = Path("/proc/self/maps").read_text()
        except OSError:
            return []
    done = []
    for folder in sorted(mapped(maps)):
        target = folder / MARK
        if not target.exists():
            try:
                target.write_text(json.dumps(_owner()))
            except OSError:  # a folder this process cannot write to is left unmarked
                continue
            done.append(folder)
    return done


def _alive(pid: int) -> bool:
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:  # another user's process
        return True
    return True


def sweep(root: Path | str | None = None) -> list[Path]:
    """Removes the unpacked folders under ``root`` (default: the temporary folder, ``TMPDIR`` else ``/tmp``) whose
    mark names a process of this host and pid namespace that has ended; returns the folders removed."""
    me = _owner()
    if me["ns"] is None:
        return []
    removed = []
    for folder in Path(root if root is not None else tempfile.gettempdir()).glob(PREFIX + "*"):
        try:
            owner = json.loads((folder / MARK).read_text())
            ours = (
                owner["host"] == me["host"]
                and owner["ns"] == me["ns"]
                and owner["pid"] != me["pid"]
            )
            ended = ours and not _alive(int(owner["pid"]))
        except (OSError, ValueError, KeyError, TypeError):  # no mark, or not one of ours
            continue
        if ended:
            shutil.rmtree(folder, ignore_errors=True)
            removed.append(folder)
    return removed
