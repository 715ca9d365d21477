//! Standard output that tolerates a closed pipe (`multifrac homogenize RVE.toml | head -3`):
//! the reader has gone, so the rest is dropped instead of panicking as `println!` does.
use std::io::Write;

/// `println!` that drops its output once stdout's reader has closed the pipe.
macro_rules! out {
    ($($arg:tt)*) => {
        $crate::output::write_line(format_args!($($arg)*))
    };
}
pub(crate) use out;

/// Writes one line to stdout; a broken pipe is silent, any other failure is reported on stderr.
pub fn write_line(args: std::fmt::Arguments) {
    let mut stdout = std::io::stdout().lock();
    if let Err(e) = writeln!(stdout, "{args}") {
        if e.kind() != std::io::ErrorKind::BrokenPipe {
            eprintln!("multifrac: cannot write to standard output: {e}");
        }
    }
}
