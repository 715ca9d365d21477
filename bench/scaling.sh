#!/usr/bin/env bash
# Thread and rank scaling of FE² and memory per linked point (BENCHMARKS.md, "Scaling").
#
#  1. The RVE pool bench (bench_rve --pool-only): 8 and 32 linked points, one process per
#     thread count with RAYON_NUM_THREADS=1 and 2; wall and CPU ms per step, speed-up, and the
#     memory held per linked point (VmHWM growth over the pool).
#  2. A short FE² run (examples/beam_fe2/beam.toml cut to STEPS steps, 40 linked points) in
#     process with --threads 1 and 2, and, when a binary built with `--features mpi` exists,
#     with mpirun -n 1, 2, 4 (--threads 1 per rank); step cost = wall_seconds / steps from
#     summary.json, peak RSS from /usr/bin/time -v (in-process runs), and the outputs of every
#     run compared with the 1-thread run (cmp, summary.json excluded).
#
# Usage: bench/scaling.sh            (prints Markdown tables to paste into BENCHMARKS.md)
# Environment: STEPS (default 5), BENCH_DIR (work folder), CARGO_TARGET_DIR (default build),
# MPI_TARGET_DIR (where the mpi build goes; default $CARGO_TARGET_DIR/mpi; set SKIP_MPI=1 to skip it).
set -euo pipefail
cd "$(dirname "$0")/.."
steps="${STEPS:-5}"
out="${BENCH_DIR:-${TMPDIR:-/tmp}/multifrac_scaling}"
target="${CARGO_TARGET_DIR:-target}"
mpi_target="${MPI_TARGET_DIR:-$target/mpi}"
rm -rf "$out"
mkdir -p "$out"

cargo build --profile bench -q -p multifrac --example bench_rve
cargo build --profile bench -q -p multifrac-cli --bin multifrac
mpi_bin=""
if [ -z "${SKIP_MPI:-}" ] && command -v mpirun >/dev/null; then
    if CARGO_TARGET_DIR="$mpi_target" cargo build --profile bench -q -p multifrac-cli --features mpi; then
        mpi_bin="$mpi_target/release/multifrac"
    else
        echo "mpi build failed: MPI rows skipped" >&2
    fi
fi

echo "machine: $(nproc) cores; load average at start: $(cut -d' ' -f1-3 /proc/loadavg)"
echo
echo "### RVE pool (bench_rve --pool-only, rve_circle.inp, 5 steps)"
echo
echo "| linked points | 1 thread ms/step (CPU) | 2 threads ms/step (CPU) | speed-up |"
echo "| ---: | ---: | ---: | ---: |"
for t in 1 2; do
    RAYON_NUM_THREADS=$t "$target/release/examples/bench_rve" --pool-only --points 8,32 --threads "$t" > "$out/pool_$t.txt"
done
for np in 8 32; do
    w1=$(awk -v n="$np" '$1 == n && /linked points/ {print $6}' "$out/pool_1.txt")
    c1=$(awk -v n="$np" '$1 == n && /linked points/ {print $11}' "$out/pool_1.txt")
    w2=$(awk -v n="$np" '$1 == n && /linked points/ {print $6}' "$out/pool_2.txt")
    c2=$(awk -v n="$np" '$1 == n && /linked points/ {print $11}' "$out/pool_2.txt")
    echo "| $np | $w1 ($c1) | $w2 ($c2) | $(awk -v a="$w1" -v b="$w2" 'BEGIN {printf "%.2fx", a / b}') |"
done
echo
echo "memory per linked point: $(grep -h 'per linked point' "$out/pool_1.txt" | sed -E 's/.*≈ ([0-9.]+) MB per linked point.*/\1 MB (VmHWM growth over 32 points, 1 thread)/')"

# The short FE² case: the main job's config and meshes with fewer steps.
mkdir -p "$out/examples"
cp -r examples/beam_fe2 examples/meshes "$out/examples/"
sed -E -e "s/^steps = .*/steps = $steps/" -e "s/^time = .*/time = $(awk -v s="$steps" 'BEGIN {print s / 10}')/" examples/beam_fe2/beam.toml > "$out/examples/beam_fe2/short.toml"
cfg="$out/examples/beam_fe2/short.toml"
step_cost() { python3 -c "import json,sys; s=json.load(open(sys.argv[1])); print(f\"{s['wall_seconds'] / max(s['steps_completed'], 1):.3f} {s['steps_completed']}\")" "$1/summary.json"; }
same() {
    for f in $(cd "$1" && find . -type f ! -name summary.json ! -name checkpoint.bin | sort); do
        cmp -s "$1/$f" "$2/$f" || { echo "differs ($f)"; return; }
    done
    echo "identical"
}
echo
echo "### FE² run, $steps steps of examples/beam_fe2/beam.toml (40 linked points)"
echo
echo "| run | s per step | vs 1 thread | peak RSS MiB | outputs |"
echo "| --- | ---: | ---: | ---: | --- |"
base=""
for t in 1 2; do
    d="$out/threads_$t"
    /usr/bin/time -v "$target/release/multifrac" run "$cfg" --out "$d" --no-plots --threads "$t" > "$d.log" 2> "$d.time"
    read -r cost n <<< "$(step_cost "$d")"
    rss=$(awk '/Maximum resident set size/ {printf "%.0f", $6 / 1024}' "$d.time")
    [ -z "$base" ] && base=$cost
    echo "| in process, --threads $t | $cost | $(awk -v a="$base" -v b="$cost" 'BEGIN {printf "%.2fx", a / b}') | $rss | $(same "$out/threads_1" "$d") |"
done
if [ -n "$mpi_bin" ]; then
    for p in 1 2 4; do
        d="$out/ranks_$p"
        mpirun --oversubscribe --allow-run-as-root -n "$p" "$mpi_bin" run "$cfg" --out "$d" --no-plots --threads 1 > "$d.log" 2>&1
        read -r cost n <<< "$(step_cost "$d")"
        echo "| mpirun -n $p, --threads 1 | $cost | $(awk -v a="$base" -v b="$cost" 'BEGIN {printf "%.2fx", a / b}') | — | $(same "$out/threads_1" "$d") |"
    done
fi
echo
echo "load average at end: $(cut -d' ' -f1-3 /proc/loadavg)"
