//! RVE benchmark: cost of one RVE step in units of one factorization + solve of that RVE, its
//! Newton iterations and factorizations, its solve and tangent phases, tangent by condensation
//! vs probing over a damaging step sequence, and the FE²-style pool evaluation of N linked
//! points on 1 and 2 threads, plus memory per point.
//!
//! Run: `cargo run --release -p multifrac --example bench_rve -- [RVE.inp] [--periodic | --minimal]
//! [--points 8,32] [--threads 1,2] [--pool-only] [--no-reuse] [--no-rank-update] [--eager-tangent]` (default mesh:
//! examples/meshes/rve_circle.inp with the Table 5.2 materials, affine BC; `--periodic`: periodic
//! BC with cohesive elements across the border, as in the main job, for a periodic mesh;
//! `--minimal`: the minimal kinematic BC; `--pool-only` skips the single-RVE part; `--no-reuse`:
//! every Newton iteration factorizes, the first one included — the solver before
//! `Model::set_reuse_factors`; `--no-rank-update`: no iteration on held factors corrected for
//! jumped interface points — the solver before `Model::set_rank_updates`; `--eager-tangent`:
//! every assembly builds its matrix — the solver before `Model::set_lazy_tangent`; all three
//! for before/after rows).
use multifrac::homogenize::{BoundaryCondition, RveDefinition, TangentMethod};
use multifrac::material::{AllenSearcy, BulkLaw, CohesiveLaw};
use multifrac::mesh::Cell;
use multifrac::model::{CellRole, ModelSpec, SolveCounts};
use multifrac::voigt::{Plane, Strain, Tangent};
use std::time::{Duration, Instant};

/// The RVE of `path` with the Table 5.2 materials (Allen–Searcy cracks on every cohesive
/// element, default contact penalty E(0)/δ_n); with `periodic`, periodic BC and cohesive
/// elements across the border (the main job's cell; the mesh must be periodic); with `minimal`,
/// the minimal kinematic BC.
fn definition(path: &str, periodic: bool, minimal: bool) -> RveDefinition {
    let mesh = multifrac::io::read_mesh(std::path::Path::new(path)).expect("RVE mesh").mesh;
    let particle = mesh.element_set("Phase2").map(|s| s.to_vec()).unwrap_or_default();
    let roles = (0..mesh.num_cells())
        .map(|c| match mesh.cells[c] {
            Cell::Cohesive4(_) => CellRole::Cohesive(0),
            Cell::Tri3(_) if particle.binary_search(&c).is_ok() => CellRole::Bulk(1),
            Cell::Tri3(_) => CellRole::Bulk(0),
        })
        .collect();
    let prony = vec![(5000.0, 1.0)];
    let penalty = AllenSearcy::initial_normal_stiffness(1.0, 5000.0, &prony);
    let czm = CohesiveLaw::AllenSearcy(AllenSearcy::new(1.0, 1.0, [0.0, 0.0], 5000.0, prony, 2.0, 0.2, penalty).unwrap());
    let def = RveDefinition::new(ModelSpec {
        mesh,
        plane: Plane::Strain,
        thickness: 1.0,
        bulk_laws: vec![BulkLaw::elastic(5000.0, 0.2).unwrap(), BulkLaw::elastic(2000.0, 0.2).unwrap()],
        cohesive_laws: vec![czm.clone()],
        roles,
    })
    .unwrap();
    if periodic {
        def.with_boundary_condition(BoundaryCondition::Periodic).and_then(|d| d.with_border_cohesive(czm)).expect("a periodic mesh")
    } else if minimal {
        def.with_boundary_condition(BoundaryCondition::Minimal).expect("a mesh filling its bounding box")
    } else {
        def
    }
}

/// One RVE per tangent method driven through the same damaging step sequence (condensation,
/// then probing with the default probe size). Per step: the RVE's Newton iterations and
/// factorizations ([`Rve::last_cost`]), and the step's wall time in units of one numeric
/// factorization + solve of the same RVE at the same state, measured right after the step —
/// a ratio of two times taken side by side, so the machine's load cancels. The difference of
/// the two tangents and the damage reached are printed too.
fn step_costs(def: &RveDefinition, strain: &dyn Fn(usize) -> Strain, reuse: bool, rank_updates: bool, lazy: bool) {
    let n = 20;
    let methods = [("condensation", TangentMethod::Condensation), ("probing (h = 1e-7)", TangentMethod::Probing { size: TangentMethod::DEFAULT_PROBE })];
    let mut tangents = vec![vec![Tangent::zeros(); n]; 2];
    let mut damage = vec![0.0; n];
    let mut stress = vec![0.0; n];
    let mut phases = Vec::new();
    let mut rows = Vec::new();
    for (i, (_, method)) in methods.iter().enumerate() {
        let mut rve = def.instantiate();
        rve.set_tangent_method(*method);
        rve.set_reuse_factors(reuse);
        rve.set_rank_updates(rank_updates);
        rve.set_lazy_tangent(lazy);
        // As the FE² pool does (`RvePool::new`): the initial tangent at zero strain, not a step.
        rve.linearize_at_rest(0.1).unwrap();
        let (mut solve, mut tangent, mut units) = (Duration::ZERO, Duration::ZERO, Vec::new());
        let (t, cpu) = (Instant::now(), cpu_seconds());
        for k in 0..n {
            let response = rve.evaluate(&strain(k + 1), 0.1).unwrap();
            tangents[i][k] = response.tangent;
            stress[k] = response.stress.norm();
            let cost = rve.last_cost();
            solve += cost.solve;
            tangent += cost.tangent;
            damage[k] = rve.model().outputs().iter().map(|o| o.damage).fold(0.0, f64::max);
            let unit = rve.time_factorization_and_solve(0.1).unwrap();
            rve.commit(&strain(k + 1));
            units.push(((cost.solve + cost.tangent).as_secs_f64() / unit.as_secs_f64(), cost.counts, unit));
        }
        // The unit's own timing is not part of the step: take it out of the pass's wall time.
        let unit_total: Duration = units.iter().map(|u| u.2).sum();
        phases.push((t.elapsed().saturating_sub(unit_total), cpu_seconds().zip(cpu).map(|(b, a)| b - a), solve, tangent));
        rows.push(units);
    }
    let peak = (0..n).max_by(|&a, &b| stress[a].total_cmp(&stress[b])).unwrap_or(0);
    println!("step | max damage | |σ̄| | |C_probe - C_cond| / |C_cond| | condensation: Newton its, factorizations, cost [factorization + solve] | probing: Newton its, factorizations, cost");
    for k in 0..n {
        let (c, p) = (&rows[0][k], &rows[1][k]);
        println!(
            "{:4} | {:10.4} | {:.4e} | {:.3e} | {}, {}, {:.2} | {}, {}, {:.2}",
            k + 1,
            damage[k],
            stress[k],
            (tangents[1][k] - tangents[0][k]).norm() / tangents[0][k].norm(),
            c.1.newton_iterations,
            c.1.factorizations,
            c.0,
            p.1.newton_iterations,
            p.1.factorizations,
            p.0
        );
    }
    for ((name, _), units) in methods.iter().zip(&rows) {
        let pre = &units[..=peak];
        let mean = |f: &dyn Fn(&(f64, SolveCounts, Duration)) -> f64| pre.iter().map(f).sum::<f64>() / pre.len() as f64;
        println!(
            "{name}, steps 1–{} (up to the peak of |σ̄|): {:.2} Newton its, {:.2} factorizations, {:.2} rank updates, cost {:.2} factorization + solve per step (mean unit {:.3} ms)",
            peak + 1,
            mean(&|u| u.1.newton_iterations as f64),
            mean(&|u| u.1.factorizations as f64),
            mean(&|u| u.1.rank_updates as f64),
            mean(&|u| u.0),
            mean(&|u| u.2.as_secs_f64() * 1e3)
        );
    }
    let ms = |d: Duration| d.as_secs_f64() * 1e3 / n as f64;
    println!("| tangent | RVE step (wall ms) | solve phase | tangent phase | CPU ms per step |");
    for ((name, _), (step, cpu, solve, tangent)) in methods.iter().zip(&phases) {
        let cpu = cpu.map_or("n/a".into(), |c| format!("{:.1}", c * 1e3 / n as f64));
        println!("| {name} | {:.2} | {:.2} | {:.3} | {cpu} |", ms(*step), ms(*solve), ms(*tangent));
    }
    println!("tangent phase, probing / condensation: {:.1}x (wall)", phases[1].3.as_secs_f64() / phases[0].3.as_secs_f64());
}

/// CPU time of this process (all threads, user + system) in seconds, from /proc/self/stat
/// (USER_HZ = 100 ticks per second on Linux, so 10 ms resolution).
fn cpu_seconds() -> Option<f64> {
    let stat = std::fs::read_to_string("/proc/self/stat").ok()?;
    let fields: Vec<&str> = stat.rsplit_once(')')?.1.split_whitespace().collect();
    let ticks = fields.get(11)?.parse::<f64>().ok()? + fields.get(12)?.parse::<f64>().ok()?;
    Some(ticks / 100.0)
}

fn vm_hwm_kb() -> u64 {
    std::fs::read_to_string("/proc/self/status").ok().and_then(|s| s.lines().find(|l| l.starts_with("VmHWM")).and_then(|l| l.split_whitespace().nth(1)?.parse().ok())).unwrap_or(0)
}

fn main() {
    multifrac::solver::sequential_factorizations();
    let args: Vec<String> = std::env::args().skip(1).collect();
    let path = args.iter().find(|a| a.ends_with(".inp")).cloned().unwrap_or_else(|| "examples/meshes/rve_circle.inp".into());
    let points: Vec<usize> =
        args.iter().position(|a| a == "--points").and_then(|i| args.get(i + 1)).map(|s| s.split(',').filter_map(|v| v.parse().ok()).collect()).unwrap_or(vec![8, 32]);
    let thread_counts: Vec<usize> =
        args.iter().position(|a| a == "--threads").and_then(|i| args.get(i + 1)).map(|s| s.split(',').filter_map(|v| v.parse().ok()).collect()).unwrap_or(vec![1, 2]);
    let t = Instant::now();
    let def = definition(&path, args.iter().any(|a| a == "--periodic"), args.iter().any(|a| a == "--minimal"));
    println!("RVE {path}: {} DOFs, {} cells; definition (pattern) {:.1} ms", 2 * def.mesh().num_nodes(), def.mesh().num_cells(), t.elapsed().as_secs_f64() * 1e3);
    let strain = |k: usize| Strain::new(2e-4 * k as f64, -0.5e-4 * k as f64, 1e-4 * k as f64);
    let reuse = !args.iter().any(|a| a == "--no-reuse");
    let rank_updates = !args.iter().any(|a| a == "--no-rank-update");
    let lazy = !args.iter().any(|a| a == "--eager-tangent");
    if !args.iter().any(|a| a == "--pool-only") {
        step_costs(&def, &strain, reuse, rank_updates, lazy);
    }
    let before = vm_hwm_kb();
    for &np in &points {
        for &threads in &thread_counts {
            let pool = rayon::ThreadPoolBuilder::new().num_threads(threads).build().unwrap();
            let mut rves: Vec<_> = (0..np)
                .map(|_| {
                    let mut r = def.instantiate();
                    r.set_reuse_factors(reuse);
                    r.set_rank_updates(rank_updates);
                    r.set_lazy_tangent(lazy);
                    r
                })
                .collect();
            let (t, cpu) = (Instant::now(), cpu_seconds());
            let steps = 5;
            pool.install(|| {
                use rayon::prelude::*;
                for k in 1..=steps {
                    rves.par_iter_mut().for_each(|r| {
                        r.evaluate(&strain(k), 0.1).unwrap();
                        r.commit(&strain(k));
                    });
                }
            });
            let cpu = cpu_seconds().zip(cpu).map_or("n/a".into(), |(b, a)| format!("{:.1}", (b - a) * 1e3 / steps as f64));
            println!("{np} linked points, {threads} thread(s): {:.1} ms per step (CPU {cpu} ms)", t.elapsed().as_secs_f64() * 1e3 / steps as f64);
        }
    }
    let after = vm_hwm_kb();
    let total: usize = points.iter().max().copied().unwrap_or(1);
    println!(
        "peak memory {:.1} MB; ≈ {:.2} MB per linked point (high-water growth over {total} points)",
        after as f64 / 1024.0,
        (after.saturating_sub(before)) as f64 / 1024.0 / total as f64
    );
}
