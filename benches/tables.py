#!/usr/bin/env python3
"""Writes BENCHMARKS.md from the bench JSON: benches/baseline.json (what
`cpsgd bench --out` writes) and benches/results/*.json (measured tables
with their commit, command and machine: their rows, or a `source` report
of `cpsgd bench`, or `sources`, several read as one, and which `table` of
it, `transports`, `mpi` or `tls`, or `variants`, the reports of several
settings of one transport side by side (`"hosts": true`: zenoh's cases
across hosts), or the `runs` of `cpsgd run` and `cpsgd
sweep` that benches/summaries.py stores, and which `table` of them,
`related`, `dynamics` or `classifier`).
`--check` exits 1 when the committed BENCHMARKS.md differs from what this
script writes."""

import json
import re
import sys
from fractions import Fraction
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
RESULTS = ROOT / "benches" / "results"
OUT = ROOT / "BENCHMARKS.md"

TOPOLOGIES = {"pingpong": "2-agent ping-pong", "paper": "paper graph, 6 agents"}
TRANSPORTS = [
    ("iceoryx2", "spin-then-block", "iceoryx2 spin-then-block"),
    ("iceoryx2", "block", "iceoryx2 block"),
    ("uds", "block", "Unix sockets"),
    ("zenoh", "block", "zenoh (TCP, loopback)"),
]


def payload(n):
    for unit, size in (("MiB", 1 << 20), ("KiB", 1 << 10)):
        if n >= size and n % size == 0:
            return f"{n // size} {unit}"
    return f"{n} B"


def num(v):
    """Three significant figures, thousands separated."""
    if v >= 100:
        return f"{round(v):,}"
    return f"{v:.3g}" if v >= 10 else f"{v:.2g}" if v < 1 else f"{v:.1f}"


def table(columns, rows):
    out = ["| " + " | ".join(columns) + " |", "|" + "---|" * len(columns)]
    out += ["| " + " | ".join(str(c) for c in r) + " |" for r in rows]
    return "\n".join(out)


def provenance(meta):
    return (
        f"Commit `{meta['commit']}` · command `{meta['command']}` · "
        f"machine: {meta['machine']}."
    )


def cell(c):
    """Median (99th percentile) · cores busy of one case; – when not run."""
    if c is None:
        return "–"
    busy = c.get("cores_busy")
    text = f"{num(c['round_time_p50_us'])} ({num(c['round_time_p99_us'])})"
    return text + (f" · {busy:.2f}" if busy is not None else "")


def ratio(r, key):
    v = r.get(key)
    return "–" if v is None else num(v)


def by_size(bench):
    """The report's ratio rows, ping-pong first, then by payload."""
    ratios = {(r["topology"], r["payload_bytes"]): r for r in bench["ratios"]}
    return sorted(ratios.items(), key=lambda k: (k[0][0] != "pingpong", k[0][1]))


def local_cases(bench):
    return {
        (c["topology"], c["payload_bytes"], c["transport"], c["wait"]): c
        for c in bench["cases"]
        if not c.get("hosts")
    }


def transport_rows(bench):
    """The transport table of a `cpsgd bench` report."""
    cases = local_cases(bench)
    rows = []
    for (topo, size), r in by_size(bench):
        row = [TOPOLOGIES.get(topo, topo), payload(size)]
        row += [cell(cases.get((topo, size, t, wait))) for t, wait, _ in TRANSPORTS]
        row.append(ratio(r, "uds_over_iceoryx2_p50"))
        rows.append(row)
    columns = ["topology", "payload"] + [t[2] for t in TRANSPORTS] + ["UDS / iceoryx2"]
    return columns, rows


MPI_COLUMNS = [
    "topology",
    "payload",
    "iceoryx2 spin-then-block",
    "OpenMPI (shared memory)",
    "iceoryx2 / OpenMPI-shm",
    "zenoh (TCP, loopback)",
    "OpenMPI (TCP, loopback)",
    "zenoh / OpenMPI-TCP",
]


def mpi_rows(bench):
    """cpsgd's transports beside OpenMPI's of a `cpsgd bench --mpi` report."""
    cases = local_cases(bench)
    mpi = {
        (m["topology"], m["payload_bytes"], m.get("transport", "shm")): m
        for m in bench.get("mpi", [])
    }

    def openmpi(key):
        m = mpi.get(key)
        return cell(m) + (f" ({m['wait']})" if m and m.get("wait") else "")

    rows = []
    for (topo, size), r in by_size(bench):
        rows.append(
            [
                TOPOLOGIES.get(topo, topo),
                payload(size),
                cell(cases.get((topo, size, "iceoryx2", "spin-then-block"))),
                openmpi((topo, size, "shm")),
                ratio(r, "iceoryx2_over_mpi_shm_p50"),
                cell(cases.get((topo, size, "zenoh", "block"))),
                openmpi((topo, size, "tcp")),
                ratio(r, "zenoh_over_mpi_tcp_p50"),
            ]
        )
    return MPI_COLUMNS, rows


def across_hosts(bench):
    """The report's zenoh cases across hosts, by topology, payload and
    plain TCP (`--insecure`) or TLS."""
    return {
        (c["topology"], c["payload_bytes"], c.get("insecure", False)): c
        for c in bench["cases"]
        if c.get("hosts") and c["transport"] == "zenoh"
    }


def tls_rows(bench):
    """zenoh across hosts over TLS beside plain TCP, from the reports of
    `cpsgd bench --hosts` with and without `--insecure`."""
    cases = across_hosts(bench)
    sizes = sorted({(t, s) for t, s, _ in cases}, key=lambda k: (k[0] != "pingpong", k[1]))
    rows = []
    for topo, size in sizes:
        tls, tcp = cases.get((topo, size, False)), cases.get((topo, size, True))
        slower = tls["round_time_p50_us"] / tcp["round_time_p50_us"] if tls and tcp else None
        rows.append(
            [
                TOPOLOGIES.get(topo, topo),
                payload(size),
                cell(tls),
                cell(tcp),
                "–" if slower is None else num(slower),
            ]
        )
    return ["topology", "payload", "zenoh over TLS", "zenoh over plain TCP", "TLS / TCP"], rows


def median(values):
    v = sorted(values)
    n = len(v)
    return v[n // 2] if n % 2 else (v[n // 2 - 1] + v[n // 2]) / 2


def repeats_cell(cases):
    """The median over repeats of the median round time, their range in
    brackets, and the median cores busy; – when not run."""
    if not cases:
        return "–"
    p50 = [c["round_time_p50_us"] for c in cases]
    text = num(median(p50))
    if len(p50) > 1:
        text += f" ({num(min(p50))}–{num(max(p50))})"
    busy = [c["cores_busy"] for c in cases if c.get("cores_busy") is not None]
    return text + (f" · {median(busy):.2f}" if busy else "")


def variant_cases(bench, meta):
    """A report's cases of the meta's `transport` and `wait` on this host,
    or with `"hosts": true` its zenoh cases across hosts, by topology and
    payload."""
    if meta.get("hosts"):
        return {(t, size): c for (t, size, _), c in across_hosts(bench).items()}
    want = (meta["transport"], meta["wait"])
    return {k[:2]: c for k, c in local_cases(bench).items() if k[2:] == want}


def variant_rows(meta):
    """One transport's cases under several settings side by side: each
    setting's reports (`sources`, repeats run alternating with the other
    settings' in one hour), and each setting against the first."""
    variants = []
    for v in meta["variants"]:
        cases = {}
        for source in v["sources"]:
            bench = json.loads((ROOT / source).read_text())
            for k, c in variant_cases(bench, meta).items():
                cases.setdefault(k, []).append(c)
        variants.append(cases)
    keys = sorted({k for r in variants for k in r}, key=lambda k: (k[0] != "pingpong", k[1]))
    rows = []
    for key in keys:
        row = [TOPOLOGIES.get(key[0], key[0]), payload(key[1])]
        row += [repeats_cell(r.get(key)) for r in variants]
        first = variants[0].get(key)
        for r in variants[1:]:
            c = r.get(key)
            ok = first and c
            p50 = lambda cs: median([x["round_time_p50_us"] for x in cs])
            row.append(num(p50(c) / p50(first)) if ok else "–")
        rows.append(row)
    labels = [v["label"] for v in meta["variants"]]
    columns = ["topology", "payload"] + labels + [f"{l} / {labels[0]}" for l in labels[1:]]
    return columns, rows


TABLES = {"transports": transport_rows, "mpi": mpi_rows, "tls": tls_rows}


def count(n):
    return "–" if n is None else f"{n:,}"


def residual(v):
    return "–" if v is None else f"{v:.4f}"


def agreed(show, values):
    """One figure when every run gave the same (a deterministic column),
    else each distinct one, so that drift between runs shows."""
    shown = list(dict.fromkeys(show(v) for v in values))
    return " / ".join(shown)


def messages(e):
    """Messages per round × vectors per message, as the run page writes it."""
    per_round = Fraction(e["messages_per_round"]).limit_denominator(64)
    return f"{per_round}×{e['vectors_per_message']}"


def ms(seconds):
    return "–" if seconds is None else f"{seconds * 1000:.1f}"


RELATED_COLUMNS = [
    "experiment",
    "status (in process / processes)",
    "R_K",
    "messages per round × vectors",
    "outside the analysis",
    "rounds to target",
    "nominal bits to target",
    "wire bytes to target",
    "ms to target, in process",
    "ms to target, processes",
    "wall s, in process",
    "wall s, processes",
]


def related_rows(meta):
    """One config's experiments on both engines, side by side: the
    deterministic columns once (both if they differ), the times of each."""
    (inproc,), (procs,) = meta["runs"]["in-process"], meta["runs"]["processes"]
    rows = []
    for a, b in zip(inproc["experiments"], procs["experiments"]):
        both = [a, b]
        rows.append(
            [
                a["name"],
                f"{a['status']} / {b['status']}",
                agreed(residual, [e["min_residual"] for e in both]),
                agreed(messages, both),
                "yes" if a.get("outside_theory") else "no",
                agreed(count, [e.get("rounds_to_target") for e in both]),
                agreed(count, [e.get("bits_to_target") for e in both]),
                agreed(count, [e.get("wire_bytes_to_target") for e in both]),
                ms(a.get("seconds_to_target")),
                ms(b.get("seconds_to_target")),
                f"{a['wall_seconds']:.1f}",
                f"{b['wall_seconds']:.1f}",
            ]
        )
    return RELATED_COLUMNS, rows


def dynamics_name(run):
    """What changes in a run, from its summary's `dynamics`."""
    d = run.get("dynamics") or {}
    parts = (["straggler"] if d.get("stragglers") else []) + (
        ["outage"] if d.get("graph_changes") else []
    )
    return " and ".join(parts) or "none"


def seconds_range(values):
    return f"{min(values):.2f}–{max(values):.2f} s" if values else "–"


DYNAMICS_COLUMNS = [
    "dynamics",
    "row",
    "R_K",
    "first k with R_k < 1",
    "nominal bits",
    "wire bytes",
    "suppressed",
    "time_s (processes)",
]


def dynamics_rows(meta):
    """Each point of a sweep over dynamics: its convergence columns, the
    same in every run of either engine (else each value), and the process
    engine's time_s, smallest to largest over its repeats."""
    runs = meta["runs"]["in-process"] + meta["runs"]["processes"]
    by_point = {}
    for run in runs:
        for e in run["experiments"]:
            by_point.setdefault((run["point"], e["name"]), []).append((run["engine"], e))
    rows = []
    for run in meta["runs"]["in-process"]:
        for e in run["experiments"]:
            runs_of_row = by_point[(run["point"], e["name"])]
            seen = [x for _, x in runs_of_row]
            timed = [x["time_s"] for engine, x in runs_of_row if engine == "processes"]
            rows.append(
                [
                    dynamics_name(run),
                    e["name"],
                    agreed(residual, [x["min_residual"] for x in seen]),
                    agreed(count, [x.get("rounds_to_target") for x in seen]),
                    agreed(count, [x["bits"] for x in seen]),
                    agreed(count, [x["wire_bytes"] for x in seen]),
                    agreed(count, [x.get("messages_skipped", 0) for x in seen]),
                    seconds_range(timed),
                ]
            )
    return DYNAMICS_COLUMNS, rows


def seconds(v):
    return "–" if v is None else f"{v:.3f}"


def split_name(value):
    """A sweep's `problem.split` value as the guide names it."""
    found = re.fullmatch(r"\{ dirichlet = ([0-9.e+-]+) \}", value)
    return f"Dirichlet({found.group(1)})" if found else value


def classifier_rows(meta):
    """A classifier sweep's points: each experiment's final test accuracy
    and its figures to the target accuracy; then the centralised baseline."""
    runs = meta["runs"]["in-process"]
    target = runs[0]["target_test_accuracy"]
    rows = []
    for run in runs:
        for e in run["experiments"]:
            rows.append(
                [
                    split_name(run["grid"]["problem.split"]),
                    e["name"],
                    f"{e['test_accuracy']:.4f}",
                    count(e.get("rounds_to_target")),
                    seconds(e.get("seconds_to_target")),
                    count(e.get("wire_bytes_to_target")),
                ]
            )
    base = meta.get("centralised")
    if base:
        rows.append([base["split"], base["method"], f"{base['test_accuracy']:.4f}", "", "", ""])
    columns = ["split", "method", "final test accuracy"] + [
        f"{what} to {target}" for what in ("rounds", "seconds", "wire bytes")
    ]
    return columns, rows


RUN_TABLES = {"related": related_rows, "dynamics": dynamics_rows, "classifier": classifier_rows}


def merged(paths):
    """The cases, ratios and OpenMPI cases of several reports, as one."""
    reports = [json.loads((ROOT / p).read_text()) for p in paths]
    return {k: [x for r in reports for x in r.get(k, [])] for k in ("cases", "ratios", "mpi")}


def measured(meta):
    """A results file's columns and rows: its own, or those of its source
    report (or reports, `sources`)."""
    if "runs" in meta:
        return RUN_TABLES[meta["table"]](meta)
    if "variants" in meta:
        return variant_rows(meta)
    if "source" not in meta and "sources" not in meta:
        return meta["columns"], meta["rows"]
    bench = merged(meta.get("sources", [meta.get("source")]))
    return TABLES[meta.get("table", "transports")](bench)


def section(meta, columns, rows):
    return "\n\n".join(
        [f"## {meta['title']}", provenance(meta), meta["note"], table(columns, rows)]
    )


def document():
    parts = [
        "# Benchmarks",
        "Every table here is written by `benches/tables.py` from the bench JSON "
        "(`benches/baseline.json`, `benches/results/*.json`); do not edit it by hand: "
        "change the JSON and run `python3 benches/tables.py`. How to run the benchmarks, "
        "and what each figure means, is in [the guide](docs/guide/benchmarks.md). "
        "A 2-core machine's figures move by 2× between days: compare a change "
        "against a baseline measured the same day.",
    ]
    first = RESULTS / "baseline.meta.json"
    for path in [first] + sorted(p for p in RESULTS.glob("*.json") if p != first):
        meta = json.loads(path.read_text())
        parts.append(section(meta, *measured(meta)))
    return "\n\n".join(parts) + "\n"


def main():
    text = document()
    if "--check" in sys.argv[1:]:
        if OUT.read_text() != text:
            print("BENCHMARKS.md is not what benches/tables.py writes: run it", file=sys.stderr)
            sys.exit(1)
        return
    OUT.write_text(text)


if __name__ == "__main__":
    main()
