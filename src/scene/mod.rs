//! Scene specs: loading a TOML file into a validated [`Scene`].
//!
//! Raw file contents ([`SceneSpec`], all defaults in `spec.rs`) are resolved into a [`Scene`]
//! whose values have been checked, so later stages never re-validate.

mod spec;

pub use spec::{CameraSpec, DropSpec, GripperSpec, ObjectsSpec, PhysicsSpec, SceneSpec, SensorSpec, TableSpec};

use crate::category::Category;
use crate::error::{Error, Result};
use std::path::{Path, PathBuf};

/// Most objects a scene may hold; well above the paper's 100 and far below what a 2-core
/// machine settles in reasonable time.
pub const MAX_OBJECTS: u32 = 500;
/// Largest image side allowed (8K UHD: 7680 x 4320).
pub const MAX_WIDTH: u32 = 7680;
pub const MAX_HEIGHT: u32 = 4320;

/// Where the objects of a scene come from.
#[derive(Debug, Clone, PartialEq)]
pub enum ObjectSource {
    /// Procedural categories with their weights (all weights finite, >= 0, some > 0).
    Procedural(Vec<(Category, f64)>),
    /// Every URDF/OBJ/STL file of a folder (an existing path).
    MeshDir(PathBuf),
}

/// A validated scene. `spec` holds the resolved values (the ones a run used), `source` where
/// the objects come from.
#[derive(Debug, Clone, PartialEq)]
pub struct Scene {
    /// The file it was loaded from, for error messages and result files.
    pub file: PathBuf,
    /// The scene's name (the spec's `name` or the file stem).
    pub name: String,
    pub spec: SceneSpec,
    pub source: ObjectSource,
}

impl Scene {
    /// Reads and validates a scene file.
    pub fn load(path: impl AsRef<Path>) -> Result<Scene> {
        let path = path.as_ref();
        let text = std::fs::read_to_string(path).map_err(|e| Error::io(path, e))?;
        Self::from_toml(path, &text)
    }

    /// Parses and validates scene text; `path` is used for messages and relative paths.
    pub fn from_toml(path: &Path, text: &str) -> Result<Scene> {
        let spec: SceneSpec = toml::from_str(text).map_err(|e| {
            let location = match e.span() {
                Some(span) => format!("line {}", line_of(text, span.start)),
                None => "scene".to_string(),
            };
            // toml's messages can span lines; the contract is one line.
            let message = crate::error::one_line(e.message());
            Error::scene(path, location, message)
        })?;
        Self::from_spec(path, spec)
    }

    /// Validates an already-parsed spec.
    pub fn from_spec(path: &Path, mut spec: SceneSpec) -> Result<Scene> {
        validate(path, &spec)?;
        let name = spec.name.clone().unwrap_or_else(|| {
            path.file_stem()
                .map(|s| s.to_string_lossy().into_owned())
                .unwrap_or_else(|| "scene".to_string())
        });
        spec.name = Some(name.clone());
        let base = path.parent().unwrap_or(Path::new("."));
        let source = match (&spec.objects.mix, &spec.objects.mesh_dir) {
            (Some(_), Some(_)) => {
                return Err(Error::scene(
                    path,
                    "objects.mesh_dir",
                    "give either objects.mix or objects.mesh_dir, not both",
                ))
            }
            (_, Some(dir)) => {
                let dir = if dir.is_absolute() { dir.clone() } else { base.join(dir) };
                spec.objects.mesh_dir = Some(dir.clone());
                ObjectSource::MeshDir(dir)
            }
            (Some(mix), None) => ObjectSource::Procedural(parse_mix(path, mix)?),
            (None, None) => ObjectSource::Procedural(Category::ALL.iter().map(|&c| (c, 1.0)).collect()),
        };
        Ok(Scene {
            file: path.to_path_buf(),
            name,
            spec,
            source,
        })
    }

    /// The seed a run uses: the scene's, or an override.
    pub fn with_seed(mut self, seed: u64) -> Self {
        self.spec.seed = seed;
        self
    }

    /// Overrides the object count (`--objects`).
    pub fn with_object_count(mut self, count: u32) -> Result<Self> {
        if count == 0 || count > MAX_OBJECTS {
            return Err(Error::Argument {
                name: "objects".into(),
                message: format!("{count} is out of range: give 1 to {MAX_OBJECTS}"),
            });
        }
        self.spec.objects.count = count;
        Ok(self)
    }

    /// Replaces the mix by the meshes of a folder (`--mesh-dir`).
    pub fn with_mesh_dir(mut self, dir: PathBuf) -> Self {
        self.spec.objects.mix = None;
        self.spec.objects.mesh_dir = Some(dir.clone());
        self.source = ObjectSource::MeshDir(dir);
        self
    }

    /// The scene a request means: this file's, then the request's seed, object count and mesh
    /// folder where it gives them (the CLI's flags, the Python bindings' keywords).
    pub fn with_overrides(
        mut self,
        seed: Option<u64>,
        objects: Option<u32>,
        mesh_dir: Option<PathBuf>,
    ) -> Result<Self> {
        if let Some(seed) = seed {
            self = self.with_seed(seed);
        }
        if let Some(n) = objects {
            self = self.with_object_count(n)?;
        }
        if let Some(dir) = mesh_dir {
            self = self.with_mesh_dir(dir);
        }
        Ok(self)
    }

    /// The resolved spec as TOML, written beside results so a run can be repeated.
    pub fn resolved_toml(&self) -> Result<String> {
        toml::to_string(&self.spec).map_err(|e| Error::Internal(format!("serialising scene: {e}")))
    }
}

pub(crate) fn line_of(text: &str, byte: usize) -> usize {
    text[..byte.min(text.len())].bytes().filter(|&b| b == b'\n').count() + 1
}

fn parse_mix(path: &Path, mix: &std::collections::BTreeMap<String, f64>) -> Result<Vec<(Category, f64)>> {
    let mut out = Vec::new();
    for (key, &w) in mix {
        let cat = Category::from_name(key).ok_or_else(|| {
            Error::scene(
                path,
                format!("objects.mix.{key}"),
                format!("unknown category; known: {}", Category::names().join(", ")),
            )
        })?;
        if !w.is_finite() || w < 0.0 {
            return Err(Error::scene(
                path,
                format!("objects.mix.{key}"),
                format!("weight {w} must be finite and >= 0"),
            ));
        }
        out.push((cat, w));
    }
    if out.iter().map(|(_, w)| w).sum::<f64>() <= 0.0 {
        return Err(Error::scene(path, "objects.mix", "at least one weight must be > 0"));
    }
    // Category order, not key order, so that apportionment is stable.
    out.sort_by_key(|(c, _)| *c);
    Ok(out)
}

fn validate(path: &Path, s: &SceneSpec) -> Result<()> {
    let err = |key: &str, msg: String| Err(Error::scene(path, key, msg));
    let pos = |key: &str, v: f32| -> Result<()> {
        if v.is_finite() && v > 0.0 {
            Ok(())
        } else {
            Err(Error::scene(path, key, format!("{v} must be a finite number > 0")))
        }
    };
    let nonneg = |key: &str, v: f32| -> Result<()> {
        if v.is_finite() && v >= 0.0 {
            Ok(())
        } else {
            Err(Error::scene(path, key, format!("{v} must be a finite number >= 0")))
        }
    };
    if let Some(name) = &s.name {
        // It names result folders (experiments write DIR/<scene>/<row>/).
        let ok = !name.is_empty()
            && name.len() <= 100
            && name.chars().all(|c| c.is_alphanumeric() || "-_.".contains(c))
            && !name.starts_with('.');
        if !ok {
            let shown: String = name.chars().take(40).collect();
            return err(
                "name",
                format!("`{shown}`: use up to 100 letters, digits, -, _ and . (it names a folder)"),
            );
        }
    }
    let o = &s.objects;
    if o.count == 0 || o.count > MAX_OBJECTS {
        return err(
            "objects.count",
            format!("{} is out of range: give 1 to {MAX_OBJECTS}", o.count),
        );
    }
    pos("objects.mesh_scale", o.mesh_scale)?;
    pos("objects.mesh_mass", o.mesh_mass)?;
    nonneg("objects.mesh_friction", o.mesh_friction)?;
    if !(8..=512).contains(&o.vhacd_resolution) {
        return Err(Error::scene(
            path,
            "objects.vhacd_resolution",
            format!("{} is out of range: give 8 to 512", o.vhacd_resolution),
        ));
    }
    if !(1..=1024).contains(&o.vhacd_max_hulls) {
        return Err(Error::scene(
            path,
            "objects.vhacd_max_hulls",
            format!("{} is out of range: give 1 to 1024", o.vhacd_max_hulls),
        ));
    }

    let t = &s.table;
    pos("table.size", t.size[0])?;
    pos("table.size", t.size[1])?;
    pos("table.thickness", t.thickness)?;
    nonneg("table.friction", t.friction)?;

    let d = &s.drop;
    pos("drop.size", d.size[0])?;
    pos("drop.size", d.size[1])?;
    nonneg("drop.height", d.height)?;
    if d.batch == 0 {
        return err("drop.batch", "must be at least 1".into());
    }
    nonneg("drop.interval", d.interval)?;
    pos("drop.wall_height", d.wall_height)?;
    for i in 0..2 {
        if !d.center[i].is_finite() || d.center[i].abs() + d.size[i] / 2.0 > t.size[i] / 2.0 {
            return err(
                "drop",
                format!(
                    "the drop region {:?} +- {:?}/2 leaves the table {:?}",
                    d.center, d.size, t.size
                ),
            );
        }
    }

    let c = &s.camera;
    if c.width == 0 || c.height == 0 || c.width > MAX_WIDTH || c.height > MAX_HEIGHT {
        return err(
            "camera.width",
            format!(
                "{}x{} is out of range: give 1x1 to {MAX_WIDTH}x{MAX_HEIGHT}",
                c.width, c.height
            ),
        );
    }
    for (key, f) in [("camera.fx", c.fx), ("camera.fy", c.fy)] {
        // Below 1 px or above 100000 px is no lens: a typo or a unit mix-up.
        if !(f.is_finite() && (1.0..=100_000.0).contains(&f)) {
            return err(
                key,
                format!("{f} is out of range: give a focal length of 1 to 100000 pixels"),
            );
        }
    }
    if !(c.cx.is_finite() && (0.0..=c.width as f32).contains(&c.cx)) {
        return err(
            "camera.cx",
            format!("{} must lie within the image width {}", c.cx, c.width),
        );
    }
    if !(c.cy.is_finite() && (0.0..=c.height as f32).contains(&c.cy)) {
        return err(
            "camera.cy",
            format!("{} must lie within the image height {}", c.cy, c.height),
        );
    }
    if !c.home.iter().all(|v| v.is_finite()) || c.home[2] <= 0.0 {
        return err(
            "camera.home",
            format!("{:?} must be finite with z > 0 (above the table)", c.home),
        );
    }

    let n = &s.sensor;
    nonneg("sensor.noise_at_400mm", n.noise_at_400mm)?;
    pos("sensor.edge_step", n.edge_step)?;
    if !(n.edge_dropout.is_finite() && (0.0..=1.0).contains(&n.edge_dropout)) {
        return err(
            "sensor.edge_dropout",
            format!("{} is a probability: give 0 to 1", n.edge_dropout),
        );
    }
    nonneg("sensor.quantisation", n.quantisation)?;
    nonneg("sensor.calibration_translation", n.calibration_translation)?;
    nonneg("sensor.calibration_yaw_deg", n.calibration_yaw_deg)?;

    let p = &s.physics;
    if !(p.step_hz.is_finite() && (30.0..=10_000.0).contains(&p.step_hz)) {
        return err(
            "physics.step_hz",
            format!("{} is out of range: give 30 to 10000", p.step_hz),
        );
    }
    if p.solver_iterations == 0 || p.solver_iterations > 100 {
        return err(
            "physics.solver_iterations",
            format!("{} is out of range: give 1 to 100", p.solver_iterations),
        );
    }
    pos("physics.settle_speed", p.settle_speed)?;
    if !(p.contact_hz.is_finite() && (1.0..=1000.0).contains(&p.contact_hz)) {
        return err(
            "physics.contact_hz",
            format!("{} is out of range: give 1 to 1000", p.contact_hz),
        );
    }
    // A million steps is over two hours of simulated time at 120 Hz: more is a typo, and a
    // pile that never settles would run for days.
    if p.max_settle_steps == 0 || p.max_settle_steps > 1_000_000 {
        return err(
            "physics.max_settle_steps",
            format!("{} is out of range: give 1 to 1000000", p.max_settle_steps),
        );
    }
    nonneg("physics.gravity", p.gravity)?;
    nonneg("physics.grasp_neighbourhood", p.grasp_neighbourhood)?;

    let g = &s.gripper;
    for (key, v) in [
        ("gripper.stroke", g.stroke),
        ("gripper.pad_width", g.pad_width),
        ("gripper.finger_thickness", g.finger_thickness),
        ("gripper.finger_length", g.finger_length),
        ("gripper.force", g.force),
        ("gripper.approach", g.approach),
        ("gripper.lift", g.lift),
        ("gripper.speed", g.speed),
        ("gripper.acceleration", g.acceleration),
        ("gripper.stop_force", g.stop_force),
        ("gripper.contact_hz", g.contact_hz),
        ("gripper.close_speed", g.close_speed),
        ("gripper.lift_speed", g.lift_speed),
        ("gripper.mimic_ratio", g.mimic_ratio),
        ("gripper.mimic_stiffness", g.mimic_stiffness),
    ] {
        pos(key, v)?;
    }
    for (key, v) in [
        ("gripper.opening_margin", g.opening_margin),
        ("gripper.pad_friction", g.pad_friction),
        ("gripper.insertion", g.insertion),
        ("gripper.min_tip_height", g.min_tip_height),
        ("gripper.hold_s", g.hold_s),
        ("gripper.back_off", g.back_off),
        ("gripper.pad_patch_radius", g.pad_patch_radius),
    ] {
        nonneg(key, v)?;
    }
    // Sizes beyond a table-top gripper's, and motions that would take simulated hours, are typos.
    for (key, v, max) in [
        ("gripper.stroke", g.stroke, 0.5),
        ("gripper.pad_width", g.pad_width, 0.2),
        ("gripper.finger_thickness", g.finger_thickness, 0.1),
        ("gripper.finger_length", g.finger_length, 0.3),
        ("gripper.approach", g.approach, 1.0),
        ("gripper.lift", g.lift, 1.0),
        ("gripper.hold_s", g.hold_s, 60.0),
        ("gripper.contact_hz", g.contact_hz, 1000.0),
        ("gripper.close_speed", g.close_speed, 2.0),
        ("gripper.lift_speed", g.lift_speed, 1.0),
        ("gripper.mimic_ratio", g.mimic_ratio, 10.0),
        ("gripper.mimic_stiffness", g.mimic_stiffness, 1.0e8),
        ("gripper.pad_patch_radius", g.pad_patch_radius, 0.02),
    ] {
        if v > max {
            return err(key, format!("{v} is out of range: give at most {max}"));
        }
    }
    if g.solver_iterations == 0 || g.solver_iterations > 100 {
        return err(
            "gripper.solver_iterations",
            format!("{} is out of range: give 1 to 100", g.solver_iterations),
        );
    }
    if g.pad_patch_points == 0 || g.pad_patch_points > 4 {
        return err(
            "gripper.pad_patch_points",
            format!(
                "{} is out of range: give 1 to 4 (rapier solves a pad's friction per group of 4 points)",
                g.pad_patch_points
            ),
        );
    }
    if g.speed < 0.001 {
        return err(
            "gripper.speed",
            format!("{} is out of range: give at least 0.001 m/s", g.speed),
        );
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    fn parse(text: &str) -> Result<Scene> {
        Scene::from_toml(Path::new("scenes/t.toml"), text)
    }

    #[test]
    fn empty_file_gives_documented_defaults() {
        let s = parse("").unwrap();
        assert_eq!(s.spec.objects.count, 20);
        assert_eq!(s.spec.camera.fx, 645.0);
        assert_eq!(s.name, "t");
        assert_eq!(
            s.source,
            ObjectSource::Procedural(Category::ALL.iter().map(|&c| (c, 1.0)).collect())
        );
    }

    #[test]
    fn unknown_key_names_file_line_and_key() {
        let e = parse("seed = 1\n[objects]\ncont = 3\n").unwrap_err().to_string();
        assert!(e.starts_with("scenes/t.toml: line 3:"), "{e}");
        assert!(e.contains("cont"), "{e}");
        assert!(!e.contains('\n'), "{e}");
    }

    #[test]
    fn count_out_of_range_names_the_key() {
        for n in ["0", "501"] {
            let e = parse(&format!("[objects]\ncount = {n}\n")).unwrap_err().to_string();
            assert!(e.contains("objects.count"), "{e}");
        }
    }

    #[test]
    fn unknown_category_is_rejected() {
        let e = parse("[objects]\nmix = { snacks = 1, fruit = 2 }\n")
            .unwrap_err()
            .to_string();
        assert!(e.contains("objects.mix.fruit"), "{e}");
    }

    #[test]
    fn mesh_dir_is_relative_to_the_scene_file() {
        let s = parse("[objects]\nmesh_dir = \"ycb\"\n").unwrap();
        assert_eq!(s.source, ObjectSource::MeshDir(PathBuf::from("scenes/ycb")));
    }

    #[test]
    fn drop_region_must_stay_on_the_table() {
        let e = parse("[drop]\nsize = [2.0, 0.3]\n").unwrap_err().to_string();
        assert!(e.contains("drop"), "{e}");
    }

    #[test]
    fn resolved_toml_round_trips() {
        let s = parse("seed = 5\n[objects]\nmix = { toys = 1 }\ncount = 7\n").unwrap();
        let again = parse(&s.resolved_toml().unwrap()).unwrap();
        assert_eq!(again.spec, s.spec);
    }
}
