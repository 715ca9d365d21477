//! A body that the `[[bc]]` entries do not hold against rigid motion is bad input: without
//! the check the solver factorized the singular tangent and "completed" with zero load.
mod common;
use common::{bin, tmpdir};

/// Source: the three rigid motions of a plane body (multifrac::supports). Setup: an elastic
/// square (two triangles) pulled on its right side with (a) no other support: free to move in
/// y and to rotate; (b) ux = 0 on the left side only: still free in y; (c) plus uy = 0 at one
/// corner: held. Expected: exit 2 from `run` and `check` for (a) and (b), naming the config,
/// `[[bc]]`, element 1 and the free motion; (c) runs.
#[test]
fn an_unsupported_body_is_refused_with_its_free_motion() {
    let dir = tmpdir("supports");
    std::fs::write(
        dir.join("square.inp"),
        "*Node\n1, 0, 0\n2, 10, 0\n3, 10, 10\n4, 0, 10\n*Element, type=CPE3, elset=Square\n1, 1, 2, 3\n2, 1, 3, 4\n*Nset, nset=Left\n1, 4\n*Nset, nset=Right\n2, 3\n*Nset, nset=Pin\n1\n",
    )
    .unwrap();
    let config = |bcs: &str| {
        format!(
            "[analysis]\nkind = \"single\"\nplane = \"strain\"\ntime = 1.0\nsteps = 1\n[mesh]\nfile = \"square.inp\"\n[materials.m]\nmodel = \"elastic\"\nE = 100.0\nnu = 0.25\n\
             [assign]\nSquare = \"m\"\n{bcs}[[bc]]\nnset = \"Right\"\nux = 0.1\n"
        )
    };
    let cases = [
        ("none", String::new(), Some("translate in y")),
        ("left", "[[bc]]\nnset = \"Left\"\nux = 0.0\n".to_string(), Some("translate in y")),
        ("held", "[[bc]]\nnset = \"Left\"\nux = 0.0\n[[bc]]\nnset = \"Pin\"\nuy = 0.0\n".to_string(), None),
    ];
    for (name, bcs, free) in cases {
        let cfg = dir.join(format!("{name}.toml"));
        std::fs::write(&cfg, config(&bcs)).unwrap();
        for cmd in [vec!["run", cfg.to_str().unwrap(), "--no-plots", "--out", dir.join(name).to_str().unwrap()], vec!["check", cfg.to_str().unwrap()]] {
            let o = bin().args(&cmd).output().unwrap();
            let err = String::from_utf8_lossy(&o.stderr);
            match free {
                Some(motion) => {
                    assert_eq!(o.status.code(), Some(2), "{name} {}: {err}", cmd[0]);
                    for part in [&format!("{name}.toml"), "[[bc]]", "element 1", motion] {
                        assert!(err.contains(part), "{name} {}: {err:?} lacks {part:?}", cmd[0]);
                    }
                }
                None => assert!(o.status.success(), "{name} {}: {err}", cmd[0]),
            }
        }
    }
}
