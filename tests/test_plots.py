"""What the run's figures show: the controls' scale without the start-up peak, math-text legends, names by content,
units, the uncertainty against its bound; and how they look: a line style per follower, legends outside the
panels, titles without equation numbers, 200 dpi, the printed width and its fonts, linear axes over narrow
ranges."""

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
    assert "1500 (off the scale)" in fig.axes[0].get_title(loc="left")  # said above the panel
    calm = plots.fig_control(
        t, np.sin(t)[:, None, None].repeat(2, 1)
    )  # no peak: matplotlib's own limits
    assert not calm.axes[0].get_title(loc="left") and calm.axes[0].get_ylim()[1] < 1.5


def test_basis_names_become_math_text():
    assert plots.math_name("E1^2") == "$E_{1}^2$" and plots.math_name("E1E2") == "$E_{1}E_{2}$"
    assert plots.math_name("x_1 weird") == "x_1 weird"  # not a monomial: as it is
    fig = plots.fig_weights(np.linspace(0, 1, 11), np.ones((11, 3, 3)), ["E1^2", "E2^2", "E1E2"])
    assert len(fig.legends) == 1 and all(ax.get_legend() is None for ax in fig.axes)  # one legend
    assert [txt.get_text() for txt in fig.legends[0].get_texts()] == [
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


def test_run_figures_are_named_by_content_with_units_and_the_ratio_to_the_bound():
    """A run's figures: named by what they show, no paper figure numbers (a run is any condition), the arm's units
    on the axes, and the uncertainty as the ratio ‖Π_i‖/Π̄_i with a reference line at 1 (Assumption 1 holds
    below it) under the tracking errors."""
    from drcc_torch.models.systems import SingleLinkArm

    arm = SingleLinkArm()
    traj = _trajectory()
    figs = plots.run_figures(traj, units=(arm.state_units, arm.input_units))
    assert list(figs) == list(plots.RUN_FIGURES) and "tracking_error_uncertainty" in figs
    assert not any("Fig." in f._suptitle.get_text() for f in figs.values())
    assert all(
        len(f.legends) == 1 and all(ax.get_legend() is None for ax in f.axes) for f in figs.values()
    )  # one legend each, the figure's
    assert [ax.get_ylabel() for ax in figs["tracking"].axes] == [
        "$x_{i,1}$ [rad]",
        "$x_{i,2}$ [rad/s]",
    ]
    assert figs["control_inputs"].axes[0].get_ylabel() == "$u_i$ [N·m]"
    errors, panel = figs["tracking_error_uncertainty"].axes
    assert (
        "x_0" in errors.get_ylabel() and "bar" in panel.get_ylabel() and "/" in panel.get_ylabel()
    )
    reference = [line for line in panel.get_lines() if list(line.get_ydata()) == [1.0, 1.0]]
    assert len(reference) == 1 and list(reference[0].get_xdata()) == [0.0, 1.0]  # across the panel
    ratios = [line for line in panel.get_lines() if line not in reference]
    assert len(ratios) == 3
    expected = traj["uncertainty"][:, 0] / traj["bound"][:, 0]
    for i, line in enumerate(ratios):
        np.testing.assert_allclose(line.get_ydata(), expected[:, i])
    assert panel.get_ylim()[0] < 1.0 < panel.get_ylim()[1]  # the line at 1 is in view
    legend = [t.get_text() for t in figs["tracking_error_uncertainty"].legends[0].get_texts()]
    assert any("Assumption 1 holds below" in text for text in legend)
    old = {k: v for k, v in _trajectory().items()}
    old["bound"] = np.full_like(old["bound"], np.nan)  # a run written before the bound was recorded
    old_figs = plots.run_figures(old)
    panel = old_figs["tracking_error_uncertainty"].axes[1]
    assert panel.get_ylabel() == "$\\|\\Pi_i(x_i)\\|$" and "not recorded" in panel.get_title(
        loc="left"
    )
    assert not any(list(line.get_ydata()) == [1.0, 1.0] for line in panel.get_lines())
    assert old_figs["tracking"].axes[0].get_ylabel() == "$x_{i,1}$"  # no units given: none shown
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
        assert im.size[0] == round(style.WIDTH * 200)  # 7 in at 200 dpi
    assert (
        b"/FontFile2" in (tmp_path / "f.pdf").read_bytes()
    )  # TrueType (Type 42), not Type 3 glyphs


# -- how the figures look ------------------------------------------------------------------------------


def test_each_follower_differs_in_dashes_or_marker_not_only_in_colour():
    """Grayscale-safe: any two of the first followers' lines differ in dash pattern and marker, the markers are
    sparse (a few per line) and staggered, so lines on top of each other still show theirs."""
    import matplotlib.pyplot as plt

    from drcc_torch.workflow import style

    kinds = [style.series_style(i, 5, 500) for i in range(5)]
    assert len({str(k["linestyle"]) for k in kinds}) == 5 and len({k["marker"] for k in kinds}) == 5
    many = [style.series_style(i, 35, 500) for i in range(35)]
    assert len({(str(k["linestyle"]), k["marker"]) for k in many}) == 35
    assert all(k["markevery"][1] == 500 // style.MARKS_PER_LINE for k in kinds)
    assert len({k["markevery"][0] for k in kinds}) == 5
    traj = _trajectory(N=4)
    fig = plots.fig_tracking(traj["t"], traj["x"][:, 0], traj["x0"][:, 0])
    followers = [ln for ln in fig.axes[0].get_lines() if ln.get_label().startswith("follower")]
    drawn = [(ln._unscaled_dash_pattern, ln.get_marker()) for ln in followers]
    assert len(drawn) == 4 and len({d for d, _ in drawn}) == 4 and len({m for _, m in drawn}) == 4
    assert all(ln.get_markevery() is not None for ln in followers)
    plt.close("all")


def _assert_looks_right(fig, min_font: float) -> None:
    """After a draw: every legend outside every panel and inside the figure, nothing drawn past the figure's
    edges (no clipped label), no title with an equation number, no text under ``min_font`` points."""
    import re

    from matplotlib.text import Text

    fig.canvas.draw()
    renderer = fig.canvas.get_renderer()
    page = fig.bbox
    legends = fig.legends + [ax.get_legend() for ax in fig.axes if ax.get_legend()]
    assert legends
    for legend in legends:
        box = legend.get_window_extent(renderer)
        for ax in fig.axes:
            if ax.get_visible():
                assert not box.overlaps(ax.get_window_extent(renderer)), (legend, ax)
        assert page.x0 - 1 <= box.x0 and box.x1 <= page.x1 + 1 and box.y1 <= page.y1 + 1
    tight = fig.get_tightbbox(renderer)  # in inches
    w, h = fig.get_size_inches()
    assert -0.02 <= tight.x0 and tight.x1 <= w + 0.02 and -0.02 <= tight.y0 and tight.y1 <= h + 0.02
    titles = [fig._suptitle.get_text() if fig._suptitle else ""] + [
        t.get_text() for ax in fig.axes for t in (ax.title, ax._left_title, ax._right_title)
    ]
    assert not any(re.search(r"\(\d+\)", t) for t in titles), titles
    sizes = [t.get_fontsize() for t in fig.findobj(Text) if t.get_visible() and t.get_text()]
    assert sizes and min(sizes) >= min_font


def test_legends_outside_the_panels_titles_without_equation_numbers_at_both_widths():
    import matplotlib.pyplot as plt

    from drcc_torch.workflow import style

    for width in (style.WIDTH, style.COLUMN_WIDTH):
        figs = plots.run_figures(_trajectory(), basis=["E1^2", "E2^2", "E1E2"], width=width)
        for name, fig in figs.items():
            assert fig.get_figwidth() == width, name
            _assert_looks_right(fig, style.MIN_FONT)
        plt.close("all")
    bare = plots.run_figures(_trajectory(), titles=False)
    assert all(f._suptitle is None or not f._suptitle.get_text() for f in bare.values())
    assert all(len(f.legends) == 1 for f in bare.values())  # the legend stays
    plt.close("all")


def test_the_width_sets_the_figure_and_its_fonts():
    """plots.width: the figure is that wide; its fonts shrink with it, never under 7 pt."""
    import matplotlib.pyplot as plt

    from drcc_torch.workflow import style

    traj = _trajectory()
    wide = plots.fig_tracking(traj["t"], traj["x"][:, 0], traj["x0"][:, 0], width=7.0)
    narrow = plots.fig_tracking(traj["t"], traj["x"][:, 0], traj["x0"][:, 0], width=3.5)
    assert wide.get_figwidth() == 7.0 and narrow.get_figwidth() == 3.5
    assert narrow.get_figheight() < wide.get_figheight()

    def sizes(fig):
        ax = fig.axes[-1]
        fig.canvas.draw()
        return (
            ax.get_yticklabels()[0].get_fontsize(),
            ax.yaxis.label.get_fontsize(),
            fig.legends[0].get_texts()[0].get_fontsize(),
        )

    small, large = sizes(narrow), sizes(wide)
    assert all(style.MIN_FONT <= a <= b for a, b in zip(small, large))
    assert small[1] < large[1] == 10.0  # the labels: 10 pt on a page, smaller in a column
    assert (
        style.font_sizes(2.0)["small"] == style.MIN_FONT and style.font_sizes(20.0)["base"] == 10.0
    )
    plt.close("all")


def test_run_pngs_are_200_dpi_at_the_printed_width():
    """The run folder's PNGs (also TensorBoard's images) at 200 dpi: the pHYs chunk says so and the pixels are
    the width in inches times 200."""
    import io

    from PIL import Image

    from drcc_torch.workflow import style

    assert style.FIG_DPI == 200
    drawn = plots.draw_run(_trajectory(), width=3.5, titles=False)
    assert list(drawn) == list(plots.RUN_FIGURES)
    for name, d in drawn.items():
        with Image.open(io.BytesIO(d.png)) as im:
            assert round(im.info["dpi"][0]) == 200 and im.size[0] == 700, name
            assert (im.size[1], im.size[0]) == d.size
        assert d.pdf.startswith(b"%PDF")


def test_a_log_axis_only_where_the_values_span_more_than_a_decade():
    import matplotlib.pyplot as plt

    from drcc_torch.workflow import style

    assert not style.use_log([0.02625, 0.0264, 0.0266])  # < 10 %: linear
    assert not style.use_log([1.0, 9.0]) and style.use_log([1.0, 11.0])
    assert not style.use_log([-1.0, 100.0]) and not style.use_log([0.0, 5.0])
    t = np.linspace(0.0, 2.0, 41)
    x = np.ones((41, 3, 2))
    calm = plots.fig_uncertainty_tracking(t, x, 0.9 * x[:, 0], np.ones((41, 3)), np.ones((41, 3)))
    assert calm.axes[0].get_yscale() == "linear"  # every error 0.14
    decaying = x * np.exp(-3 * t)[:, None, None]
    fig = plots.fig_uncertainty_tracking(t, decaying, 0 * x[:, 0], np.ones((41, 3)), None)
    assert fig.axes[0].get_yscale() == "log"
    # a log axis over a few decades: plain labels at 1, 2, 5 × 10^k, no labelled minor ticks
    fig.canvas.draw()
    labels = [t.get_text() for t in fig.axes[0].get_yticklabels() if t.get_text()]
    assert labels and not any("times" in lab or "^" in lab for lab in labels)
    assert not [t.get_text() for t in fig.axes[0].get_yticklabels(minor=True) if t.get_text()]
    assert style.plain_number(0.02) == "0.02" and style.plain_number(10000.0) == "10000"
    assert style.plain_number(2e-6) == "$2{\\times}10^{-6}$"
    plt.close("all")


def test_many_followers_are_named_in_a_note_not_a_legend_of_dozens():
    import matplotlib.pyplot as plt

    traj = _trajectory(N=plots.LEGEND_UP_TO + 2)
    fig = plots.fig_tracking(traj["t"], traj["x"][:, 0], traj["x0"][:, 0])
    assert [t.get_text() for t in fig.legends[0].get_texts()] == ["leader"]
    assert f"{plots.LEGEND_UP_TO + 2} followers" in fig.axes[0].get_title(loc="left")
    plt.close("all")


def test_plots_settings_are_checked_with_one_line_errors():
    import pytest

    from drcc_torch.errors import ConfigError
    from drcc_torch.workflow.config import read_settings
    from drcc_torch.workflow.settings import PlotsConfig

    assert read_settings(make_cfg([])).plots == PlotsConfig(width=7.0, titles=True)
    assert read_settings(make_cfg(["plots.width=3.5", "plots.titles=false"])).plots == PlotsConfig(
        3.5, False
    )
    for bad, said in (
        ({"width": 0}, "plots.width: must be a finite positive number"),
        ({"width": 1.0}, "plots.width: must be between 2 and 20 inches"),
        ({"width": 40}, "plots.width: must be between 2 and 20 inches"),
        ({"width": "wide"}, "plots.width: must be a finite positive number"),
        ({"titles": "maybe"}, "plots.titles: must be true or false"),
    ):
        with pytest.raises(ConfigError, match=said) as info:
            PlotsConfig(**bad)
        assert "\n" not in str(info.value)
    with pytest.raises(ConfigError, match="did you mean plots.width"):
        read_settings(make_cfg(["+plots.widht=3"]))
    from omegaconf import open_dict

    cfg = make_cfg([])  # a run folder's config from before the group existed: the defaults
    with open_dict(cfg):
        del cfg["plots"]
    assert read_settings(cfg).plots == PlotsConfig()


def test_a_weights_figure_draws_its_reference_values_as_one_legend_entry():
    """Fig. 4 of the reproduction: the paper's reported weights as dotted lines, one per weight and follower,
    each at its value and in its weight's colour, named once in the legend (after the weights)."""
    import matplotlib.pyplot as plt

    from drcc_torch.workflow.plots import fig_weights

    t = np.linspace(0.0, 1.0, 11)
    params = np.ones((11, 2, 3))
    reference = np.array([[1.0, 2.0, 3.0], [4.0, 5.0, 6.0]])
    fig = fig_weights(
        t, params, ["E1^2", "E2^2", "E1E2"], reference=reference, reference_label="reported"
    )
    for i, ax in enumerate(fig.axes[:2]):
        dotted = [line for line in ax.get_lines() if line.get_linestyle() == ":"]
        assert [line.get_ydata()[0] for line in dotted] == list(reference[i])
        solid = [line for line in ax.get_lines() if line.get_linestyle() != ":"]
        assert [d.get_color() for d in dotted] == [s.get_color() for s in solid]
    labels = [text.get_text() for legend in fig.legends for text in legend.get_texts()]
    assert labels.count("reported") == 1 and labels[-1] == "reported"
    plt.close(fig)
