//! The octree's unit tests: shapes and their encoding, point location, hanging vertices, leaf order
//! and trilinear weights.

use super::*;
use rand::{Rng, SeedableRng};

#[test]
fn uniform_tree_is_a_grid() {
    let t = Octree::uniform(3);
    assert_eq!(t.leaves().len(), 512);
    assert_eq!(t.vertices().len(), 9 * 9 * 9);
    assert_eq!(t.depth_histogram()[3], 512);
}

/// The shape alone is the shape of the tree built from the same rule.
#[test]
fn shape_of_is_the_built_trees_shape() {
    let rules: [&(dyn Fn(Lattice, u32) -> bool + Sync); 3] = [
        &|_, d| d < 3,
        &|o, d| d < 2 || (d < 6 && o == [0, 0, 0]),
        &|o, d| d < 1 || (d < 7 && o.iter().all(|&v| v < SCALE >> d)),
    ];
    // The plain serial pre-order walk, to compare the parallel one with.
    fn serial(o: Lattice, d: u32, split: &dyn Fn(Lattice, u32) -> bool, out: &mut Vec<u8>) {
        if d < MAX_DEPTH && split(o, d) {
            out.push(1);
            for c in 0..8u32 {
                serial(corner(o, SCALE >> (d + 1), c), d + 1, split, out);
            }
        } else {
            out.push(0);
        }
    }
    for split in rules {
        let mut plain = vec![];
        serial([0; 3], 0, split, &mut plain);
        assert_eq!(Octree::shape_of(split), plain);
        assert_eq!(Octree::build(split).shape(), plain);
    }
}

#[test]
fn shape_round_trips_and_rejects_garbage() {
    let t = Octree::build(&|o, d| d < 2 || (d < 6 && o == [0, 0, 0]));
    let s = t.shape();
    let u = Octree::from_shape(&s).unwrap();
    assert_eq!(u.leaves().len(), t.leaves().len());
    assert_eq!(u.vertices().len(), t.vertices().len());
    assert!(Octree::from_shape(&s[..s.len() - 1]).is_none());
    let mut bad = s.clone();
    bad[3] = 7;
    assert!(Octree::from_shape(&bad).is_none());
    let mut long = s;
    long.push(0);
    assert!(Octree::from_shape(&long).is_none());
    assert!(Octree::from_shape(&[]).is_none());
    // Counted before anything is sized: a megabyte of leaves is not a tree.
    assert!(Octree::from_shape(&vec![0u8; 1 << 20]).is_none());
}

#[test]
fn queries_answer_the_same_without_vertex_positions() {
    let t = Octree::build(&|o, d| d < 2 || (d < 7 && o.iter().all(|&v| v < SCALE >> d)));
    let mut u = t.clone();
    u.drop_positions();
    assert!(u.vertices().is_empty());
    assert_eq!(u.vertex_count(), t.vertices().len());
    for k in 0..3000 {
        let x = [
            k as f64 / 3000.0,
            (k * 7 % 3000) as f64 / 30000.0,
            0.003 * (k % 11) as f64,
        ];
        let (a, b) = (t.locate(x), u.locate(x));
        assert_eq!((a.leaf, a.corners, a.t), (b.leaf, b.corners, b.t));
    }
}

#[test]
fn locate_finds_the_deep_leaf() {
    let t = Octree::build(&|o, d| d < 1 || (d < 8 && o == [0, 0, 0]));
    let loc = t.locate([1e-4, 1e-4, 1e-4]);
    assert_eq!(t.leaf_depth(loc.leaf), 8);
    let loc = t.locate([0.9, 0.9, 0.9]);
    assert_eq!(t.leaf_depth(loc.leaf), 1);
    assert!((loc.t[0] - 0.8).abs() < 1e-5);
    // Out-of-cube points clamp.
    let loc = t.locate([2.0, -1.0, 0.5]);
    assert!(loc.t[0] == 1.0 && loc.t[1] == 0.0);
}

#[test]
fn leaves_around_a_hanging_vertex() {
    // Split only the first octant once more: its corner (1/4,0,0) lies on the big leaf's edge? no:
    let t = Octree::build(&|o, d| d < 1 || (d < 2 && o == [0, 0, 0]));
    // Vertex at (1/2, 1/4, 1/4) lies on the face between the fine octant and a coarse leaf.
    let v = [SCALE / 2, SCALE / 4, SCALE / 4];
    let around = t.leaves_around(v);
    let depths: Vec<u8> = around.iter().map(|&l| t.leaf_depth(l)).collect();
    assert!(depths.contains(&1) && depths.contains(&2), "{depths:?}");
}

#[test]
fn locate_agrees_with_the_leaves_and_the_grid_comes_first() {
    // Refined towards one corner: leaves of every depth from 2 to 7.
    let t = Octree::build(&|o, d| d < 2 || (d < 7 && o.iter().all(|&v| v < SCALE >> d)));
    assert_eq!(t.grid_depth, 2);
    let side = 5u32;
    for (i, v) in t.vertices()[..125].iter().enumerate() {
        let i = i as u32;
        let g = [i % side, (i / side) % side, i / side / side];
        assert_eq!(*v, g.map(|c| c * (SCALE / 4)), "grid vertex {i}");
    }
    let mut rng = 0x2545_f491_4f6c_dd1du64;
    let mut next = || {
        rng ^= rng << 13;
        rng ^= rng >> 7;
        rng ^= rng << 17;
        (rng >> 11) as f64 / (1u64 << 53) as f64
    };
    let mut depths = std::collections::BTreeSet::new();
    for k in 0..20_000 {
        // Half the points near the refined corner.
        let scale = if k % 2 == 0 { 1.0 } else { 0.02 };
        let x = [next() * scale, next() * scale, next() * scale];
        let loc = t.locate(x);
        let leaf = t.leaves()[loc.leaf as usize];
        depths.insert(t.leaf_depth(loc.leaf));
        assert_eq!(loc.corners, leaf.corners);
        let o = t.leaf_origin(loc.leaf);
        let size = SCALE >> t.leaf_depth(loc.leaf);
        for a in 0..3 {
            let p = x[a] * SCALE as f64;
            assert!(p >= o[a] as f64 && p <= (o[a] + size) as f64);
        }
        for (c, &v) in leaf.corners.iter().enumerate() {
            assert_eq!(t.vertices()[v as usize], corner(o, size, c as u32));
        }
    }
    assert_eq!(depths.len(), 6, "{depths:?}");
}

#[test]
fn clustered_leaves_come_first_with_consecutive_corners() {
    let mut t = Octree::build(&|o, d| d < 2 || (d < 7 && o.iter().all(|&v| v < SCALE >> d)));
    let before: Vec<[Lattice; 8]> = t
        .leaves()
        .iter()
        .map(|l| l.corners.map(|c| t.vertices()[c as usize]))
        .collect();
    // Some deep leaves, out of tree order.
    let mut chosen: Vec<u32> = (0..t.leaves().len() as u32)
        .filter(|&l| t.leaf_depth(l) >= 4)
        .step_by(5)
        .collect();
    chosen.reverse();
    assert!(chosen.len() > 3);
    let shape = t.shape();
    let new = t.cluster(&chosen);
    assert_eq!(t.shape(), shape);
    let grid = t.grid_vertices() as u32;
    let mut next = grid;
    for (i, &l) in chosen.iter().enumerate() {
        assert_eq!(new[l as usize], i as u32);
        for &c in &t.leaves()[i].corners {
            assert!(c < grid || c <= next, "leaf {l} corner {c} after {next}");
            if c == next {
                next += 1;
            }
        }
    }
    // Same positions at every leaf corner, and location still agrees with the leaves.
    for (l, corners) in before.iter().enumerate() {
        let leaf = t.leaves()[new[l] as usize];
        assert_eq!(leaf.corners.map(|c| t.vertices()[c as usize]), *corners);
    }
    for k in 0..2000 {
        let x = [k as f64 / 2000.0, (k * 7 % 2000) as f64 / 20000.0, 0.01];
        let loc = t.locate(x);
        assert_eq!(loc.corners, t.leaves()[loc.leaf as usize].corners);
    }
}

#[test]
fn position_is_the_division_by_the_cell_size() {
    let mut k = 1u64;
    for _ in 0..100_000 {
        k = k
            .wrapping_mul(6364136223846793005)
            .wrapping_add(1442695040888963407);
        let x = [
            (k >> 11) as f64 / (1u64 << 53) as f64,
            (k % 1000) as f64 / 999.0,
            [1.2, -0.3, 1.0, 0.0, -0.0, f64::INFINITY, 1.0 - f64::EPSILON][(k % 7) as usize],
        ];
        let cell = cell_of(x);
        let d = (k >> 7) as u32 % (MAX_DEPTH + 1);
        let s = MAX_DEPTH - d;
        let size = (SCALE >> d) as f64;
        let divided: [f32; 3] = std::array::from_fn(|a| {
            let origin = ((cell[a] >> s) << s) as f64;
            (((x[a].clamp(0.0, 1.0) * SCALE as f64) - origin) / size).clamp(0.0, 1.0) as f32
        });
        assert_eq!(
            position(x, cell, d).map(f32::to_bits),
            divided.map(f32::to_bits)
        );
    }
    let t = position([f64::NAN, 0.5, 0.5], cell_of([f64::NAN, 0.5, 0.5]), 7);
    assert!(t[0].is_nan() && t[1] == 0.0 && t[2] == 0.0);
}

#[test]
fn weights_sum_to_one() {
    let w = trilinear_weights([0.3, 0.7, 0.1]);
    assert!((w.iter().sum::<f32>() - 1.0).abs() < 1e-6);
}

#[test]
fn position_in_a_cell_is_the_offset_divided_by_the_cell_size_at_every_depth() {
    let mut rng = rand_pcg::Pcg64::seed_from_u64(5);
    for d in 0..=MAX_DEPTH {
        for _ in 0..200 {
            let x: [f64; 3] = std::array::from_fn(|_| rng.random_range(-0.1..1.1));
            let cell = cell_of(x);
            let size = (SCALE >> d) as f64;
            let expected: [f32; 3] = std::array::from_fn(|a| {
                let origin = (cell[a] / (SCALE >> d) * (SCALE >> d)) as f64;
                ((x[a].clamp(0.0, 1.0) * SCALE as f64 - origin) / size).clamp(0.0, 1.0) as f32
            });
            assert_eq!(position(x, cell, d), expected, "depth {d}, {x:?}");
        }
    }
}
