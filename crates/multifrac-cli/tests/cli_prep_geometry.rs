//! `[geometry]` of a PREP file: each kind (and each specimen) takes exactly its own keys, and
//! a misspelt key, a key of another kind, a missing required key or a value of the wrong type
//! is bad input (exit 2) naming the file, the line and the key.
//!
//! Source: README "The command line" and DESIGN.md §4 (bad input: exit code 2, the message
//! names the file, the line and the key); issue 16 item 3 (every unknown key anywhere is a
//! located error). The expected line of every message is the line on which the test wrote
//! the key (or the `[geometry]` header, line 1, for a key that is missing), and the names are
//! the ones written; nothing is taken from program output.
mod common;
use common::{bin, tmpdir};
use std::path::{Path, PathBuf};

/// One geometry kind: a PREP file that meshes, and one defect of each class.
struct Case {
    /// `kind = "…"` (and `specimen = "…"`) as the message must name them.
    context: &'static str,
    /// `[geometry]` lines (line 2 on).
    geometry: &'static [&'static str],
    /// `[mesh]` lines, empty for no `[mesh]` table.
    mesh: &'static str,
    /// A misspelt key line.
    typo: &'static str,
    /// A key line that another kind (or specimen) takes.
    other: &'static str,
    /// A required key to leave out.
    missing: &'static str,
    /// A key line with a value of the wrong type (replaces that key's line, or is added).
    wrong: &'static str,
}

const CASES: [Case; 9] = [
    Case {
        context: "kind = \"single\"",
        geometry: &["kind = \"single\"", "width = 1.0", "fraction = 0.2"],
        mesh: "max_size = 0.25",
        typo: "fracton = 0.2",
        other: "count = 3",
        missing: "fraction",
        wrong: "fraction = \"0.2\"",
    },
    Case {
        context: "kind = \"generate\"",
        geometry: &["kind = \"generate\"", "width = 1.0", "count = 3", "target_fraction = 0.2", "min_gap = 0.02"],
        mesh: "max_size = 0.1",
        typo: "target_fracion = 0.2",
        other: "fraction = 0.2",
        missing: "count",
        wrong: "count = 2.5",
    },
    Case {
        context: "kind = \"image\"",
        geometry: &["kind = \"image\"", "file = \"rve_fibres.png\"", "width = 1.0", "min_gap = 0.01"],
        mesh: "max_size = 0.1\ngrowth_rate = 1.5\nmin_angle_deg = 22.0",
        typo: "treshold = \"otsu\"",
        other: "seed = 3",
        missing: "width",
        wrong: "invert = 1",
    },
    Case {
        context: "kind = \"homogeneous\"",
        geometry: &["kind = \"homogeneous\"", "width = 1.0"],
        mesh: "max_size = 0.25",
        typo: "hieght = 1.0",
        other: "file = \"case2_input.inp\"",
        missing: "width",
        wrong: "height = true",
    },
    Case {
        context: "kind = \"import\"",
        geometry: &["kind = \"import\"", "file = \"case2_input.inp\""],
        mesh: "",
        typo: "flie = \"case2_input.inp\"",
        other: "width = 1.0",
        missing: "file",
        wrong: "file = 3",
    },
    Case {
        context: "kind = \"specimen\", specimen = \"tension\"",
        geometry: &["kind = \"specimen\"", "specimen = \"tension\"", "width = 10.0", "height = 10.0"],
        mesh: "max_size = 2.0",
        typo: "heigth = 10.0",
        other: "span = 10.0",
        missing: "height",
        wrong: "width = \"10\"",
    },
    Case {
        context: "kind = \"specimen\", specimen = \"shear\"",
        geometry: &["kind = \"specimen\"", "specimen = \"shear\"", "width = 10.0", "height = 5.0", "band_width = 2.0"],
        mesh: "max_size = 1.0",
        typo: "band_widht = 2.0",
        other: "notch_width = 1.0",
        missing: "width",
        wrong: "band_set = 7",
    },
    Case {
        context: "kind = \"specimen\", specimen = \"three_point_bending\"",
        geometry: &["kind = \"specimen\"", "specimen = \"three_point_bending\"", "span = 50.0", "height = 10.0", "overhang = 2.0"],
        mesh: "max_size = 5.0",
        typo: "overhnag = 1.0",
        other: "w = 50.0",
        missing: "span",
        wrong: "overhang = [1.0]",
    },
    Case {
        context: "kind = \"specimen\", specimen = \"four_point_bending\"",
        geometry: &["kind = \"specimen\"", "specimen = \"four_point_bending\"", "w = 120.0", "h = 30.0", "a = 10.0", "b = 40.0"],
        mesh: "max_size = 10.0",
        typo: "bandwidth = 12.0",
        other: "width = 120.0",
        missing: "a",
        wrong: "b = \"40\"",
    },
];

/// The key of a `key = value` line.
fn key(line: &str) -> &str {
    line.split('=').next().unwrap().trim()
}

/// A scratch directory with the image and mesh the image and import kinds read.
fn workdir(name: &str) -> PathBuf {
    let dir = tmpdir(&format!("prep-geometry-{name}"));
    let examples = Path::new(env!("CARGO_MANIFEST_DIR")).join("../../examples/meshes");
    for f in ["rve_fibres.png", "case2_input.inp"] {
        std::fs::copy(examples.join(f), dir.join(f)).unwrap();
    }
    dir
}

/// The PREP text with `[geometry]` on line 1 and these geometry lines, then `[mesh]`.
fn prep(geometry: &[String], mesh: &str) -> String {
    let mut text = format!("[geometry]\n{}\n", geometry.join("\n"));
    if !mesh.is_empty() {
        text += &format!("\n[mesh]\n{mesh}\n");
    }
    text
}

/// Writes `text` as `name.toml` and meshes it; (exit code, stderr, path, whether a mesh was
/// written).
fn mesh(dir: &Path, name: &str, text: &str) -> (Option<i32>, String, String, bool) {
    let cfg = dir.join(format!("{name}.toml"));
    std::fs::write(&cfg, text).unwrap();
    let out = dir.join(format!("{name}.inp"));
    let o = bin().args(["mesh", cfg.to_str().unwrap(), "--out", out.to_str().unwrap()]).output().unwrap();
    (o.status.code(), String::from_utf8_lossy(&o.stderr).into_owned(), cfg.display().to_string(), out.exists())
}

/// Meshes `text` and checks exit 2, no mesh, and every part in the message.
fn expect_bad(dir: &Path, name: &str, text: &str, parts: &[String]) {
    let (code, err, _, written) = mesh(dir, name, text);
    assert_eq!(code, Some(2), "{name}: {err}\n{text}");
    assert!(!written, "{name}: a mesh was written despite the error");
    for p in parts {
        assert!(err.contains(p.as_str()), "{name}: message lacks {p:?}:\n{err}\n--- config:\n{text}");
    }
}

/// 1-based line of the `[geometry]` line starting with `key =` in `text`.
fn line_of(text: &str, key_name: &str) -> usize {
    text.lines().position(|l| key(l) == key_name).map(|i| i + 1).unwrap_or_else(|| panic!("no {key_name} in {text}"))
}

/// Setup: every case's PREP file as written. Expected: it meshes (exit 0, mesh written), so
/// each defect below is the only thing wrong with its file.
#[test]
fn every_kind_meshes_as_written() {
    let dir = workdir("ok");
    for (k, c) in CASES.iter().enumerate() {
        let lines: Vec<String> = c.geometry.iter().map(|l| l.to_string()).collect();
        let (code, err, _, written) = mesh(&dir, &format!("ok{k}"), &prep(&lines, c.mesh));
        assert_eq!(code, Some(0), "{}: {err}", c.context);
        assert!(written, "{}: no mesh", c.context);
    }
    std::fs::remove_dir_all(&dir).ok();
}

/// Setup: each kind's file with a misspelt key, then with a key of another kind (or specimen),
/// added as the last `[geometry]` line. Expected: exit 2, `file:line:` of that line,
/// `geometry.<key>`, "unknown field" and the kind (and specimen) whose keys apply.
#[test]
fn misspelt_or_foreign_keys_are_located() {
    let dir = workdir("unknown");
    for (k, c) in CASES.iter().enumerate() {
        for (what, extra) in [("typo", c.typo), ("other", c.other)] {
            let mut lines: Vec<String> = c.geometry.iter().map(|l| l.to_string()).collect();
            lines.push(extra.to_string());
            let text = prep(&lines, c.mesh);
            let (dir_path, name) = (dir.join(format!("{what}{k}.toml")), format!("{what}{k}"));
            let line = line_of(&text, key(extra));
            assert_eq!(line, lines.len() + 1, "the added key is the last [geometry] line");
            let parts = [format!("{}:{line}:", dir_path.display()), format!("`geometry.{}`", key(extra)), "unknown field".to_string(), c.context.to_string()];
            expect_bad(&dir, &name, &text, &parts);
        }
    }
    std::fs::remove_dir_all(&dir).ok();
}

/// Setup: each kind's file without one required key. Expected: exit 2 at the `[geometry]`
/// header (line 1), naming `geometry`, the missing key and the kind (and specimen).
#[test]
fn missing_required_keys_are_located() {
    let dir = workdir("missing");
    for (k, c) in CASES.iter().enumerate() {
        let lines: Vec<String> = c.geometry.iter().filter(|l| key(l) != c.missing).map(|l| l.to_string()).collect();
        assert_eq!(lines.len() + 1, c.geometry.len(), "{}: the key to drop is written", c.context);
        let name = format!("missing{k}");
        let parts = [format!("{}:1:", dir.join(format!("{name}.toml")).display()), "`geometry`".to_string(), format!("`{}`", c.missing), c.context.to_string()];
        expect_bad(&dir, &name, &prep(&lines, c.mesh), &parts);
    }
    std::fs::remove_dir_all(&dir).ok();
}

/// Setup: each kind's file with one value of the wrong type (a string for a number, a float
/// for a count, a number for a flag or a name, an array). Expected: exit 2, `file:line:` of
/// that key, `geometry.<key>` and "invalid type".
#[test]
fn values_of_the_wrong_type_are_located() {
    let dir = workdir("type");
    for (k, c) in CASES.iter().enumerate() {
        let mut lines: Vec<String> = c.geometry.iter().filter(|l| key(l) != key(c.wrong)).map(|l| l.to_string()).collect();
        lines.push(c.wrong.to_string());
        let text = prep(&lines, c.mesh);
        let name = format!("type{k}");
        let line = line_of(&text, key(c.wrong));
        let parts = [format!("{}:{line}:", dir.join(format!("{name}.toml")).display()), format!("`geometry.{}`", key(c.wrong)), "invalid type".to_string()];
        expect_bad(&dir, &name, &text, &parts);
    }
    std::fs::remove_dir_all(&dir).ok();
}

/// Setup: the tags themselves: no `kind`, `kind = 1`, no `specimen` for a specimen, an
/// unknown specimen (line 3). Expected: exit 2; a missing tag at the header line naming it and
/// every kind (specimen) the README lists; a wrong one at its line naming the key.
#[test]
fn kind_and_specimen_tags_are_located() {
    let dir = workdir("tags");
    let path = |name: &str| dir.join(format!("{name}.toml")).display().to_string();
    let kinds = ["single", "generate", "image", "homogeneous", "import", "specimen"];
    let mut parts: Vec<String> = vec![format!("{}:1:", path("no_kind")), "`geometry`".into(), "`kind`".into()];
    parts.extend(kinds.iter().map(|k| format!("\"{k}\"")));
    expect_bad(&dir, "no_kind", "[geometry]\nwidth = 1.0\n[mesh]\nmax_size = 0.25\n", &parts);
    expect_bad(&dir, "kind_number", "[geometry]\nkind = 1\nwidth = 1.0\n", &[format!("{}:2:", path("kind_number")), "`geometry.kind`".into(), "string".into()]);
    let specimens = ["tension", "shear", "three_point_bending", "four_point_bending"];
    let mut parts: Vec<String> = vec![format!("{}:1:", path("no_specimen")), "`geometry`".into(), "`specimen`".into()];
    parts.extend(specimens.iter().map(|s| format!("\"{s}\"")));
    expect_bad(&dir, "no_specimen", "[geometry]\nkind = \"specimen\"\nwidth = 10.0\nheight = 10.0\n[mesh]\nmax_size = 2.0\n", &parts);
    let text = "[geometry]\nkind = \"specimen\"\nspecimen = \"torsion\"\nwidth = 10.0\nheight = 10.0\n[mesh]\nmax_size = 2.0\n";
    expect_bad(&dir, "torsion", text, &[format!("{}:3:", path("torsion")), "`geometry.specimen`".into(), "torsion".into(), "tension".into()]);
    std::fs::remove_dir_all(&dir).ok();
}

/// Setup: `[geometry]` as an inline table with an unknown key, as a number, and the table
/// misspelt. Expected: exit 2; the inline key at line 1 as `geometry.colour`; "expected a
/// table" for the number; the misspelt name at line 1 with `geometry` among the expected.
#[test]
fn geometry_written_otherwise_is_located() {
    let dir = workdir("forms");
    let path = |name: &str| dir.join(format!("{name}.toml")).display().to_string();
    let text = "geometry = { kind = \"single\", width = 1.0, fraction = 0.2, colour = 1 }\n[mesh]\nmax_size = 0.25\n";
    expect_bad(&dir, "inline", text, &[format!("{}:1:", path("inline")), "`geometry.colour`".into(), "unknown field".into()]);
    expect_bad(&dir, "number", "geometry = 3\n", &[format!("{}:1:", path("number")), "`geometry`".into(), "expected a table".into()]);
    let text = "[geometri]\nkind = \"single\"\nwidth = 1.0\nfraction = 0.2\n[mesh]\nmax_size = 0.25\n";
    expect_bad(&dir, "misspelt", text, &[path("misspelt"), "line 1".into(), "`geometri`".into(), "`geometry`".into()]);
    std::fs::remove_dir_all(&dir).ok();
}
