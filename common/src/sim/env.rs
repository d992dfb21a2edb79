//! MuJoCo environments with the semantics of Gymnasium 1.x `HalfCheetah-v5`, `Ant-v5` and
//! `Hopper-v5` (default arguments): same models, frame skip, observations, rewards, termination,
//! reset noise and time limit. Also the thesis's Ant-v1 observation layout and a reward scale.

use std::path::PathBuf;
use std::sync::Arc;

use mujoco_rs::prelude::{MjData, MjModel};
use rand::{RngExt, SeedableRng};
use rand_chacha::ChaCha8Rng;
use rand_distr::StandardNormal;
use serde::{Deserialize, Serialize};

/// Physics steps per environment step (Gymnasium's `frame_skip`): 5, hopper's 4.
pub fn frame_skip(kind: EnvKind) -> usize {
    match kind {
        EnvKind::HalfCheetah | EnvKind::Ant => 5,
        EnvKind::Hopper => 4,
    }
}
/// Gymnasium's `TimeLimit` for every environment.
pub const MAX_EPISODE_STEPS: u32 = 1000;

const HALF_CHEETAH_XML: &str = include_str!("../../../assets/half_cheetah.xml");
const ANT_XML: &str = include_str!("../../../assets/ant.xml");
const HOPPER_XML: &str = include_str!("../../../assets/hopper.xml");

/// Which robot.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum EnvKind {
    HalfCheetah,
    Ant,
    /// Gymnasium's `Hopper-v5`: it falls (terminates) when unhealthy.
    Hopper,
}

impl EnvKind {
    pub const ALL: [EnvKind; 3] = [EnvKind::HalfCheetah, EnvKind::Ant, EnvKind::Hopper];

    pub fn name(self) -> &'static str {
        match self {
            EnvKind::HalfCheetah => "half_cheetah",
            EnvKind::Ant => "ant",
            EnvKind::Hopper => "hopper",
        }
    }

    pub fn from_name(name: &str) -> Result<Self, EnvError> {
        Self::ALL.into_iter().find(|k| k.name() == name).ok_or_else(|| EnvError::UnknownEnv(name.to_string()))
    }
}

/// Observation layout.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum ObsLayout {
    /// Gymnasium v5: half_cheetah qpos[1:] ++ qvel (17); ant qpos[2:] ++ qvel ++ clip(cfrc_ext[1:]) (105);
    /// hopper qpos[1:] ++ clip(qvel, ±10) (11).
    #[default]
    V5,
    /// The thesis's Ant-v1: like v5 but with the world body's cfrc_ext row kept (111). Ant only.
    AntV1,
}

/// How ant's reward is computed (half_cheetah's is the same in both).
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum RewardForm {
    /// Gymnasium's Ant-v5: forward velocity of the torso's position, the healthy bonus only on
    /// healthy steps.
    #[default]
    V5,
    /// gym 0.7.4's Ant-v1 (`gym/envs/mujoco/ant.py`, the thesis's env): forward velocity of the
    /// torso's subtree centre of mass (`get_body_com` reads `com_subtree`), the survive bonus of 1
    /// on every step, the terminating one too. Ant only.
    AntV1,
}

/// Everything that defines an environment instance; part of configs and checkpoints.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct EnvSpec {
    pub kind: EnvKind,
    #[serde(default)]
    pub obs_layout: ObsLayout,
    /// Multiplies the environment's own reward (the thesis uses 3 for ant).
    #[serde(default = "one")]
    pub reward_scale: f64,
    #[serde(default)]
    pub reward_form: RewardForm,
    /// Load this MJCF file instead of the built-in model.
    #[serde(default)]
    pub model_path: Option<PathBuf>,
}

fn one() -> f64 {
    1.0
}

impl EnvSpec {
    pub fn new(kind: EnvKind) -> Self {
        EnvSpec { kind, obs_layout: ObsLayout::V5, reward_scale: 1.0, reward_form: RewardForm::V5, model_path: None }
    }
}

#[derive(Debug, thiserror::Error)]
pub enum EnvError {
    #[error("unknown env \"{0}\" (expected half_cheetah, ant or hopper)")]
    UnknownEnv(String),
    #[error("model {path} did not load: {reason}")]
    ModelLoad { path: String, reason: String },
    #[error("model {path} does not look like {env}: {reason}")]
    ModelShape { path: String, env: &'static str, reason: String },
    #[error("observation layout {0:?} is not available for {1}")]
    Layout(ObsLayout, &'static str),
    #[error("reward form {0:?} is not available for {1}")]
    RewardForm(RewardForm, &'static str),
    #[error("action has {got} values, {env} takes {want}")]
    ActionLength { env: &'static str, got: usize, want: usize },
    #[error("action value {index} is {value}, not a finite number")]
    ActionNotFinite { index: usize, value: f64 },
    #[error("{what} has {got} values, {env} has {want}")]
    StateLength { what: &'static str, env: &'static str, got: usize, want: usize },
    #[error("{what} value {index} is {value}, not a finite number")]
    StateNotFinite { what: &'static str, index: usize, value: f64 },
    #[error("{what} value {index} is {value:e}, beyond MuJoCo's limit of 1e10 (it would reset the simulation)")]
    StateTooLarge { what: &'static str, index: usize, value: f64 },
    #[error("cannot restore the saved MuJoCo state: {0}")]
    Restore(String),
    #[error("the simulation became unstable at step {step} (MuJoCo: bad {what}) and MuJoCo reset it")]
    Unstable { step: u32, what: &'static str },
}

/// An env's state between steps (`Env::snapshot`), as a resumable checkpoint stores it.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct EnvState {
    mujoco: Vec<f64>,
    qpos_before: Vec<f64>,
    main_xy: [f64; 2],
    elapsed_steps: u32,
    rng: ChaCha8Rng,
}

/// MuJoCo's `mjMAXVAL`: a state beyond it is "unstable" and reset by `mj_step`.
const MUJOCO_MAX_VALUE: f64 = 1e10;

/// What one environment step returned.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Step {
    /// The environment's own reward, times `reward_scale`.
    pub reward: f64,
    /// The episode ended in a terminal state (ant, hopper: unhealthy).
    pub terminated: bool,
    /// The episode hit the time limit.
    pub truncated: bool,
}

/// Reward weights and limits, Gymnasium's v5 defaults.
const HALF_CHEETAH_CTRL_COST: f64 = 0.1;
const ANT_CTRL_COST: f64 = 0.5;
const ANT_CONTACT_COST: f64 = 5e-4;
const ANT_HEALTHY_REWARD: f64 = 1.0;
const ANT_HEALTHY_Z: (f64, f64) = (0.2, 1.0);
const ANT_CONTACT_FORCE_RANGE: (f64, f64) = (-1.0, 1.0);
/// Ant's forward velocity is measured on this body (the torso): its position in v5, its subtree's
/// centre of mass in ant_v1. Both reward forms share the cost weights above (gym 0.7.4: 0.5, 0.5e-3).
const ANT_MAIN_BODY: usize = 1;
/// Gymnasium's `reset_noise_scale`: half_cheetah and ant U(±0.1) on qpos and 0.1·N(0, 1) on qvel;
/// hopper U(±0.005) on both.
const RESET_NOISE_SCALE: f64 = 0.1;
const HOPPER_RESET_NOISE_SCALE: f64 = 5e-3;
const HOPPER_CTRL_COST: f64 = 1e-3;
const HOPPER_HEALTHY_REWARD: f64 = 1.0;
/// Hopper-v5's `healthy_state_range` (on qpos[2:] ++ qvel), `healthy_z_range`, `healthy_angle_range`:
/// each open interval.
const HOPPER_HEALTHY_STATE: (f64, f64) = (-100.0, 100.0);
const HOPPER_HEALTHY_Z: (f64, f64) = (0.7, f64::INFINITY);
const HOPPER_HEALTHY_ANGLE: (f64, f64) = (-0.2, 0.2);
const HOPPER_MAX_OBS_VELOCITY: f64 = 10.0;

pub struct Env {
    spec: EnvSpec,
    data: MjData<Arc<MjModel>>,
    init_qpos: Vec<f64>,
    init_qvel: Vec<f64>,
    /// qpos at the start of the last step, kept for task rewards.
    qpos_before: Vec<f64>,
    /// The main body's xy as MuJoCo left it after the last step or reset (ant's forward speed is
    /// measured on it). Kept here because MuJoCo's `xpos` lags the state by one physics step and
    /// is not part of the state a snapshot restores.
    main_xy: [f64; 2],
    dt: f64,
    elapsed_steps: u32,
    rng: ChaCha8Rng,
}

impl Env {
    /// Loads the model and leaves the env in the model's initial state (call `reset` to start).
    pub fn new(spec: &EnvSpec) -> Result<Self, EnvError> {
        let env_name = spec.kind.name();
        if spec.obs_layout == ObsLayout::AntV1 && spec.kind != EnvKind::Ant {
            return Err(EnvError::Layout(spec.obs_layout, env_name));
        }
        if spec.reward_form == RewardForm::AntV1 && spec.kind != EnvKind::Ant {
            return Err(EnvError::RewardForm(spec.reward_form, env_name));
        }
        let (model, path) = match &spec.model_path {
            Some(p) => (MjModel::from_xml(p), p.display().to_string()),
            None => {
                let xml = match spec.kind {
                    EnvKind::HalfCheetah => HALF_CHEETAH_XML,
                    EnvKind::Ant => ANT_XML,
                    EnvKind::Hopper => HOPPER_XML,
                };
                (MjModel::from_xml_string(xml), format!("<built-in {env_name}.xml>"))
            }
        };
        let model = model.map_err(|e| EnvError::ModelLoad { path: path.clone(), reason: one_line(&e.to_string()) })?;
        check_model_shape(spec.kind, &model, &path)?;
        let model = Arc::new(model);
        let data = MjData::new(model.clone());
        let init_qpos = data.qpos().to_vec();
        let init_qvel = data.qvel().to_vec();
        let dt = model.ffi().opt.timestep * frame_skip(spec.kind) as f64;
        Ok(Env {
            spec: spec.clone(),
            qpos_before: init_qpos.clone(),
            main_xy: [0.0; 2],
            init_qpos,
            init_qvel,
            data,
            dt,
            elapsed_steps: 0,
            rng: ChaCha8Rng::seed_from_u64(0),
        })
    }

    pub fn obs_dim(&self) -> usize {
        obs_dim(&self.spec)
    }

    pub fn act_dim(&self) -> usize {
        self.data.model().ffi().nu as usize
    }

    /// Seconds of simulated time per env step (timestep × frame skip).
    pub fn dt(&self) -> f64 {
        self.dt
    }

    /// Steps taken since the last reset.
    pub fn elapsed_steps(&self) -> u32 {
        self.elapsed_steps
    }

    pub fn qpos(&self) -> &[f64] {
        self.data.qpos()
    }

    pub fn qvel(&self) -> &[f64] {
        self.data.qvel()
    }

    /// qpos as it was before the last `step`.
    pub fn qpos_before(&self) -> &[f64] {
        &self.qpos_before
    }

    /// Re-seeds the reset noise generator: the same seed gives the same sequence of initial states.
    pub fn seed(&mut self, seed: u64) {
        self.rng = ChaCha8Rng::seed_from_u64(seed);
    }

    /// Starts an episode from the initial state plus Gymnasium's reset noise (half_cheetah, ant:
    /// qpos += U(-0.1, 0.1), qvel += 0.1·N(0, 1); hopper: both += U(-0.005, 0.005)). Writes the
    /// first observation to `obs`.
    pub fn reset(&mut self, obs: &mut [f64]) {
        let mut qpos = self.init_qpos.clone();
        let mut qvel = self.init_qvel.clone();
        let scale = match self.spec.kind {
            EnvKind::HalfCheetah | EnvKind::Ant => RESET_NOISE_SCALE,
            EnvKind::Hopper => HOPPER_RESET_NOISE_SCALE,
        };
        for q in qpos.iter_mut() {
            *q += self.rng.random_range(-scale..scale);
        }
        for v in qvel.iter_mut() {
            *v += match self.spec.kind {
                EnvKind::HalfCheetah | EnvKind::Ant => scale * self.rng.sample::<f64, _>(StandardNormal),
                EnvKind::Hopper => self.rng.random_range(-scale..scale),
            };
        }
        self.set_state_unchecked(&qpos, &qvel);
        self.observe(obs);
    }

    /// Sets an exact state at time 0, as Gymnasium's `reset` + `set_state` does: fresh data, the
    /// given qpos/qvel, then `mj_forward`. The episode clock restarts.
    pub fn set_state(&mut self, qpos: &[f64], qvel: &[f64]) -> Result<(), EnvError> {
        let env = self.spec.kind.name();
        for (what, values, want) in [("qpos", qpos, self.init_qpos.len()), ("qvel", qvel, self.init_qvel.len())] {
            if values.len() != want {
                return Err(EnvError::StateLength { what, env, got: values.len(), want });
            }
            if let Some((index, &value)) = values.iter().enumerate().find(|(_, v)| !v.is_finite()) {
                return Err(EnvError::StateNotFinite { what, index, value });
            }
            if let Some((index, &value)) = values.iter().enumerate().find(|(_, v)| v.abs() > MUJOCO_MAX_VALUE) {
                return Err(EnvError::StateTooLarge { what, index, value });
            }
        }
        self.set_state_unchecked(qpos, qvel);
        Ok(())
    }

    fn set_state_unchecked(&mut self, qpos: &[f64], qvel: &[f64]) {
        self.data.reset();
        self.data.qpos_mut().copy_from_slice(qpos);
        self.data.qvel_mut().copy_from_slice(qvel);
        self.data.forward();
        self.qpos_before.copy_from_slice(qpos);
        self.main_xy = self.main_body_xy();
        self.elapsed_steps = 0;
    }

    /// Everything the next steps and resets depend on: MuJoCo's integration state (time, qpos,
    /// qvel, act, warm start, controls, ...), the episode clock, the reset noise generator.
    pub fn snapshot(&self) -> EnvState {
        EnvState {
            mujoco: self.data.state(mujoco_rs::mujoco_c::mjtState::mjSTATE_INTEGRATION as u32).into_vec(),
            qpos_before: self.qpos_before.clone(),
            main_xy: self.main_xy,
            elapsed_steps: self.elapsed_steps,
            rng: self.rng.clone(),
        }
    }

    /// Puts the env back where `snapshot` took it: the next step gives bit-identical results.
    pub fn restore(&mut self, s: &EnvState) -> Result<(), EnvError> {
        let env = self.spec.kind.name();
        let want = self.data.model().state_size(mujoco_rs::mujoco_c::mjtState::mjSTATE_INTEGRATION as u32);
        for (what, got, want) in [("state", s.mujoco.len(), want), ("qpos", s.qpos_before.len(), self.init_qpos.len())]
        {
            if got != want {
                return Err(EnvError::StateLength { what, env, got, want });
            }
        }
        if let Some((index, &value)) = s.mujoco.iter().enumerate().find(|(_, v)| !v.is_finite()) {
            return Err(EnvError::StateNotFinite { what: "state", index, value });
        }
        // The integration state starts with time, qpos, qvel: MuJoCo resets a simulation whose qpos
        // or qvel pass its limit, so a saved one there is damaged.
        let (nq, nv) = (self.init_qpos.len(), self.init_qvel.len());
        let mut moving = s.mujoco.iter().enumerate().skip(1).take(nq + nv);
        if let Some((index, &value)) = moving.find(|(_, v)| v.abs() > MUJOCO_MAX_VALUE) {
            return Err(EnvError::StateTooLarge { what: "state", index, value });
        }
        self.data.reset();
        self.data
            .set_state(&s.mujoco, mujoco_rs::mujoco_c::mjtState::mjSTATE_INTEGRATION as u32)
            .map_err(|e| EnvError::Restore(e.to_string()))?;
        self.qpos_before.copy_from_slice(&s.qpos_before);
        self.main_xy = s.main_xy;
        self.elapsed_steps = s.elapsed_steps;
        self.rng = s.rng.clone();
        Ok(())
    }

    /// Applies `action` for `FRAME_SKIP` physics steps and writes the next observation to `obs`.
    /// Actions are not clipped (MuJoCo clamps controls to the actuators' range; the control cost
    /// uses the action as given, like Gymnasium).
    pub fn step(&mut self, action: &[f64], obs: &mut [f64]) -> Result<Step, EnvError> {
        let want = self.act_dim();
        if action.len() != want {
            let env = self.spec.kind.name();
            return Err(EnvError::ActionLength { env, got: action.len(), want });
        }
        if let Some((index, &value)) = action.iter().enumerate().find(|(_, a)| !a.is_finite()) {
            return Err(EnvError::ActionNotFinite { index, value });
        }
        self.qpos_before.copy_from_slice(self.data.qpos());
        let xy_before = self.main_xy;

        self.data.ctrl_mut().copy_from_slice(action);
        let unstable_before = self.unstable_warnings();
        for _ in 0..frame_skip(self.spec.kind) {
            self.data.step();
        }
        // MuJoCo resets a simulation that blew up and only warns: a silent jump to the initial
        // state would poison the episode, so it is an error here.
        if let Some(what) = self
            .unstable_warnings()
            .iter()
            .zip(&unstable_before)
            .zip(["qpos", "qvel", "qacc"])
            .find_map(|((a, b), w)| (a > b).then_some(w))
        {
            return Err(EnvError::Unstable { step: self.elapsed_steps + 1, what });
        }
        // Gymnasium computes cfrc_ext (and cacc, cfrc_int) after stepping; MuJoCo skips it otherwise.
        if self.spec.kind == EnvKind::Ant {
            self.data.rne_post_constraint();
        }
        self.elapsed_steps += 1;
        self.main_xy = self.main_body_xy();

        let ctrl_sq: f64 = action.iter().map(|a| a * a).sum();
        let (reward, terminated) = match self.spec.kind {
            EnvKind::HalfCheetah => {
                let x_velocity = (self.data.qpos()[0] - self.qpos_before[0]) / self.dt;
                (x_velocity - HALF_CHEETAH_CTRL_COST * ctrl_sq, false)
            }
            EnvKind::Ant => {
                let x_velocity = (self.main_body_xy()[0] - xy_before[0]) / self.dt;
                let healthy = self.ant_is_healthy();
                let contact_sq: f64 = self.data.cfrc_ext().iter().flatten().map(|f| clip_contact(*f).powi(2)).sum();
                let healthy_reward = match (healthy, self.spec.reward_form) {
                    (false, RewardForm::V5) => 0.0,
                    _ => ANT_HEALTHY_REWARD,
                };
                let reward = x_velocity + healthy_reward - (ANT_CTRL_COST * ctrl_sq + ANT_CONTACT_COST * contact_sq);
                (reward, !healthy)
            }
            EnvKind::Hopper => {
                let x_velocity = (self.data.qpos()[0] - self.qpos_before[0]) / self.dt;
                let healthy = self.hopper_is_healthy();
                let healthy_reward = if healthy { HOPPER_HEALTHY_REWARD } else { 0.0 };
                (x_velocity + healthy_reward - HOPPER_CTRL_COST * ctrl_sq, !healthy)
            }
        };
        self.observe(obs);
        Ok(Step {
            reward: reward * self.spec.reward_scale,
            terminated,
            truncated: self.elapsed_steps >= MAX_EPISODE_STEPS,
        })
    }

    /// MuJoCo's counts of bad-qpos, bad-qvel and bad-qacc warnings (each one a reset).
    fn unstable_warnings(&self) -> [i32; 3] {
        use mujoco_rs::mujoco_c::mjtWarning::*;
        let w = self.data.warning();
        [mjWARN_BADQPOS, mjWARN_BADQVEL, mjWARN_BADQACC].map(|k| w[k as usize].number)
    }

    /// Writes the observation of the current state to `obs` (length `obs_dim()`).
    pub fn observe(&self, obs: &mut [f64]) {
        let qpos = self.data.qpos();
        let qvel = self.data.qvel();
        let skip = match self.spec.kind {
            EnvKind::HalfCheetah | EnvKind::Hopper => 1,
            EnvKind::Ant => 2,
        };
        let (pos, rest) = obs.split_at_mut(qpos.len() - skip);
        pos.copy_from_slice(&qpos[skip..]);
        let (vel, forces) = rest.split_at_mut(qvel.len());
        vel.copy_from_slice(qvel);
        if self.spec.kind == EnvKind::Hopper {
            vel.iter_mut().for_each(|v| *v = v.clamp(-HOPPER_MAX_OBS_VELOCITY, HOPPER_MAX_OBS_VELOCITY));
        }
        if self.spec.kind == EnvKind::Ant {
            let first_body = match self.spec.obs_layout {
                ObsLayout::V5 => 1,
                ObsLayout::AntV1 => 0,
            };
            let rows = &self.data.cfrc_ext()[first_body..];
            for (o, f) in forces.iter_mut().zip(rows.iter().flatten()) {
                *o = clip_contact(*f);
            }
        }
    }

    /// Gymnasium's `is_healthy`: every qpos/qvel finite and torso height inside the range.
    fn ant_is_healthy(&self) -> bool {
        let finite = self.data.qpos().iter().chain(self.data.qvel()).all(|v| v.is_finite());
        let z = self.data.qpos()[2];
        finite && (ANT_HEALTHY_Z.0..=ANT_HEALTHY_Z.1).contains(&z)
    }

    /// Hopper-v5's `is_healthy`: qpos[2:] and qvel inside ±100, height z = qpos[1] above 0.7,
    /// torso angle qpos[2] inside ±0.2 (open intervals, as Gymnasium compares).
    fn hopper_is_healthy(&self) -> bool {
        let (qpos, qvel) = (self.data.qpos(), self.data.qvel());
        let inside = |v: f64, (lo, hi): (f64, f64)| lo < v && v < hi;
        qpos[2..].iter().chain(qvel).all(|&v| inside(v, HOPPER_HEALTHY_STATE))
            && inside(qpos[1], HOPPER_HEALTHY_Z)
            && inside(qpos[2], HOPPER_HEALTHY_ANGLE)
    }

    fn main_body_xy(&self) -> [f64; 2] {
        match self.spec.kind {
            EnvKind::HalfCheetah | EnvKind::Hopper => [0.0; 2],
            EnvKind::Ant => {
                let p = match self.spec.reward_form {
                    RewardForm::V5 => self.data.xpos()[ANT_MAIN_BODY],
                    RewardForm::AntV1 => self.data.subtree_com()[ANT_MAIN_BODY],
                };
                [p[0], p[1]]
            }
        }
    }

    /// The raw MuJoCo data, for benchmarks that step the model directly.
    pub fn mujoco_data_mut(&mut self) -> &mut MjData<Arc<MjModel>> {
        &mut self.data
    }
}

fn clip_contact(f: f64) -> f64 {
    f.clamp(ANT_CONTACT_FORCE_RANGE.0, ANT_CONTACT_FORCE_RANGE.1)
}

/// Observation length of an env spec, without loading the model.
pub fn obs_dim(spec: &EnvSpec) -> usize {
    match (spec.kind, spec.obs_layout) {
        (EnvKind::HalfCheetah, _) => 17,
        (EnvKind::Ant, ObsLayout::V5) => 105,
        (EnvKind::Ant, ObsLayout::AntV1) => 111,
        (EnvKind::Hopper, _) => 11,
    }
}

/// Action length of an env kind, without loading the model.
pub fn act_dim(kind: EnvKind) -> usize {
    match kind {
        EnvKind::HalfCheetah => 6,
        EnvKind::Ant => 8,
        EnvKind::Hopper => 3,
    }
}

/// (nq, nv): the lengths of qpos and qvel, without loading the model (every model is checked to
/// have them).
pub fn state_dims(kind: EnvKind) -> (usize, usize) {
    match kind {
        EnvKind::HalfCheetah => (9, 9),
        EnvKind::Ant => (15, 14),
        EnvKind::Hopper => (6, 6),
    }
}

/// A user-supplied model must have the sizes the observation and reward code index into.
fn check_model_shape(kind: EnvKind, model: &MjModel, path: &str) -> Result<(), EnvError> {
    let m = model.ffi();
    let ((nq, nv), nu) = (state_dims(kind), act_dim(kind));
    let nbody = match kind {
        EnvKind::HalfCheetah => 8,
        EnvKind::Ant => 14,
        EnvKind::Hopper => 5,
    };
    let got = (m.nq as usize, m.nv as usize, m.nu as usize, m.nbody as usize);
    if got != (nq, nv, nu, nbody) {
        return Err(EnvError::ModelShape {
            path: path.to_string(),
            env: kind.name(),
            reason: format!(
                "nq/nv/nu/nbody = {}/{}/{}/{}, expected {nq}/{nv}/{nu}/{nbody}",
                got.0, got.1, got.2, got.3
            ),
        });
    }
    Ok(())
}

fn one_line(s: &str) -> String {
    s.split_whitespace().collect::<Vec<_>>().join(" ")
}

#[cfg(test)]
mod tests {
    use super::*;

    fn env(kind: EnvKind) -> Env {
        Env::new(&EnvSpec::new(kind)).unwrap()
    }

    /// Steps `n` times with actions from a fixed formula; every observation and reward.
    fn trajectory(e: &mut Env, n: usize) -> Vec<(Vec<f64>, f64, bool)> {
        let mut obs = vec![0.0; e.obs_dim()];
        (0..n)
            .map(|k| {
                let a: Vec<f64> = (0..e.act_dim()).map(|j| ((k * 7 + j * 3) as f64).sin()).collect();
                let step = e.step(&a, &mut obs).unwrap();
                if step.terminated || step.truncated {
                    e.reset(&mut obs);
                }
                (obs.clone(), step.reward, step.terminated)
            })
            .collect()
    }

    #[test]
    fn a_restored_snapshot_continues_bit_identically() {
        for kind in EnvKind::ALL {
            let mut a = env(kind);
            a.seed(5);
            a.reset(&mut vec![0.0; a.obs_dim()]);
            trajectory(&mut a, 37);
            let snap = a.snapshot();
            let want = trajectory(&mut a, 1100);
            let mut b = env(kind);
            b.restore(&snap).unwrap();
            // 37 steps in (hopper: since its last fall and reset).
            assert_eq!(b.elapsed_steps(), if kind == EnvKind::Hopper { snap.elapsed_steps } else { 37 });
            // Past the time limit too: the reset noise generator was restored as well.
            assert_eq!(trajectory(&mut b, 1100), want, "{kind:?}");
        }
        let mut short = env(EnvKind::HalfCheetah).snapshot();
        short.mujoco.pop();
        let err = env(EnvKind::HalfCheetah).restore(&short).unwrap_err().to_string();
        assert!(err.starts_with("state has "), "{err}");
    }

    #[test]
    fn hoppers_reset_noise_is_uniform_on_both_qpos_and_qvel() {
        let mut e = env(EnvKind::Hopper);
        let (init_q, init_v) = (e.qpos().to_vec(), e.qvel().to_vec());
        assert_eq!(init_q, [0.0, 1.25, 0.0, 0.0, 0.0, 0.0]);
        let mut obs = vec![0.0; 11];
        let (mut widest_q, mut widest_v) = (0.0f64, 0.0f64);
        for seed in 0..200 {
            e.seed(seed);
            e.reset(&mut obs);
            widest_q = e.qpos().iter().zip(&init_q).map(|(q, i)| (q - i).abs()).fold(widest_q, f64::max);
            widest_v = e.qvel().iter().zip(&init_v).map(|(v, i)| (v - i).abs()).fold(widest_v, f64::max);
        }
        assert!(widest_q < 5e-3 && widest_q > 4.5e-3, "{widest_q}");
        assert!(widest_v < 5e-3 && widest_v > 4.5e-3, "{widest_v}");
    }

    #[test]
    fn sizes_match_gymnasium() {
        for (kind, obs, act, dt) in
            [(EnvKind::HalfCheetah, 17, 6, 0.05), (EnvKind::Ant, 105, 8, 0.05), (EnvKind::Hopper, 11, 3, 0.008)]
        {
            let e = env(kind);
            assert_eq!((e.obs_dim(), e.act_dim()), (obs, act));
            assert_eq!(e.act_dim(), act_dim(kind));
            assert!((e.dt() - dt).abs() < 1e-15);
        }
        let mut spec = EnvSpec::new(EnvKind::Ant);
        spec.obs_layout = ObsLayout::AntV1;
        assert_eq!(Env::new(&spec).unwrap().obs_dim(), 111);
    }

    #[test]
    fn same_seed_same_initial_states() {
        let (mut a, mut b, mut c) = (env(EnvKind::Ant), env(EnvKind::Ant), env(EnvKind::Ant));
        a.seed(7);
        b.seed(7);
        c.seed(8);
        let mut oa = vec![0.0; 105];
        let mut ob = vec![0.0; 105];
        let mut oc = vec![0.0; 105];
        for _ in 0..3 {
            a.reset(&mut oa);
            b.reset(&mut ob);
            c.reset(&mut oc);
            assert_eq!(oa, ob);
            assert_ne!(oa, oc);
            assert_eq!(a.qpos(), b.qpos());
        }
        // Reset noise stays within Gymnasium's bounds around the initial qpos.
        for (q, q0) in a.qpos().iter().zip(&a.init_qpos) {
            assert!((q - q0).abs() <= RESET_NOISE_SCALE);
        }
    }

    #[test]
    fn truncates_at_time_limit() {
        let mut e = env(EnvKind::HalfCheetah);
        let mut obs = vec![0.0; 17];
        e.reset(&mut obs);
        let zero = [0.0; 6];
        for i in 1..=MAX_EPISODE_STEPS {
            let s = e.step(&zero, &mut obs).unwrap();
            assert_eq!(s.truncated, i == MAX_EPISODE_STEPS, "step {i}");
            assert!(!s.terminated);
        }
    }

    #[test]
    fn reward_scale_multiplies_reward() {
        let mut spec = EnvSpec::new(EnvKind::Ant);
        let mut plain = Env::new(&spec).unwrap();
        spec.reward_scale = 3.0;
        let mut scaled = Env::new(&spec).unwrap();
        let mut obs = vec![0.0; 105];
        plain.reset(&mut obs);
        scaled.reset(&mut obs);
        let a = [0.3, -0.2, 0.1, 0.5, -0.5, 0.2, 0.0, 0.9];
        let r1 = plain.step(&a, &mut obs).unwrap().reward;
        let r3 = scaled.step(&a, &mut obs).unwrap().reward;
        assert_eq!(r1 * 3.0, r3);
    }

    #[test]
    fn rejects_bad_actions() {
        let mut e = env(EnvKind::HalfCheetah);
        let mut obs = vec![0.0; 17];
        e.reset(&mut obs);
        let err = e.step(&[0.0; 5], &mut obs).unwrap_err().to_string();
        assert_eq!(err, "action has 5 values, half_cheetah takes 6");
        let err = e.step(&[0.0, f64::NAN, 0.0, 0.0, 0.0, 0.0], &mut obs).unwrap_err().to_string();
        assert_eq!(err, "action value 1 is NaN, not a finite number");
        let err = e.step(&[f64::INFINITY; 6], &mut obs).unwrap_err().to_string();
        assert_eq!(err, "action value 0 is inf, not a finite number");
    }

    #[test]
    fn ant_v1_layout_keeps_world_row() {
        let mut spec = EnvSpec::new(EnvKind::Ant);
        let mut v5 = Env::new(&spec).unwrap();
        spec.obs_layout = ObsLayout::AntV1;
        let mut v1 = Env::new(&spec).unwrap();
        let (mut o5, mut o1) = (vec![0.0; 105], vec![0.0; 111]);
        v5.reset(&mut o5);
        v1.reset(&mut o1);
        let a = [1.0, -1.0, 1.0, -1.0, 1.0, -1.0, 1.0, -1.0];
        for _ in 0..20 {
            v5.step(&a, &mut o5).unwrap();
            v1.step(&a, &mut o1).unwrap();
        }
        assert_eq!(o1[..27], o5[..27]);
        assert_eq!(o1[27 + 6..], o5[27..]);
        assert!(o5[27..].iter().any(|f| *f != 0.0), "contact forces are computed");
    }

    /// ant_v1's reward differs from v5's by the forward-velocity body point (the torso's subtree
    /// centre of mass against its position) and by the survive bonus on the terminating step; the
    /// dynamics and observations are the same.
    #[test]
    fn ant_v1_reward_form_measures_the_subtree_com_and_pays_the_last_step() {
        let mut spec = EnvSpec::new(EnvKind::Ant);
        let mut v5 = Env::new(&spec).unwrap();
        spec.reward_form = RewardForm::AntV1;
        let mut v1 = Env::new(&spec).unwrap();
        let (mut o5, mut o1) = (vec![0.0; 105], vec![0.0; 105]);
        let mut rng = ChaCha8Rng::seed_from_u64(3);
        let (mut terminations, mut com_differs) = (0, false);
        for episode in 0..3 {
            v5.seed(episode);
            v1.seed(episode);
            v5.reset(&mut o5);
            v1.reset(&mut o1);
            loop {
                let com_before = v1.data.subtree_com()[ANT_MAIN_BODY][0];
                let pos_before = v5.data.xpos()[ANT_MAIN_BODY][0];
                let a: Vec<f64> = (0..8).map(|_| rng.random_range(-1.0..1.0)).collect();
                let s5 = v5.step(&a, &mut o5).unwrap();
                let s1 = v1.step(&a, &mut o1).unwrap();
                assert_eq!(o1, o5);
                assert_eq!((s1.terminated, s1.truncated), (s5.terminated, s5.truncated));
                let com_velocity = (v1.data.subtree_com()[ANT_MAIN_BODY][0] - com_before) / v1.dt;
                let pos_velocity = (v5.data.xpos()[ANT_MAIN_BODY][0] - pos_before) / v5.dt;
                let bonus = if s5.terminated { ANT_HEALTHY_REWARD } else { 0.0 };
                let want = s5.reward - pos_velocity + com_velocity + bonus;
                assert!((s1.reward - want).abs() < 1e-9, "{} vs {want}", s1.reward);
                com_differs |= (com_velocity - pos_velocity).abs() > 1e-3;
                if s5.terminated || s5.truncated {
                    terminations += s5.terminated as usize;
                    break;
                }
            }
        }
        assert!(terminations > 0, "random actions end an ant episode by falling");
        assert!(com_differs, "the two velocities are different measurements");
        let err = Env::new(&EnvSpec { reward_form: RewardForm::AntV1, ..EnvSpec::new(EnvKind::HalfCheetah) });
        assert_eq!(err.err().unwrap().to_string(), "reward form AntV1 is not available for half_cheetah");
    }

    #[test]
    fn bad_model_is_an_error() {
        let mut spec = EnvSpec::new(EnvKind::HalfCheetah);
        spec.model_path = Some("/nonexistent/model.xml".into());
        let err = Env::new(&spec).err().unwrap().to_string();
        assert!(err.starts_with("model /nonexistent/model.xml did not load: "), "{err}");
        assert!(!err.contains('\n'));
        let dir = std::env::temp_dir().join(format!("env-model-test-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let ant = dir.join("ant.xml");
        std::fs::write(&ant, ANT_XML).unwrap();
        spec.model_path = Some(ant.clone());
        let err = Env::new(&spec).err().unwrap().to_string();
        assert_eq!(
            err,
            format!(
                "model {} does not look like half_cheetah: nq/nv/nu/nbody = 15/14/8/14, expected 9/9/6/8",
                ant.display()
            )
        );
        std::fs::remove_dir_all(&dir).unwrap();
    }
}
