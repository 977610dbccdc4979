"""A content hash of the objects a compiled chunk is traced from: what names a packaged chunk on disk.

A traced graph bakes in everything it reads besides its inputs: the field's numbers (``learning.alpha``,
``sim.dt``, a system's constants, a batched sweep's per-element tensors, the topology's matrices) and the
code that combines them. :func:`fingerprint` walks the objects it is given — attributes, containers, tensors
(their values), functions (their bytecode, constants and closures) — and hashes them with the source files
of every class it meets, so that two processes building the same run get the same name, and a changed
number, tensor or edited component file another. A class may name in ``untraced`` the attributes its maps
never read (a critic's initial weights and seed), which are then left out.
"""

from __future__ import annotations

import hashlib
import inspect
import sys
import types
from functools import lru_cache, partial

import numpy as np
import torch

__all__ = ["fingerprint", "MAX_DEPTH"]

#: how deep :func:`fingerprint` follows attributes (the paper run's deepest object is 5 levels down)
MAX_DEPTH = 16

_PLAIN = (bool, int, float, complex, str, bytes, type(None), torch.dtype, torch.device, torch.Size)


@lru_cache(maxsize=None)
def _source_digest(path: str) -> str:
    """The sha256 of the file at ``path`` ('' where it cannot be read)."""
    try:
        with open(path, "rb") as f:
            return hashlib.sha256(f.read()).hexdigest()
    except OSError:
        return ""


def _class_token(cls: type) -> str:
    """A class by name, with its source file's hash for classes outside torch and the standard library."""
    module = getattr(cls, "__module__", "") or ""
    token = f"{module}.{getattr(cls, '__qualname__', cls.__name__)}"
    if (
        module.split(".")[0] in ("builtins", "torch", "numpy", "typing", "collections", "functools")
        or module in sys.stdlib_module_names
    ):
        return token
    try:
        path = inspect.getsourcefile(cls)
    except (TypeError, OSError):
        path = None
    return f"{token}@{_source_digest(path) if path else ''}"


def _tensor_bytes(v: torch.Tensor) -> bytes:
    if v.device.type == "meta":  # no values to hash (a device-placement check's run)
        return b""
    flat = v.detach().to("cpu").contiguous().reshape(-1)
    return flat.view(torch.uint8).numpy().tobytes() if flat.numel() else b""


def fingerprint(*roots: object) -> str:
    """A hex digest of ``roots`` and everything reachable from them (see the module docstring): equal for
    objects that compute the same, different where a number, a tensor's values, shape, dtype or strides, a
    function's code or a class's source file differ. Identities never enter; a shared object counts once."""
    h = hashlib.sha256()
    seen: dict[int, int] = {}
    keep: list[object] = []  # holds what `seen` names, so no id is reused during the walk

    def put(*parts: object) -> None:
        h.update(repr(parts).encode())

    def visit(v: object, depth: int) -> None:
        if isinstance(v, _PLAIN):
            put(type(v).__name__, v)
            return
        if depth > MAX_DEPTH:
            put("deep", type(v).__qualname__)
            return
        if id(v) in seen:  # a shared object or a cycle: its first visit's position
            put("ref", seen[id(v)])
            return
        seen[id(v)] = len(seen)
        keep.append(v)
        if torch.is_tensor(v):
            put("tensor", v.dtype, tuple(v.shape), tuple(v.stride()), v.device.type)
            h.update(_tensor_bytes(v))
        elif isinstance(v, np.ndarray):
            put("array", v.dtype.str, v.shape)
            h.update(np.ascontiguousarray(v).tobytes())
        elif isinstance(v, (list, tuple)):
            put(type(v).__qualname__, len(v))
            if hasattr(v, "_fields"):
                put(_class_token(type(v)))
            for item in v:
                visit(item, depth + 1)
        elif isinstance(v, (set, frozenset)):
            put("set", sorted(repr(item) for item in v))
        elif isinstance(v, dict):
            put("dict", len(v))
            for key in sorted(v, key=repr):
                visit(key, depth + 1)
                visit(v[key], depth + 1)
        elif isinstance(v, types.MethodType):
            put("method")
            visit(v.__func__, depth + 1)
            visit(v.__self__, depth + 1)
        elif isinstance(v, types.FunctionType):
            _visit_code(v.__code__, put)
            put("function", v.__module__, v.__qualname__)
            visit(v.__defaults__, depth + 1)
            visit(v.__kwdefaults__, depth + 1)
            visit(
                tuple(c.cell_contents if _filled(c) else None for c in (v.__closure__ or ())),
                depth + 1,
            )
        elif isinstance(v, partial):
            put("partial")
            visit((v.func, v.args, v.keywords), depth + 1)
        elif isinstance(v, type):
            put("class", _class_token(v))
        elif isinstance(v, (types.ModuleType, types.BuiltinFunctionType)):
            put("named", getattr(v, "__name__", repr(type(v))))
        else:
            put("object", _class_token(type(v)))
            state = getattr(v, "__dict__", None)
            if state is not None:
                skip = getattr(type(v), "untraced", ())
                visit({k: x for k, x in state.items() if k not in skip}, depth + 1)
            for slot in getattr(type(v), "__slots__", ()):
                if isinstance(slot, str) and hasattr(v, slot):
                    visit((slot, getattr(v, slot)), depth + 1)

    for root in roots:
        visit(root, 0)
    return h.hexdigest()[:40]


def _filled(cell: types.CellType) -> bool:
    try:
        cell.cell_contents
    except ValueError:
        return False
    return True


def _visit_code(code: types.CodeType, put) -> None:
    """A function's code: its bytecode, names and constants (nested code objects included)."""
    put("code", code.co_code, code.co_names, code.co_varnames)
    for const in code.co_consts:
        if isinstance(const, types.CodeType):
            _visit_code(const, put)
        else:
            put(repr(const))
