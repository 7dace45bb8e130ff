//! The scene specification: what a scene TOML file may contain, and every default.
//!
//! This file is the one place where defaults live: each field's doc comment gives its meaning,
//! unit and default, and the `Default` impls below are the values. `pmsgp defaults` prints them
//! as a TOML file. Unknown keys are rejected everywhere (`deny_unknown_fields`), so a typo is an
//! error rather than a silently ignored setting.

use serde::{Deserialize, Serialize};
use std::collections::BTreeMap;
use std::path::PathBuf;

/// A whole scene: table, drop region, objects, camera and physics.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct SceneSpec {
    /// Name used in result files. Default: the file name without `.toml`.
    pub name: Option<String>,
    /// Experiment seed; `--seed` overrides it. Default 0.
    pub seed: u64,
    pub table: TableSpec,
    pub drop: DropSpec,
    pub objects: ObjectsSpec,
    pub camera: CameraSpec,
    pub sensor: SensorSpec,
    pub physics: PhysicsSpec,
    pub gripper: GripperSpec,
}

/// The table, centred on the world origin with its top at z = 0.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct TableSpec {
    /// Table-top size [x, y] in metres. Default [1.20, 0.80].
    pub size: [f32; 2],
    /// Slab thickness in metres. Default 0.04.
    pub thickness: f32,
    /// Coulomb friction coefficient of the table top. Default 0.5.
    pub friction: f32,
}

/// Where objects are dropped.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct DropSpec {
    /// Centre [x, y] of the drop region in metres. Default [0, 0].
    pub center: [f32; 2],
    /// Size [x, y] of the drop region in metres. Default [0.56, 0.36]: inside the camera's home
    /// view (about 0.79 x 0.45 m at 0.40 m) with margin. Settled piles still spread past the
    /// view (seed 0: 6 of 49 household objects, 15 of 49 ragdolls, 23 of 98 at 100 household
    /// objects), and the protocol puts what lies outside it back onto the pile.
    pub size: [f32; 2],
    /// Height in metres at which an object is released above whatever lies beneath it (the
    /// table or the pile so far). Default 0.05.
    pub height: f32,
    /// Objects released together; batches are poured one after another. Default 10.
    pub batch: u32,
    /// Seconds of simulated time between batches. Default 0.1.
    pub interval: f32,
    /// Temporary walls around the drop region while the pile settles, removed afterwards (a
    /// bin lifted away). Default false: pouring low over the drop region keeps piles on the
    /// table without them, and a bin makes tall towers that avalanche when it is lifted.
    pub walls: bool,
    /// Height of those walls in metres. Default 0.30.
    pub wall_height: f32,
}

/// Which objects, and how many.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct ObjectsSpec {
    /// Number of objects, 1 to 500; `--objects` overrides it. Default 20.
    pub count: u32,
    /// Category weights, keys among `ragdolls`, `snacks`, `toys`, `household`. Counts are
    /// apportioned exactly by largest remainder (weights 1:1 of 20 objects give 10 + 10), not
    /// sampled. Default: all four categories with weight 1. Not allowed together with `mesh_dir`.
    pub mix: Option<BTreeMap<String, f64>>,
    /// A folder of URDF, OBJ or STL files that replaces the procedural mix; relative paths are
    /// relative to the scene file. `--mesh-dir` overrides it. Default: none.
    pub mesh_dir: Option<PathBuf>,
    /// Scale applied to bare OBJ/STL meshes (URDF meshes carry their own scale). Default 1.0,
    /// i.e. files are in metres.
    pub mesh_scale: f32,
    /// Mass in kg given to bare OBJ/STL meshes (URDF files carry their own). Default 0.1.
    pub mesh_mass: f32,
    /// Friction coefficient of bare OBJ/STL meshes and of URDFs that give none. Default 0.5.
    pub mesh_friction: f32,
    /// Voxels per axis of the VHACD convex decomposition of non-convex imported meshes, 8 to
    /// 512. Default 64 (VHACD's own 3-D default). When VHACD fails on a mesh, 3/4 of it and then
    /// half of it with exact hulls are tried, then the mesh's convex hull, with a note.
    pub vhacd_resolution: u32,
    /// Most convex pieces VHACD may make of one mesh, 1 to 1024. Default 32: enough for a
    /// mug's handle, few enough that collision detection in a 100-object pile stays fast.
    pub vhacd_max_hulls: u32,
}

/// The eye-in-hand camera: pinhole intrinsics and the home pose (looking straight down).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct CameraSpec {
    /// Image width in pixels. Default 1280.
    pub width: u32,
    /// Image height in pixels. Default 720.
    pub height: u32,
    /// Focal lengths in pixels. Defaults 645 (D435-depth-like, about 87 deg horizontal FOV).
    pub fx: f32,
    pub fy: f32,
    /// Principal point in pixels. Defaults 640, 360.
    pub cx: f32,
    pub cy: f32,
    /// Home position [x, y, z] of the optical centre in the world, metres. Default [0, 0, 0.40].
    pub home: [f32; 3],
}

/// The depth sensor's imperfections (RealSense D435-like) and the hole filling applied before
/// grasping, as the paper does. Rendered depth is exact; this turns it into what the policy sees.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct SensorSpec {
    /// Apply noise, dropouts and quantisation. Default true; `--no-noise` turns it off.
    pub enabled: bool,
    /// Standard deviation of axial depth noise at 0.40 m, metres; it grows with z^2.
    /// Default 0.001.
    pub noise_at_400mm: f32,
    /// A pixel beside a depth step larger than this (metres) is on an occlusion edge, where
    /// stereo matching fails. Default 0.01.
    pub edge_step: f32,
    /// Probability that an occlusion-edge pixel drops out (reads 0). Default 0.5.
    pub edge_dropout: f32,
    /// Depth quantisation step, metres. Default 0.001 (the D435's 1 mm depth unit).
    pub quantisation: f32,
    /// Fill holes (zero depth) from their farthest valid neighbours before the policy sees the
    /// image. Default true; `--raw` keeps holes as 0.
    pub fill_holes: bool,
    /// Standard deviation of the camera-to-gripper calibration error, per axis, metres.
    /// Default 0.002. Drawn once per trial; execution applies it.
    pub calibration_translation: f32,
    /// Standard deviation of the calibration error's rotation about the optical axis, degrees.
    /// Default 0.5.
    pub calibration_yaw_deg: f32,
}

/// Rigid-body simulation settings.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct PhysicsSpec {
    /// Simulation rate in steps per second. Default 120: with CCD on, nothing tunnels through
    /// the table at this rate (measured), and collision detection costs half of 240 Hz.
    pub step_hz: f32,
    /// Solver iterations (rapier's soft-TGS substeps) per step. Default 8: piles of light,
    /// high-friction ragdolls never settle with fewer at 120 Hz (measured).
    pub solver_iterations: u32,
    /// Continuous collision detection on object bodies. Default true; needed at 120 Hz.
    pub ccd: bool,
    /// Natural frequency of rapier's soft contacts, Hz. Default 30 (rapier's). Stiffer piles
    /// settled slower and lost more objects off the table (measured at 120 Hz); grasp execution
    /// stiffens contacts for its own duration instead (`GripperSpec::contact_hz`).
    pub contact_hz: f32,
    /// A pile is settled when every point of every object moves slower than this, m/s.
    /// Default 0.01 (1 cm/s).
    pub settle_speed: f32,
    /// Step cap for pouring and settling; past it the pile is reported unsettled.
    /// Default 2400 (20 s at 120 Hz).
    pub max_settle_steps: u32,
    /// Gravity, m/s^2 downwards. Default 9.81.
    pub gravity: f32,
    /// How far, metres, beyond the jaws' reach and the grasped object a grasp simulates the
    /// pile. Objects whose box lies farther than this (horizontally) from every point the open
    /// jaws can reach and from the box of the object under the grasp are held still (fixed
    /// bodies) through the grasp and the settle after it, then released at rest. 0 (default)
    /// simulates the whole pile. A speed lever with a measured cost in fidelity
    /// (ARCHITECTURE.md, "What a grasp simulates"): an object held still cannot be
    /// pushed by one the gripper pushes.
    pub grasp_neighbourhood: f32,
    /// Put the pile to sleep when the settle after an attempt passes the settle test, as a
    /// freshly built pile is, so the next grasp does not pay for a pile trembling at
    /// solver-noise speeds. Default true since issue 27: it saves 10-25 % of execution and
    /// leaves outcomes at the perturbation floor (ARCHITECTURE.md, "What a grasp simulates").
    pub sleep_after_settle: bool,
}

/// The gripper and its motion: a UFACTORY xArm Gripper on an xArm, driven top-down. Every
/// number has its source here and in ARCHITECTURE.md ("The gripper"); "assumed" marks the few
/// that no source gives.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct GripperSpec {
    /// Largest jaw opening, metres. Default 0.084: the xArm Gripper datasheet's stroke, 0-84 mm.
    pub stroke: f32,
    /// Pad extent across the closing direction, metres. Default 0.030: MuJoCo Menagerie's xArm
    /// pad boxes are 30 mm wide, and the inner face of xarm_ros's left_finger.stl measures
    /// 29.5 x 37.5 mm.
    pub pad_width: f32,
    /// Finger thickness along the closing direction, metres. Default 0.010 (assumed: the pad
    /// boxes are 4 mm on a finger link whose thickness no source gives).
    pub finger_thickness: f32,
    /// How much wider than the commanded width the jaws open, metres (half each side), so that
    /// a grasp planned at an object's exact width does not land its fingers on it. Default 0.010
    /// (the planner's choice, as GG-CNN's robot code opens wider than the detected width).
    pub opening_margin: f32,
    /// Finger length below the palm, metres. Default 0.050: VGN's finger depth, and a 37 mm pad
    /// (Menagerie) with the finger link above it.
    pub finger_length: f32,
    /// Grip force limit per jaw, newtons. Default 30: the datasheet's maximum clamping force.
    pub force: f32,
    /// Friction coefficient of the rubber pads. Default 1.0, the value PyBullet's Panda fingers,
    /// ACRONYM and Isaac Gym Factory give fingers. A pad-object contact takes the larger of the
    /// pad's and the object's coefficients (rapier's `Max` rule, as MuJoCo's pad `priority`
    /// makes the pad's own value win): a rubber pad on a PET bottle grips like rubber, not
    /// like PET on PET.
    pub pad_friction: f32,
    /// How far below the surface at the grasp centre the finger tips go, metres. Default 0.035:
    /// real GR-ConvNet robot code aims 4 cm below the detected surface, GG-CNN's Kinova code 1-2 cm
    /// beyond its fingertip offset; 3.5 cm puts the tips at or below the equator of the
    /// thickest round goods (r <= 3.5 cm).
    pub insertion: f32,
    /// Lowest finger-tip height above the table, metres: the fingers never go into it.
    /// Default 0.003.
    pub min_tip_height: f32,
    /// Start of the descent above the grasp height, metres: at most this, and no higher than
    /// 1 cm above the highest object box within the jaws' reach (free space is not simulated
    /// for nothing). Default 0.12.
    pub approach: f32,
    /// Lift height, metres, and hold time, seconds. Defaults 0.20 and 0.5.
    pub lift: f32,
    pub hold_s: f32,
    /// Tool speed while descending and lifting, m/s, and its acceleration, m/s^2. Defaults 0.10
    /// and 2.0: the xArm Python SDK's default linear speed (100 mm/s) and acceleration
    /// (2000 mm/s^2).
    pub speed: f32,
    pub acceleration: f32,
    /// Tool speed while lifting what the jaws hold, m/s. Default 0.30 (the xArm SDK's move
    /// examples use 100-600 mm/s; a held object feels the same 2 m/s^2 of acceleration whatever
    /// the cruise speed, so only the simulated time changes: 20 cm take 0.8 s, not 2.05 s).
    pub lift_speed: f32,
    /// Upward contact force on fingers and palm at which the descent stops, newtons: what
    /// resists the motion along the arm's path, as a wrist force sensor or the arm's
    /// current-based collision detection feels it (a finger brushing a neighbour's side does
    /// not stop an arm; it pushes it). Default 10 (assumed: UFACTORY publishes no threshold per
    /// sensitivity level; GG-CNN's Kinova code stops at 2-5 N of wrist force).
    pub stop_force: f32,
    /// How far the palm backs off after a descent stopped on contact, metres. Default 0.004.
    pub back_off: f32,
    /// Natural frequency of rapier's soft contacts during the grasp, Hz. Default 120: contact
    /// stiffness scales with its square; at the piles' 30 Hz a 30 N grip sank the fingers 14 mm
    /// into a 120 g box and rotated boxes slipped out; at 120 Hz the jaws stop at the surface.
    pub contact_hz: f32,
    /// Solver iterations (rapier's substeps) per step during the grasp. Default 16: a squeeze
    /// is a stiff chain (motor, finger, contact, object, contact, finger) that the piles' 8 do
    /// not converge on: a 510 g bottle held at 2 x 30 N with friction 1.0 slid out of the jaws
    /// within 7 cm of lift at 8, and was held at 12, 16 and 24 (measured); grasp simulators
    /// raise iterations the same way (VGN runs PyBullet at 150 solver iterations).
    pub solver_iterations: u32,
    /// How fast the jaws close, m/s of opening. Default 0.15 (assumed: UFACTORY gives the
    /// closing speed only as a motor speed in r/min, research/gripper.md; 150 mm/s is the top of
    /// the Robotiq 2F-85's published 20-150 mm/s, a linkage gripper of the same stroke), so the
    /// full 84 mm closes in 0.56 s. The jaws close at this speed until the force limit stalls
    /// them, as a servo with a current limit does, so a thin object is squeezed with the full
    /// force too.
    pub close_speed: f32,
    /// How far the second finger moves for each metre the first moves, mirrored: the fingers
    /// are one linkage driven by one motor. Default 1.0: xarm_ros's gripper URDF makes every
    /// finger joint a `mimic` of the drive joint with multiplier 1, and VGN couples the Panda's
    /// fingers by a gear constraint of ratio -1.
    pub mimic_ratio: f32,
    /// Stiffness of that coupling, N/m: how hard the linkage holds the fingers' midpoint where
    /// the ratio puts it. Default 60000 (numerical: a real linkage is rigid; at 60 kN/m a full
    /// 30 N pushing one finger only moves the pair 0.5 mm off centre), damped critically.
    pub mimic_stiffness: f32,
    /// Radius of the contact patch a pad is flattened into, metres. Default 0.005: Hertz's
    /// contact radius for a rubber pad (E about 5 MPa, Poisson 0.5) pressed with 30 N on a 35 mm
    /// radius bottle is 4.9 mm; MuJoCo's default torsional friction coefficient is 0.005 m.
    /// It is what lets the pads resist an object turning about the closing axis
    /// (`physics::PadPatch`).
    pub pad_patch_radius: f32,
    /// Solver contact points on a pad's patch, 1 to 4 (rapier solves friction per group of 4
    /// points). Default 4; 1 leaves rapier's one or two points, which resist no twist.
    pub pad_patch_points: u32,
}

impl Default for GripperSpec {
    fn default() -> Self {
        GripperSpec {
            stroke: 0.084,
            pad_width: 0.030,
            finger_thickness: 0.010,
            opening_margin: 0.010,
            finger_length: 0.050,
            force: 30.0,
            pad_friction: 1.0,
            insertion: 0.035,
            min_tip_height: 0.003,
            approach: 0.12,
            lift: 0.20,
            hold_s: 0.5,
            speed: 0.10,
            acceleration: 2.0,
            lift_speed: 0.30,
            stop_force: 10.0,
            back_off: 0.004,
            contact_hz: 120.0,
            solver_iterations: 16,
            close_speed: 0.15,
            mimic_ratio: 1.0,
            mimic_stiffness: 60_000.0,
            pad_patch_radius: 0.005,
            pad_patch_points: 4,
        }
    }
}

impl GripperSpec {
    /// Half extents of the palm's footprint [along the closing direction, across it], metres:
    /// it spans the full stroke and both fingers, with 4 mm of housing around them.
    pub fn palm_half_extents(&self) -> [f32; 2] {
        [
            self.stroke / 2.0 + self.finger_thickness + 0.004,
            self.pad_width / 2.0 + 0.004,
        ]
    }

    /// Radius of the disc the open jaws can reach about the grasp centre, metres: the palm
    /// footprint's half-diagonal, whatever the yaw.
    pub fn reach(&self) -> f32 {
        let [hx, hy] = self.palm_half_extents();
        hx.hypot(hy)
    }
}

impl Default for TableSpec {
    fn default() -> Self {
        Self {
            size: [1.20, 0.80],
            thickness: 0.04,
            friction: 0.5,
        }
    }
}

impl Default for DropSpec {
    fn default() -> Self {
        Self {
            center: [0.0, 0.0],
            size: [0.56, 0.36],
            height: 0.05,
            batch: 10,
            interval: 0.1,
            walls: false,
            wall_height: 0.30,
        }
    }
}

impl Default for ObjectsSpec {
    fn default() -> Self {
        Self {
            count: 20,
            mix: None,
            mesh_dir: None,
            mesh_scale: 1.0,
            mesh_mass: 0.1,
            mesh_friction: 0.5,
            vhacd_resolution: 64,
            vhacd_max_hulls: 32,
        }
    }
}

impl Default for CameraSpec {
    fn default() -> Self {
        Self {
            width: 1280,
            height: 720,
            fx: 645.0,
            fy: 645.0,
            cx: 640.0,
            cy: 360.0,
            home: [0.0, 0.0, 0.40],
        }
    }
}

impl Default for SensorSpec {
    fn default() -> Self {
        Self {
            enabled: true,
            noise_at_400mm: 0.001,
            edge_step: 0.01,
            edge_dropout: 0.5,
            quantisation: 0.001,
            fill_holes: true,
            calibration_translation: 0.002,
            calibration_yaw_deg: 0.5,
        }
    }
}

impl Default for PhysicsSpec {
    fn default() -> Self {
        Self {
            step_hz: 120.0,
            solver_iterations: 8,
            ccd: true,
            contact_hz: 30.0,
            settle_speed: 0.01,
            max_settle_steps: 2400,
            gravity: 9.81,
            grasp_neighbourhood: 0.0,
            sleep_after_settle: true,
        }
    }
}
