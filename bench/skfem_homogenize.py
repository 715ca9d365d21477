"""scikit-fem side of the elastic RVE homogenization benchmark (BENCHMARKS.md, "RVE homogenization").

Reads an RVE written by `cargo run --release -p multifrac --example bench_homogenize -- RVE.inp
--write-mesh DIR` (nodes.txt, tris.txt, phase.txt, boundary.txt, problem.txt; 0-based),
assembles plane-strain linear elasticity with vector P1 triangles, phase by phase, imposes the
affine displacement u = ε̄·x on the boundary nodes (x from the bounding-box centre) for the
three load cases ε̄ = a·e_xx, a·e_yy, a·γ_xy, solves each with scikit-fem's default direct
solver (scipy.sparse.linalg.spsolve), and takes column k of C* as the volume-averaged stress
over a. Prints the time of each phase; with --compare checks C* against multifrac's
(rust_C.txt) and prints the speed ratio.

Usage: python3 bench/skfem_homogenize.py DIR/rve_NDOFS [--compare]
"""
import argparse
import sys
import time
from pathlib import Path

import numpy as np
import scipy
import skfem
from skfem import Basis, ElementTriP1, ElementVector, Functional, MeshTri, asm, condense, solve
from skfem.helpers import sym_grad, trace
from skfem.models.elasticity import lame_parameters, linear_elasticity

from skfem_elastic import read_problem  # same problem.txt format (this script's folder is on sys.path)

# Agreement required between the two codes (same mesh, same linear problem, direct solves).
SAME_PROBLEM_TOL = 1e-8


def stress_component(i: int, j: int, lam: float, mu: float) -> Functional:
    """∫ σ_ij over the basis' elements, σ = λ tr ε I + 2 μ ε (3D Lamé = plane strain)."""

    @Functional
    def integral(w):
        eps = sym_grad(w["u"])
        return lam * trace(eps) * (i == j) + 2.0 * mu * eps[i, j]

    return integral


@Functional
def unit_area(w):
    return 1.0 + 0.0 * w.x[0]


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("folder", type=Path, help="an rve_* folder written by bench_homogenize --write-mesh")
    ap.add_argument("--compare", action="store_true", help="compare with rust_C.txt / rust_result.txt")
    args = ap.parse_args()
    folder = args.folder
    prob = read_problem(folder)
    if prob.get("plane") != "strain":
        print(f"{folder / 'problem.txt'}: plane = {prob.get('plane')!r}, expected 'strain'", file=sys.stderr)
        return 2
    nodes = np.loadtxt(folder / "nodes.txt", dtype=np.float64, ndmin=2)
    tris = np.loadtxt(folder / "tris.txt", dtype=np.int64, ndmin=2)
    phase = np.loadtxt(folder / "phase.txt", dtype=np.int64, ndmin=1)
    boundary = np.loadtxt(folder / "boundary.txt", dtype=np.int64, ndmin=1)
    a = prob["amplitude"]

    times = {}
    cpu_start = time.process_time()
    t = time.perf_counter()
    mesh = MeshTri(nodes.T.copy(), tris.T.copy())
    element = ElementVector(ElementTriP1())
    bases = [Basis(mesh, element, elements=np.flatnonzero(phase == p)) for p in (0, 1)]
    full = Basis(mesh, element)
    times["setup"] = time.perf_counter() - t

    lames = [lame_parameters(prob[f"young{p}"], prob[f"poisson{p}"]) for p in (0, 1)]
    t = time.perf_counter()
    K = sum(asm(linear_elasticity(*lm), b) for lm, b in zip(lames, bases)) * prob["thickness"]
    times["assembly"] = time.perf_counter() - t

    lo, hi = nodes.min(axis=0), nodes.max(axis=0)
    centre = 0.5 * (lo + hi)
    area = float(unit_area.assemble(full))
    dofs = full.nodal_dofs  # dofs[component, node]
    prescribed = np.concatenate([dofs[0, boundary], dofs[1, boundary]])
    xb, yb = nodes[boundary, 0] - centre[0], nodes[boundary, 1] - centre[1]
    C = np.zeros((3, 3))
    times["solves"] = 0.0
    for k, (exx, eyy, gxy) in enumerate([(a, 0.0, 0.0), (0.0, a, 0.0), (0.0, 0.0, a)]):
        t = time.perf_counter()
        x = np.zeros(full.N)
        x[dofs[0, boundary]] = exx * xb + 0.5 * gxy * yb
        x[dofs[1, boundary]] = 0.5 * gxy * xb + eyy * yb
        u = solve(*condense(K, np.zeros(full.N), x=x, D=prescribed))
        for row, (i, j) in enumerate([(0, 0), (1, 1), (0, 1)]):
            C[row, k] = sum(stress_component(i, j, *lm).assemble(b, u=b.interpolate(u)) for lm, b in zip(lames, bases)) / area / a
        times["solves"] += time.perf_counter() - t
    times["total"] = times["setup"] + times["assembly"] + times["solves"]
    cpu = time.process_time() - cpu_start

    print(f"scikit-fem {skfem.__version__}, scipy {scipy.__version__}, numpy {np.__version__}; "
          "solver scipy.sparse.linalg.spsolve (SuperLU); wall times in s, cpu = process CPU s over total")
    print(f"{'dofs':>8} {'nnz(K)':>9} {'setup':>7} {'assembly':>8} {'solves':>7} {'total':>7} {'cpu':>6}")
    print(f"{full.N:>8} {K.nnz:>9} {times['setup']:>7.3f} {times['assembly']:>8.3f} {times['solves']:>7.3f} {times['total']:>7.3f} {cpu:>6.2f}")
    print("C* =", np.array2string(C, precision=10, max_line_width=200))

    if not args.compare:
        return 0
    rust_c = np.loadtxt(folder / "rust_C.txt", dtype=np.float64, ndmin=2)
    rust = {k: float(v) for k, v in (line.split(maxsplit=1) for line in (folder / "rust_result.txt").read_text().splitlines())}
    rel = np.abs(C - rust_c).max() / np.abs(rust_c).max()
    ok = rel <= SAME_PROBLEM_TOL and int(rust["dofs"]) == full.N
    print(f"max|ΔC*|/max|C*| = {rel:.1e} (tol {SAME_PROBLEM_TOL:.0e}) — {'same C*' if ok else 'MISMATCH'}")
    cpu_ratio = cpu / rust["cpu"] if rust["cpu"] > 0.0 else float("nan")
    print(f"RATIO dofs={full.N} skfem_total={times['total']:.3f} multifrac_total={rust['total']:.3f} "
          f"speedup={times['total'] / rust['total']:.1f} skfem_cpu={cpu:.2f} multifrac_cpu={rust['cpu']:.2f} "
          f"cpu_speedup={cpu_ratio:.1f} rel_diff_C={rel:.1e}")
    if "condensed" in rust:
        # multifrac's own way (`multifrac homogenize`): one solve, C* by condensation.
        print(f"multifrac one-solve homogenization (condensation): {rust['condensed']:.3f} s, "
              f"scikit-fem's three load cases {times['total'] / rust['condensed']:.1f}x slower")
    return 0 if ok else 1


if __name__ == "__main__":
    sys.exit(main())
