"""drcc_torch.workflow.summary on a sweep folder written by hand: complete, corrupt, incomplete, failed,
interrupted and running jobs; one bad job never hides the others."""

from __future__ import annotations

import csv
import json
import math

import pytest

from drcc_torch.workflow.summary import COLUMNS, collect, format_table, problems, write_csv


def _results(diverged, metrics, **extra):
    """A results.json body: each metric's value given per batch element and agent, shape (B, N)."""
    return {
        "batch_size": len(diverged),
        "num_agents": len(next(iter(metrics.values()))[0]),
        "t_final": 1.0,
        "critic_params": [],
        "diverged": diverged,
        "diverged_at": [0.5 if d else None for d in diverged],
        "metrics": metrics,
        **extra,
    }


def _metrics(**given):
    """Every COLUMN, (B=3, N=2); those not given all 1.0."""
    return {c: given.get(c, [[1.0, 1.0], [1.0, 1.0], [1.0, 1.0]]) for c in COLUMNS}


def _job(root, name, overrides=None, results=None, status=None, raw_results=None):
    job = root / name
    (job / ".hydra").mkdir(parents=True)
    (job / ".hydra" / "overrides.yaml").write_text(
        "".join(f"- {o}\n" for o in (overrides or [f"seed={name}"]))
    )
    (job / "tensorboard").mkdir()  # a job's own subfolders are not jobs
    if results is not None:
        (job / "results.json").write_text(json.dumps(results, indent=1))
    if raw_results is not None:
        (job / "results.json").write_text(raw_results)
    if status is not None:
        (job / "status.json").write_text(json.dumps(status))
    return job


@pytest.fixture
def sweep(tmp_path):
    root = tmp_path / "sweep"
    root.mkdir()
    (root / "multirun.yaml").write_text("hydra: {}\n")
    # a: complete; element 1 diverged (its huge values must not count)
    _job(
        root,
        "a",
        ["seed=0", "progress=false", "learning.alpha=0.5"],
        _results(
            [False, True, False],
            _metrics(
                tracking_error_final=[[1.0, 3.0], [1e6, 1e6], [5.0, 7.0]],  # (1+3+5+7)/4 = 4
                iae=[[0.1, 0.2], [None, None], [0.3, 0.4]],  # the nulls are in the diverged element
            ),
        ),
        status={"status": "complete", "reason": None, "t": 1.0, "t_final": 1.0},
    )
    # b: complete, an old folder (no status.json); a null in a kept element: nan; a bare NaN likewise
    text = json.dumps(
        _results(
            [False, False, False],
            _metrics(
                consensus_error_final=[[2.0, 4.0], [6.0, None], [8.0, 10.0]],
                control_energy=[[2.0, 2.0], [4.0, 4.0], [9.0, 9.0]],  # 5
            ),
        ),
        indent=1,
    )
    _job(root, "b", ["seed=1", "learning.alpha=0.5"], raw_results=text)
    # c: results.json cut off mid-write
    full = json.dumps(_results([False, False, False], _metrics()), indent=1)
    _job(root, "c", raw_results=full[: len(full) // 2])
    # d: Hydra made the folder, nothing else
    _job(root, "d")
    # e: failed, with a reason
    _job(
        root,
        "e",
        status={
            "status": "failed",
            "reason": "ValueError: the critic weights are not finite",
            "t": 0.3,
            "t_final": 1.0,
        },
    )
    # f: interrupted, with the partial results up to t=0.4
    _job(
        root,
        "f",
        ["seed=5"],
        _results(
            [False, False, True],
            _metrics(
                tracking_error_final=[[2.0, 2.0], [4.0, 4.0], [100.0, 100.0]]  # 3
            ),
            t_final=0.4,
        ),
        status={"status": "interrupted", "reason": "SIGTERM", "t": 0.4, "t_final": 1.0},
    )
    return root


def _by_job(rows):
    return {r["job"]: r for r in rows}


def test_collect_one_row_per_job_with_status(sweep):
    rows = collect(sweep)
    assert [r["job"] for r in rows] == [
        "a",
        "b",
        "c",
        "d",
        "e",
        "f",
    ]  # not the sweep root, not tensorboard/
    got = {r["job"]: r["status"] for r in rows}
    assert got == {
        "a": "complete",
        "b": "complete",
        "c": "corrupt",
        "d": "incomplete",
        "e": "failed",
        "f": "interrupted",
    }


def test_complete_rows_average_the_non_diverged_elements(sweep):
    r = _by_job(collect(sweep))
    a, b = r["a"], r["b"]
    assert a["overrides"] == "seed=0 learning.alpha=0.5"  # progress is hidden
    assert a["tracking_error_final"] == pytest.approx(4.0)
    assert a["iae"] == pytest.approx(0.25)  # the diverged element's nulls are left out
    assert a["control_energy"] == pytest.approx(1.0)
    assert (a["diverged"], a["batch_size"], a["reason"]) == (1, 3, None)
    assert math.isnan(b["consensus_error_final"])  # a null among the kept elements: nan, as NaN was
    assert b["control_energy"] == pytest.approx(5.0)
    assert (b["diverged"], b["batch_size"]) == (0, 3)


def test_bare_nan_and_all_diverged_give_nan(tmp_path):
    text = json.dumps(
        _results([False, False, False], _metrics(iae=[[1.0, 2.0], [3.0, 4.0], [5.0, 999.0]]))
    )
    _job(tmp_path, "nan", raw_results=text.replace("999.0", "NaN"))
    _job(tmp_path, "alldiv", results=_results([True, True, True], _metrics()))
    r = _by_job(collect(tmp_path))
    assert r["nan"]["status"] == "complete" and math.isnan(r["nan"]["iae"])
    assert r["nan"]["tracking_error_final"] == pytest.approx(1.0)
    assert r["alldiv"]["status"] == "complete" and r["alldiv"]["diverged"] == 3
    assert all(math.isnan(r["alldiv"][c]) for c in COLUMNS)


def test_problem_rows_say_what_is_wrong(sweep):
    r = _by_job(collect(sweep))
    assert r["c"]["reason"].startswith("results.json: invalid JSON at line ")
    assert "tracking_error_final" not in r["c"]
    assert r["d"]["reason"] == "no results.json"
    assert r["e"]["reason"] == "ValueError: the critic weights are not finite"
    assert "tracking_error_final" not in r["e"]
    f = r["f"]
    assert f["reason"] == "SIGTERM"
    assert f["tracking_error_final"] == pytest.approx(
        3.0
    )  # partial results, diverged element left out
    assert (f["diverged"], f["batch_size"]) == (1, 3)
    assert [p["job"] for p in problems(collect(sweep))] == ["c", "d", "e", "f"]


@pytest.mark.parametrize(
    "body, status, expect_status, expect_reason",
    [
        ("", None, "corrupt", "results.json: empty file"),
        ("[1, 2]", None, "corrupt", "results.json: not a JSON object"),
        (
            json.dumps({"batch_size": 3, "diverged": [False] * 3}),
            None,
            "corrupt",
            "results.json: missing key 'metrics'",
        ),
        (
            json.dumps(_results([False] * 3, {c: [[1.0]] * 3 for c in COLUMNS[:-1]})),
            None,
            "corrupt",
            "results.json: missing key 'metrics.hjb_residual_final'",
        ),
        (
            json.dumps(_results([False] * 2, _metrics())),
            None,
            "corrupt",
            "results.json: metrics.tracking_error_final has shape",
        ),
        (
            None,
            {"status": "complete", "reason": None, "t": 1.0, "t_final": 1.0},
            "corrupt",
            "no results.json (status.json says complete)",
        ),
        (
            None,
            {"status": "running", "reason": None, "t": 0.25, "t_final": 1.0},
            "running",
            "reached t=0.25 of 1",
        ),
        (None, {"status": "done"}, "corrupt", "status.json: unknown status 'done'"),
        (None, "", "running", "status.json empty: the run has claimed the folder"),
        (None, '{"status": "runn', "corrupt", "status.json: invalid JSON at line 1"),
    ],
)
def test_each_fault_becomes_a_row(tmp_path, body, status, expect_status, expect_reason):
    job = _job(tmp_path, "x", raw_results=body)
    if isinstance(status, str):
        (job / "status.json").write_text(status)
    elif status is not None:
        (job / "status.json").write_text(json.dumps(status))
    _job(tmp_path, "y", results=_results([False] * 3, _metrics()))
    r = _by_job(collect(tmp_path))
    assert r["x"]["status"] == expect_status
    assert r["x"]["reason"].startswith(expect_reason)
    assert r["y"]["status"] == "complete"


def test_what_is_a_job_folder(tmp_path):
    (tmp_path / ".hydra").mkdir()
    (tmp_path / ".hydra" / "multirun.yaml").write_text("{}\n")  # the sweep root's own: not a job
    (tmp_path / "only_status").mkdir()
    (tmp_path / "only_status" / "status.json").write_text(
        json.dumps({"status": "running", "reason": None, "t": None, "t_final": 1.0})
    )
    (tmp_path / "group" / "only_results").mkdir(parents=True)
    (tmp_path / "group" / "only_results" / "results.json").write_text(
        json.dumps(_results([False] * 3, _metrics()))
    )
    (tmp_path / "not_a_job").mkdir()
    rows = _by_job(collect(tmp_path))
    assert sorted(rows) == ["group/only_results", "only_status"]
    assert rows["only_status"]["status"] == "running" and rows["only_status"]["reason"] is None
    assert (
        rows["group/only_results"]["overrides"] == ""
        and rows["group/only_results"]["status"] == "complete"
    )
    # a single run folder summarised on its own is the job "."
    single = tmp_path / "group" / "only_results"
    assert [(r["job"], r["status"]) for r in collect(single)] == [(".", "complete")]


def test_unreadable_overrides_make_the_job_corrupt(tmp_path):
    job = _job(tmp_path, "x", results=_results([False] * 3, _metrics()))
    (job / ".hydra" / "overrides.yaml").write_text("a: 1\n")
    assert collect(tmp_path)[0]["status"] == "corrupt"
    assert collect(tmp_path)[0]["reason"] == ".hydra/overrides.yaml: not a list of override strings"


def test_format_table_keeps_the_complete_rows_and_lists_the_problems(sweep):
    rows = collect(sweep)
    text = format_table(rows)
    lines = text.splitlines()
    width = len("seed=0 learning.alpha=0.5")
    head = (
        f"{'overrides':<{width}}  "
        + "  ".join(
            f"{h:>16}"
            for h in (
                "track_final",
                "track_max_settle",
                "consensus_final",
                "iae",
                "energy",
                "hjb_final",
            )
        )
        + f"  {'diverged':>8}"
    )
    assert lines[0] == head and lines[1] == "-" * len(head)
    assert lines[2] == (
        f"{'seed=0 learning.alpha=0.5':<{width}}  "
        + "  ".join(f"{v:16.4e}" for v in (4.0, 1.0, 1.0, 0.25, 1.0, 1.0))
        + f"  {1:>4}/{3:<3}"
    )
    assert (
        lines[3].startswith("seed=1 learning.alpha=0.5")
        and "nan" in lines[3]
        and lines[3].endswith("   0/3  ")
    )
    assert "seed=5" not in "\n".join(
        lines[:4]
    )  # the interrupted job is not among the complete rows
    assert lines[4] == ""
    assert lines[5] == "4 of 6 jobs not complete:"
    problem_lines = {ln.split()[0]: ln.split(None, 2)[1:] for ln in lines[7:]}
    assert problem_lines["c"][0] == "corrupt" and problem_lines["c"][1].startswith(
        "results.json: invalid JSON"
    )
    assert problem_lines["d"] == ["incomplete", "no results.json"]
    assert problem_lines["e"] == ["failed", "ValueError: the critic weights are not finite"]
    assert problem_lines["f"] == ["interrupted", "SIGTERM"]
    assert len(lines) == 7 + 4


def test_format_table_of_a_clean_sweep_has_no_problem_section(sweep):
    done = [r for r in collect(sweep) if r["status"] == "complete"]
    assert problems(done) == []
    assert len(format_table(done).splitlines()) == 2 + 2


def test_format_table_flattens_a_multiline_reason(tmp_path):
    _job(
        tmp_path,
        "x",
        status={
            "status": "failed",
            "reason": "Traceback:\n  line 1\nKeyError: 'x'",
            "t": None,
            "t_final": None,
        },
    )
    assert (
        format_table(collect(tmp_path)).splitlines()[-1].split(None, 2)[2]
        == "Traceback: line 1 KeyError: 'x'"
    )


def test_write_csv_has_status_and_reason(sweep, tmp_path):
    rows = collect(sweep)
    path = write_csv(rows, tmp_path / "summary.csv")
    with path.open() as f:
        reader = csv.reader(f)
        header = next(reader)
    assert header == ["job", "overrides", *COLUMNS, "diverged", "batch_size", "status", "reason"]
    with path.open() as f:
        got = {r["job"]: r for r in csv.DictReader(f)}
    assert list(got) == ["a", "b", "c", "d", "e", "f"]
    assert float(got["a"]["tracking_error_final"]) == pytest.approx(4.0)
    assert (
        got["a"]["diverged"],
        got["a"]["batch_size"],
        got["a"]["status"],
        got["a"]["reason"],
    ) == ("1", "3", "complete", "")
    assert got["b"]["consensus_error_final"] == "nan"
    assert got["c"]["status"] == "corrupt" and got["c"]["reason"].startswith(
        "results.json: invalid JSON at line"
    )
    assert got["c"]["tracking_error_final"] == "" and got["c"]["diverged"] == ""
    assert (got["d"]["status"], got["d"]["reason"]) == ("incomplete", "no results.json")
    assert (got["e"]["status"], got["e"]["reason"]) == (
        "failed",
        "ValueError: the critic weights are not finite",
    )
    assert (got["f"]["status"], got["f"]["reason"]) == ("interrupted", "SIGTERM")
    assert float(got["f"]["tracking_error_final"]) == pytest.approx(3.0)


def test_a_swept_key_that_changed_nothing_is_named(tmp_path):
    from drcc_torch.workflow.summary import keys_without_effect

    same = {
        "critic_params": [[[1.0]]],
        "diverged": [False],
        "metrics": {k: [[0.5]] for k in COLUMNS},
    }
    other = {**same, "critic_params": [[[2.0]]]}
    for alpha in ("0.5", "1"):
        for seed, res in (("0", same), ("1", same)):
            job = tmp_path / f"a{alpha}s{seed}"
            (job / ".hydra").mkdir(parents=True)
            (job / ".hydra" / "overrides.yaml").write_text(
                f"- seed={seed}\n- learning.alpha={alpha}\n"
            )
            (job / "results.json").write_text(
                json.dumps({**res, "batch_size": 1, "num_agents": 1, "t_final": 1.0})
            )
    rows = collect(tmp_path)
    assert keys_without_effect(tmp_path, rows) == ["learning.alpha", "seed"]
    (tmp_path / "a1s1" / "results.json").write_text(
        json.dumps({**other, "batch_size": 1, "num_agents": 1, "t_final": 1.0})
    )
    assert (
        keys_without_effect(tmp_path, collect(tmp_path)) == []
    )  # seed=1 differs at alpha 1, and alpha at seed 1


def test_group_by_gives_mean_std_and_n_over_the_other_keys(tmp_path):
    """Four jobs over alpha x seed: per alpha the mean and sample std over the two seeds, by hand."""
    from drcc_torch.workflow.cli import summarize_main

    root = tmp_path / "sweep"
    root.mkdir()
    values = {("1", "0"): 1.0, ("1", "1"): 3.0, ("3", "0"): 10.0, ("3", "1"): 14.0}
    for (alpha, seed), v in values.items():
        m = _metrics(iae=[[v, v], [v, v], [v, v]])
        _job(
            root,
            f"a{alpha}s{seed}",
            overrides=[f"learning.alpha={alpha}", f"seed={seed}"],
            results=_results([False, False, False], m),
            status={"status": "complete"},
        )
    _job(
        root,
        "broken",
        overrides=["learning.alpha=1", "seed=2"],
        status={"status": "failed", "reason": "x"},
    )
    with pytest.raises(
        SystemExit
    ):  # the failed job makes the summary exit 1, after writing everything
        summarize_main([str(root), "--group-by", "learning.alpha"])
    rows = list(csv.DictReader(open(root / "summary_grouped.csv")))
    by = {r["learning.alpha"]: r for r in rows}
    assert set(by) == {"1", "3"} and by["1"]["n"] == "2"
    assert float(by["1"]["iae_mean"]) == pytest.approx(2.0) and float(
        by["1"]["iae_std"]
    ) == pytest.approx(math.sqrt(2))
    assert float(by["3"]["iae_mean"]) == pytest.approx(12.0) and float(
        by["3"]["iae_std"]
    ) == pytest.approx(math.sqrt(8))
    assert float(by["3"]["control_energy_std"]) == 0.0  # every job 1.0


# -- the report's figures (drcc_torch.workflow.sweep_report) ----------------------------------------------


def _rows(values: dict[str, list[float]], lost: int | None = None) -> list[dict]:
    """Complete jobs ``seed=0, 1, …`` with each given column's values (the others 1.0); job ``lost``: every
    batch element diverged, so no value."""
    n = len(next(iter(values.values())))
    rows = []
    for k in range(n):
        row = {"job": f"j{k}", "overrides": f"seed={k}", "status": "complete", "reason": None}
        row.update({c: float(values[c][k]) if c in values else 1.0 for c in COLUMNS})
        row.update(diverged=0, batch_size=1)
        if k == lost:
            row.update({c: math.nan for c in COLUMNS}, diverged=1)
        rows.append(row)
    return rows


def test_metrics_figure_linear_over_narrow_ranges_and_an_x_for_diverged_jobs():
    """A metric over < 10 % is on a linear axis with plain tick labels (not ``2.625×10^-2``), one over decades on
    a log axis; a job whose every element diverged is an × on each panel's top edge (not a bar); the legend
    lies outside the panels and says what × means; at 3.5 in the fonts stay at 7 pt or more."""
    import matplotlib.pyplot as plt

    from drcc_torch.workflow import style
    from drcc_torch.workflow.sweep_report import metrics_against
    from test_plots import _assert_looks_right

    rows = _rows(
        {"tracking_error_final": [0.02625, 0.0264, 0.0266, 0.0], "control_energy": [1, 30, 1e3, 0]},
        lost=3,
    )
    for width in (style.WIDTH, style.COLUMN_WIDTH):
        fig = metrics_against(rows, "seed", width=width)
        assert fig.get_figwidth() == width
        _assert_looks_right(fig, style.MIN_FONT)
        panels = dict(zip(COLUMNS, fig.axes))
        narrow, wide = panels["tracking_error_final"], panels["control_energy"]
        assert narrow.get_yscale() == "linear" and wide.get_yscale() == "log"
        labels = [t.get_text() for t in narrow.get_yticklabels() if t.get_text()]
        assert labels and not any("10^" in lab or "e-" in lab or "times" in lab for lab in labels)
        assert not narrow.yaxis.get_offset_text().get_text()  # no offset at the axis' end either
        for ax in fig.axes:
            if not ax.get_visible():
                continue
            marks = [ln for ln in ax.get_lines() if ln.get_marker() == "x"]
            assert len(marks) == 1 and not marks[0].get_clip_on()
            assert list(marks[0].get_xdata()) == [3.0] and list(marks[0].get_ydata()) == [1.0]
            assert marks[0].get_transform() == ax.get_xaxis_transform()  # on the top edge
            assert not ax.patches  # no bars
        legend = [t.get_text() for t in fig.legends[0].get_texts()]
        assert any("diverged" in text for text in legend)
        plt.close(fig)
    clean = metrics_against(_rows({"iae": [1.0, 2.0]}), "seed", titles=False)
    assert not any(ln.get_marker() == "x" for ax in clean.axes for ln in ax.get_lines())
    assert clean._suptitle is None or not clean._suptitle.get_text()
    plt.close("all")


def test_tracking_overlay_ends_a_diverged_jobs_curve_in_an_x_with_the_legend_outside():
    import matplotlib.pyplot as plt
    import numpy as np

    from drcc_torch.workflow import style
    from drcc_torch.workflow.sweep_report import tracking_overlay
    from test_plots import _assert_looks_right

    t = np.linspace(0.0, 1.0, 11)
    curves = {"seed=0": (t, 1.0 + 0.04 * t), "seed=1": (t[:3], 1.02 + 0 * t[:3])}  # within 5 %
    fig = tracking_overlay(curves, diverged=["seed=1"], width=style.COLUMN_WIDTH)
    _assert_looks_right(fig, style.MIN_FONT)
    ax = fig.axes[0]
    assert ax.get_yscale() == "linear"
    marks = [ln for ln in ax.get_lines() if ln.get_marker() == "x"]
    assert len(marks) == 1 and list(marks[0].get_xdata()) == [t[2]]
    legend = [tx.get_text() for tx in fig.legends[0].get_texts()]
    assert "seed=1 (diverged)" in legend and "seed=0" in legend
    plt.close(fig)


def test_the_report_draws_at_the_width_asked(sweep):
    from PIL import Image

    from drcc_torch.workflow.sweep_report import write_report

    rows = collect(sweep)
    write_report(sweep, rows, width=3.5, titles=False)
    pngs = sorted(sweep.glob("summary_vs_*.png"))
    assert pngs
    for png in pngs:
        with Image.open(png) as im:
            assert im.size[0] == 700 and round(im.info["dpi"][0]) == 200  # 3.5 in at 200 dpi
