//! Broken specs: a message naming the file, line and key, exit 2, no panic,
//! nothing written.

mod common;
use common::*;
use std::path::Path;

const BASE: &str = SMALL_SPEC;

/// Writes `text` as bad.toml in a fresh folder and verifies it with --cert.
fn run_bad(text: &[u8]) -> (Run, tempfile::TempDir) {
    let dir = tempfile::tempdir().expect("tempdir");
    std::fs::write(dir.path().join("bad.toml"), text).expect("write");
    let r = topocert_in(
        dir.path(),
        &[
            "verify",
            "bad.toml",
            "--cert",
            "out.cert.json",
            "--render",
            "out.svg",
        ],
    );
    assert!(
        !dir.path().join("out.cert.json").exists(),
        "no certificate for a bad spec"
    );
    assert!(
        !dir.path().join("out.svg").exists(),
        "no picture for a bad spec"
    );
    (r, dir)
}

fn line_of(text: &str, needle: &str) -> usize {
    text.lines()
        .position(|l| l.contains(needle))
        .expect("needle")
        + 1
}

/// Asserts exit 2 and that stderr names the file, the line and the key.
fn expect_error(text: &str, needle_line: &str, key: &str) -> String {
    let (r, _d) = run_bad(text.as_bytes());
    assert_eq!(r.code, 2, "exit 2 for {key}: {}", r.stderr);
    let line = line_of(text, needle_line);
    assert!(
        r.stderr.contains("bad.toml"),
        "names the file: {}",
        r.stderr
    );
    assert!(
        r.stderr.contains(&format!("bad.toml:{line}")),
        "names line {line}: {}",
        r.stderr
    );
    assert!(r.stderr.contains(key), "names key {key}: {}", r.stderr);
    r.stderr
}

#[test]
fn unknown_key() {
    let t = BASE.replace("cell = 0.1", "cell = 0.1\ncolour = \"red\"");
    expect_error(&t, "colour", "colour");
}

#[test]
fn nan_coordinate() {
    let t = BASE.replace("at = [1.0, 1.0]", "at = [nan, 1.0]");
    expect_error(&t, "at = [nan", "init.at");
}

#[test]
fn negative_size() {
    let t = BASE.replace("size = [1.0, 1.0]", "size = [-1.0, 1.0]");
    expect_error(&t, "size = [-1.0", "obstacles[0].size");
}

#[test]
fn self_crossing_loop() {
    let t = BASE.replace(
        "kind = \"point\"\nat = [1.0, 1.0]",
        "kind = \"loop\"\npoints = [[1.0, 1.0], [3.0, 3.0], [3.0, 1.0], [1.0, 3.0]]",
    );
    let e = expect_error(&t, "points = [[1.0, 1.0]", "init.points");
    assert!(e.contains("simple"), "{e}");
}

#[test]
fn init_overlapping_an_obstacle_is_invalid_spec() {
    let t = BASE.replace("at = [1.0, 1.0]", "at = [5.2, 5.0]");
    let (r, _d) = run_bad(t.as_bytes());
    assert_eq!(r.code, 2);
    assert!(
        r.stderr.contains("block"),
        "names the obstacle: {}",
        r.stderr
    );
    let dir = tempfile::tempdir().expect("tempdir");
    std::fs::write(dir.path().join("bad.toml"), &t).expect("write");
    let r = topocert_in(dir.path(), &["verify", "bad.toml", "--json", "-"]);
    let v: serde_json::Value = serde_json::from_str(&r.stdout).expect("json");
    assert_eq!(v["verdict"], "invalid-spec");
    assert!(
        v["reasons"][0]["detail"]
            .as_str()
            .expect("detail")
            .contains("block")
    );
}

#[test]
fn missing_map_file() {
    let t = BASE.replace(
        "[init]",
        "[map]\nimage = \"maps/none.pgm\"\nresolution = 0.05\norigin = [0.0, 0.0]\n\n[init]",
    );
    let e = expect_error(&t, "image = ", "map.image");
    assert!(e.contains("none.pgm"));
}

#[test]
fn toml_syntax_error_has_its_line() {
    // a syntax error names its line and the key and table it was in
    let t = BASE.replace("cell = 0.1", "cell = = 0.1");
    expect_error(&t, "cell = =", "space.cell");
    // a duplicate key names itself
    let t = BASE.replace("cell = 0.1", "cell = 0.1\ncell = 0.2");
    expect_error(&t, "cell = 0.2", "space.cell");
    // in the second of an array of tables
    let i = BASE.match_indices("[[obstacles]]").count();
    assert!(i >= 1, "BASE has obstacles");
    let t = format!("{BASE}\n[[obstacles]]\nname = \"x\"\nkind = \"disc\"\nradius = ]\n");
    expect_error(&t, "radius = ]", &format!("obstacles[{i}].radius"));
}

#[test]
fn wrong_version() {
    let t = BASE.replace("version = 1", "version = 2");
    expect_error(&t, "version = 2", "version");
}

#[test]
fn binary_garbage() {
    let mut bytes = vec![0xffu8, 0xfe, 0x00, 0x13];
    bytes.extend((0..2000u32).map(|i| (i * 7919 % 251) as u8));
    let (r, _d) = run_bad(&bytes);
    assert_eq!(r.code, 2);
    assert!(r.stderr.contains("bad.toml"));
}

#[test]
fn grid_too_large_suggests_a_cell() {
    let t = BASE.replace("cell = 0.1", "cell = 0.0001");
    let e = expect_error(&t, "cell = 0.0001", "space.cell");
    assert!(e.contains("budget") && e.contains("--cell"), "{e}");
    // the budget flag
    let dir = tempfile::tempdir().expect("tempdir");
    std::fs::write(dir.path().join("bad.toml"), BASE).expect("write");
    let r = topocert_in(dir.path(), &["verify", "bad.toml", "--max-cells", "100"]);
    assert_eq!(r.code, 2);
}

#[test]
fn every_problem_is_reported_at_once() {
    let t = BASE
        .replace("size = [1.0, 1.0]", "size = [0.0, 1.0]")
        .replace("at = [9.0, 9.0]", "at = [19.0, 9.0]")
        .replace("name = \"bad\"", "name = \"Bad Name\"");
    let (r, _d) = run_bad(t.as_bytes());
    assert_eq!(r.code, 2);
    assert!(r.stderr.contains("3 problems"), "{}", r.stderr);
    for key in ["obstacles[0].size", "goal", "name"] {
        assert!(r.stderr.contains(key), "{key}: {}", r.stderr);
    }
}

#[test]
fn wrong_keys_for_a_shape_kind() {
    let t = BASE.replace("size = [1.0, 1.0]", "radius = 1.0");
    let e = expect_error(&t, "radius = 1.0", "obstacles[0].radius");
    assert!(e.contains("center, size"), "{e}");
}

#[test]
fn bad_pgm_map() {
    let dir = tempfile::tempdir().expect("tempdir");
    std::fs::write(dir.path().join("m.pgm"), b"P5\n4 4\n255\n\x00\x00").expect("write");
    let t = BASE.replace(
        "[init]",
        "[map]\nimage = \"m.pgm\"\nresolution = 0.05\norigin = [0.0, 0.0]\n\n[init]",
    );
    std::fs::write(dir.path().join("bad.toml"), &t).expect("write");
    let r = topocert_in(dir.path(), &["verify", "bad.toml"]);
    assert_eq!(r.code, 2);
    assert!(r.stderr.contains("truncated"), "{}", r.stderr);
}

#[test]
fn missing_spec_file() {
    let r = topocert(&["verify", "specs/does-not-exist.toml"]);
    assert_eq!(r.code, 2);
    assert!(r.stderr.contains("does-not-exist.toml"));
    assert!(!Path::new("does-not-exist.cert.json").exists());
}
