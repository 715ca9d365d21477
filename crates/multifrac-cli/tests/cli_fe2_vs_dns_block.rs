//! FE² against the DNS it replaces, with scale separation: a block of N × N periodic cells in
//! uniaxial tension, once as two macro triangles linked to the cell (bc = "periodic",
//! border_cohesive) and once resolved by `multifrac tile` (cohesive elements between the
//! tiles, as on the cell's border). examples/periodic_block and bench/fe2_vs_dns.sh run the
//! 8 × 8 block; this test runs a 3 × 3 one so that it stays short.
mod common;
use common::{bin, csv, tmpdir};
use std::path::{Path, PathBuf};

fn example(rel: &str) -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../../examples").join(rel)
}

/// Writes `name` into `dir` from the example's file, with the given replacements (which must
/// all occur, so the test follows the example).
fn adapted(dir: &Path, name: &str, replace: &[(&str, &str)]) -> PathBuf {
    let mut text = std::fs::read_to_string(example(&format!("periodic_block/{name}"))).unwrap();
    for (from, to) in replace {
        assert!(text.contains(from), "{name}: `{from}` not found");
        text = text.replace(from, to);
    }
    let path = dir.join(name);
    std::fs::write(&path, text).unwrap();
    path
}

fn run(cfg: &Path, out: &Path) -> serde_json::Value {
    let o = bin().args(["run", cfg.to_str().unwrap(), "--out", out.to_str().unwrap(), "--no-plots"]).output().unwrap();
    assert!(o.status.success(), "{}: {}", cfg.display(), String::from_utf8_lossy(&o.stderr));
    serde_json::from_str(&std::fs::read_to_string(out.join("summary.json")).unwrap()).unwrap()
}

/// Source: periodic homogenization — the periodic cell with cohesive seams on its border is
/// exactly one tile of its infinite tiling (checked to round-off in homogenize_border_cohesive),
/// so a finite block of tiles differs from the homogenized (FE²) block only through the layer
/// of cells at its outer boundary, where the supports and free edges break the periodicity; in
/// uniaxial tension with uniform macro strain that layer is a fraction ~1/N of the block.
/// Setup: the 3 × 3 block of examples/periodic_block (cell of the main job, Table 5.2 materials,
/// Allen–Searcy cracks everywhere, plane strain), right side pulled to ε = 0.0058 in 2.9 s as in
/// the example, in 15 steps instead of 29 (peak near ε ≈ 0.003).
/// Expected (the bounds): first-step secant stiffness within 5 % and peak load within
/// 10 %; measured on this 3 × 3 block: DNS stiffer by 3.1 %, peak higher by 3.0 % (the 8 × 8
/// block of the bench: 1.1 % and 1.1 %: the gap shrinks like 1/N, the boundary layer's share). Both runs pass
/// their peak and lose load (post-peak branch present in both).
#[test]
fn block_of_periodic_cells_fe2_matches_its_dns() {
    let dir = tmpdir("fe2-vs-dns-block");
    let cell = example("meshes/rve_circle_periodic.inp");
    let block = dir.join("block_dns.inp");
    let o = bin().args(["tile", cell.to_str().unwrap(), "--nx", "3", "--ny", "3", "--out", block.to_str().unwrap()]).output().unwrap();
    assert!(o.status.success(), "tile: {}", String::from_utf8_lossy(&o.stderr));
    let rve_mesh = cell.to_str().unwrap().to_string();
    adapted(&dir, "rve.toml", &[("../meshes/rve_circle_periodic.inp", &rve_mesh)]);
    std::fs::write(
        dir.join("block_fe2.inp"),
        "*Node\n1, 0.0, 0.0\n2, 3.0, 0.0\n3, 3.0, 3.0\n4, 0.0, 3.0\n*Element, type=CPE3, elset=Block\n1, 1, 2, 3\n2, 1, 3, 4\n*Nset, nset=Left\n1, 4\n*Nset, nset=Right\n2, 3\n*Nset, nset=Corner\n1\n",
    )
    .unwrap();
    let steps = [("steps = 29", "steps = 15"), ("ux = 0.0464", "ux = 0.0174")];
    let fe2_cfg = adapted(&dir, "fe2.toml", &steps);
    let dns_cfg = adapted(&dir, "dns.toml", &steps);
    let (fe2_out, dns_out) = (dir.join("fe2"), dir.join("dns"));
    let (fe2, dns) = (run(&fe2_cfg, &fe2_out), run(&dns_cfg, &dns_out));
    let (a, b) = (csv(&fe2_out.join("load_displacement.csv")), csv(&dns_out.join("load_displacement.csv")));
    let stiffness = |rows: &[Vec<f64>]| rows[1][3] / rows[1][2];
    let (ka, kb) = (stiffness(&a), stiffness(&b));
    assert!((kb / ka - 1.0).abs() < 0.05, "initial stiffness FE² {ka}, DNS {kb}");
    let (pa, pb) = (fe2["peak_load"].as_f64().unwrap(), dns["peak_load"].as_f64().unwrap());
    assert!((pb / pa - 1.0).abs() < 0.10, "peak FE² {pa}, DNS {pb}");
    for (rows, peak, name) in [(&a, pa, "FE²"), (&b, pb, "DNS")] {
        let last = rows.last().unwrap()[3];
        assert!(last < 0.8 * peak, "{name}: no post-peak branch, last load {last} of peak {peak}");
    }
    eprintln!("stiffness FE² {ka:.4} DNS {kb:.4} ({:+.2} %), peak FE² {pa:.4} DNS {pb:.4} ({:+.2} %)", 100.0 * (kb / ka - 1.0), 100.0 * (pb / pa - 1.0));
}

/// Bad input to `multifrac tile`: a cell whose opposite edges are not meshed alike (the affine
/// chapter-5 cell) and a zero tile count. Expected: exit 2, the message names the file and what
/// is wrong, no mesh written.
#[test]
fn tile_refuses_a_non_periodic_cell_and_an_empty_tiling() {
    let dir = tmpdir("tile-errors");
    let out = dir.join("block.inp");
    let cell = example("meshes/rve_circle.inp");
    let o = bin().args(["tile", cell.to_str().unwrap(), "--nx", "2", "--ny", "2", "--out", out.to_str().unwrap()]).output().unwrap();
    let err = String::from_utf8_lossy(&o.stderr);
    assert_eq!(o.status.code(), Some(2), "{err}");
    assert!(err.contains("rve_circle.inp") && err.contains("has no partner"), "{err}");
    let periodic = example("meshes/rve_circle_periodic.inp");
    let o = bin().args(["tile", periodic.to_str().unwrap(), "--nx", "0", "--ny", "2", "--out", out.to_str().unwrap()]).output().unwrap();
    assert_eq!(o.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&o.stderr).contains("at least one tile"));
    assert!(!out.exists());
}
