//! The checker's trusted base: `certificate/` (wire format and check) and
//! `kernel/` (with the policy bound, `kernel/policy/`) may use only the
//! spec, exact geometry, bounded file reading, the floating-point mode and
//! the kernel itself, never the grid, the topology, the class analysis, a
//! solver, the simulator or the trainer (ARCHITECTURE.md, "The trusted
//! base").

use std::path::Path;

const ALLOWED: [&str; 7] = [
    "spec",
    "geometry",
    "kernel",
    "files",
    "certificate",
    "verdict",
    "fpu",
];
/// What spec/ may use: it sits under everything but geometry, the
/// vocabulary and bounded file reading.
const SPEC_ALLOWED: [&str; 4] = ["spec", "geometry", "files", "verdict"];
const FORBIDDEN_CRATES: [&str; 3] = ["clarabel", "candle_core", "tract_onnx"];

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

/// The top-level modules (`crate::X`) a file names, with their lines.
fn crate_uses(text: &str) -> Vec<(usize, String)> {
    let mut out = Vec::new();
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
            out.push((n + 1, module));
        }
    }
    out
}

/// Every .rs file under `dir`, recursively.
fn all_sources(dir: &Path) -> Vec<(String, String)> {
    let mut v = Vec::new();
    for e in std::fs::read_dir(dir).expect("dir") {
        let p = e.expect("entry").path();
        if p.is_dir() {
            v.extend(all_sources(&p));
        } else if p.extension().is_some_and(|x| x == "rs") {
            v.push((
                p.display().to_string(),
                std::fs::read_to_string(&p).expect("read"),
            ));
        }
    }
    v
}

#[test]
fn spec_uses_only_geometry_the_vocabulary_and_file_reading() {
    let root = Path::new(env!("CARGO_MANIFEST_DIR")).join("src");
    let mut seen = 0;
    for (path, text) in sources(&root.join("spec")) {
        for (line, module) in crate_uses(&text) {
            seen += 1;
            assert!(
                SPEC_ALLOWED.contains(&module.as_str()),
                "{path}:{line}: spec uses crate::{module}"
            );
        }
    }
    assert!(seen > 5, "the scan saw spec's imports ({seen})");
}

#[test]
fn the_top_level_modules_import_each_other_without_a_cycle() {
    // the module graph from `crate::X` in every file of module M (src/M.rs
    // or src/M/), then a depth-first search for a cycle
    let root = Path::new(env!("CARGO_MANIFEST_DIR")).join("src");
    let mut modules: Vec<String> = Vec::new();
    for e in std::fs::read_dir(&root).expect("src") {
        let p = e.expect("entry").path();
        let name = p.file_stem().expect("name").to_string_lossy().to_string();
        if p.is_dir()
            || (p.extension().is_some_and(|x| x == "rs") && name != "lib" && name != "main")
        {
            modules.push(name);
        }
    }
    modules.sort();
    let edges: Vec<Vec<usize>> = modules
        .iter()
        .map(|m| {
            let dir = root.join(m);
            let files = if dir.is_dir() {
                all_sources(&dir)
            } else {
                let p = root.join(format!("{m}.rs"));
                vec![(
                    p.display().to_string(),
                    std::fs::read_to_string(&p).expect("read"),
                )]
            };
            let mut to: Vec<usize> = files
                .iter()
                .flat_map(|(_, t)| crate_uses(t))
                .filter_map(|(_, u)| modules.iter().position(|x| *x == u))
                .filter(|&j| modules[j] != *m)
                .collect();
            to.sort();
            to.dedup();
            to
        })
        .collect();
    assert!(
        edges.iter().map(Vec::len).sum::<usize>() > 20,
        "the scan saw the imports"
    );
    // colours: 0 unvisited, 1 on the path, 2 done
    fn visit(
        i: usize,
        edges: &[Vec<usize>],
        colour: &mut [u8],
        path: &mut Vec<usize>,
    ) -> Option<Vec<usize>> {
        colour[i] = 1;
        path.push(i);
        for &j in &edges[i] {
            if colour[j] == 1 {
                let at = path.iter().position(|&x| x == j).expect("on the path");
                return Some(path[at..].to_vec());
            }
            if colour[j] == 0
                && let Some(c) = visit(j, edges, colour, path)
            {
                return Some(c);
            }
        }
        path.pop();
        colour[i] = 2;
        None
    }
    let mut colour = vec![0u8; modules.len()];
    for i in 0..modules.len() {
        if colour[i] == 0
            && let Some(c) = visit(i, &edges, &mut colour, &mut Vec::new())
        {
            let names: Vec<&str> = c.iter().map(|&k| modules[k].as_str()).collect();
            panic!(
                "an import cycle among the top-level modules: {}",
                names.join(" -> ")
            );
        }
    }
}

#[test]
fn check_depends_only_on_spec_geometry_and_the_kernel() {
    let root = Path::new(env!("CARGO_MANIFEST_DIR")).join("src");
    let mut files = sources(&root.join("certificate"));
    files.extend(sources(&root.join("kernel")));
    files.extend(sources(&root.join("kernel/policy")));
    files.extend(
        sources(&root)
            .into_iter()
            .filter(|(p, _)| p.ends_with("fpu.rs")),
    );
    let mut uses = 0;
    for (path, text) in &files {
        for (line, module) in crate_uses(text) {
            uses += 1;
            assert!(
                ALLOWED.contains(&module.as_str()),
                "{path}:{line}: the trusted base uses crate::{module}"
            );
        }
        for (n, line) in text.lines().enumerate() {
            let code = line.split("//").next().unwrap_or("");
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
