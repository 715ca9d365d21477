#!/usr/bin/env bash
# MPI balance by cost (docs/cluster.md, "How the points are distributed"): the same FE² run on
# RANKS ranks (default 2) with the points kept round-robin (MULTIFRAC_REBALANCE_EVERY=0) and
# balanced by their factorizations (MULTIFRAC_REBALANCE_EVERY=$EVERY), side by side in one
# script run, each rank with --threads 1. Prints per run: wall time (summary.json), rebalances
# and points moved, each rank's summed RVE work (factorizations and thread seconds, with
# max/mean over the ranks) and, summed over the synchronized rounds (each evaluate or commit
# waits for its busiest rank), the busiest rank's work over the mean rank's, all from rank 0's
# "MPI balance" line; then checks that both runs wrote identical results.
#
# Case: examples/beam_fe2/beam.toml (the main job: 40 linked points, ends at step 62), or its
# first STEPS steps.
#
# Usage: bench/mpi_balance.sh
# Environment: RANKS (default 2; more than the cores oversubscribe them: compare the counts, not
# the wall times), EVERY (check interval of the balanced run, default 1), STEPS (default: the whole
# run), BENCH_DIR (work folder), MPI_BIN (a multifrac built with --features mpi; default: build
# one into MPI_TARGET_DIR, default target/mpi).
set -euo pipefail
cd "$(dirname "$0")/.."
every="${EVERY:-1}"
ranks="${RANKS:-2}"
out="${BENCH_DIR:-${TMPDIR:-/tmp}/multifrac_mpi_balance}"
rm -rf "$out"
mkdir -p "$out/examples"
if [ -z "${MPI_BIN:-}" ]; then
    mpi_target="${MPI_TARGET_DIR:-target/mpi}"
    CARGO_TARGET_DIR="$mpi_target" cargo build --profile bench -q -p multifrac-cli --features mpi
    MPI_BIN="$mpi_target/release/multifrac"
fi
cp -r examples/beam_fe2 examples/meshes "$out/examples/"
cfg="$out/examples/beam_fe2/bench.toml"
if [ -n "${STEPS:-}" ]; then
    # Same Δt as the 100-step run: the first STEPS steps of it.
    sed -E -e "s/^steps = .*/steps = $STEPS/" -e "s/^time = .*/time = $(awk -v s="$STEPS" 'BEGIN {print s * 0.05}')/" examples/beam_fe2/beam.toml > "$cfg"
else
    cp examples/beam_fe2/beam.toml "$cfg"
fi

echo "machine: $(nproc) cores; load average at start: $(cut -d' ' -f1-3 /proc/loadavg); $ranks ranks, --threads 1 each"
echo
echo "| run | wall s | steps | rebalances / points moved | factorizations per rank | max/mean | RVE thread s per rank | max/mean | per round: factorizations, thread s |"
echo "| --- | ---: | ---: | ---: | ---: | ---: | ---: | ---: | ---: |"
for mode in round_robin balanced; do
    n=0
    [ "$mode" = balanced ] && n="$every"
    MULTIFRAC_REBALANCE_EVERY="$n" mpirun --allow-run-as-root --oversubscribe -n "$ranks" "$MPI_BIN" run "$cfg" --out "$out/$mode" --no-plots --threads 1 > "$out/$mode.log" 2>&1
    line=$(grep 'MPI balance:' "$out/$mode.log")
    python3 - "$out/$mode/summary.json" "$mode" "$n" "$line" <<'EOF'
import json, re, sys
s = json.load(open(sys.argv[1]))
mode, every, line = sys.argv[2], sys.argv[3], sys.argv[4]
m = re.search(r"(\d+) rebalances moved (\d+) points; per rank RVE factorizations ([\d ]+) \(max/mean ([\d.]+)\), RVE thread seconds ([\d. ]+) \(max/mean ([\d.]+)\); summed over the rounds, busiest over mean rank: factorizations ([\d.]+), thread seconds ([\d.]+)", line)
label = "round-robin" if mode == "round_robin" else f"balanced, every {every} commits"
print(f"| {label} | {s['wall_seconds']:.1f} | {s['steps_completed']} | {m[1]} / {m[2]} | {m[3].strip()} | {m[4]} | {m[5].strip()} | {m[6]} | {m[7]}, {m[8]} |")
EOF
done
echo
echo "load average at end: $(cut -d' ' -f1-3 /proc/loadavg)"
same=yes
for f in load_displacement.csv tangents.csv bifurcation.csv bifurcation_curves.csv eliminated.csv solver_steps.csv; do
    cmp -s "$out/round_robin/$f" "$out/balanced/$f" || { same=no; echo "$f differs"; }
done
echo "results of the two runs identical (cmp of the CSV files): $same"
