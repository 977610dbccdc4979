"""What the run's figures show: the controls' scale without the start-up peak, math-text legends, names by content,
units, the uncertainty's bound."""

from __future__ import annotations

import numpy as np

from conftest import make_cfg
from drcc_torch.workflow import plots
from drcc_torch.workflow.config import build_experiment


def test_fig5_scales_to_the_controls_after_the_start_up_peak():
    t = np.linspace(0.0, 5.0, 501)
    u = np.sin(t)[:, None, None] * np.array([1.0, 2.0])[None, :, None]  # (T, N = 2, m = 1)
    u[:3] = 1500.0  # the start-up peak
    fig = plots.fig_control(t, u)
    low, high = fig.axes[0].get_ylim()
    later = u[t >= plots.CONTROL_SETTLE]
    assert later.min() > low > later.min() - 0.5 and later.max() < high < later.max() + 0.5
    assert any("1500 (off the scale)" in txt.get_text() for txt in fig.axes[0].texts)
    calm = plots.fig_control(
        t, np.sin(t)[:, None, None].repeat(2, 1)
    )  # no peak: matplotlib's own limits
    assert not calm.axes[0].texts and calm.axes[0].get_ylim()[1] < 1.5


def test_basis_names_become_math_text():
    assert plots.math_name("E1^2") == "$E_{1}^2$" and plots.math_name("E1E2") == "$E_{1}E_{2}$"
    assert plots.math_name("x_1 weird") == "x_1 weird"  # not a monomial: as it is
    fig = plots.fig_weights(np.linspace(0, 1, 11), np.ones((11, 3, 3)), ["E1^2", "E2^2", "E1E2"])
    legends = [ax.get_legend() for ax in fig.axes]
    assert legends[0] is not None and all(lg is None for lg in legends[1:])  # one legend per figure
    assert [txt.get_text() for txt in legends[0].get_texts()] == [
        "$E_{1}^2$",
        "$E_{2}^2$",
        "$E_{1}E_{2}$",
    ]


def _trajectory(T: int = 41, N: int = 3) -> dict:
    t = np.linspace(0.0, 2.0, T)
    x = np.stack([np.sin(t), np.cos(t)], -1)[:, None, None, :].repeat(N, 2)  # (T, B = 1, N, 2)
    traj = {
        "t": t,
        "x": x,
        "x0": 0.9 * x[:, :, 0],
        "error": 0.1 * x,
        "u": x[..., :1],
        "params": np.ones((T, 1, N, 3)),
        "residual": np.zeros((T, 1, N)),
        "uncertainty": np.abs(x[..., 0]),
        "bound": 0.5 + 0.0 * x[..., 0],
    }
    return traj


def test_run_figures_are_named_by_content_with_units_and_the_bound():
    """A run's figures: named by what they show, no paper figure numbers (a run is any condition), the arm's units
    on the axes, and Π̄_i dashed beside ‖Π_i‖ in each follower's colour."""
    from drcc_torch.models.systems import SingleLinkArm

    arm = SingleLinkArm()
    figs = plots.run_figures(_trajectory(), units=(arm.state_units, arm.input_units))
    assert list(figs) == list(plots.RUN_FIGURES) and "tracking_error_uncertainty" in figs
    assert not any("Fig." in f._suptitle.get_text() for f in figs.values())
    assert all(
        sum(ax.get_legend() is not None for ax in f.axes) == 1 for f in figs.values()
    )  # one legend each
    assert [ax.get_ylabel() for ax in figs["tracking"].axes] == [
        "$x_{i,1}$ [rad]",
        "$x_{i,2}$ [rad/s]",
    ]
    assert figs["control_inputs"].axes[0].get_ylabel() == "$u_i$ [N·m]"
    panel = figs["tracking_error_uncertainty"].axes[1]
    solid = [line for line in panel.get_lines() if line.get_linestyle() == "-"]
    dashed = [line for line in panel.get_lines() if line.get_linestyle() == "--"]
    assert len(solid) == len(dashed) == 3 and [a.get_color() for a in solid] == [
        b.get_color() for b in dashed
    ]
    np.testing.assert_array_equal(dashed[1].get_ydata(), 0.5)
    old = {k: v for k, v in _trajectory().items()}
    old["bound"] = np.full_like(old["bound"], np.nan)  # a run written before the bound was recorded
    panel = plots.run_figures(old)["tracking_error_uncertainty"].axes[1]
    assert all(line.get_linestyle() == "-" for line in panel.get_lines())
    assert (
        plots.run_figures(old)["tracking"].axes[0].get_ylabel() == "$x_{i,1}$"
    )  # no units given: none shown
    import matplotlib.pyplot as plt

    plt.close("all")


def test_the_bound_is_recorded():
    """trajectory's ``bound`` is Π̄_i(x_i) = bound_scale·‖x_i‖ at every recorded point (the paper's uncertainty)."""
    rollout = build_experiment(
        make_cfg(
            ["logger=none", "sim.t_final=0.2", "uncertainty.bound_scale=5", "ablation.frozen=false"]
        )
    ).run()
    expected = 5.0 * np.linalg.norm(rollout.x.numpy(), axis=-1)
    np.testing.assert_allclose(rollout.bound.numpy(), expected, rtol=1e-12)
    assert rollout.bound.shape == rollout.uncertainty.shape


def test_one_style_for_every_figure(tmp_path):
    """workflow/style.py: a run's figures and the reports' are drawn in the same matplotlib style, which does not
    leak into the caller's; a report's figure is saved as PNG at 200 dpi and as PDF with TrueType text."""
    import matplotlib.pyplot as plt
    from PIL import Image

    from drcc_torch.workflow import style

    before = dict(plt.rcParams)
    with style.styled():
        fig = plots.fig_tracking(np.linspace(0, 1, 5), np.zeros((5, 2, 2)), np.zeros((5, 2)))
        assert (
            fig.axes[0].xaxis.get_gridlines()[0].get_visible()
            and plt.rcParams["pdf.fonttype"] == 42
        )
        name = style.save_figure(fig, tmp_path, "f")
    assert dict(plt.rcParams) == before
    assert name == "f.png" and (tmp_path / "f.pdf").read_bytes().startswith(b"%PDF")
    with Image.open(tmp_path / "f.png") as im:
        assert round(im.info["dpi"][0]) == style.REPORT_DPI == 200
    assert (
        b"/FontFile2" in (tmp_path / "f.pdf").read_bytes()
    )  # TrueType (Type 42), not Type 3 glyphs
