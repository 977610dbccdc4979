"""Topology (Sec. II-A, DESIGN §4): derived quantities of the paper's graph, the consensus error (3), validation."""

from __future__ import annotations

import numpy as np
import pytest
import torch

from drcc_torch.errors import ConfigError
from drcc_torch.models.topology import Topology

PAPER_ADJACENCY = [[0.0, 0.1, 0.1], [0.5, 0.0, 0.5], [0.4, 0.4, 0.0]]
PAPER_PINNING = [1.0, 0.0, 0.0]


@pytest.fixture
def paper() -> Topology:
    return Topology(PAPER_ADJACENCY, PAPER_PINNING)


def test_paper_degree(paper: Topology) -> None:
    # Row sums by hand: 0.1 + 0.1, 0.5 + 0.5, 0.4 + 0.4.
    np.testing.assert_allclose(paper.degree_np, [0.2, 1.0, 0.8], rtol=0, atol=1e-15)
    assert paper.num_agents == 3


def test_paper_laplacian(paper: Topology) -> None:
    expected = np.array([[0.2, -0.1, -0.1], [-0.5, 1.0, -0.5], [-0.4, -0.4, 0.8]])
    np.testing.assert_allclose(paper.laplacian_np, expected, rtol=0, atol=1e-15)
    # Every row of a Laplacian sums to zero.
    np.testing.assert_allclose(paper.laplacian_np.sum(axis=1), 0.0, atol=1e-15)


def test_paper_neighbors(paper: Topology) -> None:
    assert paper.neighbors == [[1, 2], [0, 2], [0, 1]]
    np.testing.assert_array_equal(paper.num_neighbors_np, [2.0, 2.0, 2.0])


def test_paper_tensors(paper: Topology) -> None:
    t = paper.ops()
    assert t.adjacency.dtype == torch.float64
    torch.testing.assert_close(t.adjacency, torch.tensor(PAPER_ADJACENCY, dtype=torch.float64))
    torch.testing.assert_close(t.pinning[:, 0], torch.tensor(PAPER_PINNING, dtype=torch.float64))
    torch.testing.assert_close(
        t.lc[:, 0], torch.tensor([1.2, 1.0, 0.8], dtype=torch.float64)
    )  # d_i + c_i
    torch.testing.assert_close(
        t.num_neighbors[:, 0], torch.tensor([2.0, 2.0, 2.0], dtype=torch.float64)
    )


def _paper_tensors() -> tuple[torch.Tensor, torch.Tensor]:
    a = torch.tensor(PAPER_ADJACENCY, dtype=torch.float64)
    c = torch.tensor(PAPER_PINNING, dtype=torch.float64)
    return a, c


def _consensus_error_loop(
    x: torch.Tensor, x0: torch.Tensor, a: torch.Tensor, c: torch.Tensor
) -> torch.Tensor:
    """Equation (3) literally: E_i = Σ_j a_ij (x_i − x_j) + c_i (x_i − x0)."""
    B, N, n = x.shape
    out = torch.zeros(B, N, n, dtype=torch.float64)
    for b in range(B):
        for i in range(N):
            e = c[i] * (x[b, i] - x0[b])
            for j in range(N):
                e = e + a[i, j] * (x[b, i] - x[b, j])
            out[b, i] = e
    return out


def test_consensus_error_by_hand() -> None:
    a, c = _paper_tensors()
    x = torch.tensor(
        [
            # State 1: x1 = [1, 2], x2 = [0, -1], x3 = [3, 0.5], x0 = [0.5, 0.5].
            [[1.0, 2.0], [0.0, -1.0], [3.0, 0.5]],
            # State 2: x1 = [0, 0], x2 = [1, 0], x3 = [0, 1], x0 = [2, -1].
            [[0.0, 0.0], [1.0, 0.0], [0.0, 1.0]],
        ],
        dtype=torch.float64,
    )
    x0 = torch.tensor([[0.5, 0.5], [2.0, -1.0]], dtype=torch.float64)
    # State 1:
    #   E1 = 0.1 [1, 3] + 0.1 [-2, 1.5] + 1 [0.5, 1.5] = [0.4, 1.95]
    #   E2 = 0.5 [-1, -3] + 0.5 [-3, -1.5]             = [-2.0, -2.25]
    #   E3 = 0.4 [2, -1.5] + 0.4 [3, 1.5]              = [2.0, 0.0]
    # State 2:
    #   E1 = 0.1 [-1, 0] + 0.1 [0, -1] + 1 [-2, 1]     = [-2.1, 0.9]
    #   E2 = 0.5 [1, 0] + 0.5 [1, -1]                  = [1.0, -0.5]
    #   E3 = 0.4 [0, 1] + 0.4 [-1, 1]                  = [-0.4, 0.8]
    expected = torch.tensor(
        [[[0.4, 1.95], [-2.0, -2.25], [2.0, 0.0]], [[-2.1, 0.9], [1.0, -0.5], [-0.4, 0.8]]],
        dtype=torch.float64,
    )
    got = Topology(PAPER_ADJACENCY, PAPER_PINNING).consensus_error(x, x0)
    assert got.shape == (2, 3, 2)
    assert got.dtype == torch.float64
    torch.testing.assert_close(got, expected, rtol=0, atol=1e-12)
    torch.testing.assert_close(got, _consensus_error_loop(x, x0, a, c), rtol=0, atol=1e-12)


def test_consensus_error_random_states_match_loop() -> None:
    a, c = _paper_tensors()
    g = torch.Generator().manual_seed(1)
    x = torch.randn(4, 3, 2, generator=g, dtype=torch.float64)
    x0 = torch.randn(4, 2, generator=g, dtype=torch.float64)
    torch.testing.assert_close(
        Topology(PAPER_ADJACENCY, PAPER_PINNING).consensus_error(x, x0),
        _consensus_error_loop(x, x0, a, c),
        rtol=0,
        atol=1e-12,
    )


@pytest.mark.parametrize("sparse", [False, True])
def test_every_form_of_the_state_first_error_is_equation_3(sparse: bool) -> None:
    """``GraphOps.error``'s forms — the map of (3) as one neighbour sum with the leader's components as numbers
    (an eager step's) or ``(B,)`` tensors (a compiled one's), and the separate sums with other neighbour
    values — all give (3) computed literally, dense and sparse, on a random weighted graph."""
    topo = Topology.random_bounded(7, max_in_degree=3, seed=4, pinned_share=0.3)
    a, c = (torch.as_tensor(v, dtype=torch.float64) for v in (topo.adjacency_np, topo.pinning_np))
    ops = topo.ops(torch.float64, "cpu", sparse)
    g = torch.Generator().manual_seed(2)
    x = torch.randn(5, 7, 2, generator=g, dtype=torch.float64)  # (B, N, n)
    x0 = torch.randn(5, 2, generator=g, dtype=torch.float64)
    comps = tuple(x[..., k].T.contiguous() for k in range(2))  # state-first (N, B) components
    expected = _consensus_error_loop(x, x0, a, c)
    as_tensors = ops.error(comps, tuple(x0[:, k] for k in range(2)))
    separate = ops.error(comps, tuple(x0[:, k] for k in range(2)), tuple(v.clone() for v in comps))
    for got in (as_tensors, separate):
        torch.testing.assert_close(
            torch.stack(got, -1).permute(1, 0, 2), expected, rtol=0, atol=1e-12
        )
    one = ops.error(
        tuple(v[:, :1] for v in comps), tuple(float(x0[0, k]) for k in range(2))
    )  # numbers: B = 1
    torch.testing.assert_close(
        torch.stack(one, -1).permute(1, 0, 2), expected[:1], rtol=0, atol=1e-12
    )


def test_consensus_error_zero_at_consensus() -> None:
    a, c = _paper_tensors()
    x0 = torch.tensor([[0.7, -1.3]], dtype=torch.float64)
    x = x0[:, None, :].expand(1, 3, 2).clone()
    assert _consensus_error_loop(x, x0, a, c).abs().max() == 0
    torch.testing.assert_close(
        Topology(PAPER_ADJACENCY, PAPER_PINNING).consensus_error(x, x0),
        torch.zeros(1, 3, 2, dtype=torch.float64),
    )


# --- validation -------------------------------------------------------------------------------------------


def test_rejects_non_square_adjacency() -> None:
    with pytest.raises(ConfigError, match="square") as err:
        Topology([[0.0, 1.0, 0.0], [1.0, 0.0, 1.0]], [1.0, 0.0])
    assert err.value.key == "adjacency"


def test_rejects_non_numeric_adjacency() -> None:
    with pytest.raises(ConfigError, match="nested list of numbers") as err:
        Topology([[0.0, "x"], [1.0, 0.0]], [1.0, 0.0])
    assert err.value.key == "adjacency"


def test_rejects_negative_weight() -> None:
    with pytest.raises(ConfigError, match="non-negative") as err:
        Topology([[0.0, -0.1, 0.0], [1.0, 0.0, 1.0], [1.0, 1.0, 0.0]], [1.0, 0.0, 0.0])
    assert err.value.key == "adjacency"
    assert "a[0][1]" in str(err.value)


def test_rejects_self_loop() -> None:
    with pytest.raises(ConfigError, match="self loop") as err:
        Topology([[0.0, 1.0], [1.0, 0.5]], [1.0, 1.0])
    assert err.value.key == "adjacency"
    assert "follower 1" in str(err.value)


def test_rejects_pinning_of_wrong_length() -> None:
    with pytest.raises(ConfigError, match="one gain per follower") as err:
        Topology(PAPER_ADJACENCY, [1.0, 0.0])
    assert err.value.key == "pinning"


def test_rejects_negative_pinning() -> None:
    with pytest.raises(ConfigError, match="non-negative") as err:
        Topology(PAPER_ADJACENCY, [1.0, -0.5, 0.0])
    assert err.value.key == "pinning"


def test_rejects_follower_without_any_edge() -> None:
    with pytest.raises(ConfigError, match="no directed path from the leader") as err:
        Topology([[0.0, 0.0], [0.0, 0.0]], [1.0, 0.0])
    assert err.value.key == "topology"
    assert "[1]" in str(err.value)


def test_rejects_edge_pointing_the_wrong_way() -> None:
    # a_01 > 0: follower 0 receives from follower 1, so nothing flows from the pinned follower 0 to 1.
    with pytest.raises(ConfigError, match="no directed path from the leader") as err:
        Topology([[0.0, 1.0], [0.0, 0.0]], [1.0, 0.0])
    assert err.value.key == "topology"
    assert "[1]" in str(err.value)


def test_accepts_edge_pointing_the_right_way() -> None:
    # a_10 > 0: follower 1 receives from the pinned follower 0, so it is reached.
    topo = Topology([[0.0, 0.0], [1.0, 0.0]], [1.0, 0.0])
    assert topo.neighbors == [[], [0]]


def test_rejects_unpinned_graph() -> None:
    with pytest.raises(ConfigError, match="no directed path from the leader") as err:
        Topology(PAPER_ADJACENCY, [0.0, 0.0, 0.0])
    assert err.value.key == "topology"


def test_rejects_chain_reaching_only_part_of_the_graph() -> None:
    # 0 is pinned, 1 listens to 0, 2 listens only to 3 and 3 only to 2: {2, 3} is a closed cycle.
    adjacency = [
        [0.0, 0.0, 0.0, 0.0],
        [1.0, 0.0, 0.0, 0.0],
        [0.0, 0.0, 0.0, 1.0],
        [0.0, 0.0, 1.0, 0.0],
    ]
    with pytest.raises(ConfigError, match=r"followers \[2, 3\] have no directed path") as err:
        Topology(adjacency, [1.0, 0.0, 0.0, 0.0])
    assert err.value.key == "topology"


@pytest.mark.parametrize("option, num_agents", [("ring", 12), ("random", 40)])
def test_the_large_network_options_build_their_graphs(option: str, num_agents: int) -> None:
    """``topology=ring`` and ``topology=random`` (#36 D14) as config options: the graph each builds is its
    constructor's, every follower hears someone, at least one hears the leader, and the random graph keeps its
    in-degree bound."""
    from conftest import make_cfg
    from drcc_torch.workflow.config import build_experiment

    exp = build_experiment(
        make_cfg([f"topology={option}", f"topology.num_agents={num_agents}", "init.state=[-1,1]"])
    )
    topology = exp.field.topology
    expected = (
        Topology.ring(num_agents) if option == "ring" else Topology.random_bounded(num_agents)
    )
    np.testing.assert_array_equal(topology.adjacency_np, expected.adjacency_np)
    np.testing.assert_array_equal(topology.pinning_np, expected.pinning_np)
    a = topology.adjacency_np
    assert (a > 0).sum(1).min() >= 1 and topology.pinning_np.sum() >= 1
    assert np.all(np.diag(a) == 0) and exp.x_init.shape[1] == num_agents
    if option == "random":
        assert (a > 0).sum(1).max() <= 3 and float(a[a > 0].min()) >= 0.2
