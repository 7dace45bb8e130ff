//! Property test of the mesh importer: ten thousand generated meshes of every awkward kind go
//! through the same path a user's OBJ/STL takes (`mesh_object`: checks, scale, convex hull or
//! VHACD with fallbacks). Each must end in a usable object or a typed error, never a panic.
//! Meshes that ever made the importer (or the libraries under it) panic are kept in
//! tests/corpus/ and replayed on every run.

use nalgebra::{Isometry3, Point3, Vector3};
use pmsgp::catalog::import::{mesh_object, read_mesh, RawMesh};
use pmsgp::catalog::ObjectModel;
use pmsgp::physics::PhysicsWorld;
use pmsgp::scene::ObjectsSpec;
use pmsgp::scene::PhysicsSpec;
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use std::path::{Path, PathBuf};

/// The kinds of mesh the generator makes, each a way real-world files go wrong.
const KINDS: [&str; 13] = [
    "union",
    "soup",
    "coplanar",
    "collinear",
    "duplicates",
    "sliver",
    "inverted",
    "open",
    "non_manifold",
    "rock",
    "dense_rock",
    "degenerate_triangles",
    "bad_indices",
];

/// A UV sphere of `rings` x `segments` (radius 1), closed and outward-facing.
fn sphere(rings: usize, segments: usize) -> RawMesh {
    let mut vertices = vec![Point3::new(0.0, 0.0, 1.0)];
    for r in 1..rings {
        let phi = std::f32::consts::PI * r as f32 / rings as f32;
        for s in 0..segments {
            let theta = std::f32::consts::TAU * s as f32 / segments as f32;
            vertices.push(Point3::new(phi.sin() * theta.cos(), phi.sin() * theta.sin(), phi.cos()));
        }
    }
    vertices.push(Point3::new(0.0, 0.0, -1.0));
    let bottom = vertices.len() as u32 - 1;
    let ring = |r: usize, s: usize| (1 + (r - 1) * segments + s % segments) as u32;
    let mut indices = Vec::new();
    for s in 0..segments {
        indices.push([0, ring(1, s), ring(1, s + 1)]);
        indices.push([bottom, ring(rings - 1, s + 1), ring(rings - 1, s)]);
    }
    for r in 1..rings - 1 {
        for s in 0..segments {
            let (a, b, c, d) = (ring(r, s), ring(r, s + 1), ring(r + 1, s), ring(r + 1, s + 1));
            indices.push([a, c, b]);
            indices.push([b, c, d]);
        }
    }
    RawMesh {
        vertices,
        indices,
        parts: vec![],
    }
}

/// A sphere with about `n` vertices.
fn sphere_of(n: usize) -> RawMesh {
    let rings = ((n as f32 / 2.0).sqrt() as usize).max(2);
    sphere(rings, (n / rings).max(3))
}

fn random_triangles(rng: &mut ChaCha8Rng, n: usize, count: usize) -> Vec<[u32; 3]> {
    (0..count)
        .map(|_| [0, 1, 2].map(|_| rng.random_range(0..n as u32)))
        .collect()
}

fn unit(rng: &mut ChaCha8Rng) -> f32 {
    rng.random_range(-0.5f32..0.5)
}

/// Mesh `index` of the seeded stream: its kind and contents, at a size between 1 mm and 1 m.
fn generate(seed: u64, index: u64) -> (&'static str, RawMesh) {
    let mut rng = ChaCha8Rng::seed_from_u64(seed ^ index.wrapping_mul(0x9E37_79B9_7F4A_7C15));
    let kind = match std::env::var("PMSGP_FUZZ_KIND") {
        Ok(k) => KINDS.into_iter().find(|&x| x == k).expect("a kind of KINDS"),
        Err(_) => KINDS[rng.random_range(0..KINDS.len())],
    };
    // Vertex counts log-uniform in 3..20,000, sizes log-uniform in 1 mm..1 m.
    let n = (3.0f32 * (20_000.0f32 / 3.0).powf(rng.random::<f32>().powi(2))) as usize;
    let size = 0.001f32 * 1000.0f32.powf(rng.random::<f32>());
    let mesh = match kind {
        "soup" => {
            let vertices: Vec<Point3<f32>> = (0..n)
                .map(|_| Point3::new(unit(&mut rng), unit(&mut rng), unit(&mut rng)))
                .collect();
            // Random triangles span the whole box: a few hundred already voxelise as a solid.
            let count = rng.random_range(1..=(2 * n).min(600));
            RawMesh {
                indices: random_triangles(&mut rng, n, count),
                vertices,
                parts: vec![],
            }
        }
        "coplanar" => {
            let eps = 10f32.powf(rng.random_range(-8.0..-2.0));
            let vertices: Vec<Point3<f32>> = (0..n)
                .map(|_| Point3::new(unit(&mut rng), unit(&mut rng), eps * unit(&mut rng)))
                .collect();
            let count = rng.random_range(1..=(2 * n).min(600));
            RawMesh {
                indices: random_triangles(&mut rng, n, count),
                vertices,
                parts: vec![],
            }
        }
        "collinear" => {
            let eps = 10f32.powf(rng.random_range(-8.0..-2.0));
            let vertices: Vec<Point3<f32>> = (0..n)
                .map(|_| Point3::new(unit(&mut rng), eps * unit(&mut rng), eps * unit(&mut rng)))
                .collect();
            let count = rng.random_range(1..=n);
            RawMesh {
                indices: random_triangles(&mut rng, n, count),
                vertices,
                parts: vec![],
            }
        }
        "duplicates" => {
            let mut m = sphere_of(n.min(2000));
            let copies = rng.random_range(1..4);
            let (base, base_indices) = (m.vertices.clone(), m.indices.clone());
            for _ in 0..copies {
                let eps = if rng.random_bool(0.5) { 0.0 } else { 1e-7 };
                let offset = m.vertices.len() as u32;
                m.vertices.extend(base.iter().map(|p| p + Vector3::repeat(eps)));
                m.indices.extend(base_indices.iter().map(|t| t.map(|i| i + offset)));
            }
            m
        }
        "sliver" => {
            let thin = 10f32.powf(rng.random_range(-6.0..-1.0));
            let mut m = sphere_of(n.min(500));
            for p in &mut m.vertices {
                p.z *= thin;
            }
            m
        }
        "inverted" => {
            let mut m = sphere_of(n.min(5000));
            for t in &mut m.indices {
                t.swap(1, 2);
            }
            m
        }
        "open" => {
            let mut m = sphere_of(n.min(5000));
            let keep = rng.random_range(0.05..0.95);
            let total = m.indices.len();
            m.indices.truncate(((total as f32 * keep) as usize).max(1));
            m
        }
        "non_manifold" => {
            // Tetrahedra fanned around one shared edge, with some faces repeated.
            let fins = (n / 2).clamp(2, 64);
            let mut vertices = vec![Point3::new(0.0, 0.0, -0.5), Point3::new(0.0, 0.0, 0.5)];
            let mut indices = Vec::new();
            for k in 0..fins {
                let a = std::f32::consts::TAU * k as f32 / fins as f32;
                let r = 0.2 + 0.3 * rng.random::<f32>();
                vertices.push(Point3::new(r * a.cos(), r * a.sin(), 0.0));
                let v = vertices.len() as u32 - 1;
                indices.push([0, 1, v]);
                if rng.random_bool(0.3) {
                    indices.push([1, 0, v]);
                }
            }
            RawMesh {
                vertices,
                indices,
                parts: vec![],
            }
        }
        "union" => {
            // Overlapping convex pieces written into one file, each closed, none merged: how
            // random-shaped benchmark objects are often made (and what VHACD sees of them).
            let mut m = RawMesh {
                vertices: vec![],
                indices: vec![],
                parts: vec![],
            };
            for _ in 0..rng.random_range(2..9) {
                let centre = Vector3::new(unit(&mut rng), unit(&mut rng), unit(&mut rng)) * 0.6;
                let half = Vector3::new(rng.random(), rng.random(), rng.random()) * 0.4 + Vector3::repeat(0.02);
                let points: Vec<Point3<f32>> = (0..rng.random_range(4..(n.clamp(5, 60))))
                    .map(|_| {
                        Point3::from(
                            centre + half.component_mul(&Vector3::new(unit(&mut rng), unit(&mut rng), unit(&mut rng))),
                        )
                    })
                    .collect();
                if let Ok((v, i)) = parry3d::transformation::try_convex_hull(&points) {
                    let base = m.vertices.len() as u32;
                    m.vertices.extend(v);
                    m.indices.extend(i.iter().map(|t| t.map(|k| k + base)));
                }
            }
            if m.indices.is_empty() {
                m = sphere(3, 4);
            }
            m
        }
        "rock" | "dense_rock" => {
            // Random-shaped objects (the kind generated for grasping benchmarks): a sphere with
            // strong radial noise and dents, often badly non-convex.
            let mut m = sphere_of(if kind == "rock" { n.min(800) } else { n });
            let lobes: Vec<(Vector3<f32>, f32)> = (0..rng.random_range(1..6))
                .map(|_| {
                    let d = Vector3::new(unit(&mut rng), unit(&mut rng), unit(&mut rng)).normalize();
                    (d, rng.random_range(-0.8..0.8))
                })
                .collect();
            for p in &mut m.vertices {
                let dir = p.coords.normalize();
                let bump: f32 = lobes.iter().map(|(d, a)| a * dir.dot(d).max(0.0).powi(4)).sum();
                let noise = 1.0 + 0.15 * rng.random_range(-1.0f32..1.0);
                *p = Point3::from(dir * (0.5 * noise * (1.0 + bump)).max(0.01));
            }
            m
        }
        "degenerate_triangles" => {
            let mut m = sphere_of(n.min(2000));
            let count = m.indices.len();
            for _ in 0..rng.random_range(1..=count) {
                let k = rng.random_range(0..count);
                m.indices[k][2] = m.indices[k][rng.random_range(0..2)];
            }
            m
        }
        _ => {
            let mut m = sphere_of(n.min(2000));
            let k = rng.random_range(0..m.indices.len());
            m.indices[k][0] = m.vertices.len() as u32 + rng.random_range(0..3);
            m
        }
    };
    let mesh = RawMesh {
        vertices: mesh.vertices.iter().map(|p| p * size).collect(),
        indices: mesh.indices,
        parts: mesh.parts,
    };
    (kind, mesh)
}

/// What one import ended in.
enum Ended {
    /// `unstable`: its drop on a table was a detected physics fault (a spinning sliver).
    Object {
        fallback: bool,
        unstable: bool,
    },
    Error,
}

/// Imports `mesh` as a bare OBJ of the default scene would be, checking the object is usable.
fn import(mesh: &RawMesh, what: &str, vhacd_resolution: u32) -> Result<Ended, String> {
    let spec = ObjectsSpec {
        vhacd_resolution,
        ..ObjectsSpec::default()
    };
    let path = Path::new("generated.obj");
    let result = std::panic::catch_unwind(|| mesh_object(path, mesh, &spec));
    match result {
        Err(_) => Err(format!("{what}: the importer panicked")),
        Ok(Err(e)) => {
            let text = e.to_string();
            if std::env::var("PMSGP_FUZZ_VERBOSE").is_ok() {
                eprintln!("{what}: {text}");
            }
            if !text.starts_with("generated.obj: ") || text.lines().count() != 1 {
                return Err(format!("{what}: not a one-line error naming the file: {text}"));
            }
            Ok(Ended::Error)
        }
        Ok(Ok(model)) => {
            if let (Some(f), true) = (&model.collision_fallback, std::env::var("PMSGP_FUZZ_VERBOSE").is_ok()) {
                eprintln!("{what}: fallback {f}");
            }
            let unstable = check_usable(&model).map_err(|e| format!("{what}: {e}"))?;
            Ok(Ended::Object {
                fallback: model.collision_fallback.is_some(),
                unstable,
            })
        }
    }
}

/// Height of the lowest point of a model at `pose`, exactly (a compound's box is loose once
/// it has turned).
fn lowest(model: &ObjectModel, pose: &Isometry3<f32>) -> f32 {
    let down = pose.rotation.inverse() * -Vector3::z();
    pmsgp::catalog::shapes::convex_pieces(&model.parts[0].shape)
        .iter()
        .filter_map(|(at, piece)| {
            let local = at.rotation.inverse() * down;
            piece
                .as_support_map()
                .map(|m| (pose * at * m.local_support_point(&local)).z)
        })
        .fold(f32::INFINITY, f32::min)
}

/// What physics divides by: a finite positive mass and volume, finite extents within limits;
/// then a drop on a table. True when the drop was a detected physics fault.
fn check_usable(model: &ObjectModel) -> Result<bool, String> {
    let v = model.volume();
    if !(v.is_finite() && v > 0.0) {
        return Err(format!("object volume {v}"));
    }
    let m = model.mass();
    if !(m.is_finite() && m > 0.0) {
        return Err(format!("object mass {m}"));
    }
    let r = model.bounding_radius();
    if !(r.is_finite() && r > 0.0 && r < 1.0) {
        return Err(format!("bounding radius {r}"));
    }
    // Dropped on a table, it falls and lands. Parry must not panic on its shape (a panic in
    // the engine is caught and reported as a fault); a sliver the solver sets spinning is a
    // fault the harness records as `physics_error`, counted by the caller.
    let mut world = PhysicsWorld::new(&PhysicsSpec::default());
    world.add_fixed_box(
        Isometry3::translation(0.0, 0.0, -0.02),
        Vector3::new(1.0, 1.0, 0.02),
        0.5,
    );
    // Released 1 cm above the table, so that what is measured is resting, not an impact.
    let start = Isometry3::translation(0.0, 0.0, 0.01 - lowest(model, &Isometry3::identity()));
    let bodies = world.spawn(model, 1, start);
    for _ in 0..60 {
        world.step();
    }
    if let Some(f) = world.fault() {
        if f.what.contains("panicked") {
            return Err(format!("dropped on a table: {f}"));
        }
        return Ok(true);
    }
    // Sheets thinner than 5 mm may rest a little into the table (rapier's contacts on
    // near-coplanar faces); that is fidelity, not failure, and is left to the gripper tests.
    let thinnest = model.parts[0].shape.compute_local_aabb().extents().min();
    let low = lowest(model, &world.pose(&bodies[0]));
    if thinnest >= 0.005 && low < -0.005 {
        return Err(format!("dropped on a table, it went {:.1} mm into it", -low * 1e3));
    }
    Ok(false)
}

/// Imports meshes `0..n` of the stream seeded `seed` on every core, VHACD at `resolution`.
fn fuzz(seed: u64, n: u64, resolution: u32) -> Vec<(&'static str, Result<Ended, String>)> {
    let threads = std::thread::available_parallelism().map_or(1, |t| t.get()) as u64;
    let verbose = std::env::var("PMSGP_FUZZ_VERBOSE").is_ok();
    std::thread::scope(|s| {
        let handles: Vec<_> = (0..threads)
            .map(|t| {
                s.spawn(move || {
                    (t..n)
                        .step_by(threads as usize)
                        .map(|i| {
                            let (kind, mesh) = generate(seed, i);
                            let t = std::time::Instant::now();
                            let what = format!("mesh {i} of seed {seed} ({kind}, {} vertices)", mesh.vertices.len());
                            let r = import(&mesh, &what, resolution);
                            if verbose {
                                eprintln!("{what}: {} ms", t.elapsed().as_millis());
                            }
                            (kind, r)
                        })
                        .collect::<Vec<_>>()
                })
            })
            .collect();
        handles
            .into_iter()
            .flat_map(|h| h.join().expect("a fuzz thread"))
            .collect()
    })
}

/// No failure, and not a pass by refusing everything: most kinds make usable objects.
fn check(results: &[(&'static str, Result<Ended, String>)], kinds_that_load: &[&str]) {
    let n = results.len();
    let failures: Vec<&String> = results.iter().filter_map(|(_, r)| r.as_ref().err()).collect();
    assert!(
        failures.is_empty(),
        "{} of {n} meshes: {:?}",
        failures.len(),
        &failures[..failures.len().min(10)]
    );
    for kind in kinds_that_load {
        let (made, all) = results
            .iter()
            .filter(|(k, _)| k == kind)
            .fold((0, 0), |(m, a), (_, r)| {
                (m + matches!(r, Ok(Ended::Object { .. })) as usize, a + 1)
            });
        assert!(made * 2 > all, "{kind}: only {made} of {all} became objects");
    }
    let objects = results
        .iter()
        .filter(|(_, r)| matches!(r, Ok(Ended::Object { .. })))
        .count();
    let fallbacks = results
        .iter()
        .filter(|(_, r)| matches!(r, Ok(Ended::Object { fallback: true, .. })))
        .count();
    let unstable = results
        .iter()
        .filter(|(_, r)| matches!(r, Ok(Ended::Object { unstable: true, .. })))
        .count();
    eprintln!(
        "{n} meshes: {objects} objects ({fallbacks} with a fallback, {unstable} whose drop was a detected \
         physics fault), {} typed errors",
        n - objects
    );
}

fn count(default: u64) -> u64 {
    std::env::var("PMSGP_FUZZ_MESHES")
        .ok()
        .and_then(|v| v.parse().ok())
        .unwrap_or(default)
}

/// Ten thousand meshes, decomposed on a coarse grid (16 voxels per axis) so that the suite
/// stays fast: the same voxelisation, hull and fallback code as the default 64, a 64th of
/// the voxels.
#[test]
fn ten_thousand_generated_meshes_end_in_an_object_or_a_typed_error() {
    let results = fuzz(0x6d65_7368, count(10_000), 16);
    check(&results, &["rock", "dense_rock", "inverted", "duplicates", "open"]);
}

/// A smaller sample at the scenes' default resolution, where VHACD's grids are as in use.
#[test]
fn generated_meshes_at_the_default_resolution_end_in_an_object_or_a_typed_error() {
    let results = fuzz(0x6465_6661, count(200), ObjectsSpec::default().vhacd_resolution);
    check(&results, &[]);
}

fn corpus() -> Vec<PathBuf> {
    let dir = Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/corpus");
    let mut files: Vec<PathBuf> = std::fs::read_dir(&dir)
        .expect("tests/corpus exists")
        .filter_map(|e| e.ok().map(|e| e.path()))
        .filter(|p| p.extension().is_some_and(|e| e == "obj" || e == "stl"))
        .collect();
    files.sort();
    files
}

#[test]
fn every_mesh_that_ever_failed_is_replayed() {
    let files = corpus();
    assert!(!files.is_empty(), "tests/corpus holds the meshes that once failed");
    for f in &files {
        let name = f.display().to_string();
        let raw = read_mesh(f).unwrap_or_else(|e| panic!("{name}: {e}"));
        // Each once made parry panic or yield nothing: now an object or a one-line error.
        if let Err(e) = import(&raw, &name, ObjectsSpec::default().vhacd_resolution) {
            panic!("{e}");
        }
    }
}

/// Writes mesh `index` of the generator as an OBJ (for adding a failure to the corpus):
/// `PMSGP_FUZZ_DUMP=index cargo test --test mesh_fuzz dump -- --ignored`.
#[test]
#[ignore]
fn dump() {
    let index: u64 = std::env::var("PMSGP_FUZZ_DUMP")
        .expect("PMSGP_FUZZ_DUMP=index")
        .parse()
        .unwrap();
    let seed: u64 = std::env::var("PMSGP_FUZZ_SEED").map_or(0x6d65_7368, |s| s.parse().unwrap());
    let (kind, mesh) = generate(seed, index);
    let mut text = format!("# pmsgp mesh_fuzz generator, seed {seed}, mesh {index} ({kind})\n");
    for p in &mesh.vertices {
        text += &format!("v {} {} {}\n", p.x, p.y, p.z);
    }
    for t in &mesh.indices {
        text += &format!("f {} {} {}\n", t[0] + 1, t[1] + 1, t[2] + 1);
    }
    let out = Path::new(env!("CARGO_MANIFEST_DIR")).join(format!("tests/corpus/fuzz-{seed}-{index}-{kind}.obj"));
    std::fs::write(&out, text).unwrap();
    eprintln!("wrote {}", out.display());
}
