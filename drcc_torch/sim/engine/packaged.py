"""The compiled chunk kept on disk as an AOTInductor package: compiled once, loaded by every later process.

``torch.compile`` keeps its generated code in on-disk caches, but a new process must still trace the chunk
with Dynamo before it can look the code up, which for the paper run takes longer than the whole loop. A
package made by ``torch.export`` and ``torch._inductor.aoti_compile_and_package`` is a shared library with the
chunk's graph and constants, which ``aoti_load_package`` loads without tracing, in a small part of that time
(docs/decisions/2026-12-22-aot-packages.md).

A package is named by :func:`~drcc_torch.sim.engine.fingerprint.fingerprint` of everything the traced graph bakes
in (the field with its numbers and tensors, the integrator, the step's settings, the inputs' shapes, dtypes
and strides) and the inductor settings it is built with (:func:`inductor_configs`: by the batch's size), with
the sources of the package's ``sim`` and ``models`` (:data:`GRAPH_SOURCES`) and torch's version. The first call of a loaded package is
also checked against the eager step (:mod:`~drcc_torch.sim.engine.check`), so that a package whose name missed a change is
rebuilt, not used. Packages live in ``<torch's inductor cache dir>/drcc_torch/packages`` (the cache dir is
``TORCHINDUCTOR_CACHE_DIR``, default ``/tmp/torchinductor_$USER``); a package is written to a temporary
file and renamed into place, so parallel jobs never read a partial one.
"""

from __future__ import annotations

import atexit
import contextlib
import getpass
import hashlib
import logging
import os
import platform
import re
import sys
import tempfile
import warnings
from collections.abc import Callable
from functools import lru_cache
from pathlib import Path

import torch
from torch.utils._pytree import tree_flatten, tree_unflatten

from drcc_torch.sim.engine import unpacked
from drcc_torch.sim.engine.base import compiling
from drcc_torch.sim.engine.check import check, expected
from drcc_torch.sim.tree import leaves

__all__ = [
    "package_dir",
    "package_path",
    "source_digest",
    "digest",
    "GRAPH_SOURCES",
    "Packaged",
    "Refused",
    "forget",
    "INDUCTOR_CONFIGS",
    "LARGE",
    "SCALAR",
    "INLINE_UNIT_GROWTH",
    "inductor_configs",
    "inlining_configs",
]

log = logging.getLogger("drcc_torch.sim")

#: inductor settings of a package: 0-d tensor constants kept as tensors (inductor 2.13 folds them into
#: numbers that its reshape lowering then rejects), and the driver code (the loops, and per step the buffers
#: the step's one fused kernel writes) compiled at -O1, torch's default: -O0 makes a small batch's step, which
#: the driver dominates, about twice as slow, for no shorter build
#: (docs/decisions/2026-12-22-package-inductor-settings.md, as for the constants below)
INDUCTOR_CONFIGS = {
    "always_keep_tensor_constants": True,
    "aot_inductor.compile_wrapper_opt_level": "O1",
}
#: from this many numbers per component tensor (``N·B``) on, a package writes to memory every intermediate that
#: several expressions read and that takes more than 4 operations to compute (inductor's
#: ``realize_opcount_threshold``; on CPU it is 50 by default, and reused ``sin``/``cos``/``sqrt`` are recomputed
#: in each reader). At large batches the buffer costs less than recomputing the intermediate in every reader; at
#: small ones its allocation, once per intermediate and step, costs more than the work it saves. This is about
#: where the buffers start to pay
LARGE = 2048
#: below this many numbers per component tensor, a package is built without SIMD vectors (inductor's
#: ``cpp.simdlen = 1``): none of its loops fills one vector of inductor's (8 doubles with AVX2), so the vectorised
#: code would only run its masked tail. Scalar code makes a smaller kernel source, a shorter cold build and
#: steps no slower
SCALAR = 8


#: (a LARGE package built by g++ on x86-64 Linux) g++'s limit on how far inlining may grow a translation unit,
#: in percent (``--param=inline-unit-growth``, 40 by default). A large batch's step is one fused kernel of several
#: thousand lines, and at the default g++ leaves inductor's vector helpers ``VectorizedN<double, 2>::loadu`` and
#: ``store`` out of line in it, as calls that take a good share of the step's time (docs/design.md §9). Raised,
#: none is left: the steps are faster, for a slightly longer cold build
INLINE_UNIT_GROWTH = 1000


def inlining_configs() -> dict:
    """The inductor setting that passes :data:`INLINE_UNIT_GROWTH` to g++ (through ``cpp.march``, which inductor
    2.13 places on the compiler's command line as ``-march=…``, its default being ``native`` on x86-64), or none:
    another compiler (``CXX``), another platform, or a ``TORCHINDUCTOR_CPP_MARCH`` of the user's, left as it is.
    Read from the environment, as inductor reads it, without importing inductor (which takes over a second)."""
    compiler = os.path.basename(os.environ.get("CXX", "g++"))
    gcc = "clang" not in compiler and re.search(r"(gcc|g\+\+)", compiler) is not None
    if (
        not gcc
        or platform.machine() != "x86_64"
        or not sys.platform.startswith("linux")
        or "TORCHINDUCTOR_CPP_MARCH" in os.environ
    ):
        return {}
    return {"cpp.march": f"native --param=inline-unit-growth={INLINE_UNIT_GROWTH}"}


def inductor_configs(numel: int) -> dict:
    """The inductor settings of a package whose state's component tensors hold ``numel`` numbers each."""
    if numel >= LARGE:
        return {**INDUCTOR_CONFIGS, "realize_opcount_threshold": 4, **inlining_configs()}
    if numel < SCALAR:
        return {**INDUCTOR_CONFIGS, "cpp.simdlen": 1}
    return dict(INDUCTOR_CONFIGS)


# this process's loaded and checked packages by name: (loader, out spec). A loader unpacks its package into a
# temporary folder (megabytes) that it removes when it is freed; it is kept here alone and dropped at
# exit: a process that built a package was seen to keep the package's owner referenced until the interpreter died
_LOADED: dict[str, tuple[object, object]] = {}
atexit.register(_LOADED.clear)
_FAILED: set[str] = set()  # names whose export or build failed in this process (not tried again)
_swept = False  # whether this process has removed the unpacked folders that ended processes left


def _sweep_once() -> None:
    """At this process's first load: removes the unpacked package folders of ended processes (sim/engine/unpacked.py)."""
    global _swept
    if not _swept:
        _swept = True
        gone = unpacked.sweep()
        if gone:
            log.info("removed %d unpacked package folder(s) that ended processes left", len(gone))


def package_dir() -> Path:
    """Where packages are kept: under torch's inductor cache dir (``TORCHINDUCTOR_CACHE_DIR``, else
    ``<tmp>/torchinductor_<user>`` as torch names it; found without importing ``torch._inductor``, which takes
    seconds, and loading a package does not need it)."""
    root = os.environ.get("TORCHINDUCTOR_CACHE_DIR")
    if root is None:
        try:
            user = getpass.getuser()
        except (KeyError, ModuleNotFoundError, OSError):
            user = f"uid_{os.getuid()}" if hasattr(os, "getuid") else "unknown_user"
        root = os.path.join(
            tempfile.gettempdir(), "torchinductor_" + re.sub(r'[\\/:*?"<>|]', "_", user)
        )
    return Path(os.path.abspath(root)) / "drcc_torch" / "packages"


def package_path(name: str) -> Path:
    return package_dir() / f"{name}.pt2"


#: the parts of drcc_torch whose code a compiled segment runs: imports run downward only (``workflow`` and
#: ``studies`` use ``sim`` and ``models``, never the reverse; tests/test_packaged.py checks it), so an edit to
#: the CLI, the plots or the benchmark keeps every package (a rebuild of the paper's takes about a minute)
GRAPH_SOURCES = ("errors.py", "models", "sim")


@lru_cache(maxsize=1)
def source_digest() -> str:
    """A hash of the Python sources a compiled segment runs (:data:`GRAPH_SOURCES`) and torch's version: a package
    built by other code never loads."""
    return digest(Path(__file__).resolve().parents[2])  # drcc_torch/


def digest(root: Path) -> str:
    """:func:`source_digest` of the package at ``root``."""
    h = hashlib.sha256(torch.__version__.encode())
    for part in GRAPH_SOURCES:
        paths = [root / part] if part.endswith(".py") else sorted((root / part).rglob("*.py"))
        for path in paths:
            h.update(path.relative_to(root).as_posix().encode())
            h.update(path.read_bytes())
    return h.hexdigest()[:16]


def forget() -> None:
    """Drops this process's loaded packages (the next call loads or builds again; the benchmark's cold timings)."""
    _LOADED.clear()
    _FAILED.clear()


class _Flat(torch.nn.Module):
    """``fn`` over flat tensor arguments and results, as ``torch.export`` and the package runner take them."""

    def __init__(self, fn: Callable, in_spec) -> None:
        super().__init__()
        self.fn, self.in_spec = fn, in_spec

    def forward(self, *flat):
        return tuple(tree_flatten(self.fn(*tree_unflatten(list(flat), self.in_spec)))[0])


class Packaged:
    """``fn(*args)`` (tensors in a pytree, a tuple of pytrees out) run by a package named ``name``.

    Args:
        fn: what to export (the stepper's segment); name: the package's content hash;
        reference: ``reference(*args)`` computes what ``fn`` does eagerly, for the check of a package when this
            process first loads it; trial: ``trial(args)``, the arguments of that check made from the first
            call's (a shorter segment: the check runs the reference eagerly).
    """

    def __init__(
        self,
        fn: Callable,
        name: str,
        reference: Callable,
        trial: Callable[[tuple], tuple] = lambda a: a,
        configs: dict | None = None,
    ) -> None:
        self.fn, self.name, self.reference, self.trial = fn, name, reference, trial
        self.configs = dict(INDUCTOR_CONFIGS) if configs is None else configs

    @property
    def on_disk(self) -> bool:
        """Whether this process or the disk holds the package already (no build needed)."""
        return self.name in _LOADED or (package_path(self.name).exists() and not self.refused)

    @property
    def failed(self) -> bool:
        """Whether building this package failed in this process or disagreed with its reference before."""
        return self.name in _FAILED or self.refused

    @property
    def refused(self) -> bool:
        """Whether a build of this package disagreed with its reference (kept on disk beside it: later
        processes then do not build it again)."""
        return package_path(self.name).with_suffix(".refused").exists()

    def remembered(self, key: str, compute: Callable[[], int]) -> int:
        """A number about this package's run (``key``: ``ops``, its eager operation count), kept beside the
        package: computed once, then read by later processes (``sim.compile=auto``'s operation count: one eager
        step under a dispatch mode)."""
        path = package_path(self.name).with_suffix(f".{key}")
        try:
            return int(path.read_text())
        except (OSError, ValueError):
            pass
        value = int(compute())
        try:
            path.parent.mkdir(parents=True, exist_ok=True)
        except OSError:
            pass
        _mark(path, str(value))  # a cache folder that cannot be written: counted again next time
        return value

    def _build(self, flat: list[torch.Tensor], in_spec) -> Path:
        path = package_path(self.name)
        path.parent.mkdir(parents=True, exist_ok=True)
        flat = [
            v.clone() for v in flat
        ]  # no input passed twice: export would make the two one input
        tmp = path.with_name(f"{path.stem}.{os.getpid()}.tmp.pt2")
        # torch.export's and AOTInductor's own use of a pytree API they deprecate (torch 2.13; the second
        # deep-copies the graph's pytree specs): a FutureWarning per build that says nothing about the run
        with warnings.catch_warnings(), _quiet_shims():
            warnings.filterwarnings("ignore", message=".*LeafSpec.*", category=FutureWarning)
            program = torch.export.export(_Flat(self.fn, in_spec), tuple(flat), strict=False)
            try:
                torch._inductor.aoti_compile_and_package(
                    program, package_path=str(tmp), inductor_configs=self.configs
                )
                os.replace(tmp, path)
            finally:
                tmp.unlink(missing_ok=True)
        return path

    def __call__(self, *args):
        loaded = _LOADED.get(self.name)
        if loaded is None:
            if self.name in _FAILED or self.refused:
                raise Refused(
                    "a build of this package failed or disagreed with the eager run before"
                )
            try:
                with (
                    compiling()
                ):  # a stop ends the build at once (a run's own inputs are not touched)
                    self._start(self.trial(args))
            except Exception:
                _FAILED.add(self.name)
                raise
            loaded = _LOADED[self.name]
        loader, out_spec = loaded
        return tree_unflatten(loader.run(leaves(args)), out_spec)

    def _start(self, args: tuple) -> None:
        """Loads (or builds) the package and checks a call on ``args`` against ``reference`` — its results and
        the inputs it updates in place, each run on copies of the inputs; a package that disagrees is built
        again (its name missed a change: code outside this package's sources)."""
        flat, in_spec = tree_flatten(args)
        want, out_spec, given = expected(self.reference, flat, in_spec)
        for attempt in (0, 1):
            path, built = package_path(self.name), False
            if not path.exists():
                path, built = self._build(flat, in_spec), True
            _sweep_once()
            # the loader itself (aoti_load_package would import torch._inductor: seconds), one thread calling it; it
            # unpacks the package into a temporary folder, which this process marks as its own
            loader = torch._C._aoti.AOTIModelPackageLoader(str(path), "model", True, 1, -1)
            unpacked.mark()
            gap = check(loader.run, flat, want, given)
            if gap is None:
                _LOADED[self.name] = (loader, out_spec)
                return
            if built or attempt:
                _mark(package_path(self.name).with_suffix(".refused"), gap)
                raise Refused(f"the compiled segment disagrees with the eager one ({gap})")
            log.warning(
                "packaged chunk %s disagrees with the eager step (%s): building it again",
                self.name,
                gap,
            )
            path.unlink(missing_ok=True)


class Refused(RuntimeError):
    """A package that failed to build or disagreed with its reference."""


def _no_shim_note(record: logging.LogRecord) -> bool:
    """``False`` for inductor's note that an operation has no C shim and runs through its proxy executor (e.g.
    ``aten.slice_copy`` in ``learning=extrapolation``'s package): a warning per operation and build that says
    nothing about the run's numbers, which the package's check against the eager run covers."""
    return "missing a c-shim implementation" not in record.getMessage()


@contextlib.contextmanager
def _quiet_shims():
    """Inductor's lowering logger without those notes (:func:`_no_shim_note`), for the length of a build."""
    logger, note = logging.getLogger("torch._inductor.ir"), _no_shim_note
    logger.addFilter(note)
    try:
        yield
    finally:
        logger.removeFilter(note)


def _mark(path: Path, text: str) -> None:
    """Writes ``text`` to ``path`` (a cache folder that cannot be written is no error)."""
    try:
        tmp = path.with_name(f"{path.name}.{os.getpid()}.tmp")
        tmp.write_text(text)
        os.replace(tmp, path)
    except OSError:
        pass
