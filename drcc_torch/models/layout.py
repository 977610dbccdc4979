"""The simulation's one internal layout, its small algebra, and the adapter to the public convention.

*Public* (DESIGN §2): the feature axis last, ``x`` of shape ``(..., n)``; with per-agent parameters the
agent axis just before it, ``(..., N, n)`` (a run's state is ``(B, N, n)``).

*State-first* (internal): the feature axis first, then agents, then the batch innermost — the state ``x`` is
``(n, N, B)``, held as the sequence of its ``n`` components ``x1, x2, … = x``, each ``(N, B)``. A vector is
any sequence of components: tensors that broadcast to ``(N, B)`` (a per-agent parameter as ``(N, 1)``,
:func:`per_agent`; a per-scenario one as ``(B,)``) or plain numbers; a matrix is a sequence of rows of
such entries. A long vector — a network critic's hundreds of weights — stays one ``(p, N, B)`` tensor
(:func:`as_vec`; a tensor is a sequence of its rows too), and the helpers below work on both forms. Every operation of the vector field is then elementwise over scenarios, in eager and compiled
runs alike: compiled code fuses a whole step into loops over the batch in SIMD vectors, and numeric entries
(zeros of an input matrix, a cost matrix read on the host) are folded into the generated code.

A component implements its maps in one convention; its base class derives the other (:class:`Adapted`,
through :func:`public_call` or :func:`state_first_call`: torchdiffeq's normalise-once idea, the core sees
one layout).
"""

from __future__ import annotations

import functools
import math
from collections.abc import Callable, Sequence

import torch

__all__ = [
    "Vec",
    "COMPONENTS",
    "shape",
    "per_agent",
    "flip",
    "split",
    "as_vec",
    "join",
    "full",
    "times",
    "add",
    "total",
    "muladd",
    "dot",
    "scale",
    "abs_max",
    "lin",
    "lin_t",
    "quad",
    "tile",
    "public_call",
    "state_first_call",
    "Adapted",
]

Entry = torch.Tensor | float
#: a vector in the state-first layout: its components, each broadcasting to (N, B), or numbers
Vec = Sequence[Entry]


#: how :func:`shape` reads a shape while TorchScript's tracer records a step (``sim.trace``): set by
#: :mod:`~drcc_torch.sim.engine.traced` for the trace's duration (``None``: not tracing)
shape_while_tracing: Callable[[torch.Tensor], torch.Size] | None = None


def shape(v: torch.Tensor) -> torch.Size:
    """``v.shape``, as plain numbers also while TorchScript's tracer records a step (``sim.trace``,
    :mod:`~drcc_torch.sim.engine.traced`), where a shape's entries would be traced tensors: a branch on them would
    be a branch on a tensor, which refuses the trace. A trace serves one set of shapes, so they are constants
    of it."""
    return v.shape if shape_while_tracing is None else shape_while_tracing(v)


def per_agent(v: torch.Tensor | float) -> torch.Tensor | float:
    """A scalar or per-agent ``(N,)`` parameter shaped to broadcast against ``(N, B)`` components; one with a
    value per batch element, ``(1, B)`` or ``(N, B)`` (:mod:`~drcc_torch.models.per_element`), as it is."""
    if (
        not torch.is_tensor(v) or v.ndim != 1
    ):  # a number, a 0-d tensor (it broadcasts as it is), (1, B), (N, B)
        return v
    return v.view(-1, 1)


def flip(v: torch.Tensor) -> torch.Tensor:
    """All axes reversed: a run's ``(B, N, c)`` tensors ⇄ state-first ``(c, N, B)`` (also ``(B, N)`` ⇄ ``(N, B)``,
    ``(B, k)`` ⇄ ``(k, B)``; 0-d and ``(B,)`` unchanged). A view; its own inverse."""
    return v.permute(tuple(range(v.ndim - 1, -1, -1)))


#: vectors of at most this many entries are held as components; longer ones as one tensor
COMPONENTS = 16


def split(v: torch.Tensor) -> tuple[torch.Tensor, ...]:
    """``(c, ...)`` -> its ``c`` components (views)."""
    return tuple(v.unbind(0))


def as_vec(v: torch.Tensor, like: Vec | None = None) -> Vec:
    """A stacked ``(c, ...)`` tensor in the form the loop holds it: components up to :data:`COMPONENTS`
    entries, else the tensor itself; with ``like``, the form of ``like``."""
    tensor = torch.is_tensor(like) if like is not None else v.shape[0] > COMPONENTS
    return v if tensor else split(v)


def scale(s: torch.Tensor, v: Vec) -> Vec:
    """``s v`` for a scalar field ``s (N, B)``, in the form of ``v``."""
    return s * v if torch.is_tensor(v) else tuple(s * c for c in v)


def abs_max(v: Vec) -> torch.Tensor:
    """``max_k |v_k|`` over the entries, ``(N, B)`` (NaN propagates)."""
    if torch.is_tensor(v):
        return v.abs().amax(0)
    return functools.reduce(torch.maximum, [c.abs() for c in v])


def full(v: Entry, like: torch.Tensor) -> torch.Tensor:
    """``v`` (a number or a broadcastable tensor) as a tensor of ``like``'s shape."""
    if not torch.is_tensor(v):
        return torch.full_like(like, v)
    return v.expand_as(like) if shape(v) != shape(like) else v


def join(v: Vec, like: torch.Tensor | None = None) -> torch.Tensor:
    """The components of ``v`` stacked along a new first axis, each broadcast to ``like``'s shape (default:
    the components' common shape)."""
    if torch.is_tensor(v):  # already stacked
        return v if like is None else v.expand(v.shape[0], *like.shape)
    ref = (
        like
        if like is not None
        else torch.broadcast_tensors(*[c for c in v if torch.is_tensor(c)])[0]
    )
    return torch.stack([full(c, ref) for c in v])


def times(a: Entry, v: Entry) -> Entry:
    """``a v`` with ``a = 0`` and ``a = 1`` folded."""
    if isinstance(a, (int, float)):
        if a == 0:
            return 0.0
        if a == 1:
            return v
    return a * v


def add(a: Entry, b: Entry) -> Entry:
    """``a + b`` with numeric zeros folded."""
    if isinstance(a, (int, float)) and a == 0:
        return b
    if isinstance(b, (int, float)) and b == 0:
        return a
    return a + b


def muladd(acc: Entry, a: Entry, b: Entry, value: float = 1.0) -> Entry:
    """``acc + value·a·b`` with numeric zeros and ones folded, one tensor operation where the terms allow
    (``addcmul`` for two tensors, ``add`` with ``alpha`` for a number times a tensor): at small batches an
    eager step's time is its count of operations (docs/design.md §9)."""
    number_a, number_b = isinstance(a, (int, float)), isinstance(b, (int, float))
    if number_a and number_b:
        return add(acc, value * a * b)
    if number_a or number_b:
        c, v = (value * a, b) if number_a else (value * b, a)
        if c == 0:
            return acc
        if not torch.is_tensor(acc):
            return add(acc, times(c, v))
        return acc + v if c == 1 else torch.add(acc, v, alpha=c)
    if not torch.is_tensor(acc):
        return add(acc, times(value, a * b))
    return torch.addcmul(acc, a, b, value=value)


def total(terms: Sequence[Entry]) -> Entry:
    """The sum of ``terms`` (``0.0`` for none)."""
    acc: Entry = 0.0
    for term in terms:
        acc = add(acc, term)
    return acc


def dot(a: Vec, b: Vec) -> Entry:
    """``aᵀ b`` over the components."""
    if torch.is_tensor(a) and torch.is_tensor(b):
        return (a * b).sum(0)
    acc: Entry = 0.0
    for x, y in zip(_rows(a), _rows(b)):
        acc = muladd(acc, x, y)
    return acc


def _rows(v: Vec) -> Vec:
    """The entries of ``v`` to iterate over (a stacked tensor's rows by ``unbind``, which iterating over it
    calls too, without the tracer's warning about iterating over a tensor)."""
    return split(v) if torch.is_tensor(v) else v


def lin(M: Sequence[Vec], v: Vec) -> tuple[Entry, ...]:
    """``M v`` for a matrix given as rows of entries (numbers become constants of compiled code)."""
    return tuple(dot(row, v) for row in M)


def lin_t(M: Sequence[Vec], v: Vec) -> tuple[Entry, ...]:
    """``Mᵀ v``."""
    return lin(list(zip(*M)), v)


def quad(v: Vec, M: Sequence[Sequence[float]]) -> Entry:
    """``vᵀ M v`` for a matrix of numbers (an entry may be a per-element ``(B,)`` tensor), each pair's
    coefficient computed once, numeric zeros skipped."""
    n = len(v)
    coef = {
        (k, l): M[k][l] + (M[l][k] if l != k else 0.0) for k in range(n) for l in range(k, n)
    }  # k ≤ l
    # its terms stay separate products: with the fused addcmul form, the torch.compile'd chunk of critic=module
    # (B = 1, vl2010) disagreed with the eager steps beyond the check's tolerance; the cause was not found, and
    # dot's addcmul shows no such disagreement (docs/decisions/2026-12-22-quad-separate-products.md)
    return total(
        [times(a, v[k] * v[l]) for (k, l), a in coef.items() if torch.is_tensor(a) or a != 0]
    )


def tile(v: Entry, count: int, batch: int) -> Entry:
    """``count`` copies of the batch side by side (element ``m·B + b`` is ``b``): a tensor whose last axis is
    the batch ``B`` repeated along it; numbers and broadcasting tensors (``(N, 1)``, 0-d) unchanged."""
    if not torch.is_tensor(v) or v.ndim == 0 or shape(v)[-1] != batch:
        return v
    return torch.cat([v] * count, -1)  # one op (``repeat`` costs several times more at small sizes)


# -- the adapter between the conventions -------------------------------------------------------------------
def _to_state_first(v: torch.Tensor, lead: tuple[int, ...]) -> torch.Tensor:
    """``(*lead, c)`` with ``lead = (..., N)`` -> ``(c, N, L)``, ``L`` the product of the axes before ``N``."""
    agents = lead[-1] if lead else 1
    return v.reshape(-1, agents, v.shape[-1]).permute(2, 1, 0)


def public_call(fn: Callable[..., object], *args: torch.Tensor, out_axes: int) -> torch.Tensor:
    """``fn`` of the state-first convention applied to public ``(..., c)`` arguments (their leading axes
    broadcast); its result — a tensor per point (``out_axes=0``), a vector (1) or a matrix as rows (2) —
    comes back as ``(..., *features)``."""
    lead = tuple(torch.broadcast_shapes(*(a.shape[:-1] for a in args)))
    out = fn(*(split(_to_state_first(a.expand(*lead, a.shape[-1]), lead)) for a in args))
    like = args[0].new_empty(()).expand(lead[-1] if lead else 1, math.prod(lead[:-1]))  # (N, L)
    if out_axes == 0:
        out = full(out, like)
    else:
        out = torch.stack([join(row, like) for row in out]) if out_axes == 2 else join(out, like)
    return out.movedim((out_axes, out_axes + 1), (1, 0)).reshape(*lead, *out.shape[:out_axes])


def state_first_call(fn: Callable[..., torch.Tensor], *args: Vec, out_axes: int):
    """``fn`` of the public convention applied to state-first vectors; its result comes back state-first:
    a tensor ``(N, B)`` (``out_axes=0``), a vector (1) or a matrix as rows of components (2)."""
    out = fn(*(flip(join(a)).contiguous() for a in args))  # (B, N, c)
    out = out.movedim((1, 0), (out_axes, out_axes + 1))
    return (
        split(out)
        if out_axes == 1
        else tuple(split(row) for row in out.unbind(0))
        if out_axes == 2
        else out
    )


class Adapted:
    """A method of one convention derived from the other's, which the subclass implements — a class attribute
    of the components' base classes, e.g. ``drift = Adapted("drift_sf", out_axes=1, public=True)``.

    Args:
        other: the name of the method in the other convention; out_axes: feature axes of the result (0: a
        tensor per point, 1: a vector, 2: a matrix); public: this is the public method (derived from a
        state-first one through :func:`public_call`), else the state-first one (:func:`state_first_call`);
        doc: its docstring.
    """

    def __init__(self, other: str, out_axes: int, public: bool, doc: str) -> None:
        self.other, self.out_axes, self.public, self.__doc__ = other, out_axes, public, doc

    def __set_name__(self, owner: type, name: str) -> None:
        self.name = name

    def __get__(self, obj: object, objtype: type | None = None):
        if obj is None:
            return self
        if isinstance(getattr(type(obj), self.other), Adapted):
            base, sf = (self.name, self.other) if self.public else (self.other, self.name)
            raise NotImplementedError(f"{type(obj).__name__} implements neither {base} nor {sf}")
        call = public_call if self.public else state_first_call
        return functools.partial(call, getattr(obj, self.other), out_axes=self.out_axes)
