//! FE² against a direct numerical simulation (DNS) of the same microstructure, reduced size
//! (examples/fe2_vs_dns, the `_small` files).
//!
//! Setup: three-point-bending beam, span 100, height 25, overhang 5, grid 5, Midline band 5
//! wide at mid-span; supports uy = 0, left support ux = 0, top mid-span node pushed 0.5 down
//! in 5 s (25 steps). FE²: the 20 band triangles each linked to a cell RVE of side 5 (one
//! circle at area fraction 0.2, Table 5.2 materials, affine BC). DNS: the band meshed as
//! 1 × 5 such cells with the RVE's mesh settings and cohesive elements on every band matrix
//! edge, particle boundary and band/grid edge; the same grid outside. The test meshes the
//! three PREP files, checks they reproduce the committed meshes byte for byte, runs both, runs
//! `multifrac compare FE2 DNS` and checks compare.json and the figure.
//!
//! Expected, with the reason for each bound:
//! - Initial (first-step secant) stiffness: DNS below FE². Two independent reasons give the
//!   sign: the affine RVE boundary condition is the stiffest admissible one (an upper bound in
//!   energy on the cell's stiffness; docs/method.md §5), and the FE² band is 20 coarse CST
//!   triangles while the DNS resolves it (a coarser displacement space is stiffer). The
//!   magnitude bound (less than 30 % softer) is a regression guard, not a theory bound: the
//!   difference measured at this size is 13 % (README of the example); 30 % leaves room for
//!   solver/mesher changes while still failing if one of the two models loses its band
//!   stiffness (a DNS band without the cohesive zone, or an FE² band without RVEs, moves the
//!   figure far out of it).
//! - Largest load: DNS below FE². Reason for the sign: under the affine BC a crack across the
//!   RVE cannot open at the RVE boundary (the boundary follows ε̄·x), so a localized RVE still
//!   carries stress ("stress locking"), while the DNS opens one free crack path. Magnitude
//!   guard: DNS at least 40 % of FE² (measured ratio in the README); a broken coupling or a
//!   band without cohesive elements leaves that range.
//! - compare.json lists both runs with DOFs (FE²: global + 20 × RVE DOFs from the watched
//!   RVE's VTU), wall times > 0, and the figure files exist as PNG and SVG with exactly two
//!   data series (the two palette colours of the first two series appear as polylines).
mod common;
use common::{bin, tmpdir};
use multifrac::mesh::Cell;
use std::path::{Path, PathBuf};

fn example_dir() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../../examples/fe2_vs_dns")
}

fn json(path: &Path) -> serde_json::Value {
    serde_json::from_str(&std::fs::read_to_string(path).unwrap_or_else(|e| panic!("{}: {e}", path.display()))).unwrap()
}

#[test]
fn fe2_and_dns_of_the_same_microstructure_compare() {
    let ex = example_dir();
    let work = tmpdir("dns");
    for f in ["fe2_small.toml", "dns_small.toml", "rve_small.toml"] {
        std::fs::copy(ex.join(f), work.join(f)).unwrap();
    }
    // Mesh the reduced variants; they must be the committed meshes.
    for prep in ["mesh_grid_small", "mesh_rve_small", "mesh_dns_small"] {
        let out = work.join(format!("{prep}.inp"));
        let o = bin().args(["mesh", ex.join(format!("{prep}.toml")).to_str().unwrap(), "--out", out.to_str().unwrap()]).output().unwrap();
        assert!(o.status.success(), "{prep}: {}", String::from_utf8_lossy(&o.stderr));
        assert!(
            std::fs::read(&out).unwrap() == std::fs::read(ex.join(format!("{prep}.inp"))).unwrap(),
            "{prep}.inp differs from the committed mesh: regenerate it with `multifrac mesh examples/fe2_vs_dns/{prep}.toml`"
        );
    }
    // The DNS mesh holds the microstructure band: five particles, interfaces only in the band.
    let dns_mesh = multifrac::io::read_inp(&work.join("mesh_dns_small.inp")).unwrap().mesh;
    for set in ["Phase1", "Phase2", "Cohesive", "Adhesive", "BandEdge", "Far", "Midline"] {
        assert!(dns_mesh.element_set(set).is_some_and(|s| !s.is_empty()), "set {set} missing");
    }
    for c in &dns_mesh.cells {
        if let Cell::Cohesive4(q) = c {
            assert!(q.iter().all(|&v| (52.5 - 1e-9..=57.5 + 1e-9).contains(&dns_mesh.nodes[v][0])), "interface outside the band");
        }
    }

    let run = |cfg: &str, out: &Path| {
        let o = bin().args(["run", work.join(cfg).to_str().unwrap(), "--out", out.to_str().unwrap(), "--no-plots"]).output().unwrap();
        let s = json(&out.join("summary.json"));
        (o, s)
    };
    let (fe2_dir, dns_dir) = (work.join("fe2"), work.join("dns"));
    let (o, fe2) = run("fe2_small.toml", &fe2_dir);
    assert!(o.status.success(), "FE² run failed: {}", String::from_utf8_lossy(&o.stderr));
    assert_eq!(fe2["linked_points"], 20);
    // The DNS may stop past its peak without converging (exit code 1, results kept): the
    // band's softening cannot be followed under displacement control (README).
    let (o, dns) = run("dns_small.toml", &dns_dir);
    assert!(o.status.success() || dns["status"] == "not_converged", "DNS run failed: {}", String::from_utf8_lossy(&o.stderr));
    assert_eq!(dns["linked_points"], 0);

    let cmp = work.join("cmp");
    let o = bin().args(["compare", fe2_dir.to_str().unwrap(), dns_dir.to_str().unwrap(), "--labels", "FE2,DNS", "--out", cmp.to_str().unwrap()]).output().unwrap();
    assert!(o.status.success(), "compare: {}", String::from_utf8_lossy(&o.stderr));
    let c = json(&cmp.join("compare.json"));
    assert_eq!(c["reference"], "FE2");
    let runs = c["runs"].as_array().unwrap();
    assert_eq!(runs.len(), 2);
    let (rf, rd) = (&runs[0], &runs[1]);
    assert_eq!(rf["peak_load"].as_f64().unwrap(), fe2["peak_load"].as_f64().unwrap(), "peak from the curve = summary peak");
    assert_eq!(rd["peak_load"].as_f64().unwrap(), dns["peak_load"].as_f64().unwrap());
    let rve = rf["rve_dofs"].as_u64().expect("RVE DOFs from the watched RVE");
    assert_eq!(rve, 2 * multifrac::io::read_inp(&work.join("mesh_rve_small.inp")).unwrap().mesh.num_nodes() as u64);
    assert_eq!(rf["dofs_total"].as_u64().unwrap(), fe2["dofs"].as_u64().unwrap() + 20 * rve);
    assert_eq!(rd["dofs_total"].as_u64().unwrap(), 2 * dns_mesh.num_nodes() as u64);
    assert!(rf["wall_seconds"].as_f64().unwrap() > 0.0 && rd["wall_seconds"].as_f64().unwrap() > 0.0);

    let d = &c["differences"][0];
    let k = d["initial_stiffness_rel"].as_f64().unwrap();
    assert!(k < 0.0 && k > -0.30, "DNS initial stiffness relative to FE²: {k:+.4} (expected in (−0.30, 0))");
    let p = d["peak_load_rel"].as_f64().unwrap();
    assert!(p < 0.0 && p > -0.60, "DNS largest load relative to FE²: {p:+.4} (expected in (−0.60, 0))");

    // The figure: PNG and SVG, two data series in the palette's first two colours.
    let png = std::fs::read(cmp.join("load_displacement_compare.png")).unwrap();
    assert!(png.len() > 1000 && png.starts_with(b"\x89PNG"), "not a PNG");
    let svg = std::fs::read_to_string(cmp.join("load_displacement_compare.svg")).unwrap();
    for colour in ["#1F77B4", "#D62728"] {
        assert!(svg.contains(&format!("stroke=\"{colour}\"")), "series colour {colour} missing from the SVG");
    }
    assert!(!svg.contains("stroke=\"#2CA02C\""), "a third series was drawn");
}

/// Bad `[band]` input exits with code 2 and names the file, the line and the key (source: the
/// PREP error contract, README "The command line": exit 2). Setup: mesh_dns_small.toml with one edit each.
/// Expected: the message contains `FILE:LINE` of the offending key and the key's name.
#[test]
fn bad_band_keys_are_located() {
    let text = std::fs::read_to_string(example_dir().join("mesh_dns_small.toml")).unwrap();
    let work = tmpdir("dns-bad");
    let cases: [(&str, String, &str); 5] = [
        ("cell", text.replace("cell_size = 5.0", "cell_size = 2.0"), "band.cell_size"),
        ("unknown", text.replace("cell_size = 5.0", "cell_size = 5.0\ncell = 5.0"), "unknown field `cell`"),
        ("fraction", text.replace("fraction = 0.2", "fraction = 0.9"), "band.fraction"),
        ("segments", text.replace("min_boundary_segments = 8", "min_boundary_segments = 2"), "band.min_boundary_segments"),
        ("no_band_width", text.replace("band_width = 5.0\n", ""), "`band`"),
    ];
    for (name, body, expect) in cases {
        let path = work.join(format!("{name}.toml"));
        std::fs::write(&path, &body).unwrap();
        let o = bin().args(["mesh", path.to_str().unwrap(), "--out", work.join(format!("{name}.inp")).to_str().unwrap()]).output().unwrap();
        let err = String::from_utf8_lossy(&o.stderr);
        assert_eq!(o.status.code(), Some(2), "{name}: {err}");
        assert!(err.contains(expect), "{name}: expected `{expect}` in: {err}");
        assert!(err.contains(&format!("{}:", path.display())), "{name}: no file:line in: {err}");
    }
    // [band] with a kind other than specimen.
    let path = work.join("single.toml");
    std::fs::write(&path, "[geometry]\nkind = \"single\"\nwidth = 1.0\nfraction = 0.2\n\n[mesh]\nmax_size = 0.25\n\n[band]\ncell_size = 1.0\nfraction = 0.2\nmax_size = 0.25\n")
        .unwrap();
    let o = bin().args(["mesh", path.to_str().unwrap(), "--out", work.join("single.inp").to_str().unwrap()]).output().unwrap();
    let err = String::from_utf8_lossy(&o.stderr);
    assert_eq!(o.status.code(), Some(2), "{err}");
    assert!(err.contains(&format!("{}:9: `band`", path.display())), "{err}");
}
