//! The world: eye rig, stimulus and background in one scene, stepped in iterations of 0.1 s
//! and rendered for both eyes with `aec-render`.

use std::sync::Arc;

use aec_render::{Camera, Pose, Roi, Scene, SurfaceId, Texture, TexturedRect, TexturedSphere};
use glam::{DQuat, DVec2, DVec3};
use rand_chacha::ChaCha8Rng;
use serde::{Deserialize, Serialize};

use crate::error::{IcubError, IcubParamsError};
use crate::ground_truth::GroundTruth;
use crate::optics::{GaussianBlur, OpticsParams};
use crate::protocol::IntervalSetup;
use crate::rig::{
    Eye, EyeCommand, EyeRig, EyeRigParams, EyeRigValidParams, JointsOutOfRange, RigState,
};
use crate::stimulus::{
    Reversals, Stimulus, StimulusParams, StimulusShape, StimulusState, StimulusValidParams,
};

/// The background: a large square plane facing the head at `distance` m straight ahead,
/// tiled with its own texture (mirrored repeat, no steps at the seams).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct BackgroundParams {
    /// Distance of the plane from the cyclopean point (m). Default 15 m, far behind the
    /// stimulus range.
    pub distance: f64,
    /// Side of the square plane (m). Default 140 m: it covers the whole 320 x 240 view of both
    /// eyes at every joint-range extreme (checked).
    pub width: f64,
    /// Texture copies across each side (mirrored repeat, so tiles meet without a step).
    /// Default 3: one tile is centred straight ahead and the seams, 57 deg off the midline,
    /// stay outside the agent's region of interest except near joint extremes; 600 texels per
    /// 46.7 m tile give about 1.2 texels per camera pixel at 15 m.
    pub repeats: f64,
}

impl Default for BackgroundParams {
    fn default() -> Self {
        Self {
            distance: 15.0,
            width: 140.0,
            repeats: 3.0,
        }
    }
}

/// Everything that configures a [`World`], unchecked. [`WorldParams::check`] turns it into
/// [`WorldValidParams`].
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct WorldParams {
    /// The eye rig.
    pub rig: EyeRigParams,
    /// The stimulus.
    pub stimulus: StimulusParams,
    /// The background.
    pub background: BackgroundParams,
    /// The per-eye optics (`[world.optics]`): blur, strabismus, magnification. The defaults
    /// change nothing, and a configuration that keeps them writes no `[world.optics]`.
    #[serde(skip_serializing_if = "OpticsParams::is_default")]
    pub optics: OpticsParams,
}

/// Checked world parameters (from [`WorldParams::check`]).
#[derive(Debug, Clone, PartialEq)]
pub struct WorldValidParams {
    rig: EyeRigValidParams,
    stimulus: StimulusValidParams,
    background: BackgroundParams,
    optics: OpticsParams,
}

impl Default for WorldValidParams {
    /// The paper's world (the defaults of [`WorldParams`], which pass the check).
    fn default() -> Self {
        Self {
            rig: EyeRigValidParams::default(),
            stimulus: StimulusValidParams::default(),
            background: BackgroundParams::default(),
            optics: OpticsParams::default(),
        }
    }
}

impl WorldValidParams {
    /// The rig parameters.
    pub fn rig(&self) -> &EyeRigValidParams {
        &self.rig
    }
    /// The stimulus parameters.
    pub fn stimulus(&self) -> &StimulusValidParams {
        &self.stimulus
    }
    /// The background parameters.
    pub fn background(&self) -> &BackgroundParams {
        &self.background
    }
    /// The per-eye optics.
    pub fn optics(&self) -> &OpticsParams {
        &self.optics
    }
    /// The same world without optics (what the test trials see unless
    /// `optics.in_testing`).
    pub fn without_optics(&self) -> Self {
        Self {
            optics: OpticsParams::default(),
            ..self.clone()
        }
    }
}

impl WorldParams {
    /// Checks the rig, the stimulus and the background, and that they fit together: the
    /// background lies behind every point the stimulus can reach, and it covers the full
    /// view of both eyes at every joint-range extreme.
    ///
    /// # Errors
    /// [`IcubParamsError`] naming the bad value.
    pub fn check(&self) -> Result<WorldValidParams, IcubParamsError> {
        let rig = self.rig.check()?;
        let stimulus = self.stimulus.check()?;
        self.optics.check()?;
        let b = self.background.clone();
        for (name, value) in [
            ("background.distance", b.distance),
            ("background.width", b.width),
            ("background.repeats", b.repeats),
        ] {
            if !value.is_finite() {
                return Err(IcubParamsError::NotFinite { name, value });
            }
            if value <= 0.0 {
                return Err(IcubParamsError::NotPositive { name, value });
            }
        }
        let farthest = stimulus.farthest_point();
        if b.distance <= farthest {
            return Err(IcubParamsError::BackgroundNotBehindStimulus {
                background: b.distance,
                farthest,
            });
        }
        let needed = background_width_needed(&rig, b.distance);
        if b.width < needed {
            return Err(IcubParamsError::BackgroundTooSmall {
                distance: b.distance,
                width: b.width,
                needed,
            });
        }
        Ok(WorldValidParams {
            rig,
            stimulus,
            background: b,
            optics: self.optics.clone(),
        })
    }
}

/// The width a fronto-parallel background plane at `distance` needs to fill every pixel of
/// both eyes' full frames over the joint ranges: the largest `2 max(|x|, |y|)` at which the
/// rays through the frame corners and edge midpoints meet the plane, over a 7 x 7 grid of
/// pan/tilt and both vergence bounds. Infinite if some ray misses the plane.
fn background_width_needed(rig: &EyeRigValidParams, distance: f64) -> f64 {
    let (w, h) = (rig.width() as f64, rig.height() as f64);
    let f = rig.focal_px();
    let lerp = |b: crate::Bounds, k: usize| b.min + b.width() * k as f64 / 6.0;
    let mut needed: f64 = 0.0;
    for i in 0..7 {
        for j in 0..7 {
            for vergence in [rig.vergence_range_deg().min, rig.vergence_range_deg().max] {
                let pan = lerp(rig.pan_range_deg(), i);
                let tilt = lerp(rig.tilt_range_deg(), j);
                for (x, azimuth) in [
                    (-0.5 * rig.baseline(), pan + 0.5 * vergence),
                    (0.5 * rig.baseline(), pan - 0.5 * vergence),
                ] {
                    let r = crate::rig::rotation(azimuth, tilt);
                    for px in [0.0, 0.5 * w, w] {
                        for py in [0.0, 0.5 * h, h] {
                            let d = r * DVec3::new((px - 0.5 * w) / f, (py - 0.5 * h) / f, 1.0);
                            if d.z <= 0.0 {
                                return f64::INFINITY;
                            }
                            let t = distance / d.z;
                            let hit = DVec2::new(x + t * d.x, t * d.y);
                            needed = needed.max(2.0 * hit.x.abs()).max(2.0 * hit.y.abs());
                        }
                    }
                }
            }
        }
    }
    needed
}

/// What one [`World::step`] did.
#[derive(Debug, Clone, Copy, Default, PartialEq, Serialize, Deserialize)]
pub struct StepOutcome {
    /// The gaze was reset because a joint left its range (velocities zeroed, straight ahead,
    /// new fixation distance). The frame rendered after this step shows the reset gaze.
    pub gaze_reset: bool,
    /// The joints that left their range (all `false` without a reset).
    pub out_of_range: JointsOutOfRange,
    /// The fixation distance (m) the reset drew, if one happened.
    pub reset_fixation_distance: Option<f64>,
    /// The stimulus velocity components that reversed at a bound in this step.
    pub stimulus_reversals: Reversals,
}

/// The state of a [`World`] that changes while it runs, for checkpoints: rig, stimulus and the
/// gaze-reset random stream. Textures are not included (the caller knows which texture its
/// interval uses and passes it to [`World::restore`]).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct WorldState {
    /// Joint angles and velocities.
    pub rig: RigState,
    /// Stimulus position, velocity, slant and tilt.
    pub stimulus: StimulusState,
    /// The random stream of the gaze resets.
    pub reset_rng: ChaCha8Rng,
}

/// The simulated binocular world: the iCub eye rig, the moving stimulus and the background.
///
/// One [`World::step`] is one iteration of 0.1 s (see its docs for the order of operations);
/// [`World::render_roi`] then renders what both eyes see.
#[derive(Debug)]
pub struct World {
    rig: EyeRig,
    stimulus: Stimulus,
    background: BackgroundParams,
    scene: Scene,
    stimulus_id: SurfaceId,
    camera: Camera,
    reset_rng: ChaCha8Rng,
    optics: OpticsParams,
    /// Key of the counter-based draw of which blurs are on ([`OpticsParams::blur_on`]).
    optics_key: u64,
    /// Whether each eye's blur is on in the current interval (set by
    /// [`World::begin_interval`]).
    blur_on: [bool; 2],
    /// Per eye: camera intrinsics (magnified), blur and its render buffer.
    eyes: [EyeOpticsState; 2],
}

/// What one eye's optics need while rendering.
#[derive(Debug, Clone)]
struct EyeOpticsState {
    /// The eye's camera with the magnified focal length (the world's camera without it).
    camera: Camera,
    /// The magnified focal length (px).
    focal_px: f64,
    blur: GaussianBlur,
    /// The contrast gain about mid-gray ([`crate::EyeOptics::contrast`]).
    contrast: f32,
    /// The render with the blur's margins.
    render: Vec<f32>,
}

impl EyeOpticsState {
    /// The contrast gain about mid-gray on a rendered image ([`crate::EyeOptics::contrast`]); at the
    /// default 1 the pixels stay as rendered.
    fn apply_contrast(&self, image: &mut [f32]) {
        let gain = self.contrast;
        if gain != 1.0 {
            for v in image.iter_mut() {
                *v = 0.5 + gain * (*v - 0.5);
            }
        }
    }
}

/// Camera-to-head rotation `R_x(elevation) R_y(azimuth)` as a quaternion (angles in degrees).
fn quat(azimuth_deg: f64, elevation_deg: f64) -> DQuat {
    DQuat::from_rotation_x(elevation_deg.to_radians())
        * DQuat::from_rotation_y(azimuth_deg.to_radians())
}

impl World {
    /// A world with the eyes straight ahead fixating the stimulus (velocities zero), the
    /// stimulus static and centred at the middle of its distance range, textured with
    /// `stimulus_texture`, in front of the background textured with `background_texture`.
    /// `reset_rng` draws the fixation distances of gaze resets.
    ///
    /// # Errors
    /// [`IcubError::Surface`] or [`IcubError::Camera`] if `aec-render` rejects a surface or
    /// the camera (not expected for checked parameters), [`IcubError::RigStateOutOfRange`]
    /// if the vergence fixating the initial stimulus distance is outside the vergence range.
    pub fn new(
        params: WorldValidParams,
        stimulus_texture: Arc<Texture>,
        background_texture: Arc<Texture>,
        reset_rng: ChaCha8Rng,
    ) -> Result<Self, IcubError> {
        let WorldValidParams {
            rig,
            stimulus,
            background,
            optics,
        } = params;
        let d = stimulus.distance_range();
        let distance = 0.5 * (d.min + d.max);
        let camera = Camera::new(
            rig.width(),
            rig.height(),
            rig.horizontal_fov_deg().to_radians(),
            Pose::default(),
        )?;
        let eye_state = |eye: Eye| -> Result<EyeOpticsState, IcubError> {
            let o = optics.eye(eye);
            let focal_px = rig.focal_px() * o.magnification;
            let camera = if o.magnification == 1.0 {
                camera
            } else {
                Camera::new(
                    rig.width(),
                    rig.height(),
                    2.0 * (0.5 * rig.width() as f64 / focal_px).atan(),
                    Pose::default(),
                )?
            };
            Ok(EyeOpticsState {
                camera,
                focal_px,
                blur: GaussianBlur::new(o.blur_sigma_x_px, o.blur_sigma_y_px),
                contrast: o.contrast as f32,
                render: Vec::new(),
            })
        };
        let eyes = [eye_state(Eye::Left)?, eye_state(Eye::Right)?];
        let rig = EyeRig::new(rig, distance)?;
        let stimulus = Stimulus::new(stimulus, StimulusState::at(0.0, 0.0, distance))?;
        let mut scene = Scene::new();
        let stimulus_id = match stimulus.params().shape() {
            StimulusShape::Plane { width } => scene.push(TexturedRect::from_pose(
                stimulus_pose(&stimulus),
                width,
                width,
                stimulus_texture,
            )?),
            StimulusShape::Sphere { diameter } => scene.push(TexturedSphere::new(
                stimulus_pose(&stimulus),
                0.5 * diameter,
                stimulus_texture,
            )?),
        };
        scene.push(
            TexturedRect::new(
                DVec3::new(0.0, 0.0, background.distance),
                DVec3::X,
                DVec3::Y,
                background.width,
                background.width,
                background_texture,
            )?
            .with_repeats(background.repeats, background.repeats)?,
        );
        Ok(Self {
            rig,
            stimulus,
            background,
            scene,
            stimulus_id,
            camera,
            reset_rng,
            blur_on: optics.blur_on(0, 0),
            optics,
            optics_key: 0,
            eyes,
        })
    }

    /// Sets the key of the draw of which blurs are on per interval (from the run's optics
    /// stream; 0 until set). It takes effect at the next [`World::begin_interval`].
    pub fn set_optics_key(&mut self, key: u64) {
        self.optics_key = key;
    }

    /// The per-eye optics.
    pub fn optics(&self) -> &OpticsParams {
        &self.optics
    }

    /// Whether each eye's blur (left, right) is on in the current interval.
    pub fn blur_on(&self) -> [bool; 2] {
        self.blur_on
    }

    /// The eye rig.
    pub fn rig(&self) -> &EyeRig {
        &self.rig
    }

    /// The stimulus.
    pub fn stimulus(&self) -> &Stimulus {
        &self.stimulus
    }

    /// The background parameters.
    pub fn background(&self) -> &BackgroundParams {
        &self.background
    }

    /// The scene as `aec-render` sees it (stimulus first, then the background). It shows the
    /// stimulus where it was at the last render; [`World::render_roi`] updates it.
    pub fn scene(&self) -> &Scene {
        &self.scene
    }

    /// The ground-truth errors of the current state (eq. 15 and the velocity errors).
    pub fn ground_truth(&self) -> GroundTruth {
        GroundTruth::of(&self.rig, &self.stimulus)
    }

    /// The camera of one eye at the current rig state (head frame = `aec-render` world frame),
    /// through the eye's optics: its optical axis turned by the strabismus (`inward_deg`,
    /// `upward_deg`, in the eye's own frame, on top of the joints) and its focal length times
    /// the magnification. Without optics, the rig's eye pose and the frame's camera.
    pub fn camera(&self, eye: Eye) -> Camera {
        let state = &self.eyes[eye_index(eye)];
        let mut camera = state.camera;
        let o = self.optics.eye(eye);
        let mut azimuth = self.rig.eye_azimuth_deg(eye);
        if o.inward_deg != 0.0 {
            // Nasal is to the right (+azimuth) for the left eye, to the left for the right.
            azimuth += match eye {
                Eye::Left => o.inward_deg,
                Eye::Right => -o.inward_deg,
            };
        }
        let mut rotation = quat(azimuth, self.rig.state().tilt);
        if o.upward_deg != 0.0 {
            rotation = (rotation * DQuat::from_rotation_x(o.upward_deg.to_radians())).normalize();
        }
        camera.pose = Pose::new(self.rig.eye_pose(eye).position, rotation);
        camera
    }

    /// The `width` x `height` region centred in the frame (the agent's ROI is
    /// `centred_roi(160, 160)`: columns 80..240, rows 40..200 of the 320 x 240 frame).
    pub fn centred_roi(&self, width: usize, height: usize) -> Roi {
        Roi::centred(&self.camera, width, height)
    }

    /// Starts an interval (or a test trial): sets the stimulus state and texture, and puts the
    /// eyes straight ahead fixating `setup.fixation_distance` with zero velocities. The
    /// texture index in `setup` is the caller's; `texture` is the texture it names.
    ///
    /// # Errors
    /// [`IcubError::StimulusOutOfRange`] or [`IcubError::RigStateOutOfRange`] if the set-up
    /// does not fit the stimulus ranges or the vergence range; the world is unchanged then.
    pub fn begin_interval(
        &mut self,
        setup: &IntervalSetup,
        texture: Arc<Texture>,
    ) -> Result<(), IcubError> {
        let mut stimulus = self.stimulus.clone();
        stimulus.set_state(setup.stimulus)?;
        let mut rig = self.rig.clone();
        rig.look_straight_ahead(setup.fixation_distance)?;
        self.stimulus = stimulus;
        self.rig = rig;
        self.set_stimulus_texture(texture);
        self.blur_on = self.optics.blur_on(self.optics_key, setup.interval);
        Ok(())
    }

    /// Replaces the stimulus texture.
    pub fn set_stimulus_texture(&mut self, texture: Arc<Texture>) {
        let id = self.stimulus_id;
        if let Some(rect) = self.scene.get_mut::<TexturedRect>(id) {
            rect.set_texture(texture);
        } else if let Some(sphere) = self.scene.get_mut::<TexturedSphere>(id) {
            sphere.set_texture(texture);
        }
    }

    /// Sets the joint state (e.g. for policy probes).
    ///
    /// # Errors
    /// [`IcubError::RigStateOutOfRange`]; the state is unchanged then.
    pub fn set_rig_state(&mut self, state: RigState) -> Result<(), IcubError> {
        self.rig.set_state(state)
    }

    /// Sets the stimulus state.
    ///
    /// # Errors
    /// [`IcubError::StimulusOutOfRange`]; the state is unchanged then.
    pub fn set_stimulus_state(&mut self, state: StimulusState) -> Result<(), IcubError> {
        self.stimulus.set_state(state)
    }

    /// Points both eyes exactly at the stimulus's fixation target (the plane centre), zero
    /// velocities (the "perfect fixation" of the paper's Figure 4).
    ///
    /// # Errors
    /// As [`EyeRig::aim_at`], if the target needs joint angles outside the ranges.
    pub fn fixate_stimulus(&mut self) -> Result<(), IcubError> {
        self.rig.aim_at(self.stimulus.target_point())
    }

    /// One iteration (0.1 s by default), in this order:
    /// 1. apply the actions: pan/tilt velocity `+= gain * action` (deg/s), vergence
    ///    `+= action` (deg);
    /// 2. integrate the eyes: pan/tilt `+= velocity * iteration time`;
    /// 3. limit check: if a joint is outside its range, zero the velocities and reset the gaze
    ///    (straight ahead, fixation distance drawn from the reset range with the world's
    ///    reset stream); under [`VergenceLimit::Clamp`](crate::VergenceLimit::Clamp) step 1
    ///    already stopped the vergence at its bound;
    /// 4. move the stimulus by its velocities for one iteration, reversing each component at
    ///    its bound.
    ///
    /// Rendering ([`World::render_roi`]) afterwards shows the new state; the agent renders once
    /// per iteration, after the step.
    pub fn step(&mut self, command: EyeCommand) -> StepOutcome {
        let rig = self.rig.step(command, &mut self.reset_rng);
        let stimulus_reversals = self.stimulus.step(self.rig.params().iteration_s());
        StepOutcome {
            gaze_reset: rig.gaze_reset(),
            out_of_range: rig.out_of_range,
            reset_fixation_distance: rig.reset_fixation_distance,
            stimulus_reversals,
        }
    }

    /// Renders the region `roi` of both eyes' frames into `left` and `right` (row-major,
    /// `roi.width * roi.height` values each, row 0 = frame row `roi.y0`, values in [0, 1]),
    /// through each eye's optics (see [`World::camera`]; an eye whose blur is on in this
    /// interval renders the blur's margins beyond `roi` too, then blurs). Allocation-free
    /// after the first render of a region of this size. Called on a worker of a rayon pool of more than one thread, the two
    /// eyes render in parallel (`rayon::join`; from other threads, one after the other:
    /// handing work to a pool from outside costs more than it saves). The pixels are the same.
    ///
    /// # Errors
    /// [`IcubError::Render`] if the ROI does not fit the frame or a buffer has the wrong
    /// length; [`IcubError::Surface`] if the stimulus pose is rejected (not expected).
    pub fn render_roi(
        &mut self,
        left: &mut [f32],
        right: &mut [f32],
        roi: Roi,
    ) -> Result<(), IcubError> {
        self.sync_scene()?;
        let (left_camera, right_camera) = (self.camera(Eye::Left), self.camera(Eye::Right));
        let scene = &self.scene;
        let [left_eye, right_eye] = &mut self.eyes;
        let [left_on, right_on] = self.blur_on;
        if rayon::current_thread_index().is_some() && rayon::current_num_threads() > 1 {
            let (left_done, right_done) = rayon::join(
                || render_eye(scene, &left_camera, roi, left, left_eye, left_on),
                || render_eye(scene, &right_camera, roi, right, right_eye, right_on),
            );
            left_done?;
            right_done?;
        } else {
            render_eye(scene, &left_camera, roi, left, left_eye, left_on)?;
            render_eye(scene, &right_camera, roi, right, right_eye, right_on)?;
        }
        left_eye.apply_contrast(left);
        right_eye.apply_contrast(right);
        Ok(())
    }

    /// Renders the full frames of both eyes (width x height values each).
    ///
    /// # Errors
    /// As [`World::render_roi`].
    pub fn render(&mut self, left: &mut [f32], right: &mut [f32]) -> Result<(), IcubError> {
        self.render_roi(left, right, Roi::full(&self.camera))
    }

    /// The state that changes while the world runs (for checkpoints).
    pub fn snapshot(&self) -> WorldState {
        WorldState {
            rig: self.rig.state(),
            stimulus: self.stimulus.state(),
            reset_rng: self.reset_rng.clone(),
        }
    }

    /// Restores a [`World::snapshot`], with the stimulus texture of its interval.
    ///
    /// # Errors
    /// As [`World::set_rig_state`] and [`World::set_stimulus_state`]; unchanged on error.
    pub fn restore(&mut self, state: &WorldState, texture: Arc<Texture>) -> Result<(), IcubError> {
        let mut rig = self.rig.clone();
        rig.set_state(state.rig)?;
        let mut stimulus = self.stimulus.clone();
        stimulus.set_state(state.stimulus)?;
        self.rig = rig;
        self.stimulus = stimulus;
        self.reset_rng = state.reset_rng.clone();
        self.set_stimulus_texture(texture);
        Ok(())
    }

    /// Moves the stimulus surface to the stimulus state.
    fn sync_scene(&mut self) -> Result<(), IcubError> {
        let pose = stimulus_pose(&self.stimulus);
        let id = self.stimulus_id;
        if let Some(rect) = self.scene.get_mut::<TexturedRect>(id) {
            rect.set_pose(pose)?;
        } else if let Some(sphere) = self.scene.get_mut::<TexturedSphere>(id) {
            sphere.set_pose(pose)?;
        }
        Ok(())
    }
}

fn eye_index(eye: Eye) -> usize {
    match eye {
        Eye::Left => 0,
        Eye::Right => 1,
    }
}

/// Renders `roi` of one eye through `camera` into `out`; with `blur_on` (and a blur that
/// blurs), a larger region, the blur's margins beyond `roi` on each side, rendered by a camera of
/// the same focal length and a frame larger by the margins, then blurred back to `roi`.
fn render_eye(
    scene: &Scene,
    camera: &Camera,
    roi: Roi,
    out: &mut [f32],
    eye: &mut EyeOpticsState,
    blur_on: bool,
) -> Result<(), IcubError> {
    if !blur_on || eye.blur.is_identity() {
        return Ok(scene.render_roi(camera, roi, out)?);
    }
    if out.len() != roi.len() {
        // Let the renderer report the wrong length.
        return Ok(scene.render_roi(camera, roi, out)?);
    }
    if roi.x0 + roi.width > camera.width() || roi.y0 + roi.height > camera.height() {
        return Ok(scene.render_roi(camera, roi, out)?);
    }
    let (mx, my) = eye.blur.margins();
    let (width, height) = (camera.width() + 2 * mx, camera.height() + 2 * my);
    let mut larger = Camera::new(
        width,
        height,
        2.0 * (0.5 * width as f64 / eye.focal_px).atan(),
        camera.pose,
    )?;
    larger.pose = camera.pose;
    let region = Roi::new(roi.x0, roi.y0, roi.width + 2 * mx, roi.height + 2 * my);
    if eye.render.len() < region.len() {
        eye.render.resize(region.len(), 0.0);
    }
    scene.render_roi(&larger, region, &mut eye.render[..region.len()])?;
    eye.blur.apply(&eye.render, roi.width, roi.height, out);
    Ok(())
}

/// Pose of the stimulus surface: at its centre, rotated by
/// `R_x(el) R_y(az) R_y(slant) R_x(tilt)` (see [`Stimulus::orientation`]).
fn stimulus_pose(stimulus: &Stimulus) -> Pose {
    let s = stimulus.state();
    let rotation = quat(s.azimuth_deg, s.elevation_deg)
        * DQuat::from_rotation_y(s.slant_deg.to_radians())
        * DQuat::from_rotation_x(s.tilt_deg.to_radians());
    Pose::new(stimulus.centre(), rotation.normalize())
}
