//! End-to-end runs: generator → PNG → image pipeline, Case II import, export round trip,
//! specimen templates.
mod common;
use common::*;
use multifrac::mesh::Cell;
use multifrac::voigt::Plane;
use multifrac_pre::cohesive::CohesiveConfig;
use multifrac_pre::generate::*;
use multifrac_pre::mesher::MeshConfig;
use multifrac_pre::pipeline::*;
use multifrac_pre::segment::SegmentConfig;
use multifrac_pre::templates::*;

fn tmp(name: &str) -> std::path::PathBuf {
    let d = std::env::temp_dir().join(format!("multifrac-pre-{}", std::process::id()));
    std::fs::create_dir_all(&d).unwrap();
    d.join(name)
}

/// Source: issue 4 ("same seed → identical file"; "write the microstructure as a PNG so
/// the image pipeline can be run on it"). Setup: 25 circles at 0.35, gap 0.02, rendered at
/// 600 px, written twice; then segmented. Expected: identical bytes; one particle found per
/// piece of the periodic circles inside the RVE larger than the 20 px speck limit; recovered
/// fraction within 1 % of the generated one (sub-pixel boundary of a 4×4 supersampled
/// rendering).
#[test]
fn generated_png_is_reproducible_and_segments_back() {
    let g = GeneratorConfig::circles(1.0, 25, 0.35, 0.02, 17);
    let (a, b) = (tmp("a.png"), tmp("b.png"));
    write_microstructure_png(&a, &generate(&g).unwrap(), 600).unwrap();
    write_microstructure_png(&b, &generate(&g).unwrap(), 600).unwrap();
    assert_eq!(std::fs::read(&a).unwrap(), std::fs::read(&b).unwrap());
    let cfg = PrepConfig {
        source: Source::Image { path: a.clone(), segment: SegmentConfig::new(1.0, 1.0) },
        mesh: MeshConfig::new(0.05),
        cohesive: Some(CohesiveConfig::default()),
        renumber: true,
    };
    let out = run(&cfg).unwrap();
    let seg = out.segmentation.as_ref().unwrap();
    let geo = multifrac_pre::mesher::Geometry::from_microstructure(&generate(&g).unwrap(), &MeshConfig::new(0.05));
    let px_area = 1.0 / (600.0f64 * 600.0);
    let pieces = geo.particles.iter().filter(|p| multifrac_pre::geometry::signed_area(p).abs() > 20.0 * px_area).count();
    assert!(pieces > 25, "no circle crosses the border");
    assert_eq!(seg.particles_found, pieces);
    let frac = set_area(&out.mesh, "Phase2") / total_area(&out.mesh);
    assert!((frac - 0.35).abs() < 0.01 * 0.35, "fraction {frac}");
    write_segmentation_png(&tmp("seg.png"), &a, seg).unwrap();
    write_mesh_png(&tmp("mesh.png"), &out.mesh, 800).unwrap();
    let rcm = out.rcm.unwrap();
    assert!(rcm.bandwidth_after <= rcm.bandwidth_before);
}

/// Source: reference appendix A.3.2 (Case II) and the io contract (files read back
/// identically). Setup: single-circle cell meshed, `CZ` = all elements, written as .inp,
/// imported with cohesive insertion; the result written as .inp and read back.
/// Expected: interface count = number of interior edges of the original mesh (every edge of
/// the zone), adhesive ones = edges on the particle boundary; read-back mesh equals the
/// written one exactly.
#[test]
fn case2_import_and_round_trip() {
    let out =
        run(&PrepConfig { source: Source::Single { width: 1.0, fraction: 0.2, kind: SingleCell::Circle }, mesh: MeshConfig::new(0.1), cohesive: None, renumber: false }).unwrap();
    let mut m = out.mesh.clone();
    m.element_sets.insert("CZ".into(), (0..m.cells.len()).collect());
    let interior = edge_map(&m).values().filter(|t| t.len() == 2).count();
    let p = tmp("case2.inp");
    export_mesh(&p, &m, Plane::Strain).unwrap();
    let imp = run(&PrepConfig { source: Source::Import { path: p }, mesh: MeshConfig::new(0.1), cohesive: Some(CohesiveConfig::default()), renumber: true }).unwrap();
    let rep = imp.cohesive.unwrap();
    assert_eq!(rep.cohesive + rep.adhesive + rep.particle_cohesive, interior);
    assert!(rep.adhesive > 0 && rep.particle_cohesive > 0);
    let q = tmp("case2_out.inp");
    export_mesh(&q, &imp.mesh, Plane::Strain).unwrap();
    let back = multifrac::io::read_mesh(&q).unwrap().mesh;
    assert_eq!(back, imp.mesh);
}

/// Source: template definitions (this crate's docs). Setup: notched 3-point beam span 4,
/// height 1, overhang 0.5, notch 0.1 × 0.3, band 0.8, h = 0.1. Expected: conforming, area =
/// 5·1 − 0.03 (1e-12); supports are single bottom nodes at x = 0.5 and 4.5, load the top
/// node at x = 2.5; Midline ∪ Far = Beam and Midline area = 0.8 − 0.03 (band minus notch).
#[test]
fn three_point_bending_template() {
    let mut cfg = TemplateConfig::new(Specimen::ThreePointBending { span: 4.0, height: 1.0, overhang: 0.5, notch: Some(Notch { width: 0.1, depth: 0.3 }) }, 0.1);
    cfg.band_width = Some(0.8);
    let m = build_specimen(&cfg).unwrap();
    assert_conforming(&m);
    assert!((total_area(&m) - (5.0 - 0.03)).abs() < 1e-12);
    let at = |s: &str| m.node_set(s).unwrap().iter().map(|&v| m.nodes[v]).collect::<Vec<_>>();
    assert_eq!(at("SupportLeft"), vec![[0.5, 0.0]]);
    assert_eq!(at("SupportRight"), vec![[4.5, 0.0]]);
    assert_eq!(at("Load"), vec![[2.5, 1.0]]);
    assert_eq!(at("Pin"), vec![[0.5, 0.0]]);
    assert_eq!(m.element_set("Midline").unwrap().len() + m.element_set("Far").unwrap().len(), m.element_set("Beam").unwrap().len());
    assert!((set_area(&m, "Midline") - (0.8 - 0.03)).abs() < 1e-12);
    assert!(m.cells.iter().all(|c| matches!(c, Cell::Tri3(_))));
}

/// Source: template definitions. Setup: 4-point beam w = 6, h = 1, a = 0.5, b = 2; tension
/// and shear squares. Expected: conforming, exact areas; supports at x = 0.5, 5.5; load
/// points at x = 2, 4 on top; tension Load = every node at x = width; shear Supports =
/// every node at y = 0; bad `b` rejected naming `template.b`.
#[test]
fn four_point_tension_shear_templates() {
    let m = build_specimen(&TemplateConfig::new(Specimen::FourPointBending { w: 6.0, h: 1.0, a: 0.5, b: 2.0 }, 0.25)).unwrap();
    assert_conforming(&m);
    assert!((total_area(&m) - 6.0).abs() < 1e-12);
    let xs = |s: &str| m.node_set(s).unwrap().iter().map(|&v| m.nodes[v]).collect::<Vec<_>>();
    let mut sup = xs("Supports");
    sup.sort_by(|a, b| a[0].total_cmp(&b[0]));
    assert_eq!(sup, vec![[0.5, 0.0], [5.5, 0.0]]);
    let mut load = xs("Load");
    load.sort_by(|a, b| a[0].total_cmp(&b[0]));
    assert_eq!(load, vec![[2.0, 1.0], [4.0, 1.0]]);
    let t = build_specimen(&TemplateConfig::new(Specimen::Tension { width: 2.0, height: 2.0 }, 0.3)).unwrap();
    assert_conforming(&t);
    assert_eq!(t.node_set("Load").unwrap().len(), t.nodes.iter().filter(|p| p[0] == 2.0).count());
    let s = build_specimen(&TemplateConfig::new(Specimen::Shear { width: 2.0, height: 1.0 }, 0.3)).unwrap();
    assert_eq!(s.node_set("Supports").unwrap().len(), s.nodes.iter().filter(|p| p[1] == 0.0).count());
    let e = build_specimen(&TemplateConfig::new(Specimen::FourPointBending { w: 6.0, h: 1.0, a: 0.5, b: 5.5 }, 0.25)).unwrap_err();
    assert!(e.to_string().contains("template.b"), "{e}");
}

/// Source: template definitions, Delaunay variant. Setup: the notched beam of
/// `three_point_bending_template` meshed by the constrained Delaunay mesher (growth 1.3).
/// Expected: conforming, area 5 − 0.03 (1e-12: the notch is cut out exactly), the support,
/// load and pin nodes exist at their exact positions, and min angle ≥ 25° − 1e-6 (every
/// input corner is 90°, so the refinement target is reachable everywhere).
#[test]
fn three_point_bending_delaunay_template() {
    let mut cfg = TemplateConfig::new(Specimen::ThreePointBending { span: 4.0, height: 1.0, overhang: 0.5, notch: Some(Notch { width: 0.1, depth: 0.3 }) }, 0.2);
    cfg.band_width = Some(0.8);
    cfg.mesh = TemplateMesh::Delaunay { growth_rate: 1.3 };
    let m = build_specimen(&cfg).unwrap();
    assert_conforming(&m);
    assert!((total_area(&m) - (5.0 - 0.03)).abs() < 1e-12);
    let at = |s: &str| m.node_set(s).unwrap().iter().map(|&v| m.nodes[v]).collect::<Vec<_>>();
    assert_eq!(at("SupportLeft"), vec![[0.5, 0.0]]);
    assert_eq!(at("SupportRight"), vec![[4.5, 0.0]]);
    assert_eq!(at("Load"), vec![[2.5, 1.0]]);
    assert!(multifrac_pre::mesher::mesh_stats(&m).min_angle_deg >= 25.0 - 1e-6);
    assert!(!m.element_set("Midline").unwrap().is_empty());
}
