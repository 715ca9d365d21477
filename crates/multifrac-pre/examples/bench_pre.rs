//! Preprocessor benchmark (issue 4 targets: each < 5 s).
//! Run: `cargo run --release -p multifrac-pre --example bench_pre`
//! 1. a 1024 × 1024 image with ~200 particles → mesh with cohesive elements;
//! 2. a generated 0.55-fraction RVE with 100 fibres → mesh with cohesive elements;
//!    each plain and with `periodic = true` (the cost of matching opposite edges).
use multifrac_pre::cohesive::CohesiveConfig;
use multifrac_pre::figure::render_microstructure;
use multifrac_pre::generate::{generate, GeneratorConfig, Orientation, Shape};
use multifrac_pre::mesher::MeshConfig;
use multifrac_pre::pipeline::{run, PrepConfig, Source};
use multifrac_pre::segment::SegmentConfig;
use std::time::Instant;

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let dir = std::env::temp_dir().join("multifrac-bench-pre");
    std::fs::create_dir_all(&dir)?;
    // 1. Image: 200 random ellipses at fraction 0.4, rendered at 1024 px.
    let m = generate(&GeneratorConfig {
        width: 1.0,
        height: 1.0,
        count: 200,
        target_fraction: 0.4,
        radius_spread: 0.4,
        shape: Shape::Ellipse { aspect: 1.6, orientation: Orientation::Random },
        min_gap: 0.004,
        border_gap: 0.0,
        seed: 1,
    })?;
    let png = dir.join("bench_image.png");
    render_microstructure(&m, 1024).save(&png)?;
    for periodic in [false, true] {
        let mesh = MeshConfig { periodic, ..MeshConfig::new(0.03) };
        let image = Source::Image { path: png.clone(), segment: SegmentConfig::new(1.0, 1.0) };
        timed(&format!("image 1024x1024 (periodic = {periodic})"), PrepConfig { source: image, mesh: mesh.clone(), cohesive: Some(CohesiveConfig::default()), renumber: true })?;
        // 2. Generated fibre RVE.
        let fibres = Source::Generate(GeneratorConfig::circles(1.0, 100, 0.55, 0.005, 7));
        timed(&format!("generated 0.55 RVE, 100 fibres (periodic = {periodic})"), PrepConfig { source: fibres, mesh, cohesive: Some(CohesiveConfig::default()), renumber: true })?;
    }
    Ok(())
}

/// Runs one preprocessor job and prints its wall time and mesh figures.
fn timed(label: &str, cfg: PrepConfig) -> Result<(), Box<dyn std::error::Error>> {
    let t = Instant::now();
    let out = run(&cfg)?;
    let dt = t.elapsed().as_secs_f64();
    let c = out.cohesive.ok_or("no cohesive report")?;
    println!(
        "{label}, {} particles: {:.3} s ({} nodes, {} triangles, {} cohesive, {} adhesive, angle min {:.2}° mean per-triangle min {:.2}°, size min {:.4}, neighbour size ratio max {:.3} mean {:.3}, bandwidth {:?})",
        out.segmentation.as_ref().map_or(out.microstructure.as_ref().map_or(0, |m| m.particles.len()), |s| s.particles_found),
        dt,
        out.mesh.nodes.len(),
        out.stats.num_triangles,
        c.cohesive,
        c.adhesive,
        out.stats.min_angle_deg,
        out.stats.mean_min_angle_deg,
        out.stats.min_size,
        out.stats.max_neighbour_ratio,
        out.stats.mean_neighbour_ratio,
        out.rcm.map(|r| (r.bandwidth_before, r.bandwidth_after)),
    );
    Ok(())
}
