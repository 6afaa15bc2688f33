//! Scenes at users' scale for the three-axis grid, as spec text: a hall
//! with a crowd of walkers on random waypoints (x, y, t), and a parking lot
//! of cars parked at random headings around a car that may turn
//! (x, y, theta). Shared by the tests (`tests/common/mod.rs`) and the
//! benchmark `benches/crowds.rs`.

use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

/// A `w` x `h` m hall over `t` s (cells 0.1 x 0.1 x 0.25 at `cell` = 1,
/// scaled by `cell`), with `n` walkers of radius 0.3 on 5 waypoints each,
/// drawn from `seed`; a robot disc of radius 0.2 from one corner at t = 0
/// to the other at the end.
pub fn hall(n: usize, seed: u64, [w, h, t]: [f64; 3], cell: f64) -> String {
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let mut s = format!(
        "version = 1\nname = \"hall-{n}\"\n[space]\naxes = [\"x\", \"y\", \"t\"]\nbounds = [[0.0, {w}], [0.0, {h}], [0.0, {t}]]\ntime_axis = \"t\"\ncell = [{}, {}, {}]\n[footprint]\nkind = \"disc\"\nradius = 0.2\n",
        0.1 * cell,
        0.1 * cell,
        0.25 * cell
    );
    for i in 0..n {
        let mut times: Vec<f64> = (0..5).map(|_| rng.random_range(0.0..t)).collect();
        times.sort_by(f64::total_cmp);
        times[0] = 0.0;
        let pts: Vec<String> = times
            .iter()
            .map(|tk| {
                let (x, y) = (
                    rng.random_range(2.0..w - 2.0),
                    rng.random_range(2.0..h - 2.0),
                );
                format!("[{tk:.4}, {x:.4}, {y:.4}]")
            })
            .collect();
        let first = &pts[0];
        let (x0, y0) = {
            let v: Vec<&str> = first.trim_matches(['[', ']']).split(", ").collect();
            (v[1].to_string(), v[2].to_string())
        };
        s.push_str(&format!(
            "[[obstacles]]\nname = \"walker-{i}\"\nkind = \"disc\"\ncenter = [{x0}, {y0}]\nradius = 0.3\nmotion = {{ waypoints = [{}] }}\n",
            pts.join(", ")
        ));
    }
    s.push_str(&format!(
        "[init]\nkind = \"rect\"\ncenter = [1.0, 1.0]\nsize = [0.5, 0.5]\nat_time = 0.0\n[goal]\nkind = \"rect\"\ncenter = [{}, {}]\nsize = [0.5, 0.5]\nat_time = {t}\n",
        w - 1.0,
        h - 1.0
    ));
    s
}

/// A parking lot: `n` parked 4.4 x 1.8 m cars at random places and
/// headings in a `w` x `h` m lot, and a car of the same size that may
/// turn (cells 0.1 x 0.1 x 2 pi / 64, scaled by `cell`), from `seed`.
pub fn lot(n: usize, seed: u64, [w, h]: [f64; 2], cell: f64) -> String {
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let pi = std::f64::consts::PI;
    let mut s = format!(
        "version = 1\nname = \"lot-{n}\"\n[space]\naxes = [\"x\", \"y\", \"theta\"]\nbounds = [[0.0, {w}], [0.0, {h}], [{}, {pi}]]\nperiodic = [false, false, true]\ncell = [{}, {}, {}]\n[footprint]\nkind = \"rect\"\nsize = [4.4, 1.8]\n",
        -pi,
        0.1 * cell,
        0.1 * cell,
        2.0 * pi / 64.0 * cell
    );
    for i in 0..n {
        let (x, y, a) = (
            rng.random_range(4.0..w - 4.0),
            rng.random_range(4.0..h - 4.0),
            rng.random_range(-pi..pi),
        );
        s.push_str(&format!(
            "[[obstacles]]\nname = \"car-{i}\"\nkind = \"rect\"\ncenter = [{x:.4}, {y:.4}]\nsize = [4.4, 1.8]\nangle = {a:.4}\n"
        ));
    }
    s.push_str(&format!(
        "[init]\nkind = \"point\"\nat = [2.5, 2.5]\nheading = \"any\"\n[goal]\nkind = \"rect\"\ncenter = [{}, {}]\nsize = [1.0, 1.0]\nheading = [-0.2, 0.2]\n",
        w - 2.5,
        h - 2.5
    ));
    s
}
