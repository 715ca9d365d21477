//! The subcommands: flags in, the [`crate::api`] call, output printed. Exit codes come from
//! [`crate::api::exit_code`].
use crate::api::{self, Error, HomogenizeOptions, Result, Run, RunOptions, TangentChoice};
use crate::choices::{BcChoice, PlaneChoice};
use crate::input::{BadInput, Source};
use crate::output::out;
use multifrac::bifurcation::{det_q_curve, det_q_minimum};
use multifrac::voigt::Tangent;
use std::path::{Path, PathBuf};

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

/// `multifrac run`: validates the config, then runs it with a progress bar and draws the figures.
pub fn run(config: &Path, out: Option<PathBuf>, threads: Option<usize>, no_plots: bool, resume: bool, force: bool) -> Result<()> {
    if let Some(n) = threads {
        if n == 0 {
            return Err(BadInput::flag("--threads", "expected at least 1").into());
        }
        rayon::ThreadPoolBuilder::new().num_threads(n).build_global().ok();
    }
    // Under `mpirun -n P` (P > 1) ranks 1..P only solve their RVEs; rank 0 runs the model.
    #[cfg(feature = "mpi")]
    let cluster = crate::mpi_pool::Cluster::from_env();
    #[cfg(feature = "mpi")]
    if let Some(c) = cluster.as_ref().filter(|c| !c.is_root()) {
        // A worker's RVEs run in parallel, as in [`Run::execute`].
        multifrac::solver::sequential_factorizations();
        return c.serve(config).map(|_| ()).map_err(crate::api::Error::Worker);
    }
    #[cfg(feature = "mpi")]
    let rebalance_every = match &cluster {
        Some(_) => crate::mpi_pool::rebalance_every()?,
        None => 0,
    };
    let options = RunOptions { out: out.unwrap_or_else(|| default_out(config)), resume, force };
    eprintln!("multifrac: reading {}", config.display());
    let run = Run::from_path(config)?;
    let spec = run.spec();
    if let Some(w) = too_many_files(config, &spec) {
        eprintln!("{w}");
    }
    eprintln!("multifrac: {} analysis, {} DOFs, {} linked RVE points, {} steps → {}", spec.kind, spec.dofs, spec.linked_points, spec.steps, options.out.display());
    let bar = indicatif::ProgressBar::new(spec.steps as u64);
    // The ETA assumes the remaining steps cost what the done ones did on average (under arc
    // length or adaptive steps `steps` is the most the run may take: an upper bound).
    bar.set_style(indicatif::ProgressStyle::with_template("{elapsed_precise} [{bar:30}] step {pos}/{len} ETA {eta} {msg}").expect("valid template").progress_chars("=> "));
    let started = std::time::Instant::now();
    let mut progress = |p: &multifrac::simulation::Progress| {
        let msg = format!("t={:.4} it={} cut={} load={:.4e} RVEs={} eliminated={}", p.time, p.info.iterations, p.info.cutbacks, p.load, p.rves, p.eliminated_total);
        if bar.is_hidden() {
            // Not a terminal (CI logs, batch jobs): one plain line per step, with the ETA.
            eprintln!("step {}/{} {msg} {}", p.step, p.steps, eta(started.elapsed().as_secs_f64(), p.step, p.steps));
        }
        bar.set_position(p.step as u64);
        bar.set_message(msg);
    };
    #[cfg(feature = "mpi")]
    let result = run.execute_with(
        &options,
        |spec| match &cluster {
            Some(c) => c.pool(spec, rebalance_every).map_err(|e| multifrac::solver::PoolError::Distributed(Box::new(e))),
            None => spec.in_process(),
        },
        &mut progress,
    );
    #[cfg(not(feature = "mpi"))]
    let result = run.execute(&options, &mut progress);
    // A run that did not converge keeps its results: report and draw them, then fail.
    let (summary, failed) = match result {
        Ok(s) => (s, None),
        Err(Error::NotConverged { dir, summary }) => (*summary.clone(), Some(Error::NotConverged { dir, summary })),
        Err(e) => return Err(e),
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
        draw(&options.out);
    }
    failed.map_or(Ok(()), Err)
}

/// The warning for a run that writes more than [`api::MAX_VTU_FILES`] VTU files.
fn too_many_files(config: &Path, spec: &api::RunSpec) -> Option<String> {
    (spec.vtu_files > api::MAX_VTU_FILES).then(|| {
        format!(
            "warning: {}: `analysis.steps` = {} with `output.vtk_every` writes up to {} VTU files (more than {}): raise [output] vtk_every, or lower steps",
            config.display(),
            spec.steps,
            spec.vtu_files,
            api::MAX_VTU_FILES
        )
    })
}

/// `elapsed=12s ETA 1m30s`: the time left if the `steps − step` remaining steps take the mean
/// time of the `step` done ones (empty before the first step).
pub(crate) fn eta(elapsed: f64, step: usize, steps: usize) -> String {
    if step == 0 || !elapsed.is_finite() {
        return String::new();
    }
    let left = elapsed / step as f64 * steps.saturating_sub(step) as f64;
    format!("elapsed={} ETA {}", duration(elapsed), duration(left))
}

/// Seconds as `45s`, `3m05s` or `2h07m`.
fn duration(s: f64) -> String {
    let s = s.max(0.0).round() as u64;
    match s {
        0..=59 => format!("{s}s"),
        60..=3599 => format!("{}m{:02}s", s / 60, s % 60),
        _ => format!("{}h{:02}m", s / 3600, s % 3600 / 60),
    }
}

/// `multifrac check`: validates a run config and its meshes, solving nothing.
pub fn check(config: &Path) -> Result<()> {
    let spec = Run::from_path(config)?.spec();
    if let Some(w) = too_many_files(config, &spec) {
        eprintln!("{w}");
    }
    out!(
        "{}: OK ({} analysis, {} nodes, {} elements, {} DOFs, {} linked RVE points, {} boundary conditions)",
        config.display(),
        spec.kind,
        spec.nodes,
        spec.elements,
        spec.dofs,
        spec.linked_points,
        spec.boundary_conditions
    )?;
    Ok(())
}

/// `multifrac homogenize`: prints the virgin C* as JSON.
pub fn homogenize(rve: &Path, tangent: TangentChoice, bc: Option<BcChoice>, dt: f64) -> Result<()> {
    let h = api::homogenize(rve, &HomogenizeOptions { tangent, bc: bc.map(Into::into), dt })?;
    out!("{:#}", h.to_json())?;
    Ok(())
}

/// `multifrac drive`: the CSV to `out` or to standard output.
pub fn drive(config: &Path, out: Option<PathBuf>) -> Result<()> {
    if let Some(p) = &out {
        api::check_output_file("--out", p)?;
    }
    let csv = api::drive(config)?;
    match out {
        Some(p) => std::fs::write(&p, csv).map_err(|source| Error::Io { path: p, source })?,
        None => crate::output::write_str(&csv)?,
    }
    Ok(())
}

pub use crate::compare::compare;

/// `multifrac mesh`.
pub fn mesh(config: &Path, out: Option<PathBuf>, max_nodes: Option<u64>) -> Result<()> {
    api::mesh_with_limit(config, out.as_deref(), max_nodes)
}

/// `multifrac bifurcation`: the acoustic tensor analysis of a tangent given as JSON.
pub fn bifurcation(path: &Path, step_deg: f64) -> Result<()> {
    let src = Source::read(path)?;
    let v: serde_json::Value = serde_json::from_str(&src.text).map_err(|e| BadInput::at_line(&src.path, e.line(), e))?;
    let rows = v.get("C").and_then(|c| c.as_array()).ok_or_else(|| BadInput::in_file(&src.path, "expected a JSON object with key \"C\" (3×3 array)"))?;
    let mut c = Tangent::zeros();
    if rows.len() != 3 {
        return Err(BadInput::in_file(&src.path, format!("\"C\" has {} rows: expected 3", rows.len())).into());
    }
    for (i, row) in rows.iter().enumerate() {
        let r = row.as_array().filter(|r| r.len() == 3).ok_or_else(|| BadInput::in_file(&src.path, format!("\"C\" row {}: expected 3 numbers", i + 1)))?;
        for (j, x) in r.iter().enumerate() {
            c[(i, j)] = x.as_f64().ok_or_else(|| BadInput::in_file(&src.path, format!("\"C\"[{}][{}]: expected a number", i + 1, j + 1)))?;
        }
    }
    let min = det_q_minimum(&c).map_err(|e| BadInput::in_file(&src.path, e))?;
    let curve = det_q_curve(&c, step_deg).map_err(|e| BadInput::flag("--step-deg", e))?;
    // det Q is quartic in C: entries beyond ~1e77 overflow it, and a null det_min with exit 0
    // would read as an answer.
    if !min.det_min.is_finite() || curve.iter().any(|(_, d)| !d.is_finite()) {
        let largest = c.iter().fold(0.0f64, |m, x| m.max(x.abs()));
        return Err(BadInput::in_file(
            &src.path,
            format!(
                "\"C\": det Q(θ) overflows (its largest entry is {largest:e}; det Q is a product of four entries): expected entries of magnitude at most {:e}",
                crate::schema::MAX_MAGNITUDE
            ),
        )
        .into());
    }
    let json = serde_json::json!({
        "det_min": min.det_min,
        "theta_min_deg": min.theta_min_deg(),
        "normal": min.normal,
        "band_angle_deg": min.band_angle_deg(),
        "curve": curve.iter().map(|(t, d)| [*t, *d]).collect::<Vec<_>>(),
    });
    out!("{json:#}")?;
    Ok(())
}

/// `multifrac convert`: a mesh in another format (by extension).
pub fn convert(input: &Path, output: &Path, plane: PlaneChoice) -> Result<()> {
    api::check_output_file("OUT", output)?;
    let mf = multifrac::io::read_mesh(input).map_err(BadInput::from)?;
    for w in &mf.warnings {
        eprintln!("warning: {w}");
    }
    let plane = mf.plane.unwrap_or(plane.into());
    multifrac::io::write_mesh(output, &mf.mesh, plane).map_err(Error::Mesh)?;
    eprintln!("{} → {} ({} nodes, {} elements)", input.display(), output.display(), mf.mesh.num_nodes(), mf.mesh.num_cells());
    Ok(())
}

/// The most nodes of a `tile` output without `--max-nodes`: about 1 GB of memory while tiling
/// and writing, and a `.inp` of about 100 MB.
pub const DEFAULT_MAX_NODES: u64 = 2_000_000;

/// `multifrac tile`: the `nx × ny` tiling of a periodic cell (multifrac::tiling). Its size (the
/// cell's nodes × nx × ny, at least) is estimated first and refused above `max_nodes`
/// (default [`DEFAULT_MAX_NODES`]), before anything is allocated.
pub fn tile(cell: &Path, nx: usize, ny: usize, output: &Path, plane: PlaneChoice, max_nodes: Option<u64>) -> Result<()> {
    api::check_output_file("--out", output)?;
    let mf = multifrac::io::read_mesh(cell).map_err(BadInput::from)?;
    for w in &mf.warnings {
        eprintln!("warning: {w}");
    }
    let limit = max_nodes.unwrap_or(DEFAULT_MAX_NODES);
    let estimate = (mf.mesh.num_nodes() as u128) * (nx as u128) * (ny as u128);
    if estimate > limit as u128 {
        let how = if max_nodes.is_some() { "the --max-nodes given" } else { "the default limit; pass --max-nodes N to allow more" };
        return Err(BadInput::flag(
            format!("--nx {nx} --ny {ny}"),
            format!("the tiling of {} ({} nodes) would have about {estimate} nodes, more than {limit} ({how})", cell.display(), mf.mesh.num_nodes()),
        )
        .into());
    }
    let block = multifrac::tiling::tile_periodic_cell(&mf.mesh, nx, ny).map_err(|e| BadInput::in_file(cell.display(), e))?;
    multifrac::io::write_mesh(output, &block, mf.plane.unwrap_or(plane.into())).map_err(Error::Mesh)?;
    let count = |k: multifrac::seams::Interface| block.element_set(k.seam_set()).map_or(0, |s| s.len());
    let by: Vec<String> = multifrac::seams::Interface::ALL.into_iter().filter(|&k| count(k) > 0).map(|k| format!("{} {}", count(k), k.seam_set())).collect();
    let seams: usize = multifrac::seams::Interface::ALL.into_iter().map(count).sum();
    let by = if by.is_empty() { String::new() } else { format!(": {}", by.join(", ")) };
    eprintln!(
        "{} tiled {nx} × {ny} → {} ({} nodes, {} elements, {seams} cohesive elements between tiles{by})",
        cell.display(),
        output.display(),
        block.num_nodes(),
        block.num_cells()
    );
    Ok(())
}

/// Draws figures and report.html; a plotting failure is reported but does not fail the run.
fn draw(dir: &Path) {
    match multifrac_plot::plot_results_dir(dir) {
        Ok(r) => eprintln!("multifrac: {} figures, report {}", r.figures.len(), r.report.display()),
        Err(e) => eprintln!("multifrac: figures not drawn: {e}"),
    }
}

/// `multifrac plot`: (re)draws the figures and report.html of a results directory.
pub fn plot(dir: &Path) -> Result<()> {
    if !dir.is_dir() {
        return Err(BadInput::in_file(dir.display(), "not a results directory").into());
    }
    // As `compare`: a directory without a run's results is not drawn as an empty report.
    let layout = multifrac::io::layout::LOAD_DISPLACEMENT.file;
    if !dir.join(multifrac::io::layout::SUMMARY).is_file() && !dir.join(layout).is_file() {
        return Err(BadInput::in_file(dir.display(), format!("holds no results of a run (no summary.json, no {layout}): expected the results directory of `multifrac run`")).into());
    }
    let r = multifrac_plot::plot_results_dir(dir).map_err(Error::Plot)?;
    for n in &r.notes {
        eprintln!("note: {n}");
    }
    out!("{}", r.report.display())?;
    Ok(())
}

#[cfg(test)]
mod eta_tests {
    use super::eta;

    // Expected by hand: 10 s for 5 of 20 steps → 15 steps × 2 s = 30 s left; 100 s for 1 of
    // 100 → 9 900 s = 2 h 45 min; before any step nothing is shown.
    #[test]
    fn eta_is_the_mean_step_time_times_the_steps_left() {
        assert_eq!(eta(10.0, 5, 20), "elapsed=10s ETA 30s");
        assert_eq!(eta(100.0, 1, 100), "elapsed=1m40s ETA 2h45m");
        assert_eq!(eta(3.0, 0, 10), "");
        assert_eq!(eta(65.0, 10, 10), "elapsed=1m05s ETA 0s");
    }
}
