"""The folders a loaded package is unpacked into (sim/engine/unpacked.py): marked by the process that loaded them, and
removed by a later one once that process has ended, also when it was killed."""

from __future__ import annotations

import json
import os
import signal
import socket
import subprocess
import sys
from pathlib import Path

import pytest
import torch

from drcc_torch.sim.engine import packaged, unpacked

pytestmark = pytest.mark.skipif(
    not os.path.exists("/proc/self/maps"), reason="marks need /proc (Linux)"
)


def _ended_pid() -> int:
    child = subprocess.Popen([sys.executable, "-c", "pass"])
    child.wait()
    return child.pid


def _folder(root, name, owner=None):
    folder = root / f"{unpacked.PREFIX}{name}"
    (folder / "data").mkdir(parents=True)
    if owner is not None:
        (folder / unpacked.MARK).write_text(json.dumps(owner))
    return folder


def test_the_folders_are_found_from_the_mapped_files():
    maps = (
        "7f0a-7f0b r-xp 00000000 08:01 123 /tmp/aotinductor_AbC123/ab12.4242.tmp/data/aotinductor/model/w.wrapper.so\n"
        "7f0c-7f0d r--p 00001000 08:01 123 /tmp/aotinductor_AbC123/ab12.4242.tmp/data/aotinductor/model/w.wrapper.so\n"
        "7f0e-7f0f r-xp 00000000 08:01 456 /usr/lib/libc.so.6\n"
        "7ffd-7ffe rw-p 00000000 00:00 0 [stack]\n"
        "7f10-7f11 rw-p 00000000 00:00 0\n"
    )
    assert unpacked.mapped(maps) == {Path("/tmp/aotinductor_AbC123")}


def test_a_folder_is_marked_once_with_this_process(tmp_path):
    folder = _folder(tmp_path, "mine")
    maps = f"7f0a-7f0b r-xp 00000000 08:01 1 {folder}/x.tmp/data/model.wrapper.so\n"
    assert unpacked.mark(maps) == [folder]
    owner = json.loads((folder / unpacked.MARK).read_text())
    assert owner["pid"] == os.getpid() and owner["ns"] == os.readlink("/proc/self/ns/pid")
    assert unpacked.mark(maps) == []  # marked already


def test_only_the_marks_of_ended_processes_here_are_swept(tmp_path):
    here = {"host": socket.gethostname(), "ns": os.readlink("/proc/self/ns/pid")}
    dead = _folder(tmp_path, "dead", {**here, "pid": _ended_pid()})
    alive = _folder(tmp_path, "alive", {**here, "pid": os.getppid()})
    mine = _folder(tmp_path, "mine", {**here, "pid": os.getpid()})
    unmarked = _folder(tmp_path, "other")
    elsewhere = _folder(
        tmp_path, "host", {**here, "host": here["host"] + "-not", "pid": _ended_pid()}
    )
    namespace = _folder(tmp_path, "ns", {**here, "ns": "pid:[1]", "pid": _ended_pid()})
    garbled = _folder(tmp_path, "garbled")
    (garbled / unpacked.MARK).write_text("{not json")
    assert unpacked.sweep(tmp_path) == [dead]
    assert not dead.exists()
    assert all(f.exists() for f in (alive, mine, unmarked, elsewhere, namespace, garbled))


_LOAD = """
import os, signal, sys, torch
from drcc_torch.sim.engine.packaged import Packaged
fn = lambda x: (x * 5.0, x.sum())
assert torch.equal(Packaged(fn, "unpacked", fn)(torch.arange(3.0, dtype=torch.float64))[0],
                   torch.tensor([0.0, 5, 10], dtype=torch.float64))
if sys.argv[1] == "kill":
    os.kill(os.getpid(), signal.SIGKILL)
"""


def test_a_killed_process_leaves_its_folder_to_the_next_load(tmp_path, monkeypatch):
    """A process killed after loading a package leaves its unpacked folder, marked; the next process that loads
    one removes it at its first load (and its own at its exit)."""
    monkeypatch.setenv("TORCHINDUCTOR_CACHE_DIR", str(tmp_path))
    packaged.forget()
    fn = lambda x: (x * 5.0, x.sum())  # noqa: E731  the children's function
    packaged.Packaged(fn, "unpacked", fn)(
        torch.arange(3.0, dtype=torch.float64)
    )  # built here, loaded there
    packaged.forget()
    tmp = tmp_path / "tmp"
    tmp.mkdir()
    env = {**os.environ, "TMPDIR": str(tmp)}
    killed = subprocess.run([sys.executable, "-c", _LOAD, "kill"], env=env, timeout=300)
    assert killed.returncode == -signal.SIGKILL
    left = list(tmp.glob(unpacked.PREFIX + "*"))
    assert len(left) == 1 and (left[0] / unpacked.MARK).exists()
    subprocess.run([sys.executable, "-c", _LOAD, "end"], env=env, timeout=300, check=True)
    assert not list(tmp.iterdir())
