//! The checker's trusted base: `certificate/` (wire format and check) and
//! `kernel/` may use only the spec, exact geometry, bounded file reading and
//! the kernel itself, never the grid, the topology, the class analysis, a
//! solver or the trainer (ARCHITECTURE.md, "The trusted base").

use std::path::Path;

const ALLOWED: [&str; 5] = ["spec", "geometry", "kernel", "files", "certificate"];
const FORBIDDEN_CRATES: [&str; 2] = ["clarabel", "candle_core"];

fn sources(dir: &Path) -> Vec<(String, String)> {
    let mut v = Vec::new();
    for e in std::fs::read_dir(dir).expect("dir") {
        let p = e.expect("entry").path();
        if p.extension().is_some_and(|x| x == "rs") {
            v.push((
                p.display().to_string(),
                std::fs::read_to_string(&p).expect("read"),
            ));
        }
    }
    assert!(!v.is_empty(), "{} has sources", dir.display());
    v
}

#[test]
fn check_depends_only_on_spec_geometry_and_the_kernel() {
    let root = Path::new(env!("CARGO_MANIFEST_DIR")).join("src");
    let mut files = sources(&root.join("certificate"));
    files.extend(sources(&root.join("kernel")));
    let mut uses = 0;
    for (path, text) in &files {
        for (n, line) in text.lines().enumerate() {
            let code = line.split("//").next().unwrap_or("");
            for (at, _) in code.match_indices("crate::") {
                if at > 0 && code[..at].ends_with('$') {
                    continue;
                }
                let module: String = code[at + 7..]
                    .chars()
                    .take_while(|c| c.is_alphanumeric() || *c == '_')
                    .collect();
                uses += 1;
                assert!(
                    ALLOWED.contains(&module.as_str()),
                    "{path}:{}: the trusted base uses crate::{module}: {line}",
                    n + 1
                );
            }
            for c in FORBIDDEN_CRATES {
                assert!(
                    !code.contains(&format!("{c}::")),
                    "{path}:{}: the trusted base uses {c}: {line}",
                    n + 1
                );
            }
        }
    }
    assert!(uses > 10, "the scan saw the imports ({uses})");
}
