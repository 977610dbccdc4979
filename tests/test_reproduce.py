"""scripts/reproduce_paper.py --quick writes the report, its figures and a claims table with numbers."""

from __future__ import annotations

import re
import subprocess
import sys

import pytest

from conftest import ROOT


@pytest.mark.slow  # 45 s: the default suite stays under CI's 10 minutes
def test_reproduce_quick(tmp_path):
    proc = subprocess.run(
        [
            sys.executable,
            str(ROOT / "scripts" / "reproduce_paper.py"),
            "--out",
            str(tmp_path),
            "--quick",
        ],
        capture_output=True,
        text=True,
        timeout=900,
    )
    assert proc.returncode == 0, proc.stderr
    report = (tmp_path / "REPORT.md").read_text()
    stages = [line for line in proc.stderr.splitlines() if line.startswith("[")]
    assert [s.split("]")[0] for s in stages] == [
        f"[{k}/10" for k in range(1, 11)
    ]  # a line per stage
    assert stages[6].startswith("[7/10] statistics study: ") and "3 figures" in stages[6]
    pngs = sorted(p.name for p in tmp_path.glob("*.png"))
    lines = len(report.splitlines())
    assert proc.stdout.strip().startswith(
        f"wrote {tmp_path / 'REPORT.md'} ({lines} lines) and {len(pngs)}"
    )
    assert len(pngs) >= 5
    for name in (
        "fig2_tracking",
        "fig3_consensus_errors",
        "fig4_critic_weights",
        "fig5_control_inputs",
        "fig6_tracking_uncertainty",
    ):
        assert f"{name}.png" in pngs and f"]({name}.png)" in report
    claims = report.split("## Claims of Section IV")[1].split("##")[0]
    rows = [r for r in claims.splitlines() if r.startswith("| W")]
    assert len(rows) == 3
    for row in rows:  # reported, measured and initial weights, three numbers each
        assert len(re.findall(r"-?\d+\.\d\d", row)) == 9
    assert re.search(r"max ‖x_i − x0‖: \d", claims)
    for section in (
        "## Errata",
        "## Sensitivity",
        "## Statistics over many scenarios",
        "### Sensitivity to the uncertainty",  # the failure-point study (the frozen controllers' robustness)
        "## Theorem 1 monitor",
        "## Learning laws and formulations on the paper's arms",
    ):
        assert section in report
    verdicts = re.findall(
        r"\| (reproduced only by the initial weights|not reproduced|reproduced) \|$", claims, re.M
    )
    assert len(verdicts) == 6  # one per claim row: three behaviours, three weight vectors
    assert "learning_variants.png" in pngs
    for name in ("statistics_monte_carlo", "statistics_roa", "statistics_uncertainty"):
        assert f"{name}.png" in pngs and f"]({name}.png)" in report
    assert "robustness.png" not in pngs  # replaced by the failure-point study
    assert sorted(p.stem for p in tmp_path.glob("*.pdf")) == sorted(
        p[:-4] for p in pngs
    )  # each also as a PDF
    from PIL import Image

    with Image.open(tmp_path / "fig2_tracking.png") as im:  # 200 dpi
        assert round(im.info["dpi"][0]) == 200
    assert (tmp_path / "sweep" / "summary.csv").read_text().count(
        "\n"
    ) == 1 + 3  # header + one row per job
