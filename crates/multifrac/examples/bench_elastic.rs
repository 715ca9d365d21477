//! Elastic solve benchmark (BENCHMARKS.md, "Elastic solve"): a simply supported beam in three-point
//! bending under displacement control, meshed with structured triangles at several sizes.
//! Prints the time of each phase of one linear solve and the peak resident memory, and checks
//! the answer so that a fast wrong solve cannot pass: mid-span deflection against Timoshenko
//! beam theory, equilibrium of the reactions, and the library's Newton loop accepting the
//! solution as converged. `--write-mesh DIR` also writes each mesh, its boundary conditions and
//! the solution for the scikit-fem side (`bench/skfem_elastic.py`).
//!
//! Run: `cargo run --release -p multifrac --example bench_elastic -- [--dofs 1e4,1e5,1e6]
//! [--write-mesh DIR] [--threads N] [--end-to-end]`
use multifrac::assembly::Pattern;
use multifrac::dof::dof;
use multifrac::material::BulkLaw;
use multifrac::mesh::{Cell, Mesh};
use multifrac::model::{CellRole, Model, ModelSpec};
use multifrac::solver::{LinearSolver, NewtonSettings};
use multifrac::voigt::Plane;
use std::io::{BufWriter, Write};
use std::path::{Path, PathBuf};
use std::sync::Arc;
use std::time::{Duration, Instant};

/// Span (support to support) and depth of the beam: aspect 4:1.
const LENGTH: f64 = 4.0;
const HEIGHT: f64 = 1.0;
const THICKNESS: f64 = 1.0;
const YOUNG: f64 = 1000.0;
const POISSON: f64 = 0.3;
/// Prescribed downward displacement of the load point (the problem is linear: any value).
const DELTA: f64 = 1e-3;
/// Relative tolerance of the mid-span deflection against Timoshenko beam theory. At aspect 4:1
/// beam theory misses the local fields under the point load and the supports and the
/// non-parabolic shear; the FE gap converges to about 4.2 % here (4.33 %, 4.20 %, 4.19 % at 1e4,
/// 1e5, 1e6 DOFs), so 6 % catches a wrong load, stiffness scale or element (≥ 10 % effects)
/// but not a plane stress/strain swap (≈ 9 % of the bending part): the exact-problem check is
/// the 1e-8 agreement with scikit-fem on the same mesh (`bench/compare_skfem.sh`).
const DEFLECTION_TOL: f64 = 0.06;
/// Equilibrium tolerance of the reactions relative to the load. The round-off of one direct
/// solve grows with the size and conditioning of K (measured 5e-12, 7e-11 and 1.3e-9 at 1e4,
/// 1e5 and 1e6 DOFs), so this is the library's Newton residual tolerance, not the benchmark's 1e-10
/// target (BENCHMARKS.md, "Elastic solve"), which the 1e4 and 1e5 sizes meet.
const EQUILIBRIUM_TOL: f64 = 1e-8;

/// The beam mesh and the nodes the boundary conditions and the checks refer to.
struct Beam {
    mesh: Mesh,
    nx: usize,
    ny: usize,
    /// Top node at mid-span: u_y = −DELTA.
    load: usize,
    /// Bottom-left corner: u_x = u_y = 0.
    support_left: usize,
    /// Bottom-right corner: u_y = 0.
    support_right: usize,
    /// Neutral-axis nodes at mid-span and above the two supports (deflection is measured
    /// between them, which removes the local indentation of the point supports).
    probe_mid: usize,
    probe_left: usize,
    probe_right: usize,
}

impl Beam {
    /// Structured `4n × n` mesh with about `target_dofs` DOFs (`n` even so that nodes lie on
    /// the neutral axis and at mid-span). Each quad is split into two counter-clockwise
    /// triangles with alternating diagonals, which makes the mesh mirror-symmetric about
    /// mid-span.
    fn new(target_dofs: usize) -> Beam {
        // DOFs = 2 (4n + 1)(n + 1) ≈ 8 n².
        let ny = 2 * ((target_dofs as f64 / 8.0).sqrt() / 2.0).round().max(1.0) as usize;
        let nx = 4 * ny;
        let id = |i: usize, j: usize| j * (nx + 1) + i;
        let mut mesh = Mesh::default();
        mesh.nodes.reserve((nx + 1) * (ny + 1));
        for j in 0..=ny {
            for i in 0..=nx {
                mesh.nodes.push([LENGTH * i as f64 / nx as f64, HEIGHT * j as f64 / ny as f64]);
            }
        }
        mesh.node_labels = (1..=mesh.nodes.len() as u64).collect();
        mesh.cells.reserve(2 * nx * ny);
        for j in 0..ny {
            for i in 0..nx {
                let (a, b, c, d) = (id(i, j), id(i + 1, j), id(i + 1, j + 1), id(i, j + 1));
                if (i + j) % 2 == 0 {
                    mesh.cells.push(Cell::Tri3([a, b, c]));
                    mesh.cells.push(Cell::Tri3([a, c, d]));
                } else {
                    mesh.cells.push(Cell::Tri3([a, b, d]));
                    mesh.cells.push(Cell::Tri3([b, c, d]));
                }
            }
        }
        mesh.cell_labels = (1..=mesh.cells.len() as u64).collect();
        Beam {
            nx,
            ny,
            load: id(nx / 2, ny),
            support_left: id(0, 0),
            support_right: id(nx, 0),
            probe_mid: id(nx / 2, ny / 2),
            probe_left: id(0, ny / 2),
            probe_right: id(nx, ny / 2),
            mesh,
        }
    }

    /// Prescribed DOFs and their values.
    fn prescribed(&self) -> [(usize, usize, f64); 4] {
        [(self.support_left, 0, 0.0), (self.support_left, 1, 0.0), (self.support_right, 1, 0.0), (self.load, 1, -DELTA)]
    }

    /// Mid-span deflection (positive downward) between the neutral-axis probes.
    fn deflection(&self, u: &[f64]) -> f64 {
        let uy = |n: usize| u[dof(n, 1)];
        0.5 * (uy(self.probe_left) + uy(self.probe_right)) - uy(self.probe_mid)
    }
}

/// Timoshenko beam deflection under a mid-span load `p` (plane strain: E' = E/(1 − ν²), shear
/// correction 5/6 for a rectangle).
fn timoshenko_deflection(p: f64) -> f64 {
    let e_plane = YOUNG / (1.0 - POISSON * POISSON);
    let g = YOUNG / (2.0 * (1.0 + POISSON));
    let (area, inertia) = (THICKNESS * HEIGHT, THICKNESS * HEIGHT.powi(3) / 12.0);
    p * LENGTH.powi(3) / (48.0 * e_plane * inertia) + p * LENGTH / (4.0 * 5.0 / 6.0 * g * area)
}

/// Wall time of each phase of one solve.
#[derive(Default)]
struct Phases {
    pattern: Duration,
    setup: Duration,
    assembly: Duration,
    dirichlet: Duration,
    symbolic: Duration,
    numeric: Duration,
    solve: Duration,
}

impl Phases {
    fn total(&self) -> Duration {
        self.pattern + self.setup + self.assembly + self.dirichlet + self.symbolic + self.numeric + self.solve
    }
}

/// Result of one size.
struct Run {
    dofs: usize,
    nnz: usize,
    phases: Phases,
    peak_mib: Option<f64>,
    /// CPU seconds (all threads) over the timed phases: with the wall total, shows how much
    /// of the machine the run got.
    cpu: Option<f64>,
    deflection: f64,
    beam_deflection: f64,
    load: f64,
    /// |ΣR_y| / |P| and |R_x| / |P|.
    equilibrium: [f64; 2],
    /// Newton iterations the library needed from the benchmark's solution (0 = accepted).
    newton_iterations: usize,
    u: Vec<f64>,
}

/// Peak resident set size of this process (VmHWM) in MiB, if /proc is available.
fn peak_mib() -> Option<f64> {
    let status = std::fs::read_to_string("/proc/self/status").ok()?;
    let line = status.lines().find(|l| l.starts_with("VmHWM:"))?;
    let kib: f64 = line.split_whitespace().nth(1)?.parse().ok()?;
    Some(kib / 1024.0)
}

/// CPU time of this process (all threads, user + system) in seconds, if /proc is available.
/// /proc reports it in USER_HZ ticks, which Linux fixes at 100 per second.
fn cpu_seconds() -> Option<f64> {
    let stat = std::fs::read_to_string("/proc/self/stat").ok()?;
    // Fields after the parenthesised command name start at field 3; utime and stime are 14, 15.
    let fields: Vec<&str> = stat.rsplit_once(')')?.1.split_whitespace().collect();
    let ticks = fields.get(11)?.parse::<f64>().ok()? + fields.get(12)?.parse::<f64>().ok()?;
    Some(ticks / 100.0)
}

/// Resets VmHWM to the current RSS so each size reports its own peak (Linux ≥ 4.0; a failure
/// only means later sizes report the process-wide peak, which with increasing sizes is the same).
fn reset_peak() {
    let _ = std::fs::write("/proc/self/clear_refs", "5");
}

fn timed<T>(slot: &mut Duration, f: impl FnOnce() -> T) -> T {
    let start = Instant::now();
    let out = f();
    *slot = start.elapsed();
    out
}

/// Assembles and solves the beam, timing each phase as the library's Newton step does them.
fn run(beam: &Beam) -> Result<Run, String> {
    reset_peak();
    let mut ph = Phases::default();
    let cpu_start = cpu_seconds();
    let pattern = timed(&mut ph.pattern, || Arc::new(Pattern::new(&beam.mesh)));
    let mesh = beam.mesh.clone();
    let roles = vec![CellRole::Bulk(0); mesh.num_cells()];
    let law = BulkLaw::elastic(YOUNG, POISSON).map_err(|e| e.to_string())?;
    let mut model = timed(&mut ph.setup, || {
        Model::new(ModelSpec { mesh, plane: Plane::Strain, thickness: THICKNESS, bulk_laws: vec![law], cohesive_laws: vec![], roles }, Some(pattern.clone()))
    })
    .map_err(|e| e.to_string())?;
    let n = model.num_dofs();
    let mut u = vec![0.0; n];
    for (node, comp, value) in beam.prescribed() {
        model.prescribe(dof(node, comp), value);
        u[dof(node, comp)] = value;
    }
    model.set_trial_displacement(&u);
    timed(&mut ph.assembly, || model.assemble(0.0, &mut None)).map_err(|e| e.to_string())?;
    // Newton's first iteration from u = 0 with the prescribed values in place: K du = −f_int
    // on the free DOFs, du = 0 on the prescribed ones.
    let (values, mut rhs) = timed(&mut ph.dirichlet, || {
        let mut values = model.tangent().map(<[f64]>::to_vec).ok_or("tangent not available after assembly")?;
        pattern.apply_dirichlet(&mut values, model.constraints());
        let fixed = model.constraints().mask();
        let rhs: Vec<f64> = (0..n).map(|d| if fixed[d] { 0.0 } else { -model.f_int()[d] }).collect();
        Ok::<_, String>((values, rhs))
    })?;
    timed(&mut ph.symbolic, || pattern.symbolic_llt().map(|_| ()).ok_or("symbolic Cholesky failed"))?;
    let mut solver = LinearSolver::new(pattern.clone());
    timed(&mut ph.numeric, || solver.factorize(&values)).map_err(|e| e.to_string())?;
    timed(&mut ph.solve, || solver.solve_in_place(&mut rhs)).map_err(|e| e.to_string())?;
    let cpu = cpu_seconds().zip(cpu_start).map(|(end, start)| end - start);
    let peak_mib = peak_mib();
    drop((solver, values));
    let fixed = model.constraints().mask().to_vec();
    for ((u, du), fixed) in u.iter_mut().zip(&rhs).zip(fixed) {
        if !fixed {
            *u += du;
        }
    }
    model.set_trial_displacement(&u);
    // The library's own step must accept this state without iterating; it also leaves the
    // internal forces (reactions) of the solution in f_int.
    let info = model.advance(1.0, &NewtonSettings::default(), None).map_err(|e| e.to_string())?;
    let f = model.f_int();
    let load = f[dof(beam.load, 1)];
    let sum_y = load + f[dof(beam.support_left, 1)] + f[dof(beam.support_right, 1)];
    let deflection = beam.deflection(model.u());
    Ok(Run {
        dofs: n,
        nnz: pattern.nnz(),
        phases: ph,
        peak_mib,
        cpu,
        deflection,
        beam_deflection: timoshenko_deflection(load.abs()),
        load,
        equilibrium: [sum_y.abs() / load.abs(), f[dof(beam.support_left, 0)].abs() / load.abs()],
        newton_iterations: info.iterations,
        u: model.u().to_vec(),
    })
}

/// Writes the mesh and the problem for the scikit-fem script (0-based indices):
/// `nodes.txt` (x y), `tris.txt` (a b c, counter-clockwise), `bc.txt` (node component value)
/// and `problem.txt` (key value: material, thickness and the probe nodes).
fn write_problem(dir: &Path, beam: &Beam) -> std::io::Result<()> {
    std::fs::create_dir_all(dir)?;
    let mut w = BufWriter::new(std::fs::File::create(dir.join("nodes.txt"))?);
    for [x, y] in &beam.mesh.nodes {
        writeln!(w, "{x:.17e} {y:.17e}")?;
    }
    w.flush()?;
    let mut w = BufWriter::new(std::fs::File::create(dir.join("tris.txt"))?);
    for cell in &beam.mesh.cells {
        let n = cell.nodes();
        writeln!(w, "{} {} {}", n[0], n[1], n[2])?;
    }
    w.flush()?;
    let mut w = BufWriter::new(std::fs::File::create(dir.join("bc.txt"))?);
    for (node, comp, value) in beam.prescribed() {
        writeln!(w, "{node} {comp} {value:.17e}")?;
    }
    w.flush()?;
    let mut w = BufWriter::new(std::fs::File::create(dir.join("problem.txt"))?);
    writeln!(w, "young {YOUNG:.17e}\npoisson {POISSON:.17e}\nthickness {THICKNESS:.17e}\nplane strain")?;
    writeln!(w, "load_node {}\nsupport_left {}\nsupport_right {}", beam.load, beam.support_left, beam.support_right)?;
    writeln!(w, "probe_mid {}\nprobe_left {}\nprobe_right {}", beam.probe_mid, beam.probe_left, beam.probe_right)?;
    w.flush()
}

/// Writes the solution (`rust_u.txt`: ux uy per node) and the figures (`rust_result.txt`).
fn write_solution(dir: &Path, r: &Run) -> std::io::Result<()> {
    let mut w = BufWriter::new(std::fs::File::create(dir.join("rust_u.txt"))?);
    for u in r.u.chunks(2) {
        writeln!(w, "{:.17e} {:.17e}", u[0], u[1])?;
    }
    w.flush()?;
    let p = &r.phases;
    let mut w = BufWriter::new(std::fs::File::create(dir.join("rust_result.txt"))?);
    writeln!(w, "dofs {}\ndeflection {:.17e}\nload {:.17e}", r.dofs, r.deflection, r.load)?;
    writeln!(
        w,
        "assembly {:.6}\nsolve {:.6}\ntotal {:.6}",
        (p.pattern + p.setup + p.assembly + p.dirichlet).as_secs_f64(),
        (p.symbolic + p.numeric + p.solve).as_secs_f64(),
        p.total().as_secs_f64()
    )?;
    if let Some(cpu) = r.cpu {
        writeln!(w, "cpu {cpu:.6}")?;
    }
    w.flush()
}

/// The library's own path on a fresh model: `Model::new` (pattern included) and one
/// `Model::advance` (Newton: assembly, Dirichlet, symbolic, numeric, solve, residual check).
/// Returns (new, advance) wall times, the Newton iterations and the deflection.
fn run_end_to_end(beam: &Beam) -> Result<(Duration, Duration, usize, f64), String> {
    let roles = vec![CellRole::Bulk(0); beam.mesh.num_cells()];
    let law = BulkLaw::elastic(YOUNG, POISSON).map_err(|e| e.to_string())?;
    let mesh = beam.mesh.clone();
    let (mut t_new, mut t_advance) = (Duration::ZERO, Duration::ZERO);
    let mut model = timed(&mut t_new, || Model::new(ModelSpec { mesh, plane: Plane::Strain, thickness: THICKNESS, bulk_laws: vec![law], cohesive_laws: vec![], roles }, None))
        .map_err(|e| e.to_string())?;
    for (node, comp, value) in beam.prescribed() {
        model.prescribe(dof(node, comp), value);
    }
    let info = timed(&mut t_advance, || model.advance(1.0, &NewtonSettings::default(), None)).map_err(|e| e.to_string())?;
    Ok((t_new, t_advance, info.iterations, beam.deflection(model.u())))
}

struct Args {
    dofs: Vec<usize>,
    write_mesh: Option<PathBuf>,
    threads: Option<usize>,
    end_to_end: bool,
}

const USAGE: &str = "usage: bench_elastic [--dofs 1e4,1e5,1e6] [--write-mesh DIR] [--threads N] [--end-to-end]";

fn parse_args() -> Result<Args, String> {
    let mut args = Args { dofs: vec![10_000, 100_000, 1_000_000], write_mesh: None, threads: None, end_to_end: false };
    let mut it = std::env::args().skip(1);
    while let Some(a) = it.next() {
        let mut value = |name: &str| it.next().ok_or(format!("{name} expects a value\n{USAGE}"));
        match a.as_str() {
            "--dofs" => {
                let v = value("--dofs")?;
                args.dofs = v
                    .split(',')
                    .map(|s| match s.trim().parse::<f64>() {
                        Ok(x) if (10.0..=1e8).contains(&x) => Ok(x as usize),
                        _ => Err(format!("--dofs: '{s}' is not a DOF count between 10 and 1e8")),
                    })
                    .collect::<Result<_, _>>()?;
            }
            "--write-mesh" => args.write_mesh = Some(PathBuf::from(value("--write-mesh")?)),
            "--threads" => {
                let v = value("--threads")?;
                args.threads = Some(v.parse().ok().filter(|&t| t > 0).ok_or(format!("--threads: '{v}' is not a positive integer"))?);
            }
            "--end-to-end" => args.end_to_end = true,
            "-h" | "--help" => return Err(USAGE.to_string()),
            other => return Err(format!("unknown argument '{other}'\n{USAGE}")),
        }
    }
    Ok(args)
}

fn secs(d: Duration) -> String {
    format!("{:.3}", d.as_secs_f64())
}

fn main() {
    let args = match parse_args() {
        Ok(a) => a,
        Err(e) => {
            eprintln!("{e}");
            std::process::exit(2);
        }
    };
    if let Some(t) = args.threads {
        if let Err(e) = rayon::ThreadPoolBuilder::new().num_threads(t).build_global() {
            eprintln!("--threads: {e}");
            std::process::exit(2);
        }
    }
    println!(
        "elastic three-point bending, plane strain CST, {} threads; wall times in s (total = pattern to solve; cpu = CPU s of all threads over total)",
        rayon::current_num_threads()
    );
    println!(
        "{:>9} {:>10} {:>8} {:>8} {:>8} {:>9} {:>8} {:>8} {:>8} {:>8} {:>7} {:>9}",
        "dofs", "nnz(K)", "pattern", "setup", "assembly", "dirichlet", "symbolic", "numeric", "solve", "total", "cpu", "peak MiB"
    );
    let mut failed = false;
    let mut checks = Vec::new();
    for &target in &args.dofs {
        let beam = Beam::new(target);
        let dir = args.write_mesh.as_ref().map(|d| d.join(format!("beam_{}x{}", beam.nx, beam.ny)));
        if let Some(dir) = &dir {
            if let Err(e) = write_problem(dir, &beam) {
                eprintln!("writing {}: {e}", dir.display());
                std::process::exit(1);
            }
        }
        let r = match run(&beam) {
            Ok(r) => r,
            Err(e) => {
                eprintln!("{} DOFs: solve failed: {e}", 2 * beam.mesh.num_nodes());
                failed = true;
                continue;
            }
        };
        let p = &r.phases;
        println!(
            "{:>9} {:>10} {:>8} {:>8} {:>8} {:>9} {:>8} {:>8} {:>8} {:>8} {:>7} {:>9}",
            r.dofs,
            r.nnz,
            secs(p.pattern),
            secs(p.setup),
            secs(p.assembly),
            secs(p.dirichlet),
            secs(p.symbolic),
            secs(p.numeric),
            secs(p.solve),
            secs(p.total()),
            r.cpu.map_or("n/a".into(), |c| format!("{c:.2}")),
            r.peak_mib.map_or("n/a".into(), |m| format!("{m:.0}"))
        );
        if let Some(dir) = &dir {
            if let Err(e) = write_solution(dir, &r) {
                eprintln!("writing {}: {e}", dir.display());
                std::process::exit(1);
            }
        }
        let rel = (r.deflection - r.beam_deflection).abs() / r.beam_deflection;
        let ok = rel <= DEFLECTION_TOL && r.equilibrium.iter().all(|&e| e <= EQUILIBRIUM_TOL) && r.newton_iterations == 0;
        failed |= !ok;
        checks.push(format!(
            "{:>9}: load {:.6e}, deflection {:.9e} vs Timoshenko {:.6e} (rel {:.2e}, tol {DEFLECTION_TOL}), \
             |ΣR_y|/P {:.1e}, |R_x|/P {:.1e} (tol {EQUILIBRIUM_TOL:.0e}), Newton iterations {} — {}",
            r.dofs,
            r.load.abs(),
            r.deflection,
            r.beam_deflection,
            rel,
            r.equilibrium[0],
            r.equilibrium[1],
            r.newton_iterations,
            if ok { "ok" } else { "FAILED" }
        ));
    }
    if args.end_to_end {
        println!("end to end (fresh model: Model::new with its pattern, then one Model::advance), wall s:");
        println!("{:>9} {:>8} {:>8} {:>8} {:>10}  deflection", "dofs", "new", "advance", "total", "iterations");
        for &target in &args.dofs {
            let beam = Beam::new(target);
            match run_end_to_end(&beam) {
                Ok((t_new, t_adv, it, w)) => {
                    println!("{:>9} {:>8} {:>8} {:>8} {:>10}  {w:.9e}", 2 * beam.mesh.num_nodes(), secs(t_new), secs(t_adv), secs(t_new + t_adv), it)
                }
                Err(e) => {
                    eprintln!("{} DOFs: end-to-end solve failed: {e}", 2 * beam.mesh.num_nodes());
                    failed = true;
                }
            }
        }
    }
    println!("checks:");
    for c in &checks {
        println!("{c}");
    }
    if failed {
        std::process::exit(1);
    }
}
