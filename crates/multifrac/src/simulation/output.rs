//! Where a run's results go. The stepping loop ([`Simulation::run_with`](super::Simulation::run_with))
//! hands every record to a [`RunOutput`] as it produces it and knows no file names;
//! [`ResultsDir`] is the results directory of the README ("Outputs of a run"): the CSV files of
//! [`layout`], the global and RVE VTU series with their `.pvd` indexes, `checkpoint.bin` and
//! `summary.json`. Its CSV rows are buffered and flushed at the end of every step, so a run that
//! fails late keeps what it wrote.
use super::{RunError, Summary};
use crate::checkpoint::Checkpoint;
use crate::io::{layout, write_model_vtu, PvdSeries};
use crate::model::Model;
use crate::multiscale::LinkedPool;
use crate::voigt::Tangent;
use std::fmt;
use std::fs::File;
use std::io::{BufWriter, Write};
use std::path::{Path, PathBuf};

/// A point of the load–displacement curve.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct CurvePoint {
    pub step: usize,
    pub time: f64,
    pub displacement: f64,
    pub load: f64,
}

/// RVE work of one step, all points.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct RveWork {
    pub evaluations: usize,
    pub newton_iterations: usize,
    pub factorizations: usize,
}

/// The work of a converged step (a cut-back attempt's work is booked to the step that converges).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct StepWork {
    pub step: usize,
    pub time: f64,
    pub iterations: usize,
    pub cutbacks: usize,
    /// `None` without RVEs, or when the pool cannot tell.
    pub rve: Option<RveWork>,
}

/// The committed C* of a live linked point after a step; step 0 holds the virgin C*.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct TangentRecord {
    pub step: usize,
    pub time: f64,
    /// Macro element label.
    pub element: u64,
    pub tangent: Tangent,
}

/// The bifurcation check of a live linked point after a step.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct BifurcationRecord {
    pub step: usize,
    pub time: f64,
    pub element: u64,
    pub det_min: f64,
    pub theta_min_deg: f64,
    /// min det Q / det Q of the virgin tangent.
    pub det_ratio: f64,
}

/// det Q(θ) of a linked point after a step (watched points every `vtk_every` steps, every point
/// when it localizes).
#[derive(Debug, Clone, PartialEq)]
pub struct DetQCurve {
    pub step: usize,
    pub time: f64,
    pub element: u64,
    /// (θ in degrees, det Q) samples.
    pub samples: Vec<(f64, f64)>,
}

/// A macro element eliminated after a step.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Elimination {
    pub step: usize,
    pub time: f64,
    pub element: u64,
}

/// Where a sink's outputs stand, recorded in a checkpoint so that a resumed run continues them
/// from there. [`ResultsDir`] keeps the byte length of each CSV file (in
/// [`layout::CSV_FILES`] order) and the labels of the RVEs that have a `.pvd` series; another
/// sink may store its own positions in the same two lists.
#[derive(Debug, Clone, PartialEq, Eq, Default)]
pub struct OutputCursor {
    pub csv_lengths: Vec<u64>,
    pub rve_series: Vec<u64>,
}

/// A checkpoint read back, and where it came from (named in the errors of a mismatch).
#[derive(Debug, Clone, PartialEq)]
pub struct StoredCheckpoint {
    pub checkpoint: Checkpoint,
    pub location: String,
}

/// What a run reports, in the order it happens: [`RunOutput::start`] or (continuing from a
/// checkpoint) [`RunOutput::load_checkpoint`] then [`RunOutput::resume`]; per step its records
/// and frames, then [`RunOutput::end_step`]; at the end [`RunOutput::summary`] (not after an
/// error). The loop decides what is reported when; the sink decides where it goes.
pub trait RunOutput {
    /// A new run: empty outputs.
    fn start(&mut self) -> Result<(), RunError>;
    /// The checkpoint to continue from, refused if it was written for inputs other than
    /// `config_hash`.
    fn load_checkpoint(&mut self, config_hash: u64) -> Result<StoredCheckpoint, RunError>;
    /// Continues the outputs of a checkpoint taken at committed time `time`, dropping whatever
    /// was reported after it.
    fn resume(&mut self, cursor: &OutputCursor, time: f64) -> Result<(), RunError>;
    fn curve_point(&mut self, p: &CurvePoint) -> Result<(), RunError>;
    /// Said before [`RunOutput::start`] by a run under indirect displacement control, whose
    /// curve points then come with the controlled relative displacement through
    /// [`RunOutput::relative_curve_point`].
    fn records_relative_displacement(&mut self) {}
    /// A curve point with the relative displacement w that the control prescribes; by default
    /// w is dropped.
    fn relative_curve_point(&mut self, p: &CurvePoint, relative_displacement: f64) -> Result<(), RunError> {
        let _ = relative_displacement;
        self.curve_point(p)
    }
    fn step_work(&mut self, w: &StepWork) -> Result<(), RunError>;
    fn tangent(&mut self, r: &TangentRecord) -> Result<(), RunError>;
    fn bifurcation(&mut self, r: &BifurcationRecord) -> Result<(), RunError>;
    fn det_q_curve(&mut self, c: &DetQCurve) -> Result<(), RunError>;
    fn elimination(&mut self, e: &Elimination) -> Result<(), RunError>;
    /// The macro model after `step` (0: the initial state). `time` orders the series: the step
    /// number under arc length, whose load factor may fall.
    fn global_frame(&mut self, step: usize, time: f64, model: &Model) -> Result<(), RunError>;
    /// The committed RVE of linked point `index` (macro element `element`) after `step`.
    fn rve_frame(&mut self, step: usize, time: f64, element: u64, pool: &mut dyn LinkedPool, index: usize) -> Result<(), RunError>;
    /// Every record of `step` has been reported: make them durable, so a run that fails later
    /// keeps them.
    fn end_step(&mut self, step: usize) -> Result<(), RunError>;
    /// Where the outputs stand now, for a checkpoint.
    fn cursor(&self) -> Result<OutputCursor, RunError>;
    fn save_checkpoint(&mut self, checkpoint: &Checkpoint) -> Result<(), RunError>;
    /// The run ended (completed, stopped, or a step that did not converge).
    fn summary(&mut self, summary: &Summary) -> Result<(), RunError>;
}

/// The results directory: the files of the README's "Outputs of a run" in `dir`. A record
/// reported before [`RunOutput::start`] or [`RunOutput::resume`] is a
/// [`RunError::OutputNotOpen`] (the loop always opens the output first).
pub struct ResultsDir {
    dir: PathBuf,
    open: Option<Open>,
    /// `load_displacement.csv` has the `relative_displacement` column.
    relative: bool,
}

/// The files of a started or resumed run.
struct Open {
    /// One writer per CSV file, in [`layout::CSV_FILES`] order.
    csv: Vec<BufWriter<File>>,
    global_pvd: PvdSeries,
    rve_pvd: Vec<(u64, PvdSeries)>,
}

fn io_err(path: &Path) -> impl FnOnce(std::io::Error) -> RunError + '_ {
    move |source| RunError::Io { path: path.display().to_string(), source }
}

/// Creates the CSV file of `layout` in `dir` with its header line.
fn create_csv(dir: &Path, layout: &layout::CsvLayout) -> Result<BufWriter<File>, RunError> {
    let path = dir.join(layout.file);
    let mut w = BufWriter::new(File::create(&path).map_err(io_err(&path))?);
    writeln!(w, "{}", layout.header()).map_err(io_err(&path))?;
    Ok(w)
}

/// Truncates `name` to `len` bytes (dropping rows written after the checkpoint) and appends.
fn reopen_csv(dir: &Path, name: &str, len: u64) -> Result<BufWriter<File>, RunError> {
    let path = dir.join(name);
    let f = std::fs::OpenOptions::new().write(true).open(&path).map_err(io_err(&path))?;
    f.set_len(len).map_err(io_err(&path))?;
    drop(f);
    Ok(BufWriter::new(std::fs::OpenOptions::new().append(true).open(&path).map_err(io_err(&path))?))
}

impl ResultsDir {
    /// The results directory `dir`; nothing is written before [`RunOutput::start`] or
    /// [`RunOutput::resume`].
    pub fn new(dir: &Path) -> ResultsDir {
        ResultsDir { dir: dir.to_path_buf(), open: None, relative: false }
    }

    /// The open files; an error before [`RunOutput::start`] or [`RunOutput::resume`].
    fn open(&mut self) -> Result<&mut Open, RunError> {
        self.open.as_mut().ok_or(RunError::OutputNotOpen)
    }

    /// Appends one line to the CSV file of `layout`.
    fn row(&mut self, layout: &layout::CsvLayout, line: fmt::Arguments) -> Result<(), RunError> {
        let k = layout::CSV_FILES.iter().position(|c| c.file == layout.file).expect("a CSV file of the layout");
        let path = self.dir.join(layout.file);
        writeln!(self.open()?.csv[k], "{line}").map_err(io_err(&path))
    }

    fn checkpoint_path(&self) -> PathBuf {
        self.dir.join(layout::CHECKPOINT)
    }
}

impl RunOutput for ResultsDir {
    fn start(&mut self) -> Result<(), RunError> {
        let vtk = self.dir.join(layout::VTK_DIR);
        std::fs::create_dir_all(&vtk).map_err(io_err(&vtk))?;
        let relative = self.relative;
        let csv = layout::CSV_FILES
            .iter()
            .map(|c| create_csv(&self.dir, if relative && c.file == layout::LOAD_DISPLACEMENT.file { &layout::LOAD_DISPLACEMENT_RELATIVE } else { c }))
            .collect::<Result<_, _>>()?;
        self.open = Some(Open { csv, global_pvd: PvdSeries::new(&self.dir.join(layout::GLOBAL_PVD)), rve_pvd: Vec::new() });
        Ok(())
    }

    fn load_checkpoint(&mut self, config_hash: u64) -> Result<StoredCheckpoint, RunError> {
        let path = self.checkpoint_path();
        Ok(StoredCheckpoint { checkpoint: Checkpoint::read(&path, config_hash)?, location: path.display().to_string() })
    }

    fn resume(&mut self, cursor: &OutputCursor, time: f64) -> Result<(), RunError> {
        if cursor.csv_lengths.len() != layout::CSV_FILES.len() {
            return Err(RunError::CheckpointCursor { path: self.checkpoint_path().display().to_string(), found: cursor.csv_lengths.len(), expected: layout::CSV_FILES.len() });
        }
        let csv = layout::CSV_FILES.iter().zip(&cursor.csv_lengths).map(|(c, l)| reopen_csv(&self.dir, c.file, *l)).collect::<Result<_, _>>()?;
        // Frames at the checkpoint's time stay (its own round-off must not drop them).
        let until = time * (1.0 + 1e-12);
        let mut rve_pvd = Vec::new();
        for &label in &cursor.rve_series {
            rve_pvd.push((label, PvdSeries::resume(&self.dir.join(layout::rve_pvd(label)), until)?));
        }
        self.open = Some(Open { csv, global_pvd: PvdSeries::resume(&self.dir.join(layout::GLOBAL_PVD), until)?, rve_pvd });
        Ok(())
    }

    fn curve_point(&mut self, p: &CurvePoint) -> Result<(), RunError> {
        self.row(&layout::LOAD_DISPLACEMENT, format_args!("{},{},{},{}", p.step, p.time, p.displacement, p.load))
    }

    fn records_relative_displacement(&mut self) {
        self.relative = true;
    }

    fn relative_curve_point(&mut self, p: &CurvePoint, w: f64) -> Result<(), RunError> {
        if !self.relative {
            return self.curve_point(p);
        }
        self.row(&layout::LOAD_DISPLACEMENT, format_args!("{},{},{},{},{w}", p.step, p.time, p.displacement, p.load))
    }

    fn step_work(&mut self, w: &StepWork) -> Result<(), RunError> {
        let rve = w.rve.map_or([String::new(), String::new(), String::new()], |r| [r.evaluations.to_string(), r.newton_iterations.to_string(), r.factorizations.to_string()]);
        self.row(&layout::SOLVER_STEPS, format_args!("{},{},{},{},{},{},{}", w.step, w.time, w.iterations, w.cutbacks, rve[0], rve[1], rve[2]))
    }

    fn tangent(&mut self, r: &TangentRecord) -> Result<(), RunError> {
        let c = &r.tangent;
        self.row(
            &layout::TANGENTS,
            format_args!(
                "{},{},{},{},{},{},{},{},{},{},{},{}",
                r.step,
                r.time,
                r.element,
                c[(0, 0)],
                c[(0, 1)],
                c[(0, 2)],
                c[(1, 0)],
                c[(1, 1)],
                c[(1, 2)],
                c[(2, 0)],
                c[(2, 1)],
                c[(2, 2)]
            ),
        )
    }

    fn bifurcation(&mut self, r: &BifurcationRecord) -> Result<(), RunError> {
        self.row(&layout::BIFURCATION, format_args!("{},{},{},{},{},{}", r.step, r.time, r.element, r.det_min, r.theta_min_deg, r.det_ratio))
    }

    fn det_q_curve(&mut self, c: &DetQCurve) -> Result<(), RunError> {
        for (theta, det) in &c.samples {
            self.row(&layout::BIFURCATION_CURVES, format_args!("{},{},{},{theta},{det}", c.step, c.time, c.element))?;
        }
        Ok(())
    }

    fn elimination(&mut self, e: &Elimination) -> Result<(), RunError> {
        self.row(&layout::ELIMINATED, format_args!("{},{},{}", e.step, e.time, e.element))
    }

    fn global_frame(&mut self, step: usize, time: f64, model: &Model) -> Result<(), RunError> {
        let name = format!("{}/global_{step:05}.vtu", layout::VTK_DIR);
        // Every cell: cohesive elements too, with their damage, opening and traction.
        write_model_vtu(&self.dir.join(&name), model, false)?;
        self.open()?.global_pvd.push(time, &name)?;
        Ok(())
    }

    fn rve_frame(&mut self, step: usize, time: f64, element: u64, pool: &mut dyn LinkedPool, index: usize) -> Result<(), RunError> {
        let name = format!("{}/rve_{element}_{step:05}.vtu", layout::VTK_DIR);
        pool.write_rve_vtu(index, &self.dir.join(&name))?;
        let pvd = self.dir.join(layout::rve_pvd(element));
        let open = self.open()?;
        let k = match open.rve_pvd.iter().position(|(l, _)| *l == element) {
            Some(k) => k,
            None => {
                open.rve_pvd.push((element, PvdSeries::new(&pvd)));
                open.rve_pvd.len() - 1
            }
        };
        open.rve_pvd[k].1.push(time, &name)?;
        Ok(())
    }

    fn end_step(&mut self, _step: usize) -> Result<(), RunError> {
        let dir = self.dir.clone();
        for (w, c) in self.open()?.csv.iter_mut().zip(layout::CSV_FILES) {
            w.flush().map_err(io_err(&dir.join(c.file)))?;
        }
        Ok(())
    }

    fn cursor(&self) -> Result<OutputCursor, RunError> {
        let open = self.open.as_ref().ok_or(RunError::OutputNotOpen)?;
        let csv_lengths =
            open.csv.iter().zip(layout::CSV_FILES).map(|(w, c)| w.get_ref().metadata().map(|m| m.len()).map_err(io_err(&self.dir.join(c.file)))).collect::<Result<_, _>>()?;
        Ok(OutputCursor { csv_lengths, rve_series: open.rve_pvd.iter().map(|(l, _)| *l).collect() })
    }

    fn save_checkpoint(&mut self, checkpoint: &Checkpoint) -> Result<(), RunError> {
        Ok(checkpoint.write(&self.checkpoint_path())?)
    }

    fn summary(&mut self, summary: &Summary) -> Result<(), RunError> {
        write_summary(&self.dir.join(layout::SUMMARY), summary)
    }
}

/// Writes `summary.json` atomically (temporary file + rename).
fn write_summary(path: &Path, s: &Summary) -> Result<(), RunError> {
    let mut json = serde_json::json!({
        "status": s.status.as_str(),
        "steps_completed": s.steps_completed,
        "peak_load": s.peak_load,
        "eliminated": s.eliminated,
        "first_localization_step": s.first_localization_step,
        "wall_seconds": s.wall_seconds,
        "iterations": s.iterations,
        "cutbacks": s.cutbacks,
        "dofs": s.dofs,
        "linked_points": s.linked_points,
        "messages": s.messages,
        "timing": {
            "total": s.timing.total,
            "global_solve": s.timing.global_solve,
            "rve_pool": s.timing.rve_pool,
            "rve_solve_summed": s.timing.rve_solve_summed,
            "rve_tangent_summed": s.timing.rve_tangent_summed,
            "rve_evaluations": s.timing.rve_evaluations,
            "rve_failed_summed": s.timing.rve_failed_summed,
            "rve_newton_iterations": s.timing.rve_newton_iterations,
            "rve_factorizations": s.timing.rve_factorizations,
            "localization": s.timing.localization,
            "vtu": s.timing.vtu,
            "csv": s.timing.csv,
            "checkpoint": s.timing.checkpoint,
        },
    });
    if let Some(d) = &s.distribution {
        json["timing"]["mpi"] = serde_json::json!({
            "ranks": d.ranks,
            "rebalance_every": d.rebalance_every,
            "rebalances": d.rebalances,
            "moved_points": d.moved_points,
            "rve_factorizations_by_rank": d.factorizations_by_rank,
            "rve_thread_seconds_by_rank": d.thread_seconds_by_rank,
            "rounds_busiest_over_mean": { "factorizations": d.rounds_busiest_over_mean[0], "thread_seconds": d.rounds_busiest_over_mean[1] },
        });
    }
    let tmp = path.with_extension("json.tmp");
    std::fs::write(&tmp, serde_json::to_string_pretty(&json).unwrap_or_default()).map_err(io_err(&tmp))?;
    std::fs::rename(&tmp, path).map_err(io_err(path))?;
    Ok(())
}
