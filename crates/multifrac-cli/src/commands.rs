//! The subcommands.
use crate::config::{parse_boundary_condition, read_rve_file, BOUNDARY_CONDITIONS};
use crate::input::{BadInput, Source};
use crate::output::out;
use crate::run_config::build_run;
use anyhow::{Context, Result};
use multifrac::bifurcation::{det_q_curve, det_q_minimum};
use multifrac::homogenize::{isotropic_projection, BoundaryCondition, TangentMethod};
use multifrac::io::layout;
use multifrac::multiscale::TangentForm;
use multifrac::simulation::Status;
use multifrac::voigt::{isotropic_moduli, Plane, Strain, Tangent};
use std::path::{Path, PathBuf};
use std::process::ExitCode;

/// Default results directory: `results/<config stem>/`.
/// Default results directory `results/<config's folder>/<config stem>/`: configs of the same
/// name in different folders (the examples have three `beam.toml`) get their own.
fn default_out(config: &Path) -> PathBuf {
    let stem = config.file_stem().unwrap_or_default();
    let folder = std::path::absolute(config).ok().and_then(|p| p.parent().and_then(|d| d.file_name()).map(|n| n.to_owned()));
    match folder {
        Some(f) => PathBuf::from("results").join(f).join(stem),
        None => PathBuf::from("results").join(stem),
    }
}

/// Makes `out` ready for a fresh run of `config`: a directory without results is used as is; the
/// results of an earlier run of the same config (its `config.toml` copy is byte-identical) are
/// cleared, so no file of a longer earlier run survives; the results of another run are refused
/// (exit 2) unless `force` clears them. Only files a run writes are removed.
fn prepare_out_dir(out: &Path, config: &Path, force: bool) -> Result<()> {
    let entries: Vec<std::fs::DirEntry> = match std::fs::read_dir(out) {
        Ok(rd) => rd.collect::<std::io::Result<_>>().with_context(|| format!("cannot list {}", out.display()))?,
        Err(e) if e.kind() == std::io::ErrorKind::NotFound => return Ok(()),
        Err(e) => return Err(anyhow::anyhow!("cannot list {}: {e}", out.display())),
    };
    let ours: Vec<PathBuf> = entries.iter().filter(|e| layout::is_run_output(&e.file_name().to_string_lossy())).map(|e| e.path()).collect();
    if ours.is_empty() {
        return Ok(());
    }
    let same_config = match (std::fs::read(out.join(layout::CONFIG_COPY)), std::fs::read(config)) {
        (Ok(a), Ok(b)) => a == b,
        _ => false,
    };
    if !same_config && !force {
        let what = if out.join(layout::CONFIG_COPY).exists() { format!("its config.toml differs from {}", config.display()) } else { "it has no config.toml".into() };
        return Err(BadInput(format!(
            "{}: holds the results of another run ({what}); use --force to clear them, --resume to continue that run, or --out for another directory",
            out.display()
        ))
        .into());
    }
    for path in ours {
        let removed = if path.is_dir() { std::fs::remove_dir_all(&path) } else { std::fs::remove_file(&path) };
        removed.with_context(|| format!("cannot clear {}", path.display()))?;
    }
    Ok(())
}

pub fn run(config: &Path, out: Option<PathBuf>, threads: Option<usize>, no_plots: bool, resume: bool, force: bool) -> Result<ExitCode> {
    if let Some(n) = threads {
        if n == 0 {
            return Err(BadInput("--threads: expected at least 1".into()).into());
        }
        rayon::ThreadPoolBuilder::new().num_threads(n).build_global().ok();
    }
    // RVEs run in parallel; each sparse factorization stays sequential inside.
    multifrac::solver::sequential_factorizations();
    // Under `mpirun -n P` (P > 1) ranks 1..P only solve their RVEs; rank 0 runs the model.
    #[cfg(feature = "mpi")]
    let cluster = crate::mpi_pool::Cluster::from_env();
    #[cfg(feature = "mpi")]
    if let Some(c) = cluster.as_ref().filter(|c| !c.is_root()) {
        return c.serve(config);
    }
    let out = out.unwrap_or_else(|| default_out(config));
    if resume && force {
        return Err(BadInput("--resume continues the run in the directory, --force clears it: give one of them".into()).into());
    }
    if !resume {
        prepare_out_dir(&out, config, force)?;
    }
    std::fs::create_dir_all(&out).with_context(|| format!("cannot create {}", out.display()))?;
    eprintln!("multifrac: reading {}", config.display());
    if resume && !out.join(layout::CHECKPOINT).exists() {
        return Err(BadInput(format!("--resume: {} has no checkpoint.bin (add [checkpoint] every_steps = N to the config)", out.display())).into());
    }
    #[cfg(feature = "mpi")]
    let mut plan = crate::run_config::build_run_with(config, &out, resume, |spec| match &cluster {
        Some(c) => c.pool(spec),
        None => spec.in_process(),
    })?;
    #[cfg(not(feature = "mpi"))]
    let mut plan = build_run(config, &out, resume)?;
    if !resume {
        std::fs::copy(config, out.join(layout::CONFIG_COPY)).ok();
    }
    check_supported(config, &plan.simulation)?;
    let sim = &mut plan.simulation;
    eprintln!(
        "multifrac: {} analysis, {} DOFs, {} linked RVE points, {} steps → {}",
        plan.kind,
        sim.model.num_dofs(),
        sim.pool.as_ref().map_or(0, |p| p.infos().len()),
        sim.settings.steps,
        out.display()
    );
    let bar = indicatif::ProgressBar::new(sim.settings.steps as u64);
    bar.set_style(indicatif::ProgressStyle::with_template("{elapsed_precise} [{bar:30}] step {pos}/{len} {msg}").expect("valid template").progress_chars("=> "));
    let result = sim.run(&mut |p| {
        let msg = format!("t={:.4} it={} cut={} load={:.4e} RVEs={} eliminated={}", p.time, p.info.iterations, p.info.cutbacks, p.load, p.rves, p.eliminated_total);
        if bar.is_hidden() {
            // Not a terminal (CI logs, batch jobs): one plain line per step.
            eprintln!("step {}/{} {msg}", p.step, p.steps);
        }
        bar.set_position(p.step as u64);
        bar.set_message(msg);
    });
    let summary = match result {
        Ok(s) => s,
        // A checkpoint of other inputs is the user's to fix, like any bad input.
        Err(multifrac::simulation::RunError::Checkpoint(e)) => return Err(BadInput(e.to_string()).into()),
        Err(e) => return Err(e.into()),
    };
    bar.finish();
    for m in &summary.messages {
        eprintln!("multifrac: {m}");
    }
    eprintln!(
        "multifrac: {} after {} steps in {:.1} s; peak load {:.5e}; {} eliminated",
        summary.status.as_str(),
        summary.steps_completed,
        summary.wall_seconds,
        summary.peak_load,
        summary.eliminated.len()
    );
    if !no_plots {
        draw(&out);
    }
    Ok(if summary.status == Status::NotConverged { ExitCode::from(1) } else { ExitCode::SUCCESS })
}

/// Every body of the (global) model must be held against rigid motion by the `[[bc]]` entries
/// (multifrac::supports): an unsupported body makes the tangent singular, and a solver may then
/// return a meaningless answer (zero load) instead of failing.
fn check_supported(config: &Path, sim: &multifrac::simulation::Simulation) -> Result<(), BadInput> {
    let fixed: Vec<(usize, usize)> = sim.dirichlet.iter().flat_map(|d| d.nodes.iter().map(move |&n| (n, d.component))).collect();
    multifrac::supports::check_supports(&sim.model.mesh, &fixed).map_err(|e| BadInput(format!("{}: [[bc]]: {e}", config.display())))
}

pub fn check(config: &Path) -> Result<ExitCode> {
    let tmp = std::env::temp_dir().join(format!("multifrac-check-{}", std::process::id()));
    let plan = build_run(config, &tmp, false)?;
    let sim = &plan.simulation;
    check_supported(config, sim)?;
    out!(
        "{}: OK ({} analysis, {} nodes, {} elements, {} DOFs, {} linked RVE points, {} boundary conditions)",
        config.display(),
        plan.kind,
        sim.model.mesh.num_nodes(),
        sim.model.mesh.num_cells(),
        sim.model.num_dofs(),
        sim.pool.as_ref().map_or(0, |p| p.infos().len()),
        sim.dirichlet.len()
    );
    Ok(ExitCode::SUCCESS)
}

pub fn homogenize(rve: &Path, tangent: &str, bc: Option<&str>, dt: f64) -> Result<ExitCode> {
    if !(dt > 0.0 && dt.is_finite()) {
        return Err(BadInput(format!("--dt {dt}: expected a finite time step > 0")).into());
    }
    let (method, form) = match tangent {
        "condensation" => (TangentMethod::Condensation, TangentForm::Anisotropic),
        "probing" => (TangentMethod::Probing { size: TangentMethod::DEFAULT_PROBE }, TangentForm::Anisotropic),
        "isotropic" => (TangentMethod::Condensation, TangentForm::Isotropic),
        other => return Err(BadInput(format!("--tangent {other}: expected condensation, probing or isotropic")).into()),
    };
    let bc = bc.map(|b| parse_boundary_condition(b).ok_or_else(|| BadInput(format!("--bc {b}: expected {}", BOUNDARY_CONDITIONS.replace('"', ""))))).transpose()?;
    let mut def = read_rve_file(rve)?;
    if let Some(bc) = bc {
        def = def.with_boundary_condition(bc).map_err(|e| BadInput(format!("{}: --bc: {e}", rve.display())))?;
    }
    let solve_failed = |e: multifrac::solver::SolverError| anyhow::anyhow!("{}: RVE solve failed: {e}", rve.display());
    // Uniform traction standalone is stress-driven: C* = (dε̄/dσ̄)⁻¹ from unit stresses.
    let c = if def.boundary_condition() == BoundaryCondition::Traction {
        if method != TangentMethod::Condensation {
            return Err(BadInput(format!(
                "--tangent {tangent}: with bc = traction C* is the inverse of the stress-driven compliance (three unit-stress solves); probing applies to the strain-driven BCs"
            ))
            .into());
        }
        let mut r = def.stress_driven().map_err(|e| BadInput(format!("{}: {e}", rve.display())))?;
        r.solve(&multifrac::voigt::Stress::zeros(), dt).map_err(solve_failed)?;
        r.tangent().map_err(solve_failed)?
    } else {
        let mut r = def.instantiate();
        r.set_tangent_method(method);
        r.evaluate(&Strain::zeros(), dt).map_err(solve_failed)?.tangent
    };
    // The isotropic fit (eqs. 4.10–4.13): moduli, and E*, ν* for the plane idealization.
    let isotropic = (form == TangentForm::Isotropic).then(|| {
        let (k, mu) = isotropic_moduli(&c);
        let (_, e, nu) = isotropic_projection(&c, def.plane);
        serde_json::json!({ "bulk": k, "shear": mu, "E": e, "nu": nu })
    });
    let c = form.deliver(&c);
    let fractions: serde_json::Map<String, serde_json::Value> = def.volume_fractions().into_iter().map(|(k, v)| (k, v.into())).collect();
    let json = serde_json::json!({
        "C": (0..3).map(|i| (0..3).map(|j| c[(i, j)]).collect::<Vec<_>>()).collect::<Vec<_>>(),
        "area": def.area(),
        "volume_fractions": fractions,
        "plane": if def.plane == Plane::Strain { "strain" } else { "stress" },
        "tangent": if def.boundary_condition() == BoundaryCondition::Traction { "inverse_compliance" } else { tangent },
        "bc": def.boundary_condition().name(),
        "dt": dt,
        "isotropic": isotropic,
        "border_cohesive": def.border_cohesive().map(|b| serde_json::json!({ "seams": b.cells.len(), "ghost_nodes": b.ghosts.len(), "anchor_node": def.mesh.node_labels[b.anchor] })),
    });
    out!("{}", serde_json::to_string_pretty(&json)?);
    Ok(ExitCode::SUCCESS)
}

pub fn bifurcation(path: &Path, step_deg: f64) -> Result<ExitCode> {
    let src = Source::read(path)?;
    let v: serde_json::Value = serde_json::from_str(&src.text).map_err(|e| BadInput(format!("{}:{}: {e}", src.path, e.line())))?;
    let rows = v.get("C").and_then(|c| c.as_array()).ok_or_else(|| BadInput(format!("{}: expected a JSON object with key \"C\" (3×3 array)", src.path)))?;
    let mut c = Tangent::zeros();
    if rows.len() != 3 {
        return Err(BadInput(format!("{}: \"C\" has {} rows: expected 3", src.path, rows.len())).into());
    }
    for (i, row) in rows.iter().enumerate() {
        let r = row.as_array().filter(|r| r.len() == 3).ok_or_else(|| BadInput(format!("{}: \"C\" row {}: expected 3 numbers", src.path, i + 1)))?;
        for (j, x) in r.iter().enumerate() {
            c[(i, j)] = x.as_f64().ok_or_else(|| BadInput(format!("{}: \"C\"[{}][{}]: expected a number", src.path, i + 1, j + 1)))?;
        }
    }
    let min = det_q_minimum(&c).map_err(|e| BadInput(format!("{}: {e}", src.path)))?;
    let curve = det_q_curve(&c, step_deg).map_err(|e| BadInput(format!("--step-deg: {e}")))?;
    let json = serde_json::json!({
        "det_min": min.det_min,
        "theta_min_deg": min.theta_min_deg(),
        "normal": min.normal,
        "band_angle_deg": min.band_angle_deg(),
        "curve": curve.iter().map(|(t, d)| [*t, *d]).collect::<Vec<_>>(),
    });
    out!("{}", serde_json::to_string_pretty(&json)?);
    Ok(ExitCode::SUCCESS)
}

pub fn convert(input: &Path, output: &Path, plane: &str) -> Result<ExitCode> {
    let plane = Plane::from_name(plane).ok_or_else(|| BadInput(format!("--plane {plane}: expected strain or stress")))?;
    let mf = multifrac::io::read_mesh(input).map_err(|e| BadInput(e.to_string()))?;
    for w in &mf.warnings {
        eprintln!("warning: {w}");
    }
    let plane = mf.plane.unwrap_or(plane);
    multifrac::io::write_mesh(output, &mf.mesh, plane).map_err(|e| anyhow::anyhow!("{e}"))?;
    eprintln!("{} → {} ({} nodes, {} elements)", input.display(), output.display(), mf.mesh.num_nodes(), mf.mesh.num_cells());
    Ok(ExitCode::SUCCESS)
}

/// `multifrac tile`: the `nx × ny` tiling of a periodic cell (multifrac::tiling).
pub fn tile(cell: &Path, nx: usize, ny: usize, output: &Path, plane: &str) -> Result<ExitCode> {
    let plane = Plane::from_name(plane).ok_or_else(|| BadInput(format!("--plane {plane}: expected strain or stress")))?;
    let mf = multifrac::io::read_mesh(cell).map_err(|e| BadInput(e.to_string()))?;
    for w in &mf.warnings {
        eprintln!("warning: {w}");
    }
    let block = multifrac::tiling::tile_periodic_cell(&mf.mesh, nx, ny).map_err(|e| BadInput(format!("{}: {e}", cell.display())))?;
    multifrac::io::write_mesh(output, &block, mf.plane.unwrap_or(plane)).map_err(|e| anyhow::anyhow!("{e}"))?;
    let seams = block.element_set(multifrac::seams::SEAM_SET).map_or(0, |s| s.len());
    eprintln!("{} tiled {nx} × {ny} → {} ({} nodes, {} elements, {seams} cohesive elements between tiles)", cell.display(), output.display(), block.num_nodes(), block.num_cells());
    Ok(ExitCode::SUCCESS)
}

/// Draws figures and report.html; a plotting failure is reported but does not fail the run.
fn draw(dir: &Path) {
    match multifrac_plot::plot_results_dir(dir) {
        Ok(r) => eprintln!("multifrac: {} figures, report {}", r.figures.len(), r.report.display()),
        Err(e) => eprintln!("multifrac: figures not drawn: {e}"),
    }
}

pub fn plot(dir: &Path) -> Result<ExitCode> {
    if !dir.is_dir() {
        return Err(BadInput(format!("{}: not a results directory", dir.display())).into());
    }
    let r = multifrac_plot::plot_results_dir(dir).map_err(|e| anyhow::anyhow!("{e}"))?;
    for n in &r.notes {
        eprintln!("note: {n}");
    }
    out!("{}", r.report.display());
    Ok(ExitCode::SUCCESS)
}
