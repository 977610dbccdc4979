"""The one check of every engine against the eager reference: a compiled segment's first call, a loaded package's,
a trace's first steps (:mod:`~drcc_torch.sim.engine.chain`).

An engine computes what :class:`~drcc_torch.sim.stepper.Stepper`'s eager steps compute, so its results and the
buffers it updates in place are compared with the eager ones from the same inputs, each side on its own copies;
one that disagrees is not used (the run goes on with the next engine of the chain).
"""

from __future__ import annotations

from collections.abc import Callable

import torch
from torch.utils._pytree import tree_flatten, tree_unflatten

__all__ = ["RTOL", "ATOL", "expected", "check", "disagreement"]

#: an engine's results agree with the eager ones to within these (compiled code reorders sums)
RTOL, ATOL = 1e-9, 1e-12


def expected(
    reference: Callable, flat: list[torch.Tensor], in_spec
) -> tuple[list, object, list[torch.Tensor]]:
    """``reference`` run on copies of the inputs ``flat``: its flat results, their spec, and the copies after it
    (what it updated in place)."""
    given = [v.clone() for v in flat]
    want, out_spec = tree_flatten(reference(*tree_unflatten(given, in_spec)))
    return want, out_spec, given


def check(
    run: Callable[[list], list], flat: list[torch.Tensor], want: list, given: list[torch.Tensor]
) -> str | None:
    """Where ``run`` (flat inputs to flat results) on copies of ``flat`` differs from a reference's results
    ``want`` and in-place updates ``given`` (:func:`expected`); ``None``: nowhere."""
    trial = [v.clone() for v in flat]
    return disagreement([*run(trial), *trial], [*want, *given])


def disagreement(got: list[torch.Tensor], want: list[torch.Tensor]) -> str | None:
    """Where ``got`` and ``want`` differ beyond :data:`RTOL` / :data:`ATOL` (``None``: nowhere)."""
    if len(got) != len(want):
        return f"{len(got)} outputs, {len(want)} expected"
    for k, (a, b) in enumerate(
        zip(got, want)
    ):  # numbers where an eager reference keeps them (the leader at float t)
        if a is None or b is None:  # a signal a law does not compute (a discrete law's regressor)
            if a is not b:
                return f"output {k}: {a!r}, {b!r} expected"
            continue
        a = torch.as_tensor(a)
        b = torch.as_tensor(b, device=a.device)
        if a.shape != b.shape:
            return f"output {k}: shape {tuple(a.shape)}, {tuple(b.shape)} expected"
        if a.dtype.is_floating_point:
            if not torch.allclose(a, b.to(a.dtype), rtol=RTOL, atol=ATOL, equal_nan=True):
                return f"output {k}: max difference {(a - b).abs().max().item():.3g}"
        elif not torch.equal(a, b.to(a.dtype)):
            return f"output {k}: differs"
    return None
