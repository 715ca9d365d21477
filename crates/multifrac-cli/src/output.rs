//! Standard output that reports what it could not write. A reader that closed the pipe
//! (`multifrac drive D.toml | head -1`) ends the command quietly, as Unix tools do
//! ([`crate::api::Error::Output`] with `BrokenPipe`, exit 0); any other failure (stdout on a
//! full device) is an error with exit code 1, never a panic and never a silent exit 0.
use std::io::Write;

/// `println!` that returns `Err(api::Error::Output)` when standard output cannot take the line
/// (use it with `?`).
macro_rules! out {
    ($($arg:tt)*) => {
        $crate::output::write_line(format_args!($($arg)*))
    };
}
pub(crate) use out;

/// Writes one line to stdout and flushes it, so that a failure is seen here and not lost when
/// the buffer is dropped at exit.
pub fn write_line(args: std::fmt::Arguments) -> Result<(), crate::api::Error> {
    let mut stdout = std::io::stdout().lock();
    writeln!(stdout, "{args}").and_then(|()| stdout.flush()).map_err(crate::api::Error::Output)
}

/// Writes `text` as it is to stdout and flushes it.
pub fn write_str(text: &str) -> Result<(), crate::api::Error> {
    let mut stdout = std::io::stdout().lock();
    stdout.write_all(text.as_bytes()).and_then(|()| stdout.flush()).map_err(crate::api::Error::Output)
}
