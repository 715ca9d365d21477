//! Shared helpers of the CLI tests.
#![allow(dead_code)]
use multifrac::mesh::{Cell, Mesh};
use std::path::PathBuf;
use std::process::Command;

/// The `multifrac` binary built for these tests.
pub fn bin() -> Command {
    Command::new(env!("CARGO_BIN_EXE_multifrac"))
}

/// Data rows of a results CSV (header skipped) as numbers.
pub fn csv(path: &std::path::Path) -> Vec<Vec<f64>> {
    std::fs::read_to_string(path).unwrap().lines().skip(1).map(|l| l.split(',').map(|v| v.parse().unwrap()).collect()).collect()
}

/// A fresh scratch directory.
pub fn tmpdir(name: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("multifrac-cli-{name}-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    std::fs::create_dir_all(&d).unwrap();
    d
}

/// Structured beam `lx × ly` with node sets Supports (bottom corners), Load (top mid node),
/// Pin (bottom-left corner), Top, and element set Beam.
pub fn beam(nx: usize, ny: usize, lx: f64, ly: f64) -> Mesh {
    let mut m = Mesh::default();
    let id = |i: usize, j: usize| j * (nx + 1) + i;
    for j in 0..=ny {
        for i in 0..=nx {
            m.nodes.push([lx * i as f64 / nx as f64, ly * j as f64 / ny as f64]);
        }
    }
    m.node_labels = (1..=m.nodes.len() as u64).collect();
    for j in 0..ny {
        for i in 0..nx {
            let (a, b, c, d) = (id(i, j), id(i + 1, j), id(i + 1, j + 1), id(i, j + 1));
            m.cells.push(Cell::Tri3([a, b, c]));
            m.cells.push(Cell::Tri3([a, c, d]));
        }
    }
    m.cell_labels = (1..=m.cells.len() as u64).collect();
    m.node_sets.insert("Supports".into(), vec![id(0, 0), id(nx, 0)]);
    m.node_sets.insert("Pin".into(), vec![id(0, 0)]);
    m.node_sets.insert("Load".into(), vec![id(nx / 2, ny)]);
    m.node_sets.insert("Top".into(), (0..=nx).map(|i| id(i, ny)).collect());
    m.element_sets.insert("Beam".into(), (0..m.cells.len()).collect());
    m
}

/// Writes `dir/beam.inp` — a 20 × 4 beam of 100 × 20 whose four bottom mid-span triangles are in
/// set `Link` (labels 19–22) and the rest in `Rest` — and `dir/rve.toml`, the damaging
/// circular-particle RVE with the Table 5.2 materials (Allen–Searcy cohesive elements).
pub fn write_linked_beam_and_damaging_rve(dir: &std::path::Path) {
    let mut m = beam(20, 4, 100.0, 20.0);
    // Cells 2·(j·nx + i) and +1; bottom row j = 0, columns 9 and 10 (mid-span).
    let linked: Vec<usize> = [18, 19, 20, 21].to_vec();
    let rest: Vec<usize> = (0..m.cells.len()).filter(|c| !linked.contains(c)).collect();
    m.element_sets.insert("Link".into(), linked);
    m.element_sets.insert("Rest".into(), rest);
    m.element_sets.remove("Beam");
    multifrac::io::write_inp_file(&dir.join("beam.inp"), &m, multifrac::voigt::Plane::Strain).unwrap();
    let rve_mesh = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../../examples/meshes/rve_circle.inp");
    std::fs::write(
        dir.join("rve.toml"),
        format!(
            "mesh = {:?}\nplane = \"strain\"\n[materials.matrix]\nmodel = \"elastic\"\nE = 5000.0\nnu = 0.2\n[materials.particle]\nmodel = \"elastic\"\nE = 2000.0\nnu = 0.2\n\
             [materials.czm]\nmodel = \"allen_searcy\"\ndelta_n = 1.0\ndelta_t = 1.0\nE_inf = 5000.0\nprony = [[5000.0, 1.0]]\nA = 2.0\nm = 0.2\npenalty = 1e6\n\
             [assign]\nPhase1 = \"matrix\"\nPhase2 = \"particle\"\nCohesive = \"czm\"\nAdhesive = \"czm\"\n",
            rve_mesh.display().to_string()
        ),
    )
    .unwrap();
}

/// Writes `dir/square.inp` — a 10 × 10 square of two triangles (set `Square`), node sets Left,
/// Right and Pin (bottom-left) — and `dir/NAME.toml`, an FE² run linking both triangles to
/// the RVE file `rve` and stretching the square in x (Left ux = 0, Pin uy = 0, Right ux = `ux`
/// over `time` in `steps`; y free: uniaxial stress, uniform strain). Returns the config path.
pub fn uniaxial_square_config(dir: &std::path::Path, name: &str, rve: &str, time: f64, steps: usize, ux: f64) -> PathBuf {
    std::fs::write(
        dir.join("square.inp"),
        "*Node\n1, 0, 0\n2, 10, 0\n3, 10, 10\n4, 0, 10\n*Element, type=CPE3\n1, 1, 2, 3\n2, 1, 3, 4\n\
         *Nset, nset=Left\n1, 4\n*Nset, nset=Right\n2, 3\n*Nset, nset=Pin\n1\n*Elset, elset=Square\n1, 2\n",
    )
    .unwrap();
    let cfg = dir.join(format!("{name}.toml"));
    std::fs::write(
        &cfg,
        format!(
            "[analysis]\nkind = \"fe2\"\nplane = \"strain\"\ntime = {time:?}\nsteps = {steps}\n[mesh]\nfile = \"square.inp\"\n\
             [assign]\nSquare = {{ rve = \"c\" }}\n[rve.c]\nfile = {rve:?}\n\
             [[bc]]\nnset = \"Left\"\nux = 0.0\n[[bc]]\nnset = \"Pin\"\nuy = 0.0\n[[bc]]\nnset = \"Right\"\nux = {ux:?}\n"
        ),
    )
    .unwrap();
    cfg
}

/// `mpirun -n 2 multifrac run CONFIG --out OUT --no-plots --threads 1` (OpenMPI, allowed as
/// root and oversubscribed: the tests' machines have 2 cores or fewer).
pub fn run_on_two_ranks(cfg: &std::path::Path, out: &std::path::Path) -> std::process::Output {
    Command::new("mpirun")
        .args([
            "--allow-run-as-root",
            "--oversubscribe",
            "-n",
            "2",
            env!("CARGO_BIN_EXE_multifrac"),
            "run",
            cfg.to_str().unwrap(),
            "--out",
            out.to_str().unwrap(),
            "--no-plots",
            "--threads",
            "1",
        ])
        .output()
        .expect("mpirun could not be started")
}

/// Whether `python3 -c "import <module>"` works. With MULTIFRAC_CROSSCHECK=1 (set by `.ci/run`,
/// which installs meshio and gmsh) a missing module is a failure, not a skip.
pub fn python_module_available(module: &str) -> bool {
    let ok = Command::new("python3").args(["-c", &format!("import {module}")]).status().map(|s| s.success()).unwrap_or(false);
    if !ok && std::env::var("MULTIFRAC_CROSSCHECK").as_deref() == Ok("1") {
        panic!("MULTIFRAC_CROSSCHECK=1 but `python3 -c \"import {module}\"` fails; install it (pip install {module})");
    }
    if !ok {
        eprintln!("{module} not importable: cross-check not run (set MULTIFRAC_CROSSCHECK=1 to require it)");
    }
    ok
}

/// [`python_module_available`] for meshio.
pub fn meshio_available() -> bool {
    python_module_available("meshio")
}
