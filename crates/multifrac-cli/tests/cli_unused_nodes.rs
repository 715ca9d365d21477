//! Meshes as users have them: nodes that no element uses (a Gmsh export keeps its geometry
//! points; a node duplication may keep the originals) are ignored with a warning, as Abaqus
//! does, instead of leaving DOFs without stiffness in the model.
mod common;
use common::{bin, tmpdir};
use std::path::{Path, PathBuf};

fn example(rel: &str) -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../../examples").join(rel)
}

/// `mesh` with `n` extra nodes no element uses, as a second `*Node` block after the first one
/// and, for half of them, before it (labels 90001…, positions on the cell's border, inside and
/// on top of existing nodes, so neither the boundary nor the periodic pairing may see them).
fn with_unused_nodes(mesh: &str, n: usize) -> String {
    let extra = |range: std::ops::Range<usize>| -> String {
        range
            .map(|k| {
                let t = k as f64 / n as f64;
                let (x, y) = match k % 4 {
                    0 => (t, 0.0),
                    1 => (1.0, t),
                    2 => (0.3 + 0.4 * t, 0.5),
                    _ => (0.4375, 1.0),
                };
                format!("{}, {x}, {y}\n", 90001 + k)
            })
            .collect()
    };
    let first_node = mesh.find("*Node").expect("a *Node block");
    let elements = mesh.find("*Element").expect("an *Element block");
    format!("{}*Node\n{}{}*Node\n{}{}", &mesh[..first_node], extra(0..n / 2), &mesh[first_node..elements], extra(n / 2..n), &mesh[elements..])
}

/// Homogenizes `rve_toml` with its mesh replaced by `mesh_path`; returns C* and stderr.
fn homogenize(dir: &Path, rve_toml: &str, mesh_key: &str, mesh_path: &Path) -> (Vec<f64>, String) {
    let text = std::fs::read_to_string(example(rve_toml)).unwrap();
    assert!(text.contains(mesh_key), "{rve_toml}: {mesh_key}");
    let cfg = dir.join(format!("rve_{}.toml", mesh_path.file_stem().unwrap().to_string_lossy()));
    std::fs::write(&cfg, text.replace(mesh_key, &format!("mesh = {:?}", mesh_path.to_str().unwrap()))).unwrap();
    let o = bin().args(["homogenize", cfg.to_str().unwrap()]).output().unwrap();
    let err = String::from_utf8_lossy(&o.stderr).into_owned();
    assert!(o.status.success(), "{}: {err}", cfg.display());
    let v: serde_json::Value = serde_json::from_slice(&o.stdout).unwrap();
    let c = v["C"].as_array().unwrap().iter().flat_map(|r| r.as_array().unwrap().iter().map(|x| x.as_f64().unwrap())).collect();
    (c, err)
}

/// Source: an unused node carries no stiffness and no load, so removing it cannot change the
/// solution (exact in exact arithmetic; the node order of the others is kept).
/// Setup: the chapter-5 circle cell (affine BC) and the main job's periodic cell with cohesive
/// elements across the border, each once as committed and once with 94 unused nodes (on the
/// border, inside, and on an existing node's position). Expected: the same C* to 1e-12
/// relative (the assembly order is the same, so differences are round-off at most), and a
/// warning that names 94 ignored nodes.
#[test]
fn unused_nodes_are_ignored_with_a_warning_and_change_nothing() {
    let dir = tmpdir("unused-nodes");
    for (rve, mesh_rel, key) in [
        ("beam_fe2/rve_circle.toml", "meshes/rve_circle.inp", "mesh = \"../meshes/rve_circle.inp\""),
        ("beam_fe2/rve_circle_periodic.toml", "meshes/rve_circle_periodic.inp", "mesh = \"../meshes/rve_circle_periodic.inp\""),
    ] {
        let clean = example(mesh_rel);
        let stem = clean.file_stem().unwrap().to_string_lossy().into_owned();
        let dirty = dir.join(format!("{stem}_unused.inp"));
        std::fs::write(&dirty, with_unused_nodes(&std::fs::read_to_string(&clean).unwrap(), 94)).unwrap();
        let (c0, _) = homogenize(&dir, rve, key, &clean);
        let (c1, warn) = homogenize(&dir, rve, key, &dirty);
        assert!(warn.contains("94 node(s) used by no element ignored") && warn.contains("90001"), "{rve}: {warn}");
        let scale = c0.iter().fold(0.0f64, |m, x| m.max(x.abs()));
        for (a, b) in c0.iter().zip(&c1) {
            assert!((a - b).abs() <= 1e-12 * scale, "{rve}: C* {c0:?} vs {c1:?}");
        }
    }
}
