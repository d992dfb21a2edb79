//! The names of the per-epoch metrics (`metrics.jsonl`, the MCAP `metrics` channel): written by the
//! learner's run loop, read by the report, the plots, the progress line and the launcher. One name,
//! one place.

/// Headline validation score of a run (see `learner::run::validate`).
pub const EVAL_RETURN: &str = "eval/return";
pub const EVAL_ENV_RETURN_PER_SKILL: &str = "eval/env_return_per_skill";
pub const EVAL_TASK_RETURN_PER_SKILL: &str = "eval/task_return_per_skill";
pub const EVAL_DISC_RETURN_PER_SKILL: &str = "eval/disc_return_per_skill";
pub const EVAL_DISC_RETURN_UNCLAMPED: &str = "eval/disc_return_unclamped";
pub const EVAL_DISC_ACCURACY: &str = "eval/disc_accuracy";
/// Curriculum: the stage validated, and every score on the original discriminator.
pub const EVAL_STAGE: &str = "eval/stage";
pub const EVAL_ORIGINAL_RETURN: &str = "eval/original_return";
pub const EVAL_ORIGINAL_RETURN_PER_SKILL: &str = "eval/original_return_per_skill";
pub const EVAL_ORIGINAL_ACCURACY: &str = "eval/original_accuracy";
/// Prefix of the per-task HERF scores (`eval/herf/<task>`).
pub const EVAL_HERF_PREFIX: &str = "eval/herf/";

pub const QF_LOSS: &str = "losses/qf_loss";
pub const VF_LOSS: &str = "losses/vf_loss";
pub const POLICY_LOSS: &str = "losses/policy_loss";
pub const DISC_LOSS: &str = "losses/disc_loss";
pub const ENTROPY: &str = "charts/entropy";
pub const Q_MEAN: &str = "charts/q_mean";
pub const V_MEAN: &str = "charts/v_mean";
pub const ALPHA: &str = "charts/alpha";
pub const DISC_ACCURACY: &str = "charts/disc_accuracy";
pub const PSEUDO_REWARD: &str = "charts/pseudo_reward";
pub const EPISODIC_RETURN: &str = "charts/episodic_return";
pub const EPISODES: &str = "charts/episodes";
pub const EPISODE_RETURNS: &str = "charts/episode_returns";

pub const CURRICULUM_SWITCHED_TO: &str = "curriculum/switched_to";
/// Per actor id: transitions the learner has taken from it so far.
pub const ACTORS_TRANSITIONS: &str = "actors/transitions";
pub const WALL_S: &str = "time/wall_s";
pub const SPS: &str = "time/sps";
pub const UPS: &str = "time/ups";
/// Wall seconds of the epoch's validation (validated epochs only): the plan's calibration reads it.
pub const EVAL_S: &str = "time/eval_s";
/// Wall seconds of the epoch the learner spent waiting for its next transition: on the actor loop
/// in the same thread (inline), or for an actor process's transition to arrive (distributed).
pub const WAIT_S: &str = "time/wait_s";

/// A HERF task's validation score.
pub fn eval_herf(task: &str) -> String {
    format!("{EVAL_HERF_PREFIX}{task}")
}

/// A distilled student's validation score `what` (return, accuracy, agreement).
pub fn eval_student(width: impl std::fmt::Display, what: &str) -> String {
    format!("eval/students/w{width}/{what}")
}

/// A distilled student's training statistic `what` (loss, accuracy, agreement).
pub fn student(width: impl std::fmt::Display, what: &str) -> String {
    format!("students/w{width}/{what}")
}

/// The JSON Schema of one epoch's metrics object (the MCAP `metrics` channel's schema): the
/// counters every epoch has, the headline scores, and any further metric a number, null (not
/// measured this epoch), a per-skill array or a per-actor map.
pub fn json_schema() -> String {
    let number = serde_json::json!({ "type": ["number", "null"] });
    let per_skill = serde_json::json!({ "type": "array", "items": { "type": ["number", "null"] } });
    let mut properties = serde_json::Map::new();
    for key in ["epoch", "env_steps", "updates"] {
        properties.insert(key.into(), serde_json::json!({ "type": "integer", "minimum": 0 }));
    }
    for key in
        [EVAL_RETURN, EVAL_DISC_ACCURACY, EVAL_DISC_RETURN_UNCLAMPED, QF_LOSS, VF_LOSS, POLICY_LOSS, ENTROPY, ALPHA]
    {
        properties.insert(key.into(), number.clone());
    }
    for key in [EVAL_ENV_RETURN_PER_SKILL, EVAL_TASK_RETURN_PER_SKILL, EVAL_DISC_RETURN_PER_SKILL, EPISODE_RETURNS] {
        properties.insert(key.into(), per_skill.clone());
    }
    properties.insert(
        ACTORS_TRANSITIONS.into(),
        serde_json::json!({ "type": "object", "additionalProperties": { "type": "integer" } }),
    );
    serde_json::json!({
        "$schema": "https://json-schema.org/draft/2020-12/schema",
        "title": "clad.Metrics",
        "description": "One epoch's metrics, as a line of the run's metrics.jsonl",
        "type": "object",
        "required": ["epoch", "env_steps", "updates"],
        "properties": properties,
        "additionalProperties": { "type": ["number", "null", "string", "array", "object"] },
    })
    .to_string()
}
