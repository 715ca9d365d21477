//! multifrac's front end as a library: [`api`] (config → validated run → results; homogenize;
//! drive; mesh) is what the `multifrac` binary, the fuzz targets (`fuzz/`) and a future Python
//! binding share; [`commands`] are the binary's subcommands over it (flags in, output printed).
pub mod api;
pub mod choices;
pub mod commands;
mod compare;
mod config;
mod drive;
mod input;
#[cfg(feature = "mpi")]
mod mpi_pool;
mod output;
mod prep;
mod run_config;
mod schema;

pub use input::{BadInput, InputLocation};
