//! Elastic RVE homogenization benchmark (BENCHMARKS.md, "RVE homogenization against scikit-fem"):
//! a perfectly bonded two-phase RVE (triangles only, sets Phase1 = matrix, Phase2 = particle),
//! affine displacements u = ε̄·x on the whole boundary (x from the bounding-box centre), three
//! load cases ε̄ = a·e_k, and C* column k = volume-averaged stress / a. Times each phase and
//! checks the result against the condensed tangent of the same RVE.
//!
//! Run: `cargo run --release -p multifrac --example bench_homogenize -- RVE.inp [RVE2.inp …]
//! [--write-mesh DIR] [--threads N]`. With `--write-mesh`, each RVE goes to `DIR/rve_<DOFs>/`
//! (nodes.txt, tris.txt, phase.txt, boundary.txt, problem.txt, rust_C.txt, rust_result.txt)
//! for `bench/skfem_homogenize.py`.
use multifrac::homogenize::RveDefinition;
use multifrac::material::BulkLaw;
use multifrac::mesh::{Cell, Mesh};
use multifrac::model::{CellRole, ModelSpec};
use multifrac::voigt::{Plane, Strain, Tangent};
use std::io::Write;
use std::path::{Path, PathBuf};
use std::time::Instant;

/// Matrix and particle (E, ν), plane strain (the Table 5.2 phases).
const PHASES: [(f64, f64); 2] = [(5000.0, 0.2), (2000.0, 0.2)];
/// Amplitude of each load case.
const AMPLITUDE: f64 = 1e-3;
/// Required agreement of the load-case C* with the condensed one (same linear problem).
const SELF_CHECK_TOL: f64 = 1e-8;

struct Timed {
    dofs: usize,
    read: f64,
    setup: f64,
    solves: f64,
    total: f64,
    cpu: Option<f64>,
    c: Tangent,
    self_check: f64,
    /// What `multifrac homogenize` does instead of three load cases: a new definition (pattern,
    /// symbolic analysis), one solve at ε̄ = 0 and C* by condensation (one factorization, three
    /// back-substitutions), wall s.
    condensed: f64,
}

fn main() {
    let args: Vec<String> = std::env::args().skip(1).collect();
    let value = |flag: &str| args.iter().position(|a| a == flag).and_then(|i| args.get(i + 1)).cloned();
    if let Some(n) = value("--threads").and_then(|s| s.parse::<usize>().ok()) {
        rayon::ThreadPoolBuilder::new().num_threads(n).build_global().expect("rayon pool");
    }
    let write_dir = value("--write-mesh").map(PathBuf::from);
    let meshes: Vec<&String> = args.iter().filter(|a| a.ends_with(".inp")).collect();
    if meshes.is_empty() {
        eprintln!("usage: bench_homogenize RVE.inp [RVE2.inp …] [--write-mesh DIR] [--threads N]");
        std::process::exit(2);
    }
    println!("elastic RVE homogenization, plane strain, affine BC, 3 load cases of {AMPLITUDE:e}; {} threads; wall s", rayon::current_num_threads());
    println!("{:>8} {:>8} {:>8} {:>8} {:>8} {:>6} {:>10} {:>10}", "dofs", "read", "setup", "solves", "total", "cpu", "vs cond", "condensed");
    let mut failed = false;
    for path in meshes {
        let (r, mesh, def) = match homogenize(Path::new(path)) {
            Ok(x) => x,
            Err(e) => {
                eprintln!("{path}: {e}");
                std::process::exit(2);
            }
        };
        let cpu = r.cpu.map_or("n/a".into(), |c| format!("{c:.2}"));
        println!("{:>8} {:>8.3} {:>8.3} {:>8.3} {:>8.3} {cpu:>6} {:>10.1e} {:>10.3}", r.dofs, r.read, r.setup, r.solves, r.total, r.self_check, r.condensed);
        println!("C* = {:?}", (0..3).map(|j| (0..3).map(|k| r.c[(j, k)]).collect::<Vec<_>>()).collect::<Vec<_>>());
        // NaN fails too: `partial_cmp` is not `Less`/`Equal` for it.
        failed |= !matches!(r.self_check.partial_cmp(&SELF_CHECK_TOL), Some(std::cmp::Ordering::Less | std::cmp::Ordering::Equal));
        if let Some(dir) = &write_dir {
            if let Err(e) = write_case(&dir.join(format!("rve_{}", r.dofs)), &mesh, &def, &r) {
                eprintln!("cannot write {}: {e}", dir.display());
                std::process::exit(2);
            }
        }
    }
    if failed {
        eprintln!("load-case C* differs from the condensed C* by more than {SELF_CHECK_TOL:e}");
        std::process::exit(1);
    }
}

/// Reads the mesh (timed apart: file parsing is not homogenization), builds the RVE and solves
/// the three load cases.
fn homogenize(path: &Path) -> Result<(Timed, Mesh, RveDefinition), String> {
    let t = Instant::now();
    let mesh = multifrac::io::read_mesh(path).map_err(|e| e.to_string())?.mesh;
    let read = t.elapsed().as_secs_f64();
    if mesh.cells.iter().any(|c| !matches!(c, Cell::Tri3(_))) {
        return Err("expected a perfectly bonded RVE (triangles only, no cohesive elements)".into());
    }
    let particle = mesh.element_set("Phase2").ok_or("no element set Phase2 (particle)")?.to_vec();
    let roles = (0..mesh.num_cells()).map(|c| CellRole::Bulk(usize::from(particle.binary_search(&c).is_ok()))).collect();
    let laws = PHASES.iter().map(|&(e, nu)| BulkLaw::elastic(e, nu).map_err(|e| e.to_string())).collect::<Result<Vec<_>, _>>()?;
    let (start, cpu0) = (Instant::now(), cpu_seconds());
    let def =
        RveDefinition::new(ModelSpec { mesh: mesh.clone(), plane: Plane::Strain, thickness: 1.0, bulk_laws: laws, cohesive_laws: vec![], roles }).map_err(|e| e.to_string())?;
    let mut rve = def.instantiate();
    let setup = start.elapsed().as_secs_f64();
    let mut c = Tangent::zeros();
    let mut condensed = Tangent::zeros();
    for k in 0..3 {
        let mut e = Strain::zeros();
        e[k] = AMPLITUDE;
        let r = rve.evaluate(&e, 1.0).map_err(|e| e.to_string())?;
        c.set_column(k, &(rve.volume_average_stress() / AMPLITUDE));
        if k == 0 {
            condensed = r.tangent;
        }
    }
    let total = start.elapsed().as_secs_f64();
    let cpu = cpu_seconds().zip(cpu0).map(|(b, a)| b - a);
    let self_check = (c - condensed).abs().max() / condensed.abs().max();
    // From scratch (a new definition: its own pattern and symbolic analysis), as a user's run.
    let t = Instant::now();
    let fresh = RveDefinition::new(def.spec().clone()).map_err(|e| e.to_string())?;
    fresh.instantiate().evaluate(&Strain::zeros(), 1.0).map_err(|e| e.to_string())?;
    let condensed = t.elapsed().as_secs_f64();
    Ok((Timed { dofs: 2 * mesh.num_nodes(), read, setup, solves: total - setup, total, cpu, c, self_check, condensed }, mesh, def))
}

fn write_case(dir: &Path, mesh: &Mesh, def: &RveDefinition, r: &Timed) -> std::io::Result<()> {
    std::fs::create_dir_all(dir)?;
    let mut f = std::io::BufWriter::new(std::fs::File::create(dir.join("nodes.txt"))?);
    for p in &mesh.nodes {
        writeln!(f, "{:?} {:?}", p[0], p[1])?;
    }
    let (mut tris, mut phase) = (std::io::BufWriter::new(std::fs::File::create(dir.join("tris.txt"))?), std::io::BufWriter::new(std::fs::File::create(dir.join("phase.txt"))?));
    for (c, cell) in mesh.cells.iter().enumerate() {
        if let Cell::Tri3(n) = cell {
            writeln!(tris, "{} {} {}", n[0], n[1], n[2])?;
            let particle = matches!(def.spec().roles[c], CellRole::Bulk(1));
            writeln!(phase, "{}", usize::from(particle))?;
        }
    }
    let mut b = std::io::BufWriter::new(std::fs::File::create(dir.join("boundary.txt"))?);
    for n in def.boundary() {
        writeln!(b, "{n}")?;
    }
    std::fs::write(
        dir.join("problem.txt"),
        format!("plane strain\nthickness 1\namplitude {AMPLITUDE:?}\nyoung0 {:?}\npoisson0 {:?}\nyoung1 {:?}\npoisson1 {:?}\n", PHASES[0].0, PHASES[0].1, PHASES[1].0, PHASES[1].1),
    )?;
    let mut cf = String::new();
    for j in 0..3 {
        cf += &format!("{:?} {:?} {:?}\n", r.c[(j, 0)], r.c[(j, 1)], r.c[(j, 2)]);
    }
    std::fs::write(dir.join("rust_C.txt"), cf)?;
    std::fs::write(
        dir.join("rust_result.txt"),
        format!("dofs {}\nsetup {}\nsolves {}\ntotal {}\ncpu {}\ncondensed {}\n", r.dofs, r.setup, r.solves, r.total, r.cpu.unwrap_or(f64::NAN), r.condensed),
    )
}

/// CPU time of this process (all threads, user + system) in seconds, from /proc/self/stat
/// (USER_HZ = 100 ticks per second on Linux, so 10 ms resolution).
fn cpu_seconds() -> Option<f64> {
    let stat = std::fs::read_to_string("/proc/self/stat").ok()?;
    let fields: Vec<&str> = stat.rsplit_once(')')?.1.split_whitespace().collect();
    let ticks = fields.get(11)?.parse::<f64>().ok()? + fields.get(12)?.parse::<f64>().ok()?;
    Some(ticks / 100.0)
}
