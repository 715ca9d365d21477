//! Periodic meshes (`mesh.periodic = true`): opposite RVE edges get nodes at the same
//! positions, so the solver's periodic boundary conditions (`multifrac::periodic`) can tie them.
//!
//! Source: the pairing contract of `multifrac::periodic::periodic_ties` (Left/Right nodes at the
//! same heights, Bottom/Top at the same abscissae, to 1e-9 of the RVE size) — the same function
//! the solver uses, so these tests check the guarantee against the consumer, not against the
//! mesher's own bookkeeping.
mod common;
use common::*;
use multifrac::mesh::Mesh;
use multifrac::periodic::periodic_ties;
use multifrac_pre::cohesive::CohesiveConfig;
use multifrac_pre::generate::*;
use multifrac_pre::mesher::{mesh_stats, MeshConfig, PARTICLE_SET};
use multifrac_pre::pipeline::*;
use multifrac_pre::segment::SegmentConfig;

fn tmp(name: &str) -> std::path::PathBuf {
    let d = std::env::temp_dir().join(format!("multifrac-pre-periodic-{}", std::process::id()));
    std::fs::create_dir_all(&d).unwrap();
    d.join(name)
}

fn ties(mesh: &Mesh, side: f64) -> Result<(), String> {
    periodic_ties(mesh, [0.0, 0.0], [side, side], [0.5 * side, 0.5 * side]).map(|_| ()).map_err(|e| e.to_string())
}

/// Nodes of the particle phase on the Left edge (x = 0): > 0 means a particle crosses it.
fn particle_nodes_on_left(mesh: &Mesh) -> usize {
    let mut nodes: Vec<usize> = mesh.element_sets[PARTICLE_SET].iter().flat_map(|&c| mesh.cells[c].nodes().to_vec()).filter(|&n| mesh.nodes[n][0] == 0.0).collect();
    nodes.sort_unstable();
    nodes.dedup();
    nodes.len()
}

fn fibres() -> GeneratorConfig {
    GeneratorConfig::circles(1.0, 12, 0.5, 0.01, 3)
}

fn prep(source: Source, periodic: bool) -> PrepConfig {
    PrepConfig { source, mesh: MeshConfig { periodic, ..MeshConfig::new(0.06) }, cohesive: Some(CohesiveConfig::default()), renumber: true }
}

/// Setup: 12 circles at 0.5 (gap 0.01, periodic packing, so some cross the border and their
/// images enter on the opposite edge), meshed at 0.06 with cohesive elements on every matrix
/// edge. Expected: with `periodic = true` the final mesh (cohesive duplicates included) is
/// accepted by `periodic_ties`, every particle crossing found its image's (0 unpaired: the
/// geometry is exactly periodic), particles do cross the Left edge (the case is not trivial),
/// and the 25° minimum angle still holds; without it the same geometry gives a mesh that
/// `periodic_ties` rejects (so this test can tell the two apart).
#[test]
fn generated_microstructure_meshes_periodic() {
    let out = run(&prep(Source::Generate(fibres()), true)).unwrap();
    ties(&out.mesh, 1.0).unwrap();
    assert!(particle_nodes_on_left(&out.mesh) > 0, "no particle crosses the Left edge");
    let c = out.stats.conditioning;
    assert_eq!(c.border_vertices_unpaired, 0, "{c:?}");
    assert!(out.stats.min_angle_deg >= 25.0 - 1e-6, "min angle {}", out.stats.min_angle_deg);
    assert!(out.cohesive.unwrap().cohesive > 0);
    assert_conforming(&merge_coincident(&out.mesh));

    let plain = run(&prep(Source::Generate(fibres()), false)).unwrap();
    let e = ties(&plain.mesh, 1.0).unwrap_err();
    assert!(e.contains("partner"), "{e}");
}

/// Setup: the same microstructure rendered to a 500 px PNG and read back by the image
/// pipeline (Case I), whose traced outlines meet the two edges at slightly different, pixel-
/// rounded positions. Expected: `periodic_ties` accepts the mesh, no crossing is left without a
/// partner, at least one crossing was moved onto its image's, and the particle area fraction
/// stays within 1 % of the generated 0.5 (moving a crossing by under a quarter segment changes
/// the area by far less; 1 % is the pixel tracing's own error, as in the pipeline tests).
#[test]
fn image_of_a_periodic_microstructure_meshes_periodic() {
    let png = tmp("fibres.png");
    write_microstructure_png(&png, &generate(&fibres()).unwrap(), 500).unwrap();
    let out = run(&prep(Source::Image { path: png, segment: SegmentConfig::new(1.0, 1.0) }, true)).unwrap();
    ties(&out.mesh, 1.0).unwrap();
    let c = out.stats.conditioning;
    assert_eq!(c.border_vertices_unpaired, 0, "{c:?}");
    assert!(c.border_vertices_paired > 0, "pixel rounding should have moved some crossing: {c:?}");
    let frac = set_area(&out.mesh, PARTICLE_SET) / total_area(&out.mesh);
    assert!((frac - 0.5).abs() < 0.01 * 0.5, "fraction {frac}");
}

/// Setup: one particle that crosses only the Left edge (a disc centred on it, clipped), which
/// no periodic image matches on the Right edge. Expected: the mesh is still accepted by
/// `periodic_ties` (the Right edge gets matrix nodes at the crossing heights) and the two
/// crossings are reported as unpaired, so the user learns the microstructure is not periodic.
#[test]
fn non_periodic_geometry_still_gets_matching_nodes_and_is_reported() {
    use multifrac_pre::geometry::{clip_to_rect, Rect};
    use multifrac_pre::mesher::{mesh_geometry, Geometry};
    let r = Rect::new(1.0, 1.0);
    let disc: Vec<[f64; 2]> = (0..48).map(|k| 2.0 * std::f64::consts::PI * k as f64 / 48.0).map(|t| [0.2 * t.cos(), 0.5 + 0.2 * t.sin()]).collect();
    let geo = Geometry { rect: r, particles: vec![clip_to_rect(&disc, &r)] };
    let (mesh, stats) = mesh_geometry(&geo, &MeshConfig { periodic: true, ..MeshConfig::new(0.1) }).unwrap();
    ties(&mesh, 1.0).unwrap();
    assert_eq!(stats.conditioning.border_vertices_unpaired, 2, "{:?}", stats.conditioning);
    assert!(mesh_stats(&mesh).min_angle_deg >= 25.0 - 1e-6);
}
