"""Summarise a Hydra multirun: one row per job (overrides, final metrics, diverged); writes summary.csv.

    python scripts/summarize.py multirun/2026-12-14/12-00-00
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from drcc_torch.workflow.summary import collect, format_table, write_csv


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("sweep_dir", type=Path, help="the sweep folder (hydra.sweep.dir)")
    args = ap.parse_args()
    if not args.sweep_dir.is_dir():
        print(f"error: {args.sweep_dir} is not a folder", file=sys.stderr)
        sys.exit(2)
    rows = collect(args.sweep_dir)
    if not rows:
        print(f"error: no results.json below {args.sweep_dir}", file=sys.stderr)
        sys.exit(2)
    print(format_table(rows))
    path = write_csv(rows, args.sweep_dir / "summary.csv")
    print(f"\n{len(rows)} jobs; wrote {path}")


if __name__ == "__main__":
    main()
