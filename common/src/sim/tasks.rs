//! Task rewards: the environment's own reward and the thesis's 25 hand-engineered half_cheetah
//! tasks (HERF benchmark, thesis section 9.2; details as in the thesis's `herf_hc.py`).
//!
//! Every HERF reward reads x, z, θ = rootx, rootz, rooty (qpos[0..3]) before and after the step:
//! with hill(v, t) = |t| − |v − t| and ctrl = 0.1·‖a‖²,
//! - `run±N`:   hill(Δx/dt, ±N) − ctrl
//! - `flip±N`:  5·(hill(Δθ/dt, ±N) − ctrl)
//! - `stand±A`: hill(θ_after, target) − ctrl
//! - `hop±A`:   |Δz/dt| + stand reward

use crate::sim::env::EnvKind;

/// What an episode is scored on.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Task {
    /// The environment's own reward (half_cheetah: the standard running reward).
    Env,
    Herf(HerfTask),
}

#[derive(Clone, Copy, Debug, PartialEq)]
pub enum HerfKind {
    Run,
    Flip,
    Stand,
    Hop,
}

/// One HERF task: a kind and its target (m/s, rad/s or rad).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct HerfTask {
    pub name: &'static str,
    kind: HerfKind,
    target: f64,
}

const fn herf(name: &'static str, kind: HerfKind, target: f64) -> HerfTask {
    HerfTask { name, kind, target }
}

/// The 25 tasks in the thesis's order (the index is the task id of the benchmark).
pub const HERF_TASKS: [HerfTask; 25] = {
    use HerfKind::*;
    [
        herf("run+8", Run, 8.0),
        herf("run+6", Run, 6.0),
        herf("run+4", Run, 4.0),
        herf("run+2", Run, 2.0),
        herf("run-2", Run, -2.0),
        herf("run-4", Run, -4.0),
        herf("run-6", Run, -6.0),
        herf("run-8", Run, -8.0),
        herf("flip+8", Flip, 8.0),
        herf("flip+6", Flip, 6.0),
        herf("flip+4", Flip, 4.0),
        herf("flip+2", Flip, 2.0),
        herf("flip-8", Flip, -8.0),
        herf("flip-6", Flip, -6.0),
        herf("flip-4", Flip, -4.0),
        herf("flip-2", Flip, -2.0),
        herf("stand+90", Stand, 1.6),
        herf("stand+60", Stand, 1.0),
        herf("stand+120", Stand, 2.0),
        herf("stand-90", Stand, -1.6),
        herf("stand-60", Stand, -1.0),
        herf("hop+90", Hop, 1.6),
        herf("hop+60", Hop, 1.0),
        herf("hop-90", Hop, -1.6),
        herf("hop-60", Hop, -1.0),
    ]
};

/// Name of the environment's own reward as a task.
pub const ENV_TASK_NAME: &str = "env";

#[derive(Debug, thiserror::Error)]
pub enum TaskError {
    #[error("unknown task \"{0}\" (expected \"env\" or a HERF task such as run+8, flip-2, stand+90, hop-60)")]
    Unknown(String),
    #[error("task {task} is defined for half_cheetah only, not {env}")]
    WrongEnv { task: &'static str, env: &'static str },
}

impl Task {
    pub fn from_name(name: &str, env: EnvKind) -> Result<Task, TaskError> {
        if name == ENV_TASK_NAME {
            return Ok(Task::Env);
        }
        let task = HERF_TASKS.iter().find(|t| t.name == name).ok_or_else(|| TaskError::Unknown(name.to_string()))?;
        if env != EnvKind::HalfCheetah {
            return Err(TaskError::WrongEnv { task: task.name, env: env.name() });
        }
        Ok(Task::Herf(*task))
    }

    pub fn name(&self) -> &'static str {
        match self {
            Task::Env => ENV_TASK_NAME,
            Task::Herf(t) => t.name,
        }
    }

    /// This task's reward for the step `env` just took with `action`, given the env's own reward.
    pub fn step_reward(&self, env: &crate::sim::env::Env, env_reward: f64, action: &[f64]) -> f64 {
        match self {
            Task::Env => env_reward,
            Task::Herf(h) => h.reward(env.qpos_before(), env.qpos(), action, env.dt()),
        }
    }
}

/// Six HERF task classes for the report's per-class curves (the thesis's Figures 12.9-12.14 show one
/// task of each), in the report's order.
pub const HERF_CLASSES: [&str; 6] = ["run forward", "run backward", "flip forward", "flip backward", "stand", "hop"];

/// The class (one of `HERF_CLASSES`) of a task name.
pub fn herf_class(name: &str) -> Option<&'static str> {
    let t = HERF_TASKS.iter().find(|t| t.name == name)?;
    Some(match (t.kind, t.target > 0.0) {
        (HerfKind::Run, true) => "run forward",
        (HerfKind::Run, false) => "run backward",
        (HerfKind::Flip, true) => "flip forward",
        (HerfKind::Flip, false) => "flip backward",
        (HerfKind::Stand, _) => "stand",
        (HerfKind::Hop, _) => "hop",
    })
}

/// Peak |target| at v = target, slope ±1 on either side.
pub fn hill(v: f64, target: f64) -> f64 {
    target.abs() - (v - target).abs()
}

impl HerfTask {
    /// Reward of one half_cheetah step from qpos before and after it, the action and dt.
    pub fn reward(&self, qpos_before: &[f64], qpos_after: &[f64], action: &[f64], dt: f64) -> f64 {
        let ctrl = 0.1 * action.iter().map(|a| a * a).sum::<f64>();
        let rate = |i: usize| (qpos_after[i] - qpos_before[i]) / dt;
        let stand = || hill(qpos_after[2], self.target) - ctrl;
        match self.kind {
            HerfKind::Run => hill(rate(0), self.target) - ctrl,
            HerfKind::Flip => 5.0 * (hill(rate(2), self.target) - ctrl),
            HerfKind::Stand => stand(),
            HerfKind::Hop => rate(1).abs() + stand(),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    const DT: f64 = 0.05;

    fn task(name: &str) -> HerfTask {
        match Task::from_name(name, EnvKind::HalfCheetah).unwrap() {
            Task::Herf(t) => t,
            Task::Env => unreachable!(),
        }
    }

    fn close(a: f64, b: f64) {
        assert!((a - b).abs() < 1e-12, "{a} != {b}");
    }

    #[test]
    fn hill_peaks_at_target() {
        close(hill(8.0, 8.0), 8.0);
        close(hill(5.0, 8.0), 5.0);
        close(hill(10.0, 8.0), 6.0);
        close(hill(-1.0, 2.0), -1.0);
        close(hill(-2.0, -2.0), 2.0);
        close(hill(-5.0, -2.0), -1.0);
        close(hill(1.0, -2.0), -1.0);
    }

    #[test]
    fn order_and_names_match_thesis() {
        let names: Vec<_> = HERF_TASKS.iter().map(|t| t.name).collect();
        assert_eq!(names.len(), 25);
        assert_eq!(&names[..8], ["run+8", "run+6", "run+4", "run+2", "run-2", "run-4", "run-6", "run-8"]);
        assert_eq!(&names[8..16], ["flip+8", "flip+6", "flip+4", "flip+2", "flip-8", "flip-6", "flip-4", "flip-2"]);
        assert_eq!(&names[16..21], ["stand+90", "stand+60", "stand+120", "stand-90", "stand-60"]);
        assert_eq!(&names[21..], ["hop+90", "hop+60", "hop-90", "hop-60"]);
        let targets: Vec<_> = HERF_TASKS[16..].iter().map(|t| t.target).collect();
        assert_eq!(targets, [1.6, 1.0, 2.0, -1.6, -1.0, 1.6, 1.0, -1.6, -1.0]);
    }

    // Before: x=1.0, z=0.5, θ=0.2. After: x=1.3 (Δx/dt = 6), z=0.45 (Δz/dt = −1), θ=0.6 (Δθ/dt = 8).
    const BEFORE: [f64; 9] = [1.0, 0.5, 0.2, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0];
    const AFTER: [f64; 9] = [1.3, 0.45, 0.6, 0.1, 0.1, 0.1, 0.1, 0.1, 0.1];
    // ‖a‖² = 0.25 + 0.25 + 1 = 1.5, so ctrl = 0.15.
    const ACTION: [f64; 6] = [0.5, -0.5, 1.0, 0.0, 0.0, 0.0];

    fn reward(name: &str) -> f64 {
        task(name).reward(&BEFORE, &AFTER, &ACTION, DT)
    }

    #[test]
    fn run_rewards() {
        close(reward("run+8"), 6.0 - 0.15); // below target: v
        close(reward("run+4"), 4.0 - 2.0 - 0.15); // above target: 2t − v
        close(reward("run-2"), 2.0 - 8.0 - 0.15); // wrong way: −v
    }

    #[test]
    fn flip_rewards() {
        close(reward("flip+8"), 5.0 * (8.0 - 0.15));
        close(reward("flip+2"), 5.0 * (2.0 - 6.0 - 0.15));
        close(reward("flip-4"), 5.0 * (4.0 - 12.0 - 0.15));
    }

    #[test]
    fn stand_rewards() {
        close(reward("stand+90"), 1.6 - 1.0 - 0.15); // θ = 0.6
        close(reward("stand+60"), 1.0 - 0.4 - 0.15);
        close(reward("stand-60"), 1.0 - 1.6 - 0.15);
    }

    #[test]
    fn hop_rewards() {
        close(reward("hop+90"), 1.0 + 1.6 - 1.0 - 0.15); // |Δz/dt| = 1
        close(reward("hop-90"), 1.0 + 1.6 - 2.2 - 0.15);
    }

    #[test]
    fn bad_task_names() {
        let err = Task::from_name("run+5", EnvKind::HalfCheetah).unwrap_err().to_string();
        assert!(err.starts_with("unknown task \"run+5\""), "{err}");
        let err = Task::from_name("run+8", EnvKind::Ant).unwrap_err().to_string();
        assert_eq!(err, "task run+8 is defined for half_cheetah only, not ant");
        assert_eq!(Task::from_name("env", EnvKind::Ant).unwrap(), Task::Env);
    }
}
