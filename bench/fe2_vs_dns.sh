#!/usr/bin/env bash
# FE² against the DNS it replaces, with scale separation (BENCHMARKS.md, "FE² against DNS"):
# an 8 × 8 block of the main job's periodic cell in uniaxial tension, plane strain.
#
#  FE²: examples/periodic_block/fe2.toml — two macro triangles, each linked to the cell
#       (bc = "periodic", border_cohesive), i.e. 2 RVEs of 2 882 DOFs.
#  DNS: examples/periodic_block/dns.toml — the block resolved: `multifrac tile` of the cell
#       8 × 8 with cohesive elements between the tiles (≈ 178 000 DOFs).
#
# Both run single-threaded, one after the other in this script on the same machine; the
# script prints the pre-peak stiffness and peak-load gaps and the wall-time ratio DNS / FE²
# (from `multifrac compare`, which also draws both curves).
#
# Usage: bench/fe2_vs_dns.sh      Environment: BENCH_DIR (work folder; default /tmp/multifrac_fe2_vs_dns)
set -euo pipefail
cd "$(dirname "$0")/.."
out="${BENCH_DIR:-${TMPDIR:-/tmp}/multifrac_fe2_vs_dns}"
rm -rf "$out"
mkdir -p "$out"
cargo build --profile bench -q -p multifrac-cli --bin multifrac
bin="${CARGO_TARGET_DIR:-target}/release/multifrac"
echo "machine: $(nproc) cores; load average at start: $(cut -d' ' -f1-3 /proc/loadavg)"
"$bin" tile examples/meshes/rve_circle_periodic.inp --nx 8 --ny 8 --out examples/periodic_block/block_dns.inp
"$bin" run examples/periodic_block/fe2.toml --out "$out/fe2" --no-plots --threads 1 2> "$out/fe2.log"
"$bin" run examples/periodic_block/dns.toml --out "$out/dns" --no-plots --threads 1 2> "$out/dns.log"
echo "load average at the end: $(cut -d' ' -f1-3 /proc/loadavg)"
"$bin" compare "$out/fe2" "$out/dns" --labels FE2,DNS --out "$out/compare"
python3 - "$out/compare/compare.json" <<'PY'
import json, sys
c = json.load(open(sys.argv[1]))
fe2, dns = c["runs"]
d = c["differences"][0]
print(f"initial stiffness: FE2 {fe2['initial_stiffness']:.4g}, DNS {dns['initial_stiffness']:.4g} ({100 * d['initial_stiffness_rel']:+.2f} % DNS vs FE2)")
print(f"peak load: FE2 {fe2['peak_load']:.4g}, DNS {dns['peak_load']:.4g} ({100 * d['peak_load_rel']:+.2f} %)")
print(f"largest pre-peak load gap: {100 * d['pre_peak_max_gap_rel']:.2f} % of the FE2 peak")
print(f"wall time: FE2 {fe2['wall_seconds']:.2f} s, DNS {dns['wall_seconds']:.1f} s; DNS / FE2 = {dns['wall_seconds'] / fe2['wall_seconds']:.1f}x")
print(f"DOFs: FE2 {fe2['dofs_total']}, DNS {dns['dofs_total']}")
PY
echo "curves: $out/compare/load_displacement_compare.png"
