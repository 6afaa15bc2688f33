//! Betti numbers of 3-D bitmaps against closed forms: a voxel, a solid
//! torus, a solid with tunnels, a hollow cube, a hollow torus, corner and
//! edge contact, and the heading circle (a periodic axis); and invariance
//! under translation, reflection and axis permutation.

use proptest::prelude::*;
use topocert::topology::cubical3::{Betti3, Bitmap3, BitmapError, betti3};

fn b(b0: usize, b1: usize, b2: usize) -> Betti3 {
    Betti3 { b0, b1, b2 }
}

fn boxed(lo: [usize; 3], hi: [usize; 3]) -> impl Fn(usize, usize, usize) -> bool {
    move |i, j, k| {
        (lo[0]..=hi[0]).contains(&i) && (lo[1]..=hi[1]).contains(&j) && (lo[2]..=hi[2]).contains(&k)
    }
}

fn betti_of(
    n: [usize; 3],
    periodic: [bool; 3],
    f: impl Fn(usize, usize, usize) -> bool + Sync,
) -> Betti3 {
    betti3(&Bitmap3::from_fn(n, periodic, f).unwrap())
}

const FLAT: [bool; 3] = [false; 3];

#[test]
fn a_voxel_and_an_empty_bitmap() {
    assert_eq!(
        betti_of([5, 5, 5], FLAT, |i, j, k| (i, j, k) == (2, 2, 2)),
        b(1, 0, 0)
    );
    assert_eq!(betti_of([1, 1, 1], FLAT, |_, _, _| true), b(1, 0, 0));
    assert_eq!(betti_of([4, 4, 4], FLAT, |_, _, _| false), b(0, 0, 0));
    assert_eq!(betti_of([7, 3, 2], FLAT, |_, _, _| true), b(1, 0, 0));
}

#[test]
fn a_solid_torus_has_one_loop() {
    // a square ring, three voxels thick
    let ring =
        |i, j, k| boxed([1, 1, 1], [8, 8, 3])(i, j, k) && !boxed([4, 4, 0], [5, 5, 9])(i, j, k);
    assert_eq!(betti_of([10, 10, 5], FLAT, ring), b(1, 1, 0));
}

#[test]
fn a_solid_with_two_tunnels_has_two_loops() {
    let one =
        |i, j, k| boxed([0, 0, 0], [9, 9, 9])(i, j, k) && !boxed([2, 2, 0], [3, 3, 9])(i, j, k);
    assert_eq!(betti_of([10, 10, 10], FLAT, one), b(1, 1, 0));
    let two = |i, j, k| one(i, j, k) && !boxed([6, 6, 0], [7, 7, 9])(i, j, k);
    assert_eq!(betti_of([10, 10, 10], FLAT, two), b(1, 2, 0));
    // two crossing tunnels along different axes: a genus-3 handlebody
    // (the cross of two tunnels meets in the middle: b1 = 3)
    let cross = |i, j, k| {
        boxed([0, 0, 0], [8, 8, 8])(i, j, k)
            && !boxed([3, 3, 0], [5, 5, 8])(i, j, k)
            && !boxed([0, 3, 3], [8, 5, 5])(i, j, k)
    };
    assert_eq!(betti_of([9, 9, 9], FLAT, cross), b(1, 3, 0));
}

#[test]
fn a_hollow_cube_encloses_one_void() {
    let shell =
        |i, j, k| boxed([1, 1, 1], [6, 6, 6])(i, j, k) && !boxed([2, 2, 2], [5, 5, 5])(i, j, k);
    assert_eq!(betti_of([8, 8, 8], FLAT, shell), b(1, 0, 1));
    // two voids in one solid
    let two = |i, j, k| {
        boxed([0, 0, 0], [9, 4, 4])(i, j, k)
            && !boxed([1, 1, 1], [3, 3, 3])(i, j, k)
            && !boxed([6, 1, 1], [8, 3, 3])(i, j, k)
    };
    assert_eq!(betti_of([10, 5, 5], FLAT, two), b(1, 0, 2));
}

#[test]
fn a_hollow_torus_is_a_torus() {
    // a thick square ring with a ring-shaped cavity inside its wall
    let solid =
        |i, j, k| boxed([2, 2, 2], [11, 11, 6])(i, j, k) && !boxed([5, 5, 0], [8, 8, 9])(i, j, k);
    let cavity =
        |i, j, k| boxed([3, 3, 3], [10, 10, 5])(i, j, k) && !boxed([4, 4, 0], [9, 9, 9])(i, j, k);
    assert_eq!(
        betti_of([14, 14, 9], FLAT, |i, j, k| solid(i, j, k)
            && !cavity(i, j, k)),
        b(1, 2, 1)
    );
}

#[test]
fn closed_voxels_touch_at_corners_and_edges() {
    // two voxels sharing only a corner are one component
    assert_eq!(
        betti_of([4, 4, 4], FLAT, |i, j, k| (i, j, k) == (1, 1, 1)
            || (i, j, k) == (2, 2, 2)),
        b(1, 0, 0)
    );
    // a diagonal cycle of four voxels joined at edges encloses a loop
    let edges = |i, j, k| k == 1 && matches!((i, j), (1, 2) | (2, 1) | (3, 2) | (2, 3));
    assert_eq!(betti_of([5, 5, 3], FLAT, edges), b(1, 1, 0));
    // the complement is 6-connected: an empty voxel walled off except at
    // its corners is a void
    let walled = |i, j, k| boxed([0, 0, 0], [2, 2, 2])(i, j, k) && (i, j, k) != (1, 1, 1);
    assert_eq!(betti_of([3, 3, 3], FLAT, walled), b(1, 0, 1));
}

#[test]
fn a_heading_circle_wraps_around() {
    for axis in 0..3 {
        let mut periodic = [false; 3];
        periodic[axis] = true;
        let n = [8, 8, 8];
        // the whole box times the circle: D^2 x S^1
        assert_eq!(
            betti_of(n, periodic, |_, _, _| true),
            b(1, 1, 0),
            "axis {axis}"
        );
        // an arc of the circle: contractible
        let pick = move |c: [usize; 3]| c[axis];
        assert_eq!(
            betti_of(n, periodic, move |i, j, k| pick([i, j, k]) < 5),
            b(1, 0, 0),
            "axis {axis}"
        );
        // a core tube around the circle removed from the inside: T^2 x I
        let others = move |c: [usize; 3]| {
            let o: Vec<usize> = (0..3).filter(|&a| a != axis).map(|a| c[a]).collect();
            (3..=4).contains(&o[0]) && (3..=4).contains(&o[1])
        };
        assert_eq!(
            betti_of(n, periodic, move |i, j, k| !others([i, j, k])),
            b(1, 2, 1),
            "axis {axis}"
        );
        // the same tube removed on a flat axis is a tunnel, not a loop pair
        assert_eq!(
            betti_of(n, FLAT, move |i, j, k| !others([i, j, k])),
            b(1, 1, 0),
            "axis {axis}"
        );
    }
}

#[test]
fn bad_bitmaps_are_errors() {
    assert_eq!(
        Bitmap3::new([2, 2, 2], FLAT, vec![true; 7]).unwrap_err(),
        BitmapError::Size([2, 2, 2], 8, 7)
    );
    assert!(matches!(
        Bitmap3::new([3, 3, 3], [true, true, false], vec![true; 27]),
        Err(BitmapError::Periodic(_))
    ));
    assert_eq!(
        Bitmap3::new([3, 3, 2], [false, false, true], vec![true; 18]).unwrap_err(),
        BitmapError::ShortCircle(2)
    );
    assert!(matches!(
        Bitmap3::new([1 << 20, 1 << 20, 4], FLAT, vec![]),
        Err(BitmapError::TooLarge(_))
    ));
}

/// A random bitmap of `n` with about `density` of its voxels set.
fn random(n: [usize; 3], seed: u64, density: f64) -> Vec<bool> {
    use rand::{Rng, SeedableRng};
    let mut r = rand_chacha::ChaCha8Rng::seed_from_u64(seed);
    (0..n.iter().product::<usize>())
        .map(|_| r.random::<f64>() < density)
        .collect()
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(48))]

    #[test]
    fn betti_numbers_are_invariant(
        nx in 2usize..7, ny in 2usize..7, nz in 3usize..7,
        seed in 0u64..1000, density in 0.2f64..0.8,
        shift in proptest::array::uniform3(0usize..3),
        wrap in any::<bool>(),
    ) {
        let n = [nx, ny, nz];
        let periodic = [false, false, wrap];
        let bits = random(n, seed, density);
        let at = |i: usize, j: usize, k: usize| bits[i + nx * (j + ny * k)];
        let base = betti3(&Bitmap3::new(n, periodic, bits.clone()).unwrap());
        // reflection of each axis
        for a in 0..3 {
            let flip = Bitmap3::from_fn(n, periodic, |i, j, k| {
                let mut c = [i, j, k];
                c[a] = n[a] - 1 - c[a];
                at(c[0], c[1], c[2])
            }).unwrap();
            prop_assert_eq!(betti3(&flip), base);
        }
        // translation into a larger empty box (on flat axes; a periodic
        // axis is rotated instead)
        let big = [nx + shift[0] + 2, ny + shift[1] + 2, if wrap { nz } else { nz + shift[2] + 2 }];
        let moved = Bitmap3::from_fn(big, periodic, |i, j, k| {
            let (i, j) = (i as i64 - shift[0] as i64, j as i64 - shift[1] as i64);
            let k = if wrap { ((k + shift[2]) % nz) as i64 } else { k as i64 - shift[2] as i64 };
            i >= 0 && j >= 0 && k >= 0 && (i as usize) < nx && (j as usize) < ny && (k as usize) < nz
                && at(i as usize, j as usize, k as usize)
        }).unwrap();
        prop_assert_eq!(betti3(&moved), base);
        // the periodic axis moved to the front: the same space
        let perm = Bitmap3::from_fn([nz, nx, ny], [wrap, false, false], |k, i, j| at(i, j, k)).unwrap();
        prop_assert_eq!(betti3(&perm), base);
    }
}
