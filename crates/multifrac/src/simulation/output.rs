//! Where a run's results go. The stepping loop ([`Simulation::run_with`](super::Simulation::run_with))
//! hands every record to a [`RunOutput`] as it produces it and knows no file names;
//! [`ResultsDir`] is the results directory of the README ("Outputs of a run"): the CSV files of
//! [`layout`], the global and RVE VTU series with their `.pvd` indexes, `checkpoint.bin` and
//! `summary.json`. Its CSV rows are held in memory during a step and written at
//! [`RunOutput::end_step`], each file in one write; a write that fails (a full disk) truncates
//! every file back to the end of the previous step, so a reader never sees a partial row or a
//! half-written step, and a run that fails late keeps every complete step. `summary.json` says
//! `"running"` from the start and is replaced atomically; a run that ends on an error
//! ([`ResultsDir::failed`]) leaves `"failed"` with the error, if the disk still takes it.
use super::{RunError, Summary};
use crate::checkpoint::Checkpoint;
use crate::io::{layout, write_model_vtu, PvdSeries};
use crate::model::Model;
use crate::multiscale::LinkedPool;
use crate::voigt::Tangent;
use std::fmt;
use std::fs::File;
use std::io::{Seek, Write};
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
    /// The last step whose records are complete on disk.
    last_step: Option<usize>,
    /// `load_displacement.csv` has the `relative_displacement` column.
    relative: bool,
}

/// The files of a started or resumed run.
struct Open {
    /// One per CSV file, in [`layout::CSV_FILES`] order.
    csv: Vec<CsvFile>,
    global_pvd: PvdSeries,
    rve_pvd: Vec<(u64, PvdSeries)>,
    /// VTU files of the current step, listed in their `.pvd` at [`RunOutput::end_step`] (and
    /// removed if the step cannot be completed): `(RVE label or None for global, time, name)`.
    frames: Vec<(Option<u64>, f64, String)>,
}

impl Open {
    /// Lists the current step's frames in their `.pvd` series.
    fn list_frames(&mut self, dir: &Path) -> Result<(), RunError> {
        // On a failure the frames stay, for drop_frames to remove.
        for (rve, time, name) in self.frames.clone() {
            let series = match rve {
                None => &mut self.global_pvd,
                Some(label) => match self.rve_pvd.iter().position(|(l, _)| *l == label) {
                    Some(k) => &mut self.rve_pvd[k].1,
                    None => {
                        self.rve_pvd.push((label, PvdSeries::new(&dir.join(layout::rve_pvd(label)))));
                        &mut self.rve_pvd.last_mut().expect("just pushed").1
                    }
                },
            };
            series.push(time, &name)?;
        }
        self.frames.clear();
        Ok(())
    }

    /// Removes the current step's VTU files (a step that could not be completed).
    fn drop_frames(&mut self, dir: &Path) {
        for (_, _, name) in self.frames.drain(..) {
            let _ = std::fs::remove_file(dir.join(name));
        }
    }
}

/// A CSV file of the run: the rows of the current step wait in `pending` until
/// [`RunOutput::end_step`]; `committed` is the file's length after the last complete step.
struct CsvFile {
    file: File,
    path: PathBuf,
    committed: u64,
    pending: Vec<u8>,
}

impl CsvFile {
    /// Writes the pending rows in one write and moves `committed` past them.
    fn commit(&mut self) -> std::io::Result<()> {
        if !self.pending.is_empty() {
            self.file.write_all(&self.pending)?;
            self.file.flush()?;
            self.committed += self.pending.len() as u64;
            self.pending.clear();
        }
        Ok(())
    }

    /// Drops what a failed write left after `committed` (a write on a full disk may have
    /// written part of its rows) and the pending rows.
    fn roll_back(&mut self) {
        self.pending.clear();
        // Best effort: truncating frees space, so it works on a full disk; the next write
        // goes at the new end (the file is not opened for appending when it is created).
        let _ = self.file.set_len(self.committed);
        let _ = self.file.seek(std::io::SeekFrom::Start(self.committed));
    }
}

fn io_err(path: &Path) -> impl FnOnce(std::io::Error) -> RunError + '_ {
    move |source| RunError::Io { path: path.display().to_string(), source }
}

/// Creates the CSV file of `layout` in `dir` with its header line.
fn create_csv(dir: &Path, layout: &layout::CsvLayout) -> Result<CsvFile, RunError> {
    let path = dir.join(layout.file);
    let mut file = File::create(&path).map_err(io_err(&path))?;
    let header = format!("{}\n", layout.header());
    file.write_all(header.as_bytes()).map_err(io_err(&path))?;
    Ok(CsvFile { file, path, committed: header.len() as u64, pending: Vec::new() })
}

/// Truncates `name` to `len` bytes (dropping rows written after the checkpoint) and appends.
fn reopen_csv(dir: &Path, name: &str, len: u64) -> Result<CsvFile, RunError> {
    let path = dir.join(name);
    let f = std::fs::OpenOptions::new().write(true).open(&path).map_err(io_err(&path))?;
    f.set_len(len).map_err(io_err(&path))?;
    drop(f);
    let file = std::fs::OpenOptions::new().append(true).open(&path).map_err(io_err(&path))?;
    Ok(CsvFile { file, path, committed: len, pending: Vec::new() })
}

impl ResultsDir {
    /// The results directory `dir`; nothing is written before [`RunOutput::start`] or
    /// [`RunOutput::resume`].
    pub fn new(dir: &Path) -> ResultsDir {
        ResultsDir { dir: dir.to_path_buf(), open: None, last_step: None, relative: false }
    }

    /// The run ended on `error`: `summary.json` says `"failed"`, with the error and the last
    /// complete step. Best effort: on a full disk it may not be written, and the error that
    /// ended the run is what the caller reports either way.
    pub fn failed(&mut self, error: &dyn fmt::Display) {
        // The VTU files of the step that did not complete are listed nowhere: removed.
        let dir = self.dir.clone();
        if let Some(open) = self.open.as_mut() {
            open.drop_frames(&dir);
        }
        // `null` when no step ended in this process (a resumed run that failed at once: its
        // checkpoint's step is in the CSVs).
        let json = serde_json::json!({
            "status": "failed",
            "steps_completed": self.last_step,
            "error": error.to_string(),
        });
        let _ = write_json_atomically(&self.dir.join(layout::SUMMARY), &json);
    }

    /// `summary.json` of a run under way (replaced by the final one).
    fn running(&self) -> Result<(), RunError> {
        let json = serde_json::json!({ "status": "running", "pid": std::process::id() });
        write_json_atomically(&self.dir.join(layout::SUMMARY), &json)
    }

    /// The open files; an error before [`RunOutput::start`] or [`RunOutput::resume`].
    fn open(&mut self) -> Result<&mut Open, RunError> {
        self.open.as_mut().ok_or(RunError::OutputNotOpen)
    }

    /// Appends one line to the CSV file of `layout`.
    fn row(&mut self, layout: &layout::CsvLayout, line: fmt::Arguments) -> Result<(), RunError> {
        let k = layout::CSV_FILES.iter().position(|c| c.file == layout.file).expect("a CSV file of the layout");
        let pending = &mut self.open()?.csv[k].pending;
        // Writing to a Vec cannot fail.
        let _ = writeln!(pending, "{line}");
        Ok(())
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
        self.open = Some(Open { csv, global_pvd: PvdSeries::new(&self.dir.join(layout::GLOBAL_PVD)), rve_pvd: Vec::new(), frames: Vec::new() });
        self.running()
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
        self.open = Some(Open { csv, global_pvd: PvdSeries::resume(&self.dir.join(layout::GLOBAL_PVD), until)?, rve_pvd, frames: Vec::new() });
        self.running()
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
        self.open()?.frames.push((None, time, name.clone()));
        // Every cell: cohesive elements too, with their damage, opening and traction.
        write_model_vtu(&self.dir.join(&name), model, false)?;
        Ok(())
    }

    fn rve_frame(&mut self, step: usize, time: f64, element: u64, pool: &mut dyn LinkedPool, index: usize) -> Result<(), RunError> {
        let name = format!("{}/rve_{element}_{step:05}.vtu", layout::VTK_DIR);
        self.open()?.frames.push((Some(element), time, name.clone()));
        pool.write_rve_vtu(index, &self.dir.join(&name))?;
        Ok(())
    }

    fn end_step(&mut self, step: usize) -> Result<(), RunError> {
        let dir = self.dir.clone();
        let open = self.open()?;
        let before: Vec<u64> = open.csv.iter().map(|f| f.committed).collect();
        // The step is either in every file or in none: on a failed write the CSV files already
        // written take it back, and its VTU files are removed before they are listed.
        let mut failed = None;
        for k in 0..open.csv.len() {
            if let Err(source) = open.csv[k].commit() {
                failed = Some(RunError::Io { path: open.csv[k].path.display().to_string(), source });
                break;
            }
        }
        let failed = match failed {
            Some(e) => Some(e),
            None => open.list_frames(&dir).err(),
        };
        if let Some(e) = failed {
            for (f, len) in open.csv.iter_mut().zip(&before) {
                f.committed = *len;
                f.roll_back();
            }
            open.drop_frames(&dir);
            return Err(e);
        }
        self.last_step = Some(step);
        Ok(())
    }

    fn cursor(&self) -> Result<OutputCursor, RunError> {
        let open = self.open.as_ref().ok_or(RunError::OutputNotOpen)?;
        Ok(OutputCursor { csv_lengths: open.csv.iter().map(|f| f.committed).collect(), rve_series: open.rve_pvd.iter().map(|(l, _)| *l).collect() })
    }

    fn save_checkpoint(&mut self, checkpoint: &Checkpoint) -> Result<(), RunError> {
        Ok(checkpoint.write(&self.checkpoint_path())?)
    }

    fn summary(&mut self, summary: &Summary) -> Result<(), RunError> {
        // Frames reported after the last end_step (a caller driving the sink itself).
        let dir = self.dir.clone();
        if let Some(open) = self.open.as_mut() {
            open.list_frames(&dir)?;
        }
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
    write_json_atomically(path, &json)
}

/// Writes `json` to `path` through a temporary file and a rename, so a reader sees the old file
/// or the new one, never a part; a failed write removes the temporary file.
fn write_json_atomically(path: &Path, json: &serde_json::Value) -> Result<(), RunError> {
    let tmp = path.with_extension("json.tmp");
    let text = serde_json::to_string_pretty(json).unwrap_or_default();
    let written = File::create(&tmp).and_then(|mut f| f.write_all(text.as_bytes()).and_then(|()| f.flush()));
    if let Err(source) = written {
        let _ = std::fs::remove_file(&tmp);
        return Err(RunError::Io { path: tmp.display().to_string(), source });
    }
    std::fs::rename(&tmp, path).map_err(io_err(path))?;
    Ok(())
}
