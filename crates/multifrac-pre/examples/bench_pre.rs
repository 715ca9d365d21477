//! Preprocessor benchmark (issue 4 targets: each < 5 s).
//! Run: `cargo run --release -p multifrac-pre --example bench_pre`
//! 1. a 1024 × 1024 image with ~200 particles → mesh with cohesive elements;
//! 2. a generated 0.55-fraction RVE with 100 fibres → mesh with cohesive elements.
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
    let t = Instant::now();
    let out = run(&PrepConfig {
        source: Source::Image { path: png, segment: SegmentConfig::new(1.0, 1.0) },
        mesh: MeshConfig::new(0.03),
        cohesive: Some(CohesiveConfig::default()),
        renumber: true,
    })?;
    let dt = t.elapsed().as_secs_f64();
    let c = out.cohesive.ok_or("no cohesive report")?;
    println!(
        "image 1024x1024, {} particles: {:.3} s ({} nodes, {} triangles, {} cohesive, {} adhesive, angle min {:.2}° mean per-triangle min {:.2}°, neighbour size ratio max {:.3} mean {:.3}, bandwidth {:?})",
        out.segmentation.as_ref().map_or(0, |s| s.particles_found),
        dt,
        out.mesh.nodes.len(),
        out.stats.num_triangles,
        c.cohesive,
        c.adhesive,
        out.stats.min_angle_deg,
        out.stats.mean_min_angle_deg,
        out.stats.max_neighbour_ratio,
        out.stats.mean_neighbour_ratio,
        out.rcm.map(|r| (r.bandwidth_before, r.bandwidth_after)),
    );
    // 2. Generated fibre RVE.
    let t = Instant::now();
    let out = run(&PrepConfig {
        source: Source::Generate(GeneratorConfig::circles(1.0, 100, 0.55, 0.005, 7)),
        mesh: MeshConfig::new(0.03),
        cohesive: Some(CohesiveConfig::default()),
        renumber: true,
    })?;
    let dt = t.elapsed().as_secs_f64();
    let c = out.cohesive.ok_or("no cohesive report")?;
    println!(
        "generated 0.55 RVE, 100 fibres: {:.3} s ({} nodes, {} triangles, {} cohesive, {} adhesive, angle min {:.2}° mean per-triangle min {:.2}°, neighbour size ratio max {:.3} mean {:.3}, bandwidth {:?})",
        dt,
        out.mesh.nodes.len(),
        out.stats.num_triangles,
        c.cohesive,
        c.adhesive,
        out.stats.min_angle_deg,
        out.stats.mean_min_angle_deg,
        out.stats.max_neighbour_ratio,
        out.stats.mean_neighbour_ratio,
        out.rcm.map(|r| (r.bandwidth_before, r.bandwidth_after)),
    );
    Ok(())
}
