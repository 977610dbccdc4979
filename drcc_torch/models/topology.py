"""Communication topology: adjacency, pinning gains and the quantities derived from them (Sec. II-A).

The graph is directed and weighted (DESIGN §7.8): ``a_ij > 0`` means follower ``i`` receives the state of
follower ``j``. ``degree[i] = Σ_j a_ij`` is the in-degree ``d_i``, ``L = D − A`` the Laplacian, and the
local neighbourhood consensus error (3) is ``E_i = Σ_j a_ij (x_i − x_j) + c_i (x_i − x_0)``.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np
import torch

from drcc_torch.errors import ConfigError
from drcc_torch.models.layout import Vec, flip, join, split
from drcc_torch.models.matrices import SMALL

__all__ = ["Topology", "NeighborSum", "GraphOps"]


def _as_matrix(value: object, key: str) -> np.ndarray:
    try:
        arr = np.asarray(value, dtype=np.float64)
    except (TypeError, ValueError) as exc:
        raise ConfigError(key, f"expected a nested list of numbers, got {value!r}") from exc
    return arr


class Topology:
    """A leader–follower graph with ``N`` followers.

    Args:
        adjacency: ``(N, N)`` weights ``a_ij ≥ 0`` with ``a_ii = 0``.
        pinning: ``(N,)`` pinning gains ``c_i ≥ 0`` (leader → follower ``i``).

    Raises:
        ConfigError: for a non-square or negative adjacency, a self loop, a pinning vector of the wrong
            length or with negative entries, or a follower with no directed path from the leader.
    """

    def __init__(self, adjacency: Sequence[Sequence[float]], pinning: Sequence[float]) -> None:
        a = _as_matrix(adjacency, "adjacency")
        if a.ndim != 2 or a.shape[0] != a.shape[1]:
            raise ConfigError("adjacency", f"must be a square (N, N) matrix, got shape {a.shape}")
        if not np.all(np.isfinite(a)):
            raise ConfigError("adjacency", "entries must be finite numbers")
        if np.any(a < 0):
            i, j = np.argwhere(a < 0)[0]
            raise ConfigError("adjacency", f"weights must be non-negative; a[{i}][{j}] = {a[i, j]}")
        if np.any(np.diag(a) != 0):
            i = int(np.flatnonzero(np.diag(a))[0])
            raise ConfigError("adjacency", f"self loop at follower {i}: a[{i}][{i}] must be 0")
        c = np.atleast_1d(_as_matrix(pinning, "pinning"))
        if c.shape != (a.shape[0],):
            raise ConfigError(
                "pinning", f"must have one gain per follower ({a.shape[0]}), got shape {c.shape}"
            )
        if not np.all(np.isfinite(c)) or np.any(c < 0):
            raise ConfigError("pinning", f"gains must be finite and non-negative, got {c.tolist()}")
        self.adjacency_np = a
        self.pinning_np = c
        unreachable = self._unreachable()
        if unreachable:
            raise ConfigError(
                "topology",
                f"followers {unreachable} have no directed path from the leader "
                "(pin one of them, or connect them to a pinned follower)",
            )

    def _unreachable(self) -> list[int]:
        """Followers not reached from the leader; information flows ``j → i`` when ``a_ij > 0``."""
        n = self.num_agents
        reached = set(np.flatnonzero(self.pinning_np > 0).tolist())
        frontier = list(reached)
        while frontier:
            j = frontier.pop()
            for i in np.flatnonzero(self.adjacency_np[:, j] > 0).tolist():
                if i not in reached:
                    reached.add(i)
                    frontier.append(i)
        return [i for i in range(n) if i not in reached]

    @property
    def num_agents(self) -> int:
        return int(self.adjacency_np.shape[0])

    @property
    def degree_np(self) -> np.ndarray:
        """In-degrees ``d_i = Σ_j a_ij``."""
        return self.adjacency_np.sum(axis=1)

    @property
    def laplacian_np(self) -> np.ndarray:
        """``L = D − A``."""
        return np.diag(self.degree_np) - self.adjacency_np

    @property
    def neighbors(self) -> list[list[int]]:
        """``N_i = {j : a_ij > 0}``."""
        return [np.flatnonzero(row > 0).tolist() for row in self.adjacency_np]

    @property
    def num_neighbors_np(self) -> np.ndarray:
        """``|N_i|``."""
        return (self.adjacency_np > 0).sum(axis=1).astype(np.float64)

    def ops(
        self,
        dtype: torch.dtype = torch.float64,
        device: str | torch.device = "cpu",
        sparse: bool = False,
    ) -> "GraphOps":
        """The graph's tensors and neighbour sums on ``device``, for the state-first simulation."""
        return GraphOps(self, dtype, device, sparse)

    def consensus_error(self, x: torch.Tensor, x0: torch.Tensor) -> torch.Tensor:
        """(3) for follower states ``x (B, N, n)`` and leader states ``x0 (B, n)``: ``(B, N, n)`` (through
        :meth:`GraphOps.error`)."""
        ops = self.ops(x.dtype, x.device)
        return flip(join(ops.error(split(flip(x)), split(flip(x0)))))

    @classmethod
    def ring(cls, num_agents: int, weight: float = 1.0, pinned: Sequence[int] = (0,)) -> "Topology":
        """A directed ring: follower ``i`` hears follower ``i − 1``; the followers in ``pinned`` hear the leader."""
        a = np.zeros((num_agents, num_agents))
        idx = np.arange(num_agents)
        a[idx, (idx - 1) % num_agents] = weight
        if num_agents == 1:
            a[:] = 0.0
        c = np.zeros(num_agents)
        c[list(pinned)] = 1.0
        return cls(a.tolist(), c.tolist())

    @classmethod
    def random_bounded(
        cls, num_agents: int, max_in_degree: int = 3, seed: int = 0, pinned_share: float = 0.1
    ) -> "Topology":
        """A random directed graph: each follower hears ``1..max_in_degree`` random others (weights in
        ``[0.2, 1]``), the ring edge ``i − 1 → i`` among them so that every follower is reached; a share of
        the followers is pinned."""
        rng = np.random.default_rng(seed)
        a = np.zeros((num_agents, num_agents))
        for i in range(num_agents):
            if num_agents == 1:
                break
            a[i, (i - 1) % num_agents] = rng.uniform(0.2, 1.0)
            others = rng.choice(
                [j for j in range(num_agents) if j != i],
                size=min(max_in_degree, num_agents - 1),
                replace=False,
            )
            for j in others[: int(rng.integers(0, max_in_degree))]:
                if (a[i] > 0).sum() < max_in_degree:
                    a[i, j] = rng.uniform(0.2, 1.0)
        c = np.zeros(num_agents)
        c[rng.choice(num_agents, size=max(1, int(pinned_share * num_agents)), replace=False)] = 1.0
        return cls(a.tolist(), c.tolist())

    @property
    def num_edges(self) -> int:
        return int((self.adjacency_np > 0).sum())

    def __repr__(self) -> str:
        return f"Topology(N={self.num_agents}, degree={self.degree_np.tolist()}, pinning={self.pinning_np.tolist()})"


class NeighborSum:
    """``v ↦ Σ_j w_ij v_j`` along the agent axis of a state-first component ``v (N, B)``, for weights ``w (N, N)``.

    ``sparse=False``: dense, ``O(N²)`` (a broadcast sum up to ``matrices.SMALL`` followers, else a
    matmul). ``sparse=True``: a gather over the edge list and an ``index_add``, ``O(edges)`` — the choice
    for large sparse graphs.
    """

    def __init__(
        self, weights: torch.Tensor, sparse: bool, edges: tuple[torch.Tensor, torch.Tensor]
    ) -> None:
        """``edges``: the ``(dst, src)`` index pair of the nonzero weights (from the host's copy of the graph,
        so that no device synchronisation is needed)."""
        self.sparse = bool(sparse)
        self.row_sums = weights.sum(1, keepdim=True)  # for a component that is a number
        if self.sparse:
            self.dst, self.src = edges
            self.w = weights[self.dst, self.src][:, None]
        else:
            self.weights = weights
            self.small = (
                weights.shape[0] <= SMALL
            )  # read once: a shape read in the call would be traced (sim.trace)
            self.broadcast = (
                weights[:, :, None].clone()
            )  # (N, N, 1), made once (its own storage: compiled loops reject aliased constants)

    def __call__(self, v: torch.Tensor | float) -> torch.Tensor:
        if not torch.is_tensor(v):
            return self.row_sums * v
        if not self.sparse:
            if (
                self.small
            ):  # broadcast and sum: fuses in a compiled graph, and every scenario gets the
                # same arithmetic whatever B (unlike a matmul); a component (N, B) broadcasts against (N, N, 1)
                # as it is (one operation fewer per sum eagerly: 24 of the paper step's 438)
                return (self.broadcast * (v if v.ndim == 2 else v.unsqueeze(-3))).sum(-2)
            return torch.matmul(self.weights, v)
        contrib = v.index_select(-2, self.src) * self.w
        return torch.zeros_like(v).index_add_(-2, self.dst, contrib)


class GraphOps:
    """The topology on a device, state-first: per-agent constants ``(N, 1)`` and the neighbour sums.

    Attributes:
        lc: ``d_i + c_i``; pinning: ``c_i``; num_neighbors: ``|N_i|``; mix: ``Σ_j a_ij v_j``; mix_mask:
        ``Σ_{j∈N_i} v_j``; mix_sq: ``Σ_j a_ij² v_j``; lca: ``(d_i + c_i) v_i − Σ_j a_ij v_j``, the map of (3) as
        one neighbour sum.
    """

    def __init__(
        self, topology: Topology, dtype: torch.dtype, device: str | torch.device, sparse: bool
    ) -> None:
        def t(arr: np.ndarray) -> torch.Tensor:
            return torch.as_tensor(arr, dtype=dtype, device=device)

        a = topology.adjacency_np
        self.sparse = bool(sparse)
        self.adjacency = t(a)
        self.pinning = t(topology.pinning_np)[:, None]
        self.lc = t(topology.degree_np)[:, None] + self.pinning
        self.num_neighbors = t(topology.num_neighbors_np)[:, None]
        self.half_lc = 0.5 * self.lc  # constants of (21) and Γ_i, computed once
        self.half_lc_sq = 0.5 * self.lc**2
        self.half_num_neighbors = 0.5 * self.num_neighbors
        edges = tuple(torch.as_tensor(i, device=device) for i in np.nonzero(a))  # a_ij > 0
        self.mix = NeighborSum(self.adjacency, sparse, edges)
        # (3) as one neighbour sum: E = (D + C − A) x − C x0, the diagonal joining the edges
        lca = np.diag(topology.degree_np + topology.pinning_np) - a
        self.lca = NeighborSum(
            t(lca), sparse, tuple(torch.as_tensor(i, device=device) for i in np.nonzero(lca))
        )
        self.mix_mask = NeighborSum(t((a > 0).astype(np.float64)), sparse, edges)
        self.mix_sq = NeighborSum(self.adjacency**2, sparse, edges)

    def _pinned(self, lx: torch.Tensor, x0k: torch.Tensor | float) -> torch.Tensor:
        """``lx − C x0k``: one operation, the leader's component a number (an eager step's) or a tensor."""
        return (
            torch.sub(lx, self.pinning, alpha=x0k)
            if isinstance(x0k, (int, float))
            else torch.addcmul(lx, self.pinning, x0k, value=-1.0)
        )

    def error(self, x: Vec, x0: Vec, x_neighbors: Vec | None = None) -> tuple[torch.Tensor, ...]:
        """(3): ``E = (D + C) x − A x − C x0`` for the components of ``x`` (``(N, B)`` each) and ``x0``
        (``(B,)`` each, or numbers).

        The same linear map gives the error rate (6) from the followers' and the leader's rates;
        ``x_neighbors`` is what the neighbours contribute when it differs from ``x`` (their controls held
        fixed for the regressor of (23))."""
        if x_neighbors is None:
            return tuple(self._pinned(self.lca(xk), x0k) for xk, x0k in zip(x, x0))
        return tuple(
            self.lc * xk - self.mix(nk) - self.pinning * x0k
            for xk, nk, x0k in zip(x, x_neighbors, x0)
        )
