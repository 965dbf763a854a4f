#!/usr/bin/env python3
"""Stores what a measured table of BENCHMARKS.md needs from `cpsgd run`
and `cpsgd sweep` folders in its results file, for benches/tables.py.

    python3 benches/summaries.py [--commit SHA] benches/results/NAME.json LABEL=FOLDER ...

FOLDER is a run folder (its summary.json) or a sweep folder (its
sweep.csv, then each point's summary.json); a LABEL given several times
(repeats of one command) keeps every run. The file's `runs` becomes
{LABEL: [run, ...]} and its `commit` SHA (default: the checkout's HEAD,
which should be the commit the binary was built from); its title,
command, machine and note are left as they are (write them by hand)."""

import csv
import json
import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent

# The figures of an experiment that a table may show; the rest of
# summary.json stays in the run folder.
EXPERIMENT_FIELDS = [
    "name",
    "status",
    "min_residual",
    "final_residual",
    "rounds_to_target",
    "bits_to_target",
    "wire_bytes_to_target",
    "seconds_to_target",
    "bits",
    "wire_bytes",
    "messages_skipped",
    "messages_per_round",
    "vectors_per_message",
    "outside_theory",
    "time_s",
    "wall_seconds",
    "test_accuracy",
]
RUN_FIELDS = [
    "engine",
    "status",
    "seed",
    "rounds",
    "wall_seconds",
    "dynamics",
    "target_residual",
    "target_test_accuracy",
]


def run_of(summary_path, point=None, grid=None):
    summary = json.loads(summary_path.read_text())
    run = {k: summary.get(k) for k in RUN_FIELDS if k in summary}
    if point is not None:
        run["point"], run["grid"] = point, grid
    run["experiments"] = [
        {k: e[k] for k in EXPERIMENT_FIELDS if k in e} for e in summary["experiments"]
    ]
    return run


def sweep_runs(folder):
    """One run per point of a sweep, in grid order, with its grid values
    as sweep.csv writes them."""
    with (folder / "sweep.csv").open(newline="") as f:
        rows = list(csv.DictReader(f))
    header = list(rows[0])
    keys = header[1 : header.index("experiment")]
    points = list(dict.fromkeys(r["point"] for r in rows))
    grid = {r["point"]: {k: r[k] for k in keys} for r in rows}
    return [run_of(folder / "runs" / p / "summary.json", p, grid[p]) for p in points]


def runs_of(folder):
    if (folder / "sweep.csv").exists():
        return sweep_runs(folder)
    return [run_of(folder / "summary.json")]


def head_commit():
    out = subprocess.run(
        ["git", "-C", str(ROOT), "rev-parse", "--short", "HEAD"],
        capture_output=True,
        text=True,
        check=True,
    )
    return out.stdout.strip()


def main(argv):
    commit = None
    if argv[:1] == ["--commit"] and len(argv) > 1:
        commit, argv = argv[1], argv[2:]
    if len(argv) < 2 or any("=" not in a for a in argv[1:]):
        print(__doc__, file=sys.stderr)
        return 2
    target = Path(argv[0])
    meta = json.loads(target.read_text()) if target.exists() else {}
    runs = {}
    for arg in argv[1:]:
        label, folder = arg.split("=", 1)
        runs.setdefault(label, []).extend(runs_of(Path(folder)))
    meta["commit"] = commit or head_commit()
    meta["runs"] = runs
    target.write_text(json.dumps(meta, indent=2, ensure_ascii=False) + "\n")
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
