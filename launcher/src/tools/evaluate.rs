//! `launcher evaluate TARGET`: a checkpoint's agent validated as its run validates it, printed as
//! one JSON object. An agent with a discriminator (the DIAYN run's own, the run's frozen one, or
//! `--discriminator`) has every skill's deterministic rollout scored on it and on the env's
//! reward; one without (sac, finetune, herf) its validated skills on the run's task (HERF: task k
//! on its k-th skill). The deterministic action is chosen by `--eval-action`. What a validation
//! would say of a checkpoint without training it further, and how much the choice of the
//! deterministic action matters.

use std::path::{Path, PathBuf};

use anyhow::Result;
use common::config::{Config, EvalAction};
use common::mode::Scoring;
use learner::eval::{EvalResult, EvalSpec, evaluate};
use learner::objective::finetune::{task_headline, validated_tasks};
use serde_json::{Value, json};

/// What to evaluate and how.
pub struct Evaluation<'a> {
    target: &'a Path,
    discriminator: Option<&'a Path>,
    eval_action: Option<EvalAction>,
    episodes: usize,
    steps: Option<u32>,
    /// Default: the seed of the run's validation at the checkpoint's epoch, so that with the run's
    /// settings the numbers are that validation's.
    seed: Option<u64>,
}

/// The discriminator that scores a run's agent: the given file, the DIAYN run's own, or the
/// frozen one the run was rewarded by (retrain, distilled; the curriculum's last); none for a
/// run that has none (sac, finetune, herf).
fn discriminator_of(target_ckpt: &Path, config: &Config, given: Option<&Path>) -> Option<PathBuf> {
    if let Some(path) = given {
        return Some(path.to_path_buf());
    }
    match config.mode.rules().scoring(config.common()) {
        Scoring::Own => Some(target_ckpt.to_path_buf()),
        Scoring::Frozen(path) => Some(path),
        Scoring::None => None,
    }
}

/// The validation's scores as JSON: the headline `return` (on a discriminator: the mean over
/// skills of its clamped pseudo-reward sum, with its accuracy; else the task return), the env's
/// return, the steps an episode lived before it ended (or `steps`), and per skill.
pub fn run_evaluation(e: &Evaluation) -> Result<Value> {
    let run = crate::tools::render::run_checkpoint(e.target)?;
    let (ckpt, mut config) = (run.path.clone(), run.header.config.clone());
    let epoch = run.header.counters.epochs;
    let seed = e.seed.unwrap_or_else(|| common::seeds::validation(config.seed, epoch));
    let agent = run.agent()?;
    if let Some(a) = e.eval_action {
        config.train.eval_action = a;
    }
    if let Some(steps) = e.steps {
        config.train.eval_max_steps = steps;
    }
    let critic = Some(common::nets::policy::Critic { net: &agent.q, params: &agent.q_params });
    let action = match config.train.eval_action {
        EvalAction::ArgmaxQ => "argmax_q",
        EvalAction::Heaviest => "heaviest",
        EvalAction::Sample => "sample",
    };
    let mut out = json!({
        "target": ckpt.display().to_string(),
        "epoch": epoch,
        "seed": seed,
        "eval_action": action,
        "episodes_per_skill": e.episodes,
        "steps": config.train.eval_max_steps,
    });
    let scores = match discriminator_of(&ckpt, &config, e.discriminator) {
        Some(disc_path) => {
            // The run's own checkpoint (a DIAYN run's discriminator) is the file already read.
            let disc = match disc_path == ckpt {
                true => learner::stored::checked_discriminator(&run.checkpoint, &ckpt, &config)?,
                false => learner::stored::load_discriminator(&disc_path, &config)?,
            };
            let skills: Vec<u32> = (0..config.num_skills().max(1) as u32).collect();
            let spec =
                EvalSpec { skills: &skills, tasks: &[], discs: &[&disc], episodes: e.episodes, record: false, critic };
            let r = evaluate(&config, &agent.policy, &agent.policy_params, &spec, seed)?;
            json!({
                "discriminator": disc_path.display().to_string(),
                "return": EvalResult::mean(&r.disc_return[0]),
                "return_unclamped": EvalResult::mean(&r.disc_return_unclamped[0]),
                "disc_accuracy": r.disc_accuracy[0],
                "env_return": EvalResult::mean(&r.env_return),
                "steps_lived": EvalResult::mean(&r.steps),
                "per_skill": { "return": r.disc_return[0], "env_return": r.env_return, "steps_lived": r.steps },
            })
        }
        None => task_scores(&config, &agent, critic, e.episodes, seed)?,
    };
    if let (Value::Object(out), Value::Object(scores)) = (&mut out, scores) {
        out.extend(scores);
    }
    Ok(out)
}

/// A run without a discriminator, as its validation scores it: its validated skills (the
/// fine-tuned ones) on its task, HERF each task on its own skill.
fn task_scores(
    config: &Config,
    agent: &learner::sac::SacNets,
    critic: Option<common::nets::policy::Critic>,
    episodes: usize,
    seed: u64,
) -> Result<Value> {
    let skills = common::plan::Plan::new(config)?.skills;
    let tasks = validated_tasks(config)?;
    let spec = EvalSpec { skills: &skills, tasks: &tasks, discs: &[], episodes, record: false, critic };
    let r = evaluate(config, &agent.policy, &agent.policy_params, &spec, seed)?;
    let headline = task_headline(&r, config.mode.each_skill_its_task());
    Ok(json!({
        "discriminator": null,
        "skills": skills,
        "tasks": tasks.iter().map(|t| t.name()).collect::<Vec<_>>(),
        "return": EvalResult::mean(&headline),
        "env_return": EvalResult::mean(&r.env_return),
        "steps_lived": EvalResult::mean(&r.steps),
        "per_skill": { "return": headline, "env_return": r.env_return, "steps_lived": r.steps },
    }))
}

/// `launcher evaluate`: validate a checkpoint's agent as its run does, without training it.
#[derive(clap::Args)]
pub struct EvaluateArgs {
    /// A run directory (its newest checkpoint) or a learner checkpoint file.
    target: PathBuf,
    /// Score every skill on this discriminator (a DIAYN run's checkpoint or a distilled
    /// student's file); default: the DIAYN run's own, or the frozen one the run was rewarded by;
    /// none for a sac, finetune or herf run (its validated skills on its task).
    #[arg(long)]
    discriminator: Option<PathBuf>,
    /// The action: argmax_q (the component mean the agent's Q values most, the thesis code's),
    /// heaviest (the heaviest component's mean) or sample (the policy sampled, as in training,
    /// seeded); default: the run's.
    #[arg(long, value_parser = parse_eval_action)]
    eval_action: Option<EvalAction>,
    /// Episodes per skill, 1-100.
    #[arg(long, default_value_t = 1, value_parser = clap::value_parser!(u16).range(1..=100))]
    episodes: u16,
    /// Episode length (default: the run's validation length).
    #[arg(long)]
    steps: Option<u32>,
    /// Seed of the rollouts (default: the run's validation seed at the checkpoint's epoch: with
    /// the run's settings, its validation's numbers).
    #[arg(long)]
    seed: Option<u64>,
}

fn parse_eval_action(s: &str) -> Result<EvalAction, String> {
    match s {
        "argmax_q" => Ok(EvalAction::ArgmaxQ),
        "heaviest" => Ok(EvalAction::Heaviest),
        "sample" => Ok(EvalAction::Sample),
        _ => Err(format!("{s:?} is not argmax_q, heaviest or sample")),
    }
}

impl EvaluateArgs {
    pub fn run(self) -> Result<()> {
        let e = Evaluation {
            target: &self.target,
            discriminator: self.discriminator.as_deref(),
            eval_action: self.eval_action,
            episodes: self.episodes as usize,
            steps: self.steps,
            seed: self.seed,
        };
        common::out!("{}", run_evaluation(&e)?)?;
        Ok(())
    }
}
