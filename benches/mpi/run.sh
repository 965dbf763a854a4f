#!/usr/bin/env bash
# OpenMPI on the cases of `cpsgd bench` (the 2-agent ping-pong and the
# paper's 6-agent graph; 64 B, 4 KiB, 1 MiB; the same rounds), shared
# memory only (btl self,vader), each case 3 times: one JSON line per run.
# Needs mpicc and mpirun (Debian: apt-get install openmpi-bin libopenmpi-dev).
#
#   bash benches/mpi/run.sh [OUT.jsonl]
set -euo pipefail
here="$(cd "$(dirname "$0")" && pwd)"
out="${1:-/dev/stdout}"
for tool in mpicc mpirun; do
    command -v "$tool" >/dev/null || { echo "error: $tool not found (apt-get install openmpi-bin libopenmpi-dev)" >&2; exit 2; }
done
bin="$(mktemp -d)/exchange"
trap 'rm -rf "$(dirname "$bin")"' EXIT
mpicc -O2 -Wall -o "$bin" "$here/exchange.c"
# root may run it (CI and containers run as root)
export OMPI_ALLOW_RUN_AS_ROOT=1 OMPI_ALLOW_RUN_AS_ROOT_CONFIRM=1
[ -n "${1:-}" ] && : >"$out"
for topology in pingpong paper; do
    np=2; [ "$topology" = paper ] && np=6
    for spec in 64:20000 4096:10000 1048576:600; do
        for _ in 1 2 3; do
            # more ranks than cores: OpenMPI yields the core while it polls
            mpirun --oversubscribe -np "$np" --mca btl self,vader \
                "$bin" "$topology" "${spec%%:*}" "${spec##*:}" >>"$out"
        done
    done
done
