//! Hand-built piles for the trial tests: boxes placed where a test wants them.

use crate::catalog::{rigid, Appearance, Category, Texture};
use crate::physics::PhysicsWorld;
use crate::pile::{Pile, PileObject};
use crate::scene::Scene;
use nalgebra::{Isometry3, Vector3};
use std::path::Path;

/// A box of half extents `half` resting on the table with its centre at (x, y), turned by `yaw`.
#[derive(Debug, Clone, Copy)]
pub struct BoxAt {
    pub half: [f32; 3],
    pub x: f32,
    pub y: f32,
    pub yaw: f32,
}

impl BoxAt {
    /// An 8 x 4 x 3 cm, 120 g box.
    pub fn small(x: f32, y: f32, yaw: f32) -> Self {
        BoxAt {
            half: [0.04, 0.02, 0.015],
            x,
            y,
            yaw,
        }
    }
}

/// The default scene (camera, table, sensor), from a file that does not exist.
pub fn default_scene() -> Scene {
    Scene::from_toml(Path::new("boxes.toml"), "").expect("the default scene is valid")
}

/// A settled pile of `boxes`, ids 1, 2, ... in order, on the default scene's table.
pub fn pile_of_boxes(scene: &Scene, boxes: &[BoxAt]) -> Pile {
    let mut world = PhysicsWorld::new(&scene.spec.physics);
    let t = &scene.spec.table;
    world.add_fixed_box(
        Isometry3::translation(0.0, 0.0, -t.thickness / 2.0),
        Vector3::new(t.size[0] / 2.0, t.size[1] / 2.0, t.thickness / 2.0),
        t.friction,
    );
    let mut objects = Vec::new();
    for (k, b) in boxes.iter().enumerate() {
        let shape = parry3d::shape::SharedShape::cuboid(b.half[0], b.half[1], b.half[2]);
        let appearance = Appearance {
            color: [30, 120 + 20 * k as u8, 200],
            texture: Texture::Plain,
        };
        let model = rigid(Category::Mesh, format!("box{k}"), shape, 0.12, 0.5, appearance);
        let id = k as u32 + 1;
        let pose = Isometry3::new(Vector3::new(b.x, b.y, b.half[2] + 0.001), Vector3::new(0.0, 0.0, b.yaw));
        let bodies = world.spawn(&model, id, pose);
        objects.push(PileObject { id, model, bodies });
    }
    for _ in 0..120 {
        world.step();
    }
    Pile {
        world,
        objects,
        settled: true,
        settle_steps: 120,
        fell_off: vec![],
        off_table: vec![],
        seed: 0,
        rebuilds: 0,
        held: vec![],
    }
}
