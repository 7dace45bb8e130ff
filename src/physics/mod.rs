//! The rigid-body world shared by piles, grasp execution and the renderer's pose queries.

mod world;

pub use world::{BodyInfo, Held, PhysicsFault, PhysicsWorld, Touch, MAX_SPEED, STATIC_ID};
