//! The TOML targets: each input is written to `case/fuzz_case.toml` in a scratch directory and
//! fed in-process to the validation entry of `multifrac_cli::api` that the `multifrac`
//! subcommand runs before its work: a run config is validated into its model (no RVE of the
//! pool is solved), an RVE file into its RVE model (no solve), a PREP file into its meshing job
//! (nothing is meshed); a drive config runs (it is cheap). The scratch directory holds copies
//! of the repository's `examples/` and `fuzz/seeds/`, so the seeds' relative mesh and image
//! paths (`../examples/…`, `../fuzz/seeds/…`) resolve. The property: `Ok`, or an error whose
//! message (as the binary prints it after `error: `) starts with a file it names
//! (`PATH.toml:…`, a mesh or an image); a panic is a finding by itself.
use std::path::{Path, PathBuf};
use std::sync::OnceLock;

use multifrac_cli::api::{self, HomogenizeOptions, Run};

/// The config kind, i.e. the subcommand it is fed to.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Kind {
    /// `multifrac check RUN.toml` ([`Run::from_path`]): run config → validated model and settings.
    Run,
    /// [`api::check_rve`] with the default flags of `multifrac homogenize`: RVE file → RVE model.
    Rve,
    /// `multifrac drive DRIVE.toml` ([`api::drive`]): material law and strain/opening history → CSV.
    Drive,
    /// [`api::check_prep`] with `--out case/mesh.inp`: PREP file → meshing job.
    Prep,
}

/// What the config code did with an input that kept the property.
#[derive(Debug, PartialEq)]
pub enum Outcome {
    Accepted,
    Rejected,
}

/// The scratch case directory (created once per process).
fn case_dir() -> &'static Path {
    static CASE: OnceLock<PathBuf> = OnceLock::new();
    CASE.get_or_init(|| {
        let repo = Path::new(env!("CARGO_MANIFEST_DIR")).parent().expect("fuzz/ has a parent").to_path_buf();
        let root = std::env::temp_dir().join(format!("multifrac-fuzz-toml-{}", std::process::id()));
        let case = root.join("case");
        std::fs::create_dir_all(&case).expect("create the scratch case directory");
        copy_dir(&repo.join("examples"), &root.join("examples")).expect("copy examples/ into the scratch directory");
        copy_dir(&repo.join("fuzz/seeds"), &root.join("fuzz/seeds")).expect("copy fuzz/seeds/ into the scratch directory");
        case
    })
}

/// Feeds `input` as `fuzz_case.toml` to the subcommand of `kind`; `Err` says which property broke.
pub fn check(kind: Kind, input: &[u8]) -> Result<Outcome, String> {
    let case = case_dir();
    let config = case.join("fuzz_case.toml");
    std::fs::write(&config, input).map_err(|e| format!("cannot write the case: {e}"))?;
    let result = match kind {
        Kind::Run => Run::from_path(&config).map(|_| ()),
        Kind::Rve => api::check_rve(&config, &HomogenizeOptions::default()).map(|_| ()),
        Kind::Drive => api::drive(&config).map(|_| ()),
        Kind::Prep => api::check_prep(&config, Some(&case.join("mesh.inp"))),
    };
    match result {
        Ok(()) => Ok(Outcome::Accepted),
        // As the binary prints it after `error: `.
        Err(e) if located(&e.to_string()) => Ok(Outcome::Rejected),
        Err(e) => Err(format!("error without a file location: {e}")),
    }
}

/// A message that starts with a file: `NAME.EXT:` (then a line, a key or the problem).
pub fn located(message: &str) -> bool {
    let head = message.split(": ").next().unwrap_or("");
    let file = head.split(':').next().unwrap_or("");
    [".toml", ".inp", ".msh", ".vtu", ".png", ".jpg", ".jpeg", ".tif", ".tiff", ".csv"].iter().any(|ext| file.to_ascii_lowercase().ends_with(ext))
}

fn copy_dir(from: &Path, to: &Path) -> std::io::Result<()> {
    std::fs::create_dir_all(to)?;
    for entry in std::fs::read_dir(from)? {
        let entry = entry?;
        let target = to.join(entry.file_name());
        if entry.file_type()?.is_dir() {
            copy_dir(&entry.path(), &target)?;
        } else {
            std::fs::copy(entry.path(), target)?;
        }
    }
    Ok(())
}
