//! `pile.json`: what a pile run writes.

use super::Pile;
use serde::Serialize;

/// The settled pile as written to `pile.json`. Field order is fixed, floats are written in
/// shortest round-trip form, so equal piles give byte-identical files.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct PileReport {
    pub scene: String,
    pub seed: u64,
    /// The object source's registry name (`procedural` or `mesh-dir`).
    pub object_source: String,
    pub settled: bool,
    pub settle_steps: u32,
    /// How many objects left the table (they are not in `objects`).
    pub fell_off: u32,
    /// Builds whose physics blew up before this one, each retried with the next seed stream;
    /// written only when there were any.
    #[serde(skip_serializing_if = "is_zero")]
    pub rebuilds: u32,
    /// The seed the objects and drops were drawn from, when a rebuild changed it.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub built_with_seed: Option<u64>,
    pub objects: Vec<PileObjectReport>,
}

/// One object on the table: the pose of its object frame (for articulated ragdolls, the torso).
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct PileObjectReport {
    pub id: u32,
    pub category: String,
    pub name: String,
    /// Metres, world frame (origin at the table-top centre, z up).
    pub translation: [f32; 3],
    /// Unit quaternion [x, y, z, w].
    pub rotation: [f32; 4],
    /// How its collision shape was made when the usual way failed (imported meshes only).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub collision_fallback: Option<String>,
}

fn is_zero(n: &u32) -> bool {
    *n == 0
}

impl PileReport {
    pub fn new(pile: &Pile, scene: &str, seed: u64, object_source: &str) -> Self {
        let objects = pile
            .objects
            .iter()
            .map(|o| {
                // The root body's pose composed with the inverse of its rest offset gives the
                // object frame; procedural roots sit at the object origin, so this is exact.
                let pose = pile.world.pose(&o.bodies[0]) * o.model.parts[0].pose.inverse();
                let t = pose.translation.vector;
                let q = pose.rotation.into_inner().coords;
                PileObjectReport {
                    id: o.id,
                    category: o.model.category.name().to_string(),
                    name: o.model.name.clone(),
                    translation: [t.x, t.y, t.z],
                    rotation: [q.x, q.y, q.z, q.w],
                    collision_fallback: o.model.collision_fallback.clone(),
                }
            })
            .collect();
        PileReport {
            scene: scene.to_string(),
            seed,
            object_source: object_source.to_string(),
            settled: pile.settled,
            settle_steps: pile.settle_steps,
            fell_off: pile.fell_off.len() as u32,
            rebuilds: pile.rebuilds,
            built_with_seed: (pile.seed != seed).then_some(pile.seed),
            objects,
        }
    }
}
