//! Per-point RVE realizations (`[rve.NAME] generate = "gen.toml"`, `seed = N`, issue #17):
//! every two-way linked point owns the microstructure the generator makes with seed N + k, k
//! its rank in element-label order.
//!
//! Expected values come from an independent path through the tool: `multifrac mesh` of the
//! PREP file with `seed = N + k` written into it, then `multifrac homogenize` of the RVE file on
//! that mesh (the cohesive law has no Prony terms, so the virgin C* does not depend on the time
//! step, which differs: Δt = 0.1 in the run, 1 in `homogenize`). The run meshes in memory
//! instead, so the two agree to the .inp writer's coordinate precision (tolerance 1e-6 relative on C*, far below the 5–20 % scatter between
//! realizations that the test also requires).
mod common;
use common::{bin, csv, tmpdir, write_linked_beam_and_damaging_rve};
use std::path::{Path, PathBuf};

/// A small periodic cell generator: two circular particles (radius spread 0.3) at area fraction
/// 0.25 with cohesive elements in the matrix and on the particle boundaries.
const GEN: &str = "[geometry]\nkind = \"generate\"\nwidth = 1.0\ncount = 2\ntarget_fraction = 0.25\nradius_spread = 0.3\nshape = \"circle\"\nmin_gap = 0.05\n\
                   [mesh]\nmax_size = 0.4\ngrowth_rate = 1.8\nmin_angle_deg = 20.0\nmin_boundary_segments = 8\nperiodic = true\n[output]\npng = false\n";

/// Materials of the realizations (no `mesh`: the run generates one per point); stiff particles
/// so that the particle arrangement shows in C*; the load of [`case`] damages the cohesive
/// elements slightly (the beam's load falls 0.6 % below linear by the last step).
const RVE: &str = "plane = \"strain\"\nbc = \"periodic\"\n[materials.matrix]\nmodel = \"elastic\"\nE = 5000.0\nnu = 0.2\n\
                   [materials.particle]\nmodel = \"elastic\"\nE = 40000.0\nnu = 0.2\n\
                   [materials.czm]\nmodel = \"allen_searcy\"\ndelta_n = 1.0\ndelta_t = 1.0\nE_inf = 5000.0\nprony = []\nA = 2.0\nm = 0.2\npenalty = 1e6\n\
                   [assign]\nPhase1 = \"matrix\"\nPhase2 = \"particle\"\nCohesive = \"czm\"\nAdhesive = \"czm\"\n";

/// Linked labels of `write_linked_beam_and_damaging_rve`'s beam (set Link), in label order.
const LINKED: [u64; 4] = [19, 20, 21, 22];

/// The beam of `write_linked_beam_and_damaging_rve` with its four linked points on
/// realizations of GEN (seed 7), `rve_extra` appended to `[rve.c]`.
fn case(dir: &Path, rve_extra: &str) -> PathBuf {
    write_linked_beam_and_damaging_rve(dir);
    std::fs::write(dir.join("gen.toml"), GEN).unwrap();
    std::fs::write(dir.join("cell.toml"), RVE).unwrap();
    let cfg = dir.join("beam.toml");
    std::fs::write(
        &cfg,
        format!(
            "[analysis]\nkind = \"fe2\"\nplane = \"strain\"\ntime = 0.4\nsteps = 4\n[mesh]\nfile = \"beam.inp\"\n[materials.beam]\nmodel = \"elastic\"\nE = 5000.0\nnu = 0.2\n\
             [assign]\nRest = \"beam\"\nLink = {{ rve = \"c\" }}\n[rve.c]\nfile = \"cell.toml\"\ngenerate = \"gen.toml\"\nseed = 7\n{rve_extra}\
             [[bc]]\nnset = \"Supports\"\nuy = 0.0\n[[bc]]\nnset = \"Pin\"\nux = 0.0\n[[bc]]\nnset = \"Load\"\nuy = -1.5\n[output]\nvtk_every = 4\n"
        ),
    )
    .unwrap();
    cfg
}

fn run(cfg: &Path, out: &Path) -> std::process::Output {
    bin().args(["run", cfg.to_str().unwrap(), "--out", out.to_str().unwrap(), "--no-plots", "--force"]).output().unwrap()
}

/// C* of the realization with `seed`, by `multifrac mesh` + `multifrac homogenize`.
fn homogenized_by_hand(dir: &Path, seed: u64) -> Vec<f64> {
    let gen = dir.join(format!("gen_{seed}.toml"));
    std::fs::write(&gen, GEN.replace("min_gap = 0.05\n", &format!("min_gap = 0.05\nseed = {seed}\n"))).unwrap();
    let o = bin().args(["mesh", gen.to_str().unwrap()]).output().unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let rve = dir.join(format!("cell_{seed}.toml"));
    std::fs::write(&rve, format!("mesh = \"gen_{seed}.inp\"\n{RVE}")).unwrap();
    let o = bin().args(["homogenize", rve.to_str().unwrap()]).output().unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let v: serde_json::Value = serde_json::from_slice(&o.stdout).unwrap();
    v["C"].as_array().unwrap().iter().flat_map(|r| r.as_array().unwrap().iter().map(|x| x.as_f64().unwrap())).collect()
}

fn relative_difference(a: &[f64], b: &[f64]) -> f64 {
    let scale = a.iter().fold(0.0f64, |m, x| m.max(x.abs()));
    a.iter().zip(b).fold(0.0f64, |m, (x, y)| m.max((x - y).abs())) / scale
}

#[test]
fn every_linked_point_owns_its_realization_and_reruns_are_identical() {
    let dir = tmpdir("realizations");
    let cfg = case(&dir, "");
    let (first, second) = (dir.join("first"), dir.join("second"));
    for out in [&first, &second] {
        let o = run(&cfg, out);
        assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    }
    // Step 0 of tangents.csv: the virgin C* of each point, against its realization by hand.
    let rows = csv(&first.join("tangents.csv"));
    let virgin: Vec<&Vec<f64>> = rows.iter().filter(|r| r[0] == 0.0).collect();
    assert_eq!(virgin.iter().map(|r| r[2] as u64).collect::<Vec<_>>(), LINKED);
    for (k, row) in virgin.iter().enumerate() {
        let expected = homogenized_by_hand(&dir, 7 + k as u64);
        let d = relative_difference(&expected, &row[3..]);
        assert!(d < 1e-6, "point {} (k = {k}): C* differs from its realization with seed {} by {d:e}", LINKED[k], 7 + k);
    }
    // Distinct microstructures: every pair of points differs clearly in C*.
    for i in 0..virgin.len() {
        for j in i + 1..virgin.len() {
            let d = relative_difference(&virgin[i][3..], &virgin[j][3..]);
            assert!(d > 1e-3, "points {} and {} have the same C* (difference {d:e})", LINKED[i], LINKED[j]);
        }
    }
    // The report shows the scatter, with the mean of C11 over the points.
    let o = bin().args(["plot", first.to_str().unwrap()]).output().unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    assert!(first.join("figures/virgin_tangents.png").exists());
    let mean_c11 = virgin.iter().map(|r| r[3]).sum::<f64>() / virgin.len() as f64;
    let report = std::fs::read_to_string(first.join("report.html")).unwrap();
    assert!(report.contains(&format!("C11 {mean_c11:.4e} ±")), "mean C11 {mean_c11:.4e} not in the report's caption");
    // Same seed, same run: every result file is identical.
    for f in ["load_displacement.csv", "tangents.csv", "bifurcation.csv", "eliminated.csv", "vtk/global_00004.vtu"] {
        assert!(std::fs::read(first.join(f)).unwrap() == std::fs::read(second.join(f)).unwrap(), "{f} differs between two runs with the same seed");
    }
}

#[test]
fn another_seed_gives_other_microstructures() {
    let dir = tmpdir("realizations-seed");
    let cfg = case(&dir, "");
    let a = dir.join("a");
    assert!(run(&cfg, &a).status.success());
    std::fs::write(&cfg, std::fs::read_to_string(&cfg).unwrap().replace("seed = 7", "seed = 8")).unwrap();
    let b = dir.join("b");
    assert!(run(&cfg, &b).status.success());
    // Seed 8 shifts the realizations by one point: point k of run b is point k + 1 of run a.
    let virgin = |p: &Path| csv(&p.join("tangents.csv")).into_iter().filter(|r| r[0] == 0.0).map(|r| r[3..].to_vec()).collect::<Vec<_>>();
    let (va, vb) = (virgin(&a), virgin(&b));
    for k in 0..3 {
        assert!(relative_difference(&vb[k], &va[k + 1]) < 1e-12, "seed 8 + {k} should equal seed 7 + {}", k + 1);
    }
    assert!(relative_difference(&vb[0], &va[0]) > 1e-3);
}

/// Bad realization inputs fail before any step with a message naming the key and the line.
#[test]
fn bad_realization_inputs_are_located_errors() {
    let dir = tmpdir("realizations-bad");
    let check = |cfg: &Path, needles: &[&str]| {
        let o = bin().args(["check", cfg.to_str().unwrap()]).output().unwrap();
        let err = String::from_utf8_lossy(&o.stderr);
        assert_eq!(o.status.code(), Some(2), "{err}");
        for n in needles {
            assert!(err.contains(n), "`{n}` not in: {err}");
        }
    };
    // A typo next to `file` (it used to be ignored silently).
    let cfg = case(&dir, "bogus_key = 1\n");
    check(&cfg, &["beam.toml:", "rve.c.bogus_key", "unknown key"]);
    // `seed` without `generate`.
    let text = std::fs::read_to_string(&cfg).unwrap().replace("bogus_key = 1\n", "").replace("generate = \"gen.toml\"\n", "");
    std::fs::write(&cfg, &text).unwrap();
    check(&cfg, &["rve.c.seed", "only used together with `generate`"]);
    // A PREP file of another kind.
    let cfg = case(&dir, "");
    std::fs::write(dir.join("gen.toml"), "[geometry]\nkind = \"single\"\nwidth = 1.0\nfraction = 0.2\n[mesh]\nmax_size = 0.2\n").unwrap();
    check(&cfg, &["gen.toml", "geometry.kind", "kind = \"generate\""]);
    // A missing generator file.
    std::fs::write(&cfg, std::fs::read_to_string(&cfg).unwrap().replace("\"gen.toml\"", "\"nope.toml\"")).unwrap();
    check(&cfg, &["rve.c.generate", "nope.toml does not exist"]);
    // A hierarchical link needs one homogenized RVE.
    let cfg = case(&dir, "");
    std::fs::write(&cfg, std::fs::read_to_string(&cfg).unwrap().replace("{ rve = \"c\" }", "{ rve = \"c\", hierarchical = true }")).unwrap();
    check(&cfg, &["assign.Link", "hierarchical"]);
}

/// `multifrac check` builds the first realization only — enough to check the RVE file against
/// the generated mesh (its sets, materials and plane, which every realization shares) — and the
/// run meshes the other three (`LINKED` has four points). Expected: check succeeds and meshes no
/// further realization; an assignment to a set the generator does not make is found by check;
/// the run reports the three further realizations.
#[test]
fn check_builds_one_realization_and_the_run_the_others() {
    let dir = tmpdir("realizations-lazy");
    let cfg = case(&dir, "");
    let o = bin().args(["check", cfg.to_str().unwrap()]).output().unwrap();
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(o.status.success(), "{err}");
    assert!(!err.contains("more realizations"), "{err}");
    let o = run(&cfg, &dir.join("out"));
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(o.status.success(), "{err}");
    assert!(err.contains(&format!("meshing {} more realizations of RVE `c`", LINKED.len() - 1)), "{err}");
    // The generated cells have no set `Phase9`.
    std::fs::write(dir.join("cell.toml"), RVE.replace("Phase2 = \"particle\"", "Phase9 = \"particle\"")).unwrap();
    let o = bin().args(["check", cfg.to_str().unwrap()]).output().unwrap();
    let err = String::from_utf8_lossy(&o.stderr);
    assert_eq!(o.status.code(), Some(2), "{err}");
    assert!(err.contains("cell.toml") && err.contains("Phase9"), "{err}");
}

/// The checkpoint identity covers what the RVEs are made of, not only the config: a resumed run
/// whose generator file (realizations) or RVE mesh file (shared RVE) changed is refused, and
/// one whose inputs are unchanged resumes (each point's state goes back into its own
/// realization).
#[test]
fn checkpoint_identity_covers_generator_and_rve_mesh_files() {
    let refused = |cfg: &Path, out: &Path| {
        let o = bin().args(["run", cfg.to_str().unwrap(), "--out", out.to_str().unwrap(), "--no-plots", "--resume"]).output().unwrap();
        let err = String::from_utf8_lossy(&o.stderr);
        assert_eq!(o.status.code(), Some(2), "{err}");
        assert!(err.contains("checkpoint.bin") && err.contains("different configuration"), "{err}");
    };
    let dir = tmpdir("realizations-checkpoint");
    let cfg = case(&dir, "[checkpoint]\nevery_steps = 2\n");
    let out = dir.join("out");
    assert!(run(&cfg, &out).status.success());
    let o = bin().args(["run", cfg.to_str().unwrap(), "--out", out.to_str().unwrap(), "--no-plots", "--resume"]).output().unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    std::fs::write(dir.join("gen.toml"), GEN.replace("min_gap = 0.05", "min_gap = 0.06")).unwrap();
    refused(&cfg, &out);

    // A shared (affine) RVE whose mesh file moves one node by 1e-3 after the checkpoint.
    let mesh = std::fs::read_to_string(Path::new(env!("CARGO_MANIFEST_DIR")).join("../../examples/meshes/rve_circle.inp")).unwrap();
    std::fs::write(dir.join("cell.inp"), &mesh).unwrap();
    std::fs::write(dir.join("cell.toml"), format!("mesh = \"cell.inp\"\n{}", RVE.replace("bc = \"periodic\"", "bc = \"affine\""))).unwrap();
    let text = std::fs::read_to_string(&cfg).unwrap().replace("generate = \"gen.toml\"\nseed = 7\n", "");
    std::fs::write(&cfg, text).unwrap();
    assert!(run(&cfg, &out).status.success());
    // One shared RVE: one virgin C*, no scatter figure.
    assert!(bin().args(["plot", out.to_str().unwrap()]).output().unwrap().status.success());
    assert!(!out.join("figures/virgin_tangents.png").exists());
    // The first node and the nodes coincident with it (cohesive duplicates) move together.
    let first_node = mesh.lines().skip_while(|l| !l.to_ascii_lowercase().starts_with("*node")).nth(1).unwrap();
    let at = first_node.split_once(',').unwrap().1.to_string();
    let x: f64 = at.split(',').next().unwrap().trim().parse().unwrap();
    let moved: Vec<String> = mesh
        .lines()
        .map(|l| if l.split_once(',').is_some_and(|(_, rest)| rest == at) { l.replacen(&at, &at.replacen(&format!("{x}"), &format!("{}", x + 1e-3), 1), 1) } else { l.to_string() })
        .collect();
    std::fs::write(dir.join("cell.inp"), moved.join("\n")).unwrap();
    refused(&cfg, &out);
}

/// `mpirun -n 2`: every rank meshes the same realizations from the config, so the distributed
/// run writes the files of the single-process run byte for byte (each point's arithmetic is
/// the same on whichever rank owns it).
#[cfg(feature = "mpi")]
#[test]
fn two_ranks_carry_the_realizations() {
    let dir = tmpdir("realizations-mpi");
    let cfg = case(&dir, "");
    let single = dir.join("single");
    assert!(run(&cfg, &single).status.success());
    let ranks = dir.join("ranks");
    let o = common::run_on_two_ranks(&cfg, &ranks);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    for f in ["load_displacement.csv", "tangents.csv", "bifurcation.csv", "eliminated.csv"] {
        assert!(std::fs::read(single.join(f)).unwrap() == std::fs::read(ranks.join(f)).unwrap(), "{f} differs between 1 process and 2 ranks");
    }
}

/// `examples/realizations` (README): its config checks, and its first two steps give the 40
/// linked points 40 different virgin C* (one realization each).
#[test]
fn the_example_gives_forty_points_forty_microstructures() {
    let ex = Path::new(env!("CARGO_MANIFEST_DIR")).join("../../examples/realizations").canonicalize().unwrap();
    let o = bin().args(["check", ex.join("beam.toml").to_str().unwrap()]).output().unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let dir = tmpdir("realizations-example");
    let text = std::fs::read_to_string(ex.join("beam.toml")).unwrap();
    let short = text
        .replace("time = 5.0\nsteps = 100", "time = 0.1\nsteps = 2")
        .replace("\"../meshes/", &format!("\"{}/../meshes/", ex.display()))
        .replace("file = \"cell.toml\"", &format!("file = \"{}/cell.toml\"", ex.display()))
        .replace("generate = \"gen.toml\"", &format!("generate = \"{}/gen.toml\"", ex.display()));
    assert!(short.contains("steps = 2") && short.contains(&format!("{}/gen.toml", ex.display())));
    let cfg = dir.join("beam.toml");
    std::fs::write(&cfg, short).unwrap();
    let out = dir.join("out");
    let o = run(&cfg, &out);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let mut c11: Vec<f64> = csv(&out.join("tangents.csv")).into_iter().filter(|r| r[0] == 0.0).map(|r| r[3]).collect();
    assert_eq!(c11.len(), 40);
    c11.sort_by(f64::total_cmp);
    assert!(c11.windows(2).all(|w| w[1] - w[0] > 1e-9 * w[1]), "two linked points share a C11: {c11:?}");
}
