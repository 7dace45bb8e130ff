//! Policies: what plans a grasp from what the camera sees.
//!
//! A [`Policy`] gets an [`Observation`]: it may move the eye-in-hand camera in x/y and render
//! views (full or a region) through the sensor model, and returns an image grasp in the last
//! view it rendered, or none. Ground truth (instance ids) is handed out only to policies that
//! declare themselves oracles ([`Policy::is_oracle`]); for any other policy
//! [`Observation::ground_truth_ids`] is an error, so a policy under test cannot read it by
//! accident. Policies are chosen by name through [`policy_by_name`]; that name is what configs,
//! the CLI and result files use.

pub mod baselines;
pub mod debug;
pub mod fault;
pub mod oracle;
pub mod pmsgp;
pub mod tva;

use crate::camera::{sensor, Camera, Region};
use crate::error::{Error, Result};
use crate::grasp::ImageGrasp;
use crate::render::Renderer;
use crate::scene::{GripperSpec, SensorSpec};
use nalgebra::Isometry3;
use std::time::{Duration, Instant};

/// One rendered view as a policy sees it: colour and sensor depth (holes filled as the paper
/// does), from `camera`, covering `region` of the image.
#[derive(Debug, Clone)]
pub struct View {
    pub camera: Camera,
    pub region: Region,
    pub rgb: Vec<[u8; 3]>,
    /// Metres along the optical axis, sensor model applied, holes filled.
    pub depth: Vec<f32>,
    /// Instance ids: only for oracles, and only when asked for.
    ids: Option<Vec<u32>>,
}

impl View {
    /// A view without ground truth, as a policy is handed one.
    pub fn new(camera: Camera, region: Region, rgb: Vec<[u8; 3]>, depth: Vec<f32>) -> View {
        View {
            camera,
            region,
            rgb,
            depth,
            ids: None,
        }
    }

    pub fn width(&self) -> usize {
        self.region.width as usize
    }
}

/// What a policy may do during one attempt.
pub struct Observation<'a> {
    renderer: &'a mut dyn Renderer,
    poses: &'a [Option<Isometry3<f32>>],
    sensor: &'a SensorSpec,
    seed: u64,
    /// Numbers views so each gets its own sensor noise: attempt index x 16 + view.
    view_base: u64,
    views: u64,
    camera: Camera,
    home: Camera,
    oracle: bool,
    gripper: &'a GripperSpec,
    last: Option<View>,
    aim: Option<(Camera, u32, u32)>,
    /// Time spent rendering, so planning time can exclude it.
    pub render_time: Duration,
}

impl<'a> Observation<'a> {
    #[allow(clippy::too_many_arguments)]
    pub fn new(
        renderer: &'a mut dyn Renderer,
        poses: &'a [Option<Isometry3<f32>>],
        sensor: &'a SensorSpec,
        home: Camera,
        seed: u64,
        attempt: u64,
        oracle: bool,
        gripper: &'a GripperSpec,
    ) -> Self {
        Observation {
            gripper,
            renderer,
            poses,
            sensor,
            seed,
            view_base: attempt * 16,
            views: 0,
            camera: home,
            home,
            oracle,
            last: None,
            aim: None,
            render_time: Duration::ZERO,
        }
    }

    /// The random generator of this attempt's planning: derived from the experiment seed and the
    /// attempt, so a sampling policy repeats itself exactly on any number of threads.
    pub fn policy_rng(&self) -> crate::rng::Rng {
        crate::rng::rng_for(self.seed, crate::rng::Stream::Policy, self.view_base / 16)
    }

    /// The gripper the plan is for (the robot's own hardware, not ground truth).
    pub fn gripper(&self) -> &'a GripperSpec {
        self.gripper
    }

    /// The sensor and calibration the robot is specified with (how accurate its hand-eye
    /// calibration is known to be, not this trial's error, which no policy sees).
    pub fn sensor(&self) -> &'a SensorSpec {
        self.sensor
    }

    /// The trial's seed (the pile's, the sensor's and the calibration's).
    pub fn seed(&self) -> u64 {
        self.seed
    }

    /// The attempt being planned, 0-based within the trial.
    pub fn attempt(&self) -> u64 {
        self.view_base / 16
    }

    /// Where the camera is now.
    pub fn camera(&self) -> &Camera {
        &self.camera
    }

    /// Moves the camera in x/y (eye-in-hand: the arm moves), keeping height and orientation.
    pub fn move_camera_to(&mut self, x: f32, y: f32) {
        self.camera = self.camera.moved_to_xy(x, y);
    }

    /// Renders `region` of the current view through the sensor model, with holes filled.
    pub fn render(&mut self, region: Region) -> Result<&View> {
        let start = Instant::now();
        let frame = self.renderer.render(&self.camera, self.poses, region)?;
        let mut depth = frame.depth;
        let w = region.width as usize;
        sensor::read(self.sensor, &mut depth, w, self.seed, self.view_base + self.views);
        self.views += 1;
        let ids = self.oracle.then_some(frame.ids);
        self.last = Some(View {
            camera: self.camera,
            region,
            rgb: frame.rgb,
            depth,
            ids,
        });
        self.render_time += start.elapsed();
        self.last
            .as_ref()
            .ok_or_else(|| Error::Internal("view just rendered".into()))
    }

    /// The full image at the current camera pose.
    pub fn render_full(&mut self) -> Result<&View> {
        let full = Region::full(&self.camera.intrinsics);
        self.render(full)
    }

    /// The last view rendered, if any.
    pub fn last_view(&self) -> Option<&View> {
        self.last.as_ref()
    }

    /// Says which pixel (`x`, `y`) of the current camera's image the plan is working on (a
    /// segmentation prompt, say). When the plan then finds no grasp, the protocol counts the
    /// failure against the object there, as an operator watching the robot would (ground truth
    /// looked up by the harness, never shown to the policy).
    pub fn aim_at(&mut self, x: u32, y: u32) {
        self.aim = Some((self.camera, x, y));
    }

    /// What the plan worked on, as a camera and a pixel of its image: the last `aim_at`, else
    /// the centre of the last view when the camera was moved from home before it (a policy
    /// that aims the camera, as TVA does), else nothing (a plan from the home view that said
    /// nothing: the protocol's target-less rule applies).
    pub fn aim(&self) -> Option<(Camera, u32, u32)> {
        self.aim.or_else(|| {
            let v = self.last.as_ref().filter(|v| v.camera != self.home)?;
            let r = v.region;
            Some((v.camera, r.x + r.width / 2, r.y + r.height / 2))
        })
    }

    /// The instance ids of the last view. Oracles only: for any other policy this is an error.
    pub fn ground_truth_ids(&self) -> Result<&[u32]> {
        if !self.oracle {
            return Err(Error::Internal(
                "a policy that is not an oracle asked for ground truth".into(),
            ));
        }
        self.last
            .as_ref()
            .and_then(|v| v.ids.as_deref())
            .ok_or_else(|| Error::Internal("no view rendered yet".into()))
    }
}

/// A policy's `parameters()`: the name and model files of the segmenter and detector it uses,
/// and its own settings (a JSON object) merged in.
pub(crate) fn parameters_with(
    segmenter: Option<&dyn crate::segment::Segmenter>,
    detector: &dyn crate::detect::GraspDetector,
    own: serde_json::Value,
) -> serde_json::Value {
    let mut p = serde_json::Map::new();
    if let Some(s) = segmenter {
        p.insert("segmenter".into(), s.name().into());
        p.insert("segmenter_models".into(), serde_json::json!(s.model_files()));
    }
    p.insert("detector".into(), detector.name().into());
    p.insert("detector_models".into(), serde_json::json!(detector.model_files()));
    if let serde_json::Value::Object(own) = own {
        p.extend(own);
    }
    serde_json::Value::Object(p)
}

/// A grasp planner.
pub trait Policy {
    /// The registry name, used in configs, the CLI and result files.
    fn name(&self) -> &'static str;
    /// True only for policies allowed ground truth; their names say so.
    fn is_oracle(&self) -> bool {
        false
    }
    /// Plans one grasp in the last view the policy renders, or none.
    fn plan(&mut self, obs: &mut Observation) -> Result<Option<ImageGrasp>>;
    /// The resolved parameters, for summary.json.
    fn parameters(&self) -> serde_json::Value {
        serde_json::Value::Null
    }
    /// Asks the policy to keep what its next plans see, for [`Policy::debug_image`].
    fn set_debug(&mut self, _on: bool) {}
    /// A picture of the last plan (`--debug-dir`), where the policy draws one.
    fn debug_image(&self) -> Option<image::RgbImage> {
        None
    }
}

/// What a policy is built with besides its name: the segmenter and detector it uses (where it
/// uses them), by registry name, and the model files of learned ones.
#[derive(Debug, Clone, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
pub struct PolicyConfig {
    pub segmenter: String,
    pub detector: String,
    #[serde(flatten)]
    pub models: crate::onnx::ModelFiles,
    /// The side of the baselines' home-view crops, image pixels (squares covering the home
    /// image, each resized to the detector's input); None: [`baselines::CropSpec`]'s default.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub crop: Option<u32>,
}

impl Default for PolicyConfig {
    fn default() -> Self {
        PolicyConfig::resolve(None, None, Default::default(), None)
    }
}

impl PolicyConfig {
    /// The configuration a user's choices mean, the one place that defaults them (the CLI's
    /// flags and an experiment file's keys both come through here): a back-end named is used;
    /// else a model file picks its back-end (a SAM encoder `sam-onnx`, a detector model
    /// `grconvnet-onnx`); else the model-free ones (`rgbd-grow`, `antipodal`).
    pub fn resolve(
        segmenter: Option<String>,
        detector: Option<String>,
        models: crate::onnx::ModelFiles,
        crop: Option<u32>,
    ) -> PolicyConfig {
        let segmenter = segmenter.unwrap_or_else(|| {
            if models.sam_encoder.is_some() {
                "sam-onnx"
            } else {
                "rgbd-grow"
            }
            .into()
        });
        let detector = detector.unwrap_or_else(|| {
            if models.detector_model.is_some() {
                "grconvnet-onnx"
            } else {
                "antipodal"
            }
            .into()
        });
        PolicyConfig {
            segmenter,
            detector,
            models,
            crop,
        }
    }
}

/// How a registered policy is made from its configuration.
#[derive(Clone, Copy)]
enum Make {
    /// A policy of its own type, from the configuration and the baselines' home-view crop.
    With(fn(&PolicyConfig, baselines::CropSpec) -> Result<Box<dyn Policy>>),
    /// PMSGP with these stages, on the configuration's segmenter and detector.
    Pmsgp(pmsgp::Stages),
}

/// A registered policy: the name configs, the CLI and result files use, and how it is made.
#[derive(Clone, Copy)]
pub struct Registered {
    pub name: &'static str,
    /// Whether it plans with the configuration's grasp detector (a table's Acc column scores
    /// that detector for its row).
    pub detects: bool,
    make: Make,
}

const fn pmsgp_with(name: &'static str, stages: pmsgp::Stages) -> Registered {
    Registered {
        name,
        detects: true,
        make: Make::Pmsgp(stages),
    }
}

/// Whether the registered policy `name` plans with its configuration's detector (false for an
/// unknown name).
pub fn uses_detector(name: &str) -> bool {
    REGISTRY.iter().any(|r| r.name == name && r.detects)
}

/// The registry: every policy a name can ask for, in the order `--help` lists them. The one
/// table [`POLICIES`] and [`build_policy`] both come from.
pub const REGISTRY: [Registered; 12] = {
    use pmsgp::Stages;
    let all = Stages::ALL;
    [
        Registered {
            name: "oracle",
            detects: false,
            make: Make::With(|_, _| Ok(Box::new(oracle::OraclePolicy::default()))),
        },
        pmsgp_with("pmsgp", all),
        pmsgp_with("pmsgp-no-tva", Stages { tva: false, ..all }),
        pmsgp_with("pmsgp-no-cps", Stages { cps: false, ..all }),
        pmsgp_with(
            "pmsgp-no-msp",
            Stages {
                msp: false,
                gac: false,
                ogr: false,
                ..all
            },
        ),
        pmsgp_with("pmsgp-no-gac", Stages { gac: false, ..all }),
        pmsgp_with("pmsgp-no-ogr", Stages { ogr: false, ..all }),
        Registered {
            name: "quality-argmax",
            detects: true,
            make: Make::With(|c, crop| {
                let mut p = baselines::quality_argmax::QualityArgmax::new(detector_of(c)?);
                p.crop = crop;
                Ok(Box::new(p))
            }),
        },
        Registered {
            name: "dexnet4-style",
            detects: false,
            make: Make::With(|_, crop| {
                Ok(Box::new(baselines::dexnet::Dexnet4Style {
                    crop,
                    ..Default::default()
                }))
            }),
        },
        Registered {
            name: "graspnet-planar-style",
            detects: true,
            make: Make::With(|c, crop| {
                let mut p = baselines::planar::GraspnetPlanar::new(detector_of(c)?);
                p.crop = crop;
                Ok(Box::new(p))
            }),
        },
        Registered {
            name: "mask-guided",
            detects: true,
            make: Make::With(|c, crop| {
                let mut p = baselines::mask_guided::MaskGuided::new(segmenter_of(c)?, detector_of(c)?);
                p.crop = crop;
                Ok(Box::new(p))
            }),
        },
        Registered {
            name: "random-antipodal",
            detects: false,
            make: Make::With(|_, crop| {
                Ok(Box::new(baselines::random::RandomAntipodal {
                    crop,
                    ..Default::default()
                }))
            }),
        },
    ]
};

/// Names of the registered policies, in [`REGISTRY`]'s order.
pub const POLICIES: [&str; REGISTRY.len()] = {
    let mut names = [""; REGISTRY.len()];
    let mut i = 0;
    while i < REGISTRY.len() {
        names[i] = REGISTRY[i].name;
        i += 1;
    }
    names
};

fn segmenter_of(c: &PolicyConfig) -> Result<Box<dyn crate::segment::Segmenter>> {
    crate::segment::segmenter_by_name(&c.segmenter, &c.models)
}

fn detector_of(c: &PolicyConfig) -> Result<Box<dyn crate::detect::GraspDetector>> {
    crate::detect::detector_by_name(&c.detector, &c.models)
}

/// A policy made by code outside the registry: a Python callable through the bindings, or a
/// user's own Rust type. Runs make one per trial with [`CustomPolicy::build`], as they build a
/// registered one by name, so a custom policy is run by the same protocol on the same threads.
#[derive(Clone)]
pub struct CustomPolicy {
    name: &'static str,
    build: std::sync::Arc<dyn Fn(&'static str) -> Result<Box<dyn Policy>> + Send + Sync>,
}

impl std::fmt::Debug for CustomPolicy {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("CustomPolicy").field("name", &self.name).finish()
    }
}

impl CustomPolicy {
    /// A custom policy called `name` in result files, made by `build(name)`, which must build a
    /// policy of that name. The name is refused when
    /// it is a registered policy's (two policies would share a column value) or not of
    /// lower-case letters, digits, `-` and `_` (it becomes a folder and a CSV cell).
    pub fn try_new(
        name: &str,
        build: impl Fn(&'static str) -> Result<Box<dyn Policy>> + Send + Sync + 'static,
    ) -> Result<CustomPolicy> {
        let bad = |message: String| Error::Argument {
            name: "policy name".into(),
            message,
        };
        if name.is_empty()
            || !name
                .chars()
                .all(|c| c.is_ascii_lowercase() || c.is_ascii_digit() || c == '-' || c == '_')
        {
            return Err(bad(format!("`{name}`: use lower-case letters, digits, `-` and `_`")));
        }
        if POLICIES.contains(&name) || name == fault::NAME {
            return Err(bad(format!(
                "`{name}` is a registered policy's name; give yours another"
            )));
        }
        // Policy::name is 'static, as the registry's are; one small string per custom policy.
        let name: &'static str = Box::leak(name.to_string().into_boxed_str());
        Ok(CustomPolicy {
            name,
            build: std::sync::Arc::new(build),
        })
    }

    pub fn name(&self) -> &'static str {
        self.name
    }

    /// A new instance (one per trial), checked as [`checked`] checks a registered one.
    pub fn build(&self) -> Result<Box<dyn Policy>> {
        let policy = (self.build)(self.name)?;
        if policy.name() != self.name {
            return Err(Error::Internal(format!(
                "the custom policy `{}` built a policy called `{}`",
                self.name,
                policy.name()
            )));
        }
        checked(policy)
    }
}

/// A custom policy that reads ground truth must say so in its name (`oracle`), so no result
/// file can show an oracle's numbers under a policy's name. (A registered policy run with the
/// `oracle` segmenter reads it too; its configuration, in every result file, says so.)
pub fn checked(policy: Box<dyn Policy>) -> Result<Box<dyn Policy>> {
    if policy.is_oracle() && !policy.name().contains("oracle") {
        return Err(Error::Argument {
            name: "policy name".into(),
            message: format!(
                "`{}` reads ground truth but its name does not say `oracle`",
                policy.name()
            ),
        });
    }
    Ok(policy)
}

/// A policy by its registry name, with the default segmenter and detector.
pub fn policy_by_name(name: &str) -> Result<Box<dyn Policy>> {
    build_policy(name, &PolicyConfig::default())
}

/// A policy by its registry name, built with `config`.
pub fn build_policy(name: &str, config: &PolicyConfig) -> Result<Box<dyn Policy>> {
    if name == fault::NAME {
        return Ok(Box::new(fault::PanicAt::default()));
    }
    let Some(entry) = REGISTRY.iter().find(|r| r.name == name) else {
        return Err(Error::Argument {
            name: "policy".into(),
            message: format!("unknown policy `{name}`; known: {}", POLICIES.join(", ")),
        });
    };
    let crop = baselines::CropSpec {
        crop: config.crop.unwrap_or(baselines::CropSpec::default().crop),
        ..baselines::CropSpec::default()
    };
    if crop.crop < crop.input {
        return Err(Error::Argument {
            name: "crop".into(),
            message: format!(
                "{} px is smaller than the detector's {} px input",
                crop.crop, crop.input
            ),
        });
    }
    match entry.make {
        Make::With(make) => make(config, crop),
        Make::Pmsgp(stages) => Ok(Box::new(pmsgp::PmsgpPolicy::new(
            entry.name,
            stages,
            segmenter_of(config)?,
            detector_of(config)?,
        ))),
    }
}
