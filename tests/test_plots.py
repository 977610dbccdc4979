"""What the run's figures show: Fig. 5's scale without the start-up peak, math-text legends."""

from __future__ import annotations

import numpy as np

from drcc_torch.workflow import plots


def test_fig5_scales_to_the_controls_after_the_start_up_peak():
    t = np.linspace(0.0, 5.0, 501)
    u = np.sin(t)[:, None, None] * np.array([1.0, 2.0])[None, :, None]  # (T, N = 2, m = 1)
    u[:3] = 1500.0  # the start-up peak
    fig = plots.fig_control(t, u)
    low, high = fig.axes[0].get_ylim()
    later = u[t >= plots.CONTROL_SETTLE]
    assert later.min() > low > later.min() - 0.5 and later.max() < high < later.max() + 0.5
    assert any("1500 (off the scale)" in txt.get_text() for txt in fig.axes[0].texts)
    calm = plots.fig_control(t, np.sin(t)[:, None, None].repeat(2, 1))  # no peak: matplotlib's own limits
    assert not calm.axes[0].texts and calm.axes[0].get_ylim()[1] < 1.5


def test_basis_names_become_math_text():
    assert plots.math_name("E1^2") == "$E_{1}^2$" and plots.math_name("E1E2") == "$E_{1}E_{2}$"
    assert plots.math_name("x_1 weird") == "x_1 weird"  # not a monomial: as it is
    fig = plots.fig_weights(np.linspace(0, 1, 11), np.ones((11, 3, 3)), ["E1^2", "E2^2", "E1E2"])
    legends = [ax.get_legend() for ax in fig.axes]
    assert legends[0] is not None and all(lg is None for lg in legends[1:])  # one legend per figure
    assert [txt.get_text() for txt in legends[0].get_texts()] == ["$E_{1}^2$", "$E_{2}^2$", "$E_{1}E_{2}$"]
