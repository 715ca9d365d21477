//! The library API (`multifrac_cli::api`) without the binary: a run config validated from a
//! path or a value, RVE files homogenized and validated, PREP files validated without meshing.
use multifrac_cli::api::{self, exit_code, Error, HomogenizeOptions, Run, TangentChoice};
use multifrac_cli::InputLocation;
use std::path::{Path, PathBuf};

fn example(rel: &str) -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../../examples").join(rel)
}

/// The lines of an Abaqus `.inp` block: after the line starting with `header` up to the next
/// keyword line (`*…`).
fn inp_block<'a>(text: &'a str, header: &str) -> Vec<&'a str> {
    let mut lines = text.lines().skip_while(|l| !l.to_ascii_lowercase().starts_with(&header.to_ascii_lowercase()));
    lines.next().unwrap_or_else(|| panic!("no {header} block"));
    lines.take_while(|l| !l.starts_with('*')).filter(|l| !l.trim().is_empty()).collect()
}

/// Node, element and element-set counts written in an `.inp` file, read here line by line (not
/// through multifrac's reader): one line per node and per element, a set as comma-separated labels.
struct InpCounts {
    nodes: usize,
    elements: usize,
}

fn inp_counts(text: &str) -> InpCounts {
    let nodes = inp_block(text, "*Node").len();
    let mut elements = 0;
    let mut rest = text;
    while let Some(i) = rest.find("*Element,") {
        rest = &rest[i..];
        elements += inp_block(rest, "*Element,").len();
        rest = &rest[1..];
    }
    InpCounts { nodes, elements }
}

fn elset_size(text: &str, name: &str) -> usize {
    inp_block(text, &format!("*Elset, elset={name}")).iter().flat_map(|l| l.split(',')).filter(|s| !s.trim().is_empty()).count()
}

/// A misspelt key in a config given as a value. Source: README ("unknown keys are errors") and
/// DESIGN.md §4 (exit code 2; the message names the file, the line and the key). The expected
/// line is the line of the misspelt key in the text the test wrote.
#[test]
fn misspelt_key_in_a_config_value_is_bad_input_at_its_line() {
    let dir = example("fe2_vs_dns");
    let text = std::fs::read_to_string(dir.join("fe2_small.toml")).unwrap();
    assert!(text.contains("\nsteps = 9\n"));
    let text = text.replace("\nsteps = 9\n", "\nstepz = 9\n");
    let line = text.lines().position(|l| l.starts_with("stepz")).unwrap() + 1;
    let err = Run::from_str(&text, &dir).err().expect("a misspelt key is refused");
    assert!(matches!(err, Error::BadInput(_)), "{err:?}");
    assert_eq!(exit_code(&err), 2);
    let msg = err.to_string();
    assert!(msg.starts_with(&format!("<config>:{line}: ")), "{msg}");
    assert!(msg.contains("stepz"), "{msg}");
}

/// A value outside a choice (`plane`) is refused by the config's parser at its key, with the
/// choices. Source: DESIGN.md (`plane = "strain" | "stress"`); the expected line and key are the
/// ones the test wrote; the location is data of the error, not only text.
#[test]
fn a_plane_outside_its_choices_is_bad_input_at_its_key() {
    let dir = example("fe2_vs_dns");
    let text = std::fs::read_to_string(dir.join("fe2_small.toml")).unwrap();
    assert!(text.contains("\nplane = \"strain\"\n"));
    let text = text.replace("\nplane = \"strain\"\n", "\nplane = \"strains\"\n");
    let line = text.lines().position(|l| l.starts_with("plane = \"strains\"")).unwrap() + 1;
    let Err(Error::BadInput(e)) = Run::from_str(&text, &dir) else { panic!("plane = \"strains\" is refused as bad input") };
    assert_eq!(e.at, InputLocation::File { path: "<config>".into(), line: Some(line), key: Some("analysis.plane".into()) });
    assert!(e.problem.contains("unknown variant `strains`, expected `strain` or `stress`"), "{e}");
}

/// A valid FE² config validates into the model of its mesh. Source: the mesh file itself,
/// counted line by line here: two DOFs per node (plane problem, every node used by an
/// element), one linked point per element of the set `Midline` that `[assign]` links to the
/// RVE, one prescribed component per `ux`/`uy` of the three `[[bc]]` tables (counted from the
/// TOML). Exact counts.
#[test]
fn fe2_config_validates_with_the_dofs_and_linked_points_of_its_mesh() {
    let config = example("fe2_vs_dns/fe2_small.toml");
    let text = std::fs::read_to_string(&config).unwrap();
    let doc: toml::Table = text.parse().unwrap();
    assert_eq!(doc["assign"]["Midline"]["rve"].as_str(), Some("cell"));
    let bcs = doc["bc"].as_array().unwrap().iter().map(|b| ["ux", "uy"].iter().filter(|k| b.get(**k).is_some()).count()).sum::<usize>();
    let mesh = std::fs::read_to_string(example("fe2_vs_dns/mesh_grid_small.inp")).unwrap();
    let counts = inp_counts(&mesh);

    let from_path = Run::from_path(&config).unwrap().spec();
    assert_eq!(from_path.kind, "fe2");
    assert_eq!(from_path.nodes, counts.nodes);
    assert_eq!(from_path.elements, counts.elements);
    assert_eq!(from_path.dofs, 2 * counts.nodes);
    assert_eq!(from_path.linked_points, elset_size(&mesh, "Midline"));
    assert_eq!(from_path.boundary_conditions, bcs);
    assert_eq!(from_path.steps, doc["analysis"]["steps"].as_integer().unwrap() as usize);
    // The same text as a value validates to the same run.
    assert_eq!(Run::from_str(&text, config.parent().unwrap()).unwrap().spec(), from_path);
}

/// The virgin C* of the example RVE. Source: condensation of a symmetric stiffness (linear
/// elastic bulk, cohesive elements in their undamaged, symmetric penalty range) gives a
/// symmetric tangent, K_bb − K_bi K_ii⁻¹ K_ib, and a stable material a positive-definite one
/// (checked by its leading principal minors). Tolerance 1e-9 of the largest entry: round-off
/// of a sparse factorization of ~5000 unknowns, far below any modelling asymmetry.
#[test]
fn homogenized_example_rve_tangent_is_symmetric_positive_definite() {
    let h = api::homogenize(&example("fe2_vs_dns/rve_small.toml"), &HomogenizeOptions::default()).unwrap();
    let c = h.c;
    let scale = c.iter().flatten().fold(0.0f64, |m, x| m.max(x.abs()));
    for (i, j) in [(1, 0), (2, 0), (2, 1)] {
        assert!((c[i][j] - c[j][i]).abs() <= 1e-9 * scale, "C[{i}][{j}] = {} vs C[{j}][{i}] = {}", c[i][j], c[j][i]);
    }
    let m2 = c[0][0] * c[1][1] - c[0][1] * c[1][0];
    let m3 = c[0][0] * (c[1][1] * c[2][2] - c[1][2] * c[2][1]) - c[0][1] * (c[1][0] * c[2][2] - c[1][2] * c[2][0]) + c[0][2] * (c[1][0] * c[2][1] - c[1][1] * c[2][0]);
    assert!(c[0][0] > 0.0 && m2 > 0.0 && m3 > 0.0, "{c:?}");
    assert_eq!(h.tangent, "condensation");
}

/// `check_rve` validates without a solve and reports the mesh of the file. Source: the RVE's
/// `.inp` counted line by line. Exact.
#[test]
fn check_rve_reports_the_mesh_of_the_rve_file() {
    let spec = api::check_rve(&example("fe2_vs_dns/rve_small.toml"), &HomogenizeOptions::default()).unwrap();
    let counts = inp_counts(&std::fs::read_to_string(example("fe2_vs_dns/mesh_rve_small.inp")).unwrap());
    assert_eq!((spec.nodes, spec.elements), (counts.nodes, counts.elements));
    // Probing does not apply to the stress-driven BC: refused before any solve.
    let options = HomogenizeOptions { tangent: TangentChoice::Probing, bc: Some(multifrac::homogenize::BoundaryCondition::Traction), dt: 1.0 };
    let err = api::check_rve(&example("fe2_vs_dns/rve_small.toml"), &options).unwrap_err();
    assert_eq!(exit_code(&err), 2, "{err}");
    assert!(err.to_string().starts_with("--tangent probing"), "{err}");
}

/// `check_prep` validates a PREP file without meshing. Source: the API's contract (nothing is
/// written by a validation), and DESIGN.md §4 for the bad input: an output in a directory that
/// does not exist is refused (exit code 2) naming the path.
#[test]
fn check_prep_writes_nothing_and_refuses_an_output_in_a_missing_directory() {
    let dir = std::env::temp_dir().join(format!("multifrac-api-prep-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).unwrap();
    let prep = example("fe2_vs_dns/mesh_rve_small.toml");
    let out = dir.join("rve.inp");
    api::check_prep(&prep, Some(&out)).unwrap();
    assert_eq!(std::fs::read_dir(&dir).unwrap().count(), 0, "validation wrote a file");
    let missing = dir.join("no_such_dir/rve.inp");
    let err = api::check_prep(&prep, Some(&missing)).unwrap_err();
    assert_eq!(exit_code(&err), 2, "{err}");
    assert!(err.to_string().contains(&missing.display().to_string()), "{err}");
    std::fs::remove_dir_all(&dir).unwrap();
}
