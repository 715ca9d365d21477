//! `multifrac`: the command-line front end over `multifrac_cli::api`. Exit codes
//! (`api::exit_code`): 0 success, 2 bad input (the message names the file, line or key and what
//! was expected), 1 a run that could not finish.
use clap::{Parser, Subcommand};
use multifrac_cli::api::TangentChoice;
use multifrac_cli::choices::{BcChoice, PlaneChoice};
use multifrac_cli::{api, commands};
use std::path::PathBuf;
use std::process::ExitCode;

#[derive(Parser)]
#[command(name = "multifrac", version, about = "Two-way coupled multiscale (FE²) fracture simulation of heterogeneous quasi-brittle materials")]
struct Cli {
    #[command(subcommand)]
    command: Command,
}

#[derive(Subcommand)]
enum Command {
    /// Run an analysis (single-scale or FE²) and write results.
    Run {
        config: PathBuf,
        /// Results directory (default: results/CONFIG_FOLDER/CONFIG_STEM/, e.g. results/beam_fe2/beam/ for examples/beam_fe2/beam.toml).
        #[arg(long)]
        out: Option<PathBuf>,
        /// Worker threads for the RVE pool and element kernels (default: all cores).
        #[arg(long)]
        threads: Option<usize>,
        /// Do not draw figures and report.html at the end.
        #[arg(long)]
        no_plots: bool,
        /// Continue from the last checkpoint in the results directory.
        #[arg(long)]
        resume: bool,
        /// Clear the results of another run found in the results directory.
        #[arg(long)]
        force: bool,
    },
    /// Homogenize an RVE in its virgin state: prints C* as JSON.
    Homogenize {
        rve: PathBuf,
        /// `isotropic`: condensation, then the two-parameter isotropic fit of eqs. 4.9–4.15
        /// with its moduli, E* and ν*.
        #[arg(long, value_enum, default_value_t = TangentChoice::Condensation)]
        tangent: TangentChoice,
        /// Overrides the RVE file's `bc` key (`traction`: stress-driven, C* from unit stresses).
        #[arg(long, value_enum)]
        bc: Option<BcChoice>,
        /// Time step of the virgin evaluation: a viscoelastic cohesive law's initial stiffness
        /// depends on it (a run's linked points use its first step's Δt).
        #[arg(long, default_value_t = 1.0)]
        dt: f64,
    },
    /// Acoustic tensor analysis of a tangent given as JSON with key "C".
    Bifurcation {
        tangent: PathBuf,
        #[arg(long, default_value_t = 1.0)]
        step_deg: f64,
    },
    /// Drive one material point through a strain or opening history (CSV out).
    Drive {
        config: PathBuf,
        #[arg(long)]
        out: Option<PathBuf>,
    },
    /// Validate a run config and its meshes; runs nothing.
    Check { config: PathBuf },
    /// (Re)draw figures and report.html of a results directory.
    Plot { dir: PathBuf },
    /// Preprocessor: geometry (single cell, generated, image, imported mesh or specimen
    /// template) → mesh with cohesive elements → .inp (default: next to PREP.toml).
    Mesh {
        config: PathBuf,
        #[arg(long)]
        out: Option<PathBuf>,
        /// The most nodes the mesh may have (default: 5e6 triangles, about 2.5e6 nodes, and at
        /// most 100 000 generated particles); a larger estimate is refused before any work.
        #[arg(long)]
        max_nodes: Option<u64>,
    },
    /// Compare finished runs (e.g. FE² and DNS): load–displacement curves on one chart,
    /// compare.json with peak loads, differences, wall times and DOFs.
    Compare {
        #[arg(required = true, num_args = 2..)]
        runs: Vec<PathBuf>,
        /// Comma-separated labels, one per run (default: the directory names).
        #[arg(long)]
        labels: Option<String>,
        #[arg(long)]
        out: PathBuf,
    },
    /// Tile a periodic cell mesh NX × NY times with cohesive elements between the tiles by the
    /// phases on both sides (sets BorderCohesive: matrix–matrix, BorderAdhesive:
    /// matrix–particle, BorderParticleCohesive: particle–particle if the cell has
    /// ParticleCohesive; otherwise particles are whole across tiles, their nodes merged): the
    /// DNS specimen of an FE² run whose RVE is that cell with bc = "periodic" and
    /// border_cohesive; node sets Left, Right, Bottom, Top, Corner.
    Tile {
        cell: PathBuf,
        #[arg(long)]
        nx: usize,
        #[arg(long)]
        ny: usize,
        #[arg(long)]
        out: PathBuf,
        /// Element type for .inp output: strain (CPE3) or stress (CPS3).
        #[arg(long, value_enum, default_value_t = PlaneChoice::Strain)]
        plane: PlaneChoice,
        /// The most nodes the tiling may have (default 2000000: about 1 GB while tiling);
        /// a larger estimate (cell nodes × NX × NY) is refused before any work.
        #[arg(long)]
        max_nodes: Option<u64>,
    },
    /// Convert meshes between .inp, .msh and .vtu (by extension).
    Convert {
        input: PathBuf,
        output: PathBuf,
        /// Element type for .inp output: strain (CPE3) or stress (CPS3).
        #[arg(long, value_enum, default_value_t = PlaneChoice::Strain)]
        plane: PlaneChoice,
    },
}

fn main() -> ExitCode {
    let cli = Cli::parse();
    let result = match cli.command {
        Command::Run { config, out, threads, no_plots, resume, force } => commands::run(&config, out, threads, no_plots, resume, force),
        Command::Homogenize { rve, tangent, bc, dt } => commands::homogenize(&rve, tangent, bc, dt),
        Command::Bifurcation { tangent, step_deg } => commands::bifurcation(&tangent, step_deg),
        Command::Drive { config, out } => commands::drive(&config, out),
        Command::Check { config } => commands::check(&config),
        Command::Plot { dir } => commands::plot(&dir),
        Command::Mesh { config, out, max_nodes } => commands::mesh(&config, out, max_nodes),
        Command::Compare { runs, labels, out } => commands::compare(&runs, labels.as_deref(), &out),
        Command::Convert { input, output, plane } => commands::convert(&input, &output, plane),
        Command::Tile { cell, nx, ny, out, plane, max_nodes } => commands::tile(&cell, nx, ny, &out, plane, max_nodes),
    };
    match result {
        Ok(()) => ExitCode::SUCCESS,
        // The reader closed the pipe: nothing more is wanted, as `… | head` means.
        Err(e) if e.is_closed_pipe() => ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("error: {e}");
            ExitCode::from(api::exit_code(&e))
        }
    }
}
