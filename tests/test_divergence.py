"""Per-element divergence detection: a diverging scenario is frozen and flagged, the rest run on."""

from __future__ import annotations

import torch

from conftest import make_cfg
from drcc_torch.workflow.config import build_experiment


def test_one_diverging_element_is_frozen_and_flagged():
    exp = build_experiment(make_cfg(["sim.t_final=3", "batch.size=3", "sim.divergence_bound=1e3"]))
    params = exp.params_init.clone()
    params[1] = -50.0  # a negative definite critic: positive feedback, the arm runs away
    exp.params_init = params
    r = exp.run()
    assert r.diverged.tolist() == [False, True, False]
    assert 0 < float(r.diverged_at[1]) < 3.0
    assert torch.isnan(r.diverged_at[[0, 2]]).all()
    assert torch.isfinite(r.final_state).all() and torch.isfinite(r.final_params).all()
    assert r.final_state[1].abs().max() <= 1e3 and r.final_params[1].abs().max() <= 1e3
    # frozen: the diverged element's recorded state stops changing after it was flagged
    after = r.t > float(r.diverged_at[1]) + 0.1
    assert torch.equal(r.x[after, 1], r.x[-1:, 1].expand_as(r.x[after, 1]))
    # the healthy elements are exactly what they are alone
    alone = exp.with_initial_states(exp.x_init[:1]).run()
    torch.testing.assert_close(alone.x[:, 0], r.x[:, 0], rtol=0, atol=1e-12)
    assert not alone.diverged.any()


def test_a_diverging_run_without_safeguards_says_what_to_try():
    """The extrapolation law on the paper's experiment without a safeguard diverges within the first steps
    (docs/learning.md); the warning names the element, the time, and the safeguards and the presets that keep
    the weights bounded; with the safeguards on, the same warning leaves the advice out; a run that does not
    diverge says nothing."""
    from drcc_torch.workflow.train import divergence_warning

    base = ["sim.t_final=0.1", "batch.size=1", "learning=extrapolation", "ablation.frozen=false"]
    exp = build_experiment(make_cfg(base))
    r = exp.run()
    assert r.diverged.tolist() == [True] and float(r.diverged_at[0]) < 0.1
    said = divergence_warning(exp, r)
    assert said.startswith(
        f"WARNING: batch elements [0] diverged (at t = [{round(float(r.diverged_at[0]), 4)}])"
    )
    assert "; Extrapolation ran without a safeguard: " in said
    assert "learning.projection" in said and "experiment=paper_cooperative" in said
    guarded = build_experiment(make_cfg([*base, "learning.weight_bound=1e-3"]))
    assert "safeguard" not in (divergence_warning(guarded, r) or "no warning")
    healthy = build_experiment(make_cfg(["sim.t_final=0.1", "batch.size=1"]))
    assert divergence_warning(healthy, healthy.run()) is None
