//! `multifrac check` on a run config, in-process: no panic, and every error names its file
//! (`multifrac_fuzz::config_check`).
#![no_main]
use libfuzzer_sys::fuzz_target;
use multifrac_fuzz::config_check::{check, Kind};

fuzz_target!(|data: &[u8]| {
    if let Err(why) = check(Kind::Run, data) {
        panic!("{why}");
    }
});
