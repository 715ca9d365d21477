//! `multifrac::io::parse_inp` on arbitrary bytes (lossily decoded as UTF-8, as the CLI reads
//! files): no panic, located rejections, valid and round-tripping accepted meshes
//! (`multifrac_fuzz::mesh_check`).
#![no_main]
use libfuzzer_sys::fuzz_target;
use multifrac_fuzz::mesh_check::{check, Format};

fuzz_target!(|data: &[u8]| {
    if let Err(why) = check(Format::Inp, data) {
        panic!("{why}");
    }
});
