use super::*;

/// A `w x h` mask of the rectangle centred at (cx, cy) with half sides (a, b), turned by `deg`.
fn rect(w: u32, h: u32, c: (f32, f32), half: (f32, f32), deg: f32) -> Mask {
    let (s, co) = deg.to_radians().sin_cos();
    Mask::from_fn(w, h, |x, y| {
        let (dx, dy) = (x as f32 + 0.5 - c.0, y as f32 + 0.5 - c.1);
        let (a, b) = (dx * co + dy * s, -dx * s + dy * co);
        a.abs() <= half.0 && b.abs() <= half.1
    })
}

fn grasp(x: f32, y: f32, w: f32, h: f32, deg: f32) -> ImageGrasp {
    ImageGrasp {
        x,
        y,
        w,
        h,
        theta: deg.to_radians(),
        quality: 1.0,
    }
}

fn deg_mod_180(rad: f32) -> f32 {
    rad.to_degrees().rem_euclid(180.0)
}

#[test]
fn gac_turns_a_candidate_square_to_the_edges_of_a_turned_box() {
    // A 60 x 24 px box turned by 30 degrees; a candidate at 45 degrees, a little too turned.
    let m = rect(120, 120, (60.0, 60.0), (30.0, 12.0), 30.0);
    let g = gac(&grasp(60.0, 60.0, 40.0, 10.0, 45.0), &m, &MspSpec::default());
    let a = deg_mod_180(g.theta);
    // Closing across either pair of sides is square to the edges, 30 or 120 degrees; the
    // nearer to the candidate's own 45 wins.
    assert!((a - 30.0).abs() <= 2.0, "{a}");
    assert_eq!((g.x, g.y, g.w), (60.0, 60.0, 40.0));
}

#[test]
fn gac_keeps_a_grasp_across_the_short_side_rather_than_swing_it_along_the_box() {
    // Already square across the 24 px side (90 degrees); along the 60 px side is square too.
    let m = rect(120, 120, (60.0, 60.0), (30.0, 12.0), 0.0);
    for start in [88.0, 90.0, 93.0] {
        let g = gac(&grasp(60.0, 60.0, 40.0, 10.0, start), &m, &MspSpec::default());
        let a = deg_mod_180(g.theta);
        assert!((a - 90.0).abs() <= 4.0, "from {start}: {a}");
    }
}

#[test]
fn gac_leaves_a_candidate_off_the_mask_alone() {
    let m = rect(60, 60, (30.0, 30.0), (10.0, 5.0), 0.0);
    let g = grasp(5.0, 5.0, 20.0, 10.0, 17.0);
    assert_eq!(gac(&g, &m, &MspSpec::default()), g);
}

#[test]
fn the_mask_test_wants_the_centre_on_the_object_and_the_fingers_off_it() {
    let m = rect(80, 80, (40.0, 40.0), (20.0, 8.0), 0.0);
    // Across the 16 px side with 30 px opening: fingers land 7 px beyond each edge.
    assert!(mask_test(&grasp(40.0, 40.0, 30.0, 10.0, 90.0), &m));
    // Too narrow: the fingers land on the object.
    assert!(!mask_test(&grasp(40.0, 40.0, 12.0, 10.0, 90.0), &m));
    // Along the 40 px side with a 30 px opening: on the object.
    assert!(!mask_test(&grasp(40.0, 40.0, 30.0, 10.0, 0.0), &m));
    // Centre off the object.
    assert!(!mask_test(&grasp(40.0, 60.0, 30.0, 10.0, 90.0), &m));
}

/// Depth of an 80 x 80 view: table 0.40, the box of `rect` at 0.30, and optionally a neighbour
/// block at `neighbour` depth just above the box.
fn depth_view(neighbour: Option<f32>) -> Vec<f32> {
    (0..6400)
        .map(|k| {
            let (x, y) = ((k % 80) as f32 + 0.5, (k / 80) as f32 + 0.5);
            if (x - 40.0).abs() <= 20.0 && (y - 40.0).abs() <= 8.0 {
                0.30
            } else if let (Some(d), true) = (neighbour, (x - 40.0).abs() <= 20.0 && (49.0..62.0).contains(&y)) {
                d
            } else {
                0.40
            }
        })
        .collect()
}

#[test]
fn the_depth_test_wants_free_space_beside_the_object() {
    let g = grasp(40.0, 40.0, 30.0, 10.0, 90.0);
    let spec = MspSpec::default();
    assert!(depth_test(&g, &depth_view(None), 80, &spec));
    // A neighbour as tall as the object under one finger: no room.
    assert!(!depth_test(&g, &depth_view(Some(0.305)), 80, &spec));
    // A neighbour 2 cm lower leaves room (more than T_d = 9 mm).
    assert!(depth_test(&g, &depth_view(Some(0.32)), 80, &spec));
}

#[test]
fn g_star_is_the_survivor_nearest_the_camera() {
    let m = rect(80, 80, (40.0, 40.0), (20.0, 8.0), 0.0);
    let mut depth = depth_view(None);
    // The object's right half stands 1 cm higher.
    for (k, d) in depth.iter_mut().enumerate() {
        if k % 80 >= 40 && *d < 0.35 {
            *d = 0.29;
        }
    }
    let a = grasp(30.0, 40.0, 30.0, 10.0, 90.0);
    let b = grasp(50.0, 40.0, 30.0, 10.0, 90.0);
    let off = grasp(40.0, 70.0, 30.0, 10.0, 90.0);
    let best = select(&[off, a, b], &m, &depth, &MspSpec::default()).unwrap();
    assert_eq!((best.x, best.y), (50.0, 40.0));
    assert_eq!(select(&[off], &m, &depth, &MspSpec::default()), None);
}

#[test]
fn ogr_recentres_on_the_object_and_fits_the_width_to_it() {
    // The object spans y 32..48 (16 px); a candidate 3 px off centre, 40 px open.
    let m = rect(80, 80, (40.0, 40.0), (20.0, 8.0), 0.0);
    let g = ogr(&grasp(40.0, 43.0, 40.0, 10.0, 90.0), &m, 4.0);
    assert!((g.y - 40.0).abs() < 0.51, "{g:?}");
    assert!((g.x - 40.0).abs() < 0.51, "{g:?}");
    assert!((g.w - 20.0).abs() < 1.01, "{g:?}");
    // A box over no mask pixel stays as it was.
    let far = grasp(5.0, 5.0, 4.0, 4.0, 0.0);
    assert_eq!(ogr(&far, &m, 4.0), far);
}

#[test]
fn floor_i64_is_floor_as_i64_bit_for_bit() {
    let mut values = vec![
        0.0f32,
        -0.0,
        0.5,
        -0.5,
        1.0,
        -1.0,
        -1.5,
        223.999_98,
        -223.999_98,
        16_777_215.0,
        16_777_217.0,
        -16_777_217.0,
        1e19,
        -1e19,
        f32::MAX,
        f32::MIN,
        f32::MIN_POSITIVE,
        -f32::MIN_POSITIVE,
        f32::EPSILON,
        -f32::EPSILON,
        f32::INFINITY,
        f32::NEG_INFINITY,
        f32::NAN,
    ];
    // Every f32 bit pattern in a stride through the whole range, and dense around the mask's
    // pixel range.
    values.extend((0..u32::MAX).step_by(9973).map(f32::from_bits));
    values.extend((-4_000_000..4_000_000).map(|k| k as f32 / 4096.0));
    for v in values {
        assert_eq!(super::floor_i64(v), v.floor() as i64, "{v:e} ({:#x})", v.to_bits());
    }
}

/// GAC's march as first written: every 0.5 px sample looked at.
fn crossings_sample_by_sample(mask: &Mask, f: &Frame, b: f32, reach: f32) -> Option<((f32, f32), (f32, f32))> {
    if !inside(mask, f.point(0.0, b)) {
        return None;
    }
    let walk = |dir: f32| {
        let mut a = 0.0;
        while a + 0.5 <= reach && inside(mask, f.point(dir * (a + 0.5), b)) {
            a += 0.5;
        }
        f.point(dir * a, b)
    };
    Some((walk(-1.0), walk(1.0)))
}

#[test]
fn the_crossings_march_skips_only_samples_inside() {
    use rand::{Rng, SeedableRng};
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(7);
    let (w, h) = (224u32, 224u32);
    let mut lines = 0;
    for m in 0..24 {
        // Unions of turned rectangles and discs, with holes, some touching the image border.
        let shapes: Vec<(f32, f32, f32, f32, f32, bool)> = (0..rng.random_range(1..6))
            .map(|k| {
                (
                    rng.random_range(-20.0..244.0),
                    rng.random_range(-20.0..244.0),
                    rng.random_range(2.0..90.0),
                    rng.random_range(2.0..60.0),
                    rng.random_range(0.0..std::f32::consts::PI),
                    k > 0 && rng.random_bool(0.3),
                )
            })
            .collect();
        let mask = Mask::from_fn(w, h, |x, y| {
            let (px, py) = (x as f32 + 0.5, y as f32 + 0.5);
            let mut inside = false;
            for &(cx, cy, a, b, t, hole) in &shapes {
                let (s, c) = t.sin_cos();
                let (dx, dy) = (px - cx, py - cy);
                let (u, v) = (c * dx + s * dy, -s * dx + c * dy);
                let hit = if m % 2 == 0 {
                    u.abs() < a && v.abs() < b
                } else {
                    (u / a).powi(2) + (v / b).powi(2) < 1.0
                };
                if hit {
                    inside = !hole;
                }
            }
            inside
        });
        let clearance = Clearance::of(&mask);
        let reach = (w + h) as f32;
        for _ in 0..400 {
            let g = ImageGrasp {
                x: rng.random_range(0.0..224.0),
                y: rng.random_range(0.0..224.0),
                w: 40.0,
                h: rng.random_range(2.0..40.0),
                theta: rng.random_range(-4.0..4.0),
                quality: 1.0,
            };
            let f = Frame::of(&g, g.theta);
            for b in [-g.h / 2.0, 0.0, g.h / 2.0] {
                let want = crossings_sample_by_sample(&mask, &f, b, reach);
                lines += usize::from(want.is_some());
                assert_eq!(
                    crossings(&mask, &clearance, &f, b, reach),
                    want,
                    "mask {m}, grasp {g:?}, b {b}"
                );
            }
        }
    }
    assert!(lines > 3000, "only {lines} lines started inside a mask");
}
