#!/usr/bin/env bash
# Elastic RVE homogenization, multifrac against scikit-fem on the same meshes (BENCHMARKS.md,
# "RVE homogenization"). Meshes the bonded RVEs bench/rve_bonded_*.toml with `multifrac mesh`,
# runs the bench_homogenize example (three affine load cases, C* from the volume-averaged
# stress), which writes each RVE and its C*; runs bench/skfem_homogenize.py on each; checks the
# two C* agree to 1e-8 and prints the speed ratio (scikit-fem total / multifrac total).
#
# Usage: bench/compare_skfem_rve.sh [SIZES]   SIZES defaults to "5k 1e5" (bench/rve_bonded_<size>.toml)
# Environment: BENCH_DIR (where meshes go), THREADS (multifrac's thread count; default all
# cores; scikit-fem runs on one), CARGO_TARGET_DIR (as for any cargo build).
set -euo pipefail
cd "$(dirname "$0")/.."
sizes="${1:-5k 1e5}"
out="${BENCH_DIR:-${TMPDIR:-/tmp}/multifrac_bench_rve}"
target="${CARGO_TARGET_DIR:-target}"

if ! python3 -c "import skfem, scipy" 2>/dev/null; then
    echo "installing bench/requirements.txt" >&2
    python3 -m pip install -r bench/requirements.txt
fi
rm -rf "$out"
mkdir -p "$out"
cargo build --profile bench -p multifrac-cli --bin multifrac
cargo build --profile bench -p multifrac --example bench_homogenize
meshes=()
for s in $sizes; do
    "$target/release/multifrac" mesh "bench/rve_bonded_$s.toml" --out "$out/rve_bonded_$s.inp" >/dev/null
    meshes+=("$out/rve_bonded_$s.inp")
done
"$target/release/examples/bench_homogenize" "${meshes[@]}" --write-mesh "$out" ${THREADS:+--threads "$THREADS"}

status=0
: > "$out/ratios.txt"
for dir in $(ls -d "$out"/rve_*/ | sort -V); do
    echo
    python3 bench/skfem_homogenize.py "$dir" --compare | tee "$dir/skfem.log" || status=1
    grep '^RATIO' "$dir/skfem.log" >> "$out/ratios.txt" || status=1
done
echo
echo "speed-up of multifrac over scikit-fem (same RVE mesh, three load cases; wall time, and CPU time of all threads):"
sed -E 's/^RATIO dofs=([0-9]+) skfem_total=([0-9.]+) multifrac_total=([0-9.]+) speedup=([0-9.]+) skfem_cpu=([0-9.]+) multifrac_cpu=([0-9.na]+) cpu_speedup=([0-9.na]+) rel_diff_C=(.*)/  \1 DOFs: wall scikit-fem \2 s, multifrac \3 s, ratio \4x; CPU scikit-fem \5 s, multifrac \6 s, ratio \7x; max|ΔC*|\/max|C*| \8/' "$out/ratios.txt"
exit $status
