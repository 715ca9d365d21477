#!/usr/bin/env bash
# Elastic solve, multifrac against scikit-fem on the same meshes (BENCHMARKS.md, "Elastic solve").
# Builds and runs the bench_elastic example, which writes each mesh, its boundary conditions and
# its solution; runs bench/skfem_elastic.py on each; checks they solved the same problem (1e-8)
# and prints the speed ratio (scikit-fem total / multifrac total).
#
# Usage: bench/compare_skfem.sh [DOFS]   DOFS defaults to 1e4,1e5; pass 1e4,1e5,1e6 for the
# largest size (scikit-fem's SuperLU needs minutes and several GB there).
# Environment: BENCH_DIR (where meshes go), THREADS (multifrac's thread count; default all
# cores; scikit-fem's assembly and SuperLU run on one), CARGO_TARGET_DIR (as for any cargo build).
set -euo pipefail
cd "$(dirname "$0")/.."
dofs="${1:-1e4,1e5}"
out="${BENCH_DIR:-${TMPDIR:-/tmp}/multifrac_bench_elastic}"

if ! python3 -c "import skfem, scipy" 2>/dev/null; then
    echo "installing bench/requirements.txt" >&2
    python3 -m pip install -r bench/requirements.txt
fi
rm -rf "$out"
mkdir -p "$out"
cargo build --profile bench -p multifrac --example bench_elastic
cargo run --profile bench -q -p multifrac --example bench_elastic -- --dofs "$dofs" --write-mesh "$out" ${THREADS:+--threads "$THREADS"}

status=0
: > "$out/ratios.txt"
for dir in $(ls -d "$out"/beam_* | sort -V); do
    echo
    python3 bench/skfem_elastic.py "$dir" --compare | tee "$dir/skfem.log" || status=1
    grep '^RATIO' "$dir/skfem.log" >> "$out/ratios.txt" || status=1
done
echo
echo "speed-up of multifrac over scikit-fem (same mesh and problem; wall time, and CPU time of all threads):"
sed -E 's/^RATIO dofs=([0-9]+) skfem_total=([0-9.]+) multifrac_total=([0-9.]+) speedup=([0-9.]+) skfem_cpu=([0-9.]+) multifrac_cpu=([0-9.na]+) cpu_speedup=([0-9.na]+).*/  \1 DOFs: wall scikit-fem \2 s, multifrac \3 s, ratio \4x; CPU scikit-fem \5 s, multifrac \6 s, ratio \7x/' "$out/ratios.txt"
exit $status
