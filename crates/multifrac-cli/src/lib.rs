//! The library behind the `multifrac` binary: the subcommands and the config readers. It is a
//! library so that the fuzz targets (`fuzz/`) can feed configs to the same code in-process.
pub mod commands;
pub mod compare;
pub mod config;
pub mod drive;
pub mod input;
#[cfg(feature = "mpi")]
mod mpi_pool;
mod output;
pub mod prep;
mod run_config;
