//! The checkpoint file format (serde + postcard behind the `MFRACCKP` magic and a u32 version,
//! a CRC-32 after it):
//! f64 values come back bit for bit, the bytes are the documented wire format, and a truncated,
//! damaged or foreign file is a typed error naming it, never a panic or a huge allocation.
use multifrac::checkpoint::{Checkpoint, CheckpointError, VERSION};
use multifrac::homogenize::{Linearization, StepIncrement};
use multifrac::material::BulkResponse;
use multifrac::model::ModelState;
use multifrac::multiscale::PointState;
use multifrac::voigt::{Strain, Tangent};
use std::path::{Path, PathBuf};

/// Bit patterns a decimal or arithmetic round trip would lose: quiet and signalling NaNs with
/// payloads and either sign, both zeros, the smallest and largest subnormals, the infinities.
const SPECIAL: [u64; 10] = [
    0x7ff8_0000_dead_beef,
    0xfff8_0000_0000_0001,
    0x7ff0_0000_0000_0001,
    0xfff4_0000_1234_5678,
    0x8000_0000_0000_0000,
    0x0000_0000_0000_0000,
    0x0000_0000_0000_0001,
    0x000f_ffff_ffff_ffff,
    0x7ff0_0000_0000_0000,
    0xfff0_0000_0000_0000,
];

fn special() -> Vec<f64> {
    SPECIAL.iter().map(|&b| f64::from_bits(b)).collect()
}

fn scratch(name: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("multifrac_checkpoint_codec_{}_{name}", std::process::id()));
    std::fs::create_dir_all(&d).unwrap();
    d
}

/// A checkpoint whose every f64 field holds special values, with one linked point carrying
/// every optional part (predictor, its step, held factors).
fn checkpoint() -> Checkpoint {
    let s = special();
    let v3 = |k: usize| Strain::new(s[k % 10], s[(k + 1) % 10], s[(k + 2) % 10]);
    let point = PointState {
        u: s.clone(),
        history: s.iter().rev().copied().collect(),
        time: s[0],
        strain: v3(1),
        committed: BulkResponse { stress: v3(2), szz: s[3], tangent: Tangent::from_fn(|i, j| s[(3 * i + j) % 10]) },
        localized: true,
        linearization: Some(Linearization {
            strain: v3(4),
            u: s.clone(),
            dt: s[5],
            response: Some(vec![s.clone(), Vec::new(), s[..3].to_vec()]),
            step: Some(StepIncrement { de: v3(6), dt: s[7], drift_rate: s.clone(), drift_acceleration: Some(s[2..].to_vec()), response_change: None }),
        }),
        lu: true,
        factored: Some(s.clone()),
    };
    let plain = PointState { linearization: None, factored: None, lu: false, localized: false, ..point.clone() };
    Checkpoint {
        config_hash: 0x0123_4567_89ab_cdef,
        step: 17,
        model: ModelState {
            u: s.clone(),
            history: s.clone(),
            active: vec![true, false, true],
            fixed: vec![false, true],
            target: s.clone(),
            f_ext: s.clone(),
            time: s[1],
            previous_du: s.clone(),
            previous_dt: s[2],
        },
        dirichlet_nodes: vec![vec![0, 5, usize::MAX], Vec::new()],
        points: Some(vec![point, plain]),
        peak_load: s[2],
        eliminated: vec![3, u64::MAX],
        first_localization_step: Some(4),
        iterations: vec![1, 2, 3],
        cutbacks: 2,
        messages: vec!["élément 7: ∂σ".into(), String::new()],
        csv_lengths: vec![10, 0],
        rve_series: vec![45],
    }
}

/// Every f64 of a checkpoint, in a fixed order.
fn floats(c: &Checkpoint) -> Vec<u64> {
    let mut f: Vec<f64> = Vec::new();
    let m = &c.model;
    for v in [&m.u, &m.history, &m.target, &m.f_ext, &m.previous_du] {
        f.extend(v);
    }
    f.extend([m.time, m.previous_dt, c.peak_load]);
    for p in c.points.iter().flatten() {
        f.extend(p.u.iter().chain(&p.history).chain(p.strain.iter()).chain(p.committed.stress.iter()).chain(p.committed.tangent.iter()));
        f.extend([p.time, p.committed.szz]);
        if let Some(l) = &p.linearization {
            f.extend(l.strain.iter().chain(&l.u).chain(l.response.iter().flatten().flatten()));
            f.push(l.dt);
            if let Some(st) = &l.step {
                f.extend(st.drift_rate.iter().chain(st.drift_acceleration.iter().flatten()).chain(st.response_change.iter().flatten()).chain(st.de.iter()));
                f.push(st.dt);
            }
        }
        f.extend(p.factored.iter().flatten());
    }
    f.into_iter().map(f64::to_bits).collect()
}

/// Checkpoint equality with f64 compared by bits (NaN != NaN under `==`).
fn assert_bit_identical(a: &Checkpoint, b: &Checkpoint) {
    assert_eq!(floats(a), floats(b));
    let strip = |c: &Checkpoint| {
        format!(
            "{:?}",
            Checkpoint {
                model: ModelState { u: vec![], history: vec![], target: vec![], f_ext: vec![], time: 0.0, previous_du: vec![], previous_dt: 0.0, ..c.model.clone() },
                points: None,
                peak_load: 0.0,
                ..c.clone()
            }
        )
    };
    assert_eq!(strip(a), strip(b));
    let flags = |c: &Checkpoint| c.points.iter().flatten().map(|p| (p.localized, p.lu, p.linearization.is_some(), p.factored.is_some())).collect::<Vec<_>>();
    assert_eq!(flags(a), flags(b));
}

fn write(dir: &Path, name: &str, bytes: &[u8]) -> PathBuf {
    let p = dir.join(name);
    std::fs::write(&p, bytes).unwrap();
    p
}

/// Source: restarts must be bit-identical (README, restart), so every f64 must come back with
/// its exact bits, NaN payloads and signs included. Expected: the bits that were written.
#[test]
fn special_values_round_trip_bit_exactly() {
    let dir = scratch("roundtrip");
    let path = dir.join("checkpoint.bin");
    let c = checkpoint();
    c.write(&path).unwrap();
    let back = Checkpoint::read(&path, c.config_hash).unwrap();
    assert_bit_identical(&c, &back);
    assert!(floats(&c).iter().filter(|b| SPECIAL.contains(b)).count() > 100, "the case holds the special values");
}

/// Source: the header this crate defines (8-byte magic `MFRACCKP`, u32 little-endian version)
/// and postcard's wire format specification (an f64 is its IEEE 754 bits as 8 little-endian
/// bytes, a u64 an unsigned LEB128 varint). Expected: the file starts with the header, then
/// the config hash as a varint, the step 17 as one byte, the length 10 of `model.u` as one
/// byte, then `model.u`'s ten values as 80 raw little-endian bytes.
#[test]
fn the_file_is_the_header_then_postcard() {
    let dir = scratch("wire");
    let path = dir.join("checkpoint.bin");
    let c = checkpoint();
    c.write(&path).unwrap();
    let bytes = std::fs::read(&path).unwrap();
    assert_eq!(&bytes[..8], b"MFRACCKP");
    assert_eq!(bytes[8..12], VERSION.to_le_bytes());
    assert_eq!(VERSION, 8);
    // The last four bytes: the CRC-32 (IEEE) of everything before them.
    let (body, crc) = bytes.split_at(bytes.len() - 4);
    assert_eq!(crc, crc32fast::hash(body).to_le_bytes());
    let mut expected = Vec::new();
    let mut h = c.config_hash;
    while h >= 0x80 {
        expected.push((h as u8 & 0x7f) | 0x80);
        h >>= 7;
    }
    expected.push(h as u8);
    expected.extend([17, 10]);
    SPECIAL.iter().for_each(|b| expected.extend(b.to_le_bytes()));
    assert_eq!(bytes[12..12 + expected.len()], expected[..]);
}

/// Source: the checkpoint contract (a damaged file is a clear error naming it, never a panic).
/// Setup: the valid file cut at every length from 0 to one byte short. Expected: every cut is
/// refused with the file's path in the message: no magic → not a checkpoint, a whole magic and
/// no room for a version and a checksum → damaged or truncated, longer → a checksum mismatch
/// (the last four bytes are no longer the CRC-32 of the rest).
#[test]
fn every_truncation_is_refused_naming_the_file() {
    let dir = scratch("truncated");
    let full = dir.join("full.bin");
    checkpoint().write(&full).unwrap();
    let bytes = std::fs::read(&full).unwrap();
    for cut in 0..bytes.len() {
        let p = write(&dir, "cut.bin", &bytes[..cut]);
        let err = Checkpoint::read(&p, checkpoint().config_hash).unwrap_err();
        assert!(err.to_string().starts_with(&p.display().to_string()), "cut {cut}: {err}");
        match cut {
            0..8 => assert!(matches!(err, CheckpointError::NotACheckpoint { .. }), "cut {cut}: {err}"),
            8..16 => assert!(matches!(err, CheckpointError::Corrupt { len, .. } if len == cut), "cut {cut}: {err}"),
            _ => assert!(matches!(err, CheckpointError::Checksum { len, .. } if len == cut), "cut {cut}: {err}"),
        }
    }
}

/// The file `bytes` with its CRC-32 trailer replaced by `body`'s (what a damage that also
/// rewrote the checksum would leave), to reach the decoder's own checks.
fn sealed(body: &[u8]) -> Vec<u8> {
    let mut out = body.to_vec();
    out.extend(crc32fast::hash(body).to_le_bytes());
    out
}

/// Source: the checkpoint contract. Setup: a valid file with (a) one byte appended before the
/// checksum, (b) the version word set to 7 (the layout before the checksum), (c) a wrong magic,
/// (d) the length of `model.u` replaced by a varint of 2^63 (a corrupt length must not make the
/// reader allocate 2^66 bytes: postcard reads only what the input holds), (e) a bool byte 2,
/// (f) eight bytes in the middle of the state overwritten (the issue-34 case: a damage the
/// decoder alone accepts as other numbers). (a), (d), (e) carry a CRC-32 recomputed over the
/// damaged bytes. Expected: (a) trailing-bytes error, (b) a version error naming format 7 and
/// 8, (c) not a checkpoint, (d) and (e) damaged, (f) a checksum mismatch naming the file.
#[test]
fn damaged_or_foreign_files_are_typed_errors() {
    let dir = scratch("damaged");
    let full = dir.join("full.bin");
    let c = checkpoint();
    c.write(&full).unwrap();
    let bytes = std::fs::read(&full).unwrap();
    let read = |name: &str, b: &[u8]| Checkpoint::read(&write(&dir, name, b), c.config_hash).unwrap_err();

    let body = &bytes[..bytes.len() - 4];
    let mut trailing = body.to_vec();
    trailing.push(0);
    assert!(matches!(read("trailing.bin", &sealed(&trailing)), CheckpointError::Trailing { extra: 1, .. }));

    let mut old = bytes.clone();
    old[8..12].copy_from_slice(&7u32.to_le_bytes());
    let err = read("old.bin", &old);
    assert!(matches!(err, CheckpointError::Version { found: 7, .. }), "{err}");
    assert!(err.to_string().contains("format 7") && err.to_string().contains("format 8"), "{err}");

    let mut overwritten = bytes.clone();
    let mid = bytes.len() / 2;
    overwritten[mid..mid + 8].copy_from_slice(&1.5f64.to_le_bytes());
    assert_ne!(overwritten, bytes);
    let p = write(&dir, "overwritten.bin", &overwritten);
    let err = Checkpoint::read(&p, c.config_hash).unwrap_err();
    assert!(matches!(err, CheckpointError::Checksum { .. }), "{err}");
    assert!(err.to_string().starts_with(&p.display().to_string()) && err.to_string().contains("CRC-32"), "{err}");

    let mut magic = bytes.clone();
    magic[0] = b'X';
    assert!(matches!(read("magic.bin", &magic), CheckpointError::NotACheckpoint { .. }));

    // Header, then the hash varint (9 bytes for this hash), the step, then model.u's length.
    let at = 12 + 9 + 1;
    assert_eq!(bytes[at], 10, "model.u's length is where the wire format puts it");
    let mut huge = bytes[..at].to_vec();
    huge.extend([0x80, 0x80, 0x80, 0x80, 0x80, 0x80, 0x80, 0x80, 0x80, 0x01]);
    huge.extend(&body[at + 1..]);
    assert!(matches!(read("huge.bin", &sealed(&huge)), CheckpointError::Corrupt { .. }));

    // model.active follows model.u and model.history (10 values each, 1 length byte each).
    let active = at + 1 + 80 + 1 + 80 + 1;
    assert_eq!(bytes[active - 1..active + 3], [3, 1, 0, 1], "model.active is where the wire format puts it");
    let mut bad_bool = body.to_vec();
    bad_bool[active] = 2;
    assert!(matches!(read("bool.bin", &sealed(&bad_bool)), CheckpointError::Corrupt { .. }));
}

/// Source: the checkpoint contract (a checkpoint of other inputs is refused). Expected: the
/// other-configuration error, not a decode error.
#[test]
fn another_configuration_is_refused() {
    let dir = scratch("other");
    let path = dir.join("checkpoint.bin");
    checkpoint().write(&path).unwrap();
    assert!(matches!(Checkpoint::read(&path, 1), Err(CheckpointError::OtherConfig { .. })));
}
