//! The rigid-body world shared by piles, grasp execution and the renderer's pose queries.

mod pads;
mod world;

pub use pads::{PadPatch, PAD_FLAG};

pub use world::{BodyInfo, GraspStep, Held, PhysicsFault, PhysicsWorld, Touch, MAX_SPEED, STATIC_ID};
