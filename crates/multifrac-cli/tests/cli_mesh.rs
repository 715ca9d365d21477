//! `multifrac mesh`: the example PREP files run and their meshes read back with the expected
//! sets, the generator reaches its target fraction reproducibly, and bad inputs exit with code 2
//! naming the file, line and key. The built binary is run in a temporary copy of
//! examples/meshes so tests never write into the repository or into each other's files.
use multifrac::mesh::{Cell, Mesh};
use std::path::{Path, PathBuf};
use std::process::{Command, Output};

fn examples_dir() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../../examples/meshes")
}

/// A fresh temporary directory holding copies of the example inputs (toml, png, inp).
fn workdir(name: &str) -> PathBuf {
    let dir = std::env::temp_dir().join(format!("multifrac-cli-mesh-{name}-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).unwrap();
    for e in std::fs::read_dir(examples_dir()).unwrap() {
        let p = e.unwrap().path();
        let ext = p.extension().and_then(|x| x.to_str()).unwrap_or("");
        if matches!(ext, "toml" | "png") || p.file_name().is_some_and(|n| n == "case2_input.inp") {
            std::fs::copy(&p, dir.join(p.file_name().unwrap())).unwrap();
        }
    }
    dir
}

fn run(args: &[&str]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_multifrac")).args(args).output().unwrap()
}

fn mesh_cmd(config: &Path, out: &Path) -> Output {
    run(&["mesh", config.to_str().unwrap(), "--out", out.to_str().unwrap()])
}

fn stderr(o: &Output) -> String {
    String::from_utf8_lossy(&o.stderr).into_owned()
}

fn read(path: &Path) -> Mesh {
    multifrac::io::read_inp(path).unwrap_or_else(|e| panic!("{}: {e}", path.display())).mesh
}

fn tri_area(m: &Mesh, set: &str) -> f64 {
    m.element_set(set).unwrap_or(&[]).iter().filter_map(|&e| if let Cell::Tri3(t) = m.cells[e] { Some(m.signed_area(t)) } else { None }).sum()
}

/// Every cohesive element's facing nodes coincide (COH2D4: 0↔3, 1↔2) and its faces have
/// length > 0; returns the number of cohesive elements.
fn check_cohesive_pairs(m: &Mesh) -> usize {
    let mut n = 0;
    for c in &m.cells {
        if let Cell::Cohesive4(q) = c {
            let p = q.map(|v| m.nodes[v]);
            let d = |a: [f64; 2], b: [f64; 2]| ((a[0] - b[0]).powi(2) + (a[1] - b[1]).powi(2)).sqrt();
            let len = d(p[0], p[1]);
            assert!(len > 0.0, "cohesive element {q:?} has a zero-length face");
            assert!(d(p[0], p[3]) <= 1e-12 * len && d(p[1], p[2]) <= 1e-12 * len, "cohesive element {q:?}: node pairs do not coincide: {p:?}");
            n += 1;
        }
    }
    n
}

/// Every node of a boundary set lies on that side of the bounding box, and every node on the
/// side is in it (duplicates included).
fn check_boundary_sets(m: &Mesh) {
    let (x0, x1) = m.nodes.iter().fold((f64::MAX, f64::MIN), |(a, b), p| (a.min(p[0]), b.max(p[0])));
    let (y0, y1) = m.nodes.iter().fold((f64::MAX, f64::MIN), |(a, b), p| (a.min(p[1]), b.max(p[1])));
    let tol = 1e-9 * (x1 - x0).max(y1 - y0);
    for (name, axis, v) in [("Left", 0, x0), ("Right", 0, x1), ("Bottom", 1, y0), ("Top", 1, y1)] {
        let set = m.node_set(name).unwrap_or_else(|| panic!("node set {name} missing"));
        let expect: Vec<usize> = (0..m.num_nodes()).filter(|&i| (m.nodes[i][axis] - v).abs() <= tol).collect();
        let mut got = set.to_vec();
        got.sort_unstable();
        assert_eq!(got, expect, "node set {name} is not exactly the nodes on that side");
    }
}

// Source: the `multifrac mesh` contract (README, "The command line"; examples/meshes/README.md): sets
// Phase1/Phase2/Cohesive/Adhesive, boundary sets with every duplicate; beam sets Midline/Supports/Load/Pin.
// Setup: every examples/meshes/*.toml is meshed; the .inp is read back by the library reader.
// Expected: exit 0, the listed sets non-empty, cohesive node pairs coincide to 1e-12 of the
// face length (they are copies of one node, so only round-off could separate them), the
// triangles tile the bounding box (area sum = box area to 1e-9, i.e. round-off), and each RVE's
// Phase2 area fraction is within 1 % of the target its toml states (the polygons preserve the
// particle areas; the image case loses < 1 % to pixelation); beam_4pb's interfaces lie in its
// Midline zone.
#[test]
fn every_example_runs_and_reads_back_with_its_sets() {
    let dir = workdir("examples");
    let rve = ["Phase1", "Phase2", "Cohesive", "Adhesive"];
    let cases: [(&str, &[&str], Option<f64>); 10] = [
        ("rve_circle", &rve, Some(0.2)),
        ("rve_circle_periodic", &rve, Some(0.2)),
        ("rve_hellipse", &rve, Some(0.2)),
        ("rve_vellipse", &rve, Some(0.2)),
        ("rve_fibres", &rve, Some(0.55)),
        ("rve_image", &rve, Some(0.55)),
        ("case2_import", &["Phase1", "Phase2", "CZ", "Cohesive", "Adhesive"], Some(0.15)),
        ("beam_3pb", &["Beam", "Midline", "Far"], None),
        ("beam_3pb_midline", &["Beam", "Midline", "Far"], None),
        ("beam_4pb", &["Beam", "Midline", "Far", "Cohesive"], None),
    ];
    let mut seen: Vec<String> = std::fs::read_dir(&dir)
        .unwrap()
        .filter_map(|e| e.ok())
        .map(|e| e.path())
        .filter(|p| p.extension().is_some_and(|x| x == "toml"))
        .map(|p| p.file_stem().unwrap().to_string_lossy().into_owned())
        .collect();
    seen.sort();
    let mut listed: Vec<String> = cases.iter().map(|c| c.0.to_string()).collect();
    listed.sort();
    assert_eq!(seen, listed, "every example toml must be covered by this test");
    for (name, esets, fraction) in cases {
        let out = dir.join(format!("{name}.inp"));
        let o = mesh_cmd(&dir.join(format!("{name}.toml")), &out);
        assert!(o.status.success(), "{name}: {}", stderr(&o));
        let m = read(&out);
        for s in esets {
            assert!(m.element_set(s).is_some_and(|v| !v.is_empty()), "{name}: element set {s} missing or empty");
        }
        check_boundary_sets(&m);
        let ncoh = check_cohesive_pairs(&m);
        assert_eq!(ncoh > 0, esets.contains(&"Cohesive"), "{name}: cohesive elements present iff expected");
        let b = multifrac_bbox(&m);
        let total: f64 = m.cells.iter().filter_map(|c| if let Cell::Tri3(t) = c { Some(m.signed_area(*t)) } else { None }).sum();
        assert!((total - b).abs() <= 1e-9 * b, "{name}: triangles cover {total}, box {b}");
        if let Some(f) = fraction {
            let got = tri_area(&m, "Phase2") / total;
            assert!((got - f).abs() <= 0.01 * f, "{name}: Phase2 fraction {got}, expected {f}");
        }
        if name == "beam_4pb" {
            // Zone = Midline (x in 60 ± 6): every interface lies inside or on the band edge.
            for c in &m.cells {
                if let Cell::Cohesive4(q) = c {
                    assert!(q.iter().all(|&v| (m.nodes[v][0] - 60.0).abs() <= 6.0 + 1e-9), "beam_4pb: interface {q:?} outside the Midline band");
                }
            }
        }
        if name.starts_with("beam") {
            for s in ["Supports", "Load", "Pin"] {
                assert!(m.node_set(s).is_some_and(|v| !v.is_empty()), "{name}: node set {s} missing");
            }
        }
    }
    std::fs::remove_dir_all(&dir).ok();
}

fn multifrac_bbox(m: &Mesh) -> f64 {
    let (x0, x1) = m.nodes.iter().fold((f64::MAX, f64::MIN), |(a, b), p| (a.min(p[0]), b.max(p[0])));
    let (y0, y1) = m.nodes.iter().fold((f64::MAX, f64::MIN), |(a, b), p| (a.min(p[1]), b.max(p[1])));
    (x1 - x0) * (y1 - y0)
}

// Source: the examples use these meshes (README, "Examples": `multifrac mesh` regenerates them byte for byte).
// Setup: regenerate rve_circle, rve_hellipse, rve_vellipse, beam_3pb (and the image
// rve_fibres.png that rve_image.toml reads) from their tomls in a scratch copy.
// Expected: byte-identical to the committed .inp (so `multifrac mesh examples/meshes/X.toml`
// reproduces them); the RVEs have 1000–3000 DOFs; the beam spans 110 × 25 with a Midline band
// of width 10 (all Midline centroids within 5 of x = 55, every element within 5 in it).
#[test]
fn committed_example_meshes_are_reproduced_by_their_tomls() {
    let dir = workdir("committed");
    let o = mesh_cmd(&dir.join("rve_fibres.toml"), &dir.join("rve_fibres.inp"));
    assert!(o.status.success(), "rve_fibres: {}", stderr(&o));
    assert!(
        std::fs::read(dir.join("rve_fibres.png")).unwrap() == std::fs::read(examples_dir().join("rve_fibres.png")).unwrap(),
        "rve_fibres.png differs from what rve_fibres.toml writes"
    );
    for name in ["rve_circle", "rve_hellipse", "rve_vellipse", "beam_3pb", "beam_3pb_midline"] {
        let out = dir.join(format!("{name}.inp"));
        let o = mesh_cmd(&dir.join(format!("{name}.toml")), &out);
        assert!(o.status.success(), "{name}: {}", stderr(&o));
        let committed = std::fs::read(examples_dir().join(format!("{name}.inp"))).unwrap();
        assert!(std::fs::read(&out).unwrap() == committed, "{name}.inp differs from its toml's output: regenerate with `multifrac mesh examples/meshes/{name}.toml`");
        let m = read(&out);
        if name.starts_with("rve") {
            let dofs = 2 * m.num_nodes();
            assert!((1000..=3000).contains(&dofs), "{name}: {dofs} DOFs");
        } else {
            assert!((multifrac_bbox(&m) - 110.0 * 25.0).abs() < 1e-9);
            let mid: std::collections::BTreeSet<usize> = m.element_set("Midline").unwrap().iter().copied().collect();
            for (e, c) in m.cells.iter().enumerate() {
                let xc = c.nodes().iter().map(|&v| m.nodes[v][0]).sum::<f64>() / 3.0;
                let half_band = if name == "beam_3pb" { 5.0 } else { 2.5 };
                assert_eq!(mid.contains(&e), (xc - 55.0).abs() < half_band, "element {e} at x = {xc}");
            }
        }
    }
    std::fs::remove_dir_all(&dir).ok();
}

// Source: reproducible generation (same seed → identical file) and the generator's target (0.55
// monodisperse circles within ±0.01; the fibre fraction of the dissertation's Figure 5.13).
// Setup: rve_fibres.toml twice with the same seed, once with another seed.
// Expected: same seed → byte-identical .inp and PNG; another seed → a different .inp that
// still reaches 0.55 ± 0.01 (Phase2 triangle area over total, recomputed from the mesh).
#[test]
fn generated_fibres_reach_055_and_the_seed_fixes_the_file() {
    let dir = workdir("seed");
    let cfg = dir.join("rve_fibres.toml");
    let (a, b) = (dir.join("a.inp"), dir.join("b.inp"));
    let o = mesh_cmd(&cfg, &a);
    assert!(o.status.success(), "{}", stderr(&o));
    let png_a = std::fs::read(dir.join("rve_fibres.png")).unwrap();
    assert!(mesh_cmd(&cfg, &b).status.success());
    assert!(std::fs::read(&a).unwrap() == std::fs::read(&b).unwrap(), "same seed gave different .inp files");
    assert!(std::fs::read(dir.join("rve_fibres.png")).unwrap() == png_a, "same seed gave different PNGs");
    let text = std::fs::read_to_string(&cfg).unwrap().replace("seed = 7", "seed = 8");
    let other = dir.join("other.toml");
    std::fs::write(&other, text).unwrap();
    let c = dir.join("c.inp");
    let o = mesh_cmd(&other, &c);
    assert!(o.status.success(), "{}", stderr(&o));
    assert!(std::fs::read(&a).unwrap() != std::fs::read(&c).unwrap(), "another seed gave the same mesh");
    for p in [&a, &c] {
        let m = read(p);
        let total: f64 = m.cells.iter().filter_map(|c| if let Cell::Tri3(t) = c { Some(m.signed_area(*t)) } else { None }).sum();
        let f = tri_area(&m, "Phase2") / total;
        assert!((f - 0.55).abs() <= 0.01, "{}: fraction {f}", p.display());
    }
    std::fs::remove_dir_all(&dir).ok();
}

// Source: the `multifrac mesh` contract (report on stderr; default output next to the PREP file).
// Setup: rve_circle.toml without --out, with png and vtu/msh outputs switched on.
// Expected: rve_circle.inp, .vtu, .msh and rve_circle_mesh.png appear next to the toml; the report names the
// particle count, area fraction, mesh stats, cohesive counts, RCM bandwidths and the files;
// the .msh reads back to the same mesh as the .inp (same nodes, cells and sets); an --out
// that is not .inp is bad input (exit 2).
#[test]
fn default_output_extra_formats_and_report() {
    let dir = workdir("default");
    let cfg = dir.join("rve_circle.toml");
    let text = std::fs::read_to_string(&cfg).unwrap().replace("[output]", "[output]\nvtu = true\nmsh = true\npng = true");
    std::fs::write(&cfg, text).unwrap();
    let o = run(&["mesh", cfg.to_str().unwrap()]);
    let err = stderr(&o);
    assert!(o.status.success(), "{err}");
    for ext in ["inp", "vtu", "msh"] {
        assert!(dir.join(format!("rve_circle.{ext}")).is_file(), "rve_circle.{ext} not written:\n{err}");
    }
    let png = std::fs::read(dir.join("rve_circle_mesh.png")).unwrap();
    assert_eq!(&png[..8], b"\x89PNG\r\n\x1a\n", "the mesh figure is not a PNG");
    for needle in ["particles: 1", "area fraction 0.2000", "triangles", "angle min", "Cohesive", "Adhesive", "RCM bandwidth", "rve_circle_mesh.png"] {
        assert!(err.contains(needle), "report lacks `{needle}`:\n{err}");
    }
    let o = mesh_cmd(&cfg, &dir.join("other.msh"));
    assert_eq!(o.status.code(), Some(2), "--out with a non-.inp extension must be bad input: {}", stderr(&o));
    assert!(stderr(&o).contains("--out"), "{}", stderr(&o));
    let inp = read(&dir.join("rve_circle.inp"));
    let msh = multifrac::io::read_msh(&dir.join("rve_circle.msh")).unwrap().mesh;
    assert_eq!(inp.nodes, msh.nodes);
    assert_eq!(inp.cells, msh.cells);
    assert_eq!(inp.element_sets, msh.element_sets);
    std::fs::remove_dir_all(&dir).ok();
}

/// Writes `text` as a PREP file, runs it, and checks exit code 2 with a message naming
/// `file:line` and every needle.
fn expect_bad(dir: &Path, name: &str, text: &str, line: Option<usize>, needles: &[&str]) {
    let cfg = dir.join(format!("{name}.toml"));
    std::fs::write(&cfg, text).unwrap();
    let o = mesh_cmd(&cfg, &dir.join(format!("{name}.inp")));
    let err = stderr(&o);
    assert_eq!(o.status.code(), Some(2), "{name}: expected exit code 2, got {:?}:\n{err}", o.status.code());
    assert!(err.contains(cfg.to_str().unwrap()), "{name}: message does not name the file:\n{err}");
    if let Some(l) = line {
        let named = err.contains(&format!("{}:{l}:", cfg.display())) || err.contains(&format!("line {l}"));
        assert!(named, "{name}: message does not name line {l}:\n{err}");
    }
    for n in needles {
        assert!(err.contains(n), "{name}: message lacks `{n}`:\n{err}");
    }
    assert!(!dir.join(format!("{name}.inp")).exists(), "{name}: a mesh was written despite the error");
}

/// A grayscale PNG of one gray level (stored deflate blocks, so no encoder is needed).
fn uniform_png(w: u32, h: u32, gray: u8) -> Vec<u8> {
    fn crc32(data: &[u8]) -> u32 {
        let mut c = 0xFFFF_FFFFu32;
        for &b in data {
            c ^= b as u32;
            for _ in 0..8 {
                c = if c & 1 != 0 { 0xEDB8_8320 ^ (c >> 1) } else { c >> 1 };
            }
        }
        !c
    }
    fn chunk(out: &mut Vec<u8>, kind: &[u8], data: &[u8]) {
        out.extend((data.len() as u32).to_be_bytes());
        let mut body = kind.to_vec();
        body.extend(data);
        out.extend(&body);
        out.extend(crc32(&body).to_be_bytes());
    }
    let mut raw = Vec::new();
    for _ in 0..h {
        raw.push(0u8); // filter: none
        raw.extend(std::iter::repeat_n(gray, w as usize));
    }
    // zlib stream: header, stored blocks (≤ 65535 bytes each), Adler-32.
    let mut z = vec![0x78, 0x01];
    let blocks: Vec<&[u8]> = raw.chunks(65535).collect();
    for (i, b) in blocks.iter().enumerate() {
        z.push((i + 1 == blocks.len()) as u8);
        z.extend((b.len() as u16).to_le_bytes());
        z.extend((!(b.len() as u16)).to_le_bytes());
        z.extend(*b);
    }
    let (mut s1, mut s2) = (1u32, 0u32);
    for &b in &raw {
        s1 = (s1 + b as u32) % 65521;
        s2 = (s2 + s1) % 65521;
    }
    z.extend(((s2 << 16) | s1).to_be_bytes());
    let mut png = vec![0x89, b'P', b'N', b'G', 0x0D, 0x0A, 0x1A, 0x0A];
    let mut ihdr = Vec::new();
    ihdr.extend(w.to_be_bytes());
    ihdr.extend(h.to_be_bytes());
    ihdr.extend([8, 0, 0, 0, 0]); // 8-bit grayscale
    chunk(&mut png, b"IHDR", &ihdr);
    chunk(&mut png, b"IDAT", &z);
    chunk(&mut png, b"IEND", &[]);
    png
}

// Source: README, "The command line" (exit code 2, message names file, line/key and what was
// expected); an image with no particles is a clear error, not an empty mesh.
// Setup: small PREP files, each with one defect: unknown key, fraction 1.5, growth_rate 2.5,
// unknown kind, a key of another kind, missing image file, uniform (particle-free) image,
// unknown [output] plane, an import whose zone set does not exist, a missing required key, a
// negative pixel size, a specimen with interfaces but no zone, `periodic` not a boolean, and
// `periodic` on a specimen (a structured grid, not an RVE).
// Expected: exit code 2, the file path and the defect's line in the message, the key named,
// and no mesh written.
#[test]
fn bad_inputs_exit_2_naming_file_line_and_key() {
    let dir = workdir("bad");
    let single = |fraction: &str, mesh_extra: &str| {
        format!("[geometry]\nkind = \"single\"\nshape = \"circle\"\nwidth = 1.0\nfraction = {fraction}\n\n[mesh]\nmax_size = 0.25\n{mesh_extra}")
    };
    expect_bad(&dir, "unknown_key", &single("0.2", "colour = \"red\"\n"), Some(9), &["colour"]);
    expect_bad(&dir, "fraction", &single("1.5", ""), Some(5), &["geometry.fraction", "1.5"]);
    expect_bad(&dir, "growth", &single("0.2", "growth_rate = 2.5\n"), Some(9), &["mesh.growth_rate", "2.5"]);
    expect_bad(&dir, "periodic_type", &single("0.2", "periodic = \"yes\"\n"), Some(9), &["periodic", "bool"]);
    expect_bad(&dir, "kind", "[geometry]\nkind = \"sphere\"\n", Some(2), &["geometry.kind", "sphere"]);
    expect_bad(&dir, "other_kind_key", "[geometry]\nkind = \"single\"\nwidth = 1.0\nfraction = 0.2\ncount = 3\n[mesh]\nmax_size = 0.2\n", Some(5), &["geometry.count", "single"]);
    expect_bad(&dir, "plane", &format!("{}\n[output]\nplane = \"axisymmetric\"\n", single("0.2", "")), Some(11), &["output.plane", "axisymmetric"]);
    let image = |file: &str| format!("[geometry]\nkind = \"image\"\nfile = \"{file}\"\nwidth = 1.0\n\n[mesh]\nmax_size = 0.1\n");
    expect_bad(&dir, "missing_image", &image("nowhere.png"), Some(3), &["geometry.file", "nowhere.png"]);
    std::fs::write(dir.join("blank.png"), uniform_png(64, 64, 128)).unwrap();
    expect_bad(&dir, "blank_image", &image("blank.png"), Some(3), &["geometry.file", "no particle"]);
    expect_bad(&dir, "zone", "[geometry]\nkind = \"import\"\nfile = \"case2_input.inp\"\n[cohesive]\nzone_sets = [\"Crack\"]\n", Some(5), &["cohesive.zone_sets", "Crack"]);
    expect_bad(&dir, "missing_key", "[geometry]\nkind = \"generate\"\nwidth = 1.0\ntarget_fraction = 0.3\n[mesh]\nmax_size = 0.1\n", Some(1), &["count", "kind = \"generate\""]);
    expect_bad(
        &dir,
        "pixel",
        "[geometry]\nkind = \"generate\"\nwidth = 1.0\ncount = 2\ntarget_fraction = 0.3\nimage = \"m.png\"\nimage_pixel_size = -1.0\n[mesh]\nmax_size = 0.1\n",
        Some(7),
        &["geometry.image_pixel_size"],
    );
    assert!(!dir.join("m.png").exists(), "the image was written despite the error");
    expect_bad(
        &dir,
        "specimen_periodic",
        "[geometry]\nkind = \"specimen\"\nspecimen = \"tension\"\nwidth = 10.0\nheight = 10.0\n[mesh]\nmax_size = 2.0\nperiodic = true\n",
        None,
        &["mesh.periodic", "specimen"],
    );
    expect_bad(
        &dir,
        "beam_zone",
        "[geometry]\nkind = \"specimen\"\nspecimen = \"tension\"\nwidth = 10.0\nheight = 10.0\n[mesh]\nmax_size = 2.0\n[cohesive]\nenabled = true\n",
        Some(8),
        &["cohesive", "zone_sets"],
    );
    std::fs::remove_dir_all(&dir).ok();
}

// Issue 33 ("count = 6 reported as particles: 8"): the mesh report counts whole particles and
// pieces clipped at the border apart. Setup: 6 generated circles at fraction 0.3 (seed 5). The
// expectation is derived from the generated layout itself (multifrac_pre::generate with the same
// keys), not from the mesh: a circle inside the cell is one whole piece; one crossing a side of
// the periodic cell is cut into 2 pieces (itself and its image), one crossing a corner into 4.
// Expected: `particles: W whole + C clipped at the border (W + C pieces); generated 6, K of them
// crossing the border`, with W, C and K so counted (the seed is chosen so that K > 0).
#[test]
fn generated_particles_report_whole_and_clipped_pieces() {
    use multifrac_pre::generate::{generate, GeneratorConfig};
    let dir = workdir("clipped");
    let cfg = dir.join("six.toml");
    std::fs::write(
        &cfg,
        "[geometry]\nkind = \"generate\"\nwidth = 1.0\ncount = 6\ntarget_fraction = 0.3\nmin_gap = 0.02\nseed = 5\n[mesh]\nmax_size = 0.05\n[output]\npng = false\n",
    )
    .unwrap();
    let o = mesh_cmd(&cfg, &dir.join("six.inp"));
    let err = stderr(&o);
    assert!(o.status.success(), "{err}");
    let m = generate(&GeneratorConfig::circles(1.0, 6, 0.3, 0.02, 5)).unwrap();
    let (mut whole, mut clipped, mut crossing) = (0, 0, 0);
    for p in &m.particles {
        let r = p.a;
        let cx = usize::from(p.center[0] - r < 0.0 || p.center[0] + r > 1.0);
        let cy = usize::from(p.center[1] - r < 0.0 || p.center[1] + r > 1.0);
        if cx + cy == 0 {
            whole += 1;
        } else {
            crossing += 1;
            clipped += (1 + cx) * (1 + cy);
        }
    }
    assert!(crossing > 0, "seed 5 gives no crossing particle: pick another");
    let expected = format!("particles: {whole} whole + {clipped} clipped at the border ({} pieces); generated 6, {crossing} of them crossing the border", whole + clipped);
    assert!(err.contains(&expected), "expected {expected:?} in:\n{err}");
}
