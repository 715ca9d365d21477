//! The layout of a results directory — file names and CSV columns — shared by the run that
//! writes it and by the figures, comparisons and directory checks that read it, so a renamed
//! column cannot drift between writer and readers.

/// One CSV file of a results directory and its columns, in order.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct CsvLayout {
    pub file: &'static str,
    pub columns: &'static [&'static str],
}

impl CsvLayout {
    /// The header line (without the newline).
    pub fn header(&self) -> String {
        self.columns.join(",")
    }
}

pub const LOAD_DISPLACEMENT: CsvLayout = CsvLayout { file: "load_displacement.csv", columns: &["step", "time", "displacement", "load"] };
/// `load_displacement.csv` of a run under indirect displacement control (`[arc_length.relative]`):
/// also the controlled relative displacement w.
pub const LOAD_DISPLACEMENT_RELATIVE: CsvLayout = CsvLayout { file: "load_displacement.csv", columns: &["step", "time", "displacement", "load", "relative_displacement"] };
/// The extra column of [`LOAD_DISPLACEMENT_RELATIVE`].
pub const RELATIVE_DISPLACEMENT: &str = "relative_displacement";
pub const TANGENTS: CsvLayout = CsvLayout { file: "tangents.csv", columns: &["step", "time", "element", "C11", "C12", "C13", "C21", "C22", "C23", "C31", "C32", "C33"] };
pub const BIFURCATION: CsvLayout = CsvLayout { file: "bifurcation.csv", columns: &["step", "time", "element", "det_min", "theta_min_deg", "det_ratio"] };
pub const BIFURCATION_CURVES: CsvLayout = CsvLayout { file: "bifurcation_curves.csv", columns: &["step", "time", "element", "theta_deg", "detQ"] };
pub const ELIMINATED: CsvLayout = CsvLayout { file: "eliminated.csv", columns: &["step", "time", "element"] };
/// The work of each converged step (RVE columns empty in a run without RVEs).
pub const SOLVER_STEPS: CsvLayout =
    CsvLayout { file: "solver_steps.csv", columns: &["step", "time", "global_iterations", "cutbacks", "rve_evaluations", "rve_newton_iterations", "rve_factorizations"] };

/// Every CSV file of a run, in the order checkpoints record their lengths.
pub const CSV_FILES: [CsvLayout; 6] = [LOAD_DISPLACEMENT, TANGENTS, BIFURCATION, BIFURCATION_CURVES, ELIMINATED, SOLVER_STEPS];

pub const SUMMARY: &str = "summary.json";
/// The run's copy of its config.
pub const CONFIG_COPY: &str = "config.toml";
pub const CHECKPOINT: &str = "checkpoint.bin";
/// The index of the global VTU files (`vtk/global_NNNNN.vtu`).
pub const GLOBAL_PVD: &str = "global.pvd";
pub const VTK_DIR: &str = "vtk";
pub const FIGURES_DIR: &str = "figures";
pub const REPORT: &str = "report.html";

/// The index of RVE `label`'s VTU files (`vtk/rve_<label>_NNNNN.vtu`).
pub fn rve_pvd(label: u64) -> String {
    format!("rve_{label}.pvd")
}

/// Whether `name` is a file or folder a run writes into its results directory.
pub fn is_run_output(name: &str) -> bool {
    CSV_FILES.iter().any(|c| c.file == name)
        || [SUMMARY, CONFIG_COPY, CHECKPOINT, GLOBAL_PVD, VTK_DIR, FIGURES_DIR, REPORT, "summary.json.tmp"].contains(&name)
        || (name.starts_with("rve_") && name.ends_with(".pvd"))
}
