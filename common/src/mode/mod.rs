//! The training modes. `Mode` is the config's `mode` key; each mode's file implements
//! `ModeRules`: its validation, the files it reads from earlier runs, the skills and tasks its
//! actors act on, and which discriminators it trains, is rewarded by and is scored on. The
//! learner's objective for each mode is in `learner::objective`.

mod curriculum;
mod diayn;
mod distill;
mod finetune;
mod herf;
mod retrain;
mod sac;

use std::path::PathBuf;

use crate::config::Config;
pub use crate::config::Mode;
use crate::sim::tasks::{Task, TaskError};

impl Mode {
    /// The mode's rules: the one place a mode's variant is matched outside its objective.
    pub fn rules(self) -> &'static dyn ModeRules {
        match self {
            Mode::Sac => &sac::Sac,
            Mode::Diayn => &diayn::Diayn,
            Mode::Retrain => &retrain::Retrain,
            Mode::Curriculum => &curriculum::Curriculum,
            Mode::Distill => &distill::Distill,
            Mode::Finetune => &finetune::Finetune,
            Mode::Herf => &herf::Herf,
        }
    }

    /// The name the config gives it (`mode = "diayn"`).
    pub fn name(self) -> &'static str {
        self.into()
    }

    /// Whether the policy is conditioned on a skill (every mode but `sac`).
    pub fn uses_skills(self) -> bool {
        self.rules().uses_skills()
    }

    /// Whether the run fine-tunes a policy on tasks, one skill each (`finetune`, `herf`).
    pub fn fine_tunes(self) -> bool {
        self.rules().fine_tunes().is_some()
    }

    /// Whether each validated skill has a task of its own (`herf`: task k on the k-th assigned
    /// skill) rather than the config's one `task`.
    pub fn each_skill_its_task(self) -> bool {
        self.rules().fine_tunes() == Some(FineTuning::HerfTasks)
    }
}

/// A file a run reads from an earlier one, by the config key that names it.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Input {
    /// `curriculum.discriminators` (every entry).
    CurriculumDiscriminators,
    /// `distill.teacher`.
    DistillTeacher,
    /// `finetune.policy`.
    FinetunePolicy,
    /// `retrain.discriminator`.
    RetrainDiscriminator,
}

/// The discriminator a run's agent is scored on.
#[derive(Clone, Debug, PartialEq)]
pub enum Scoring {
    /// The discriminator the run trains, in its own checkpoint (DIAYN).
    Own,
    /// A frozen discriminator in this file (the original: retrain, curriculum).
    Frozen(PathBuf),
    /// None: the run has no discriminator to be scored on.
    None,
}

/// How a fine-tuning mode picks and validates its tasks.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum FineTuning {
    /// The config's one `task`, on the skill that scores best on it (`finetune`).
    OneTask,
    /// Every HERF task at once, task k on the k-th assigned skill (`herf`).
    HerfTasks,
}

/// What a mode is, apart from its learning objective.
pub trait ModeRules: Sync {
    /// Whether the policy is conditioned on a skill.
    fn uses_skills(&self) -> bool {
        true
    }

    /// How the mode fine-tunes on tasks; none for a mode that does not.
    fn fine_tunes(&self) -> Option<FineTuning> {
        None
    }

    /// Whether the run's checkpoint holds a discriminator it trained (a teacher to distil, an
    /// original to retrain on).
    fn trains_discriminator(&self) -> bool {
        false
    }

    /// The mode's own checks of a config whose common keys are valid: one line naming the key.
    fn validate(&self, config: &Config) -> Result<(), String>;

    /// The keys naming the files the run reads from earlier runs, in a fixed order.
    fn inputs(&self) -> &'static [Input] {
        &[]
    }

    /// The frozen discriminators whose pseudo-reward trains the agent, with the epochs after
    /// which the next takes over (one fewer); none for a mode not rewarded by frozen ones.
    fn frozen_schedule(&self, _config: &Config) -> Option<(Vec<PathBuf>, Vec<usize>)> {
        None
    }

    /// The discriminator the agent is scored on: by default the original named by
    /// `retrain.discriminator`, if any.
    fn scoring(&self, config: &Config) -> Scoring {
        config.retrain.discriminator.clone().map_or(Scoring::None, Scoring::Frozen)
    }

    /// The skills actors start episodes with and validation scores, and the task rewarding each.
    fn skills_and_tasks(&self, config: &Config) -> Result<(Vec<u32>, Vec<Task>), TaskError> {
        let task = Task::from_name(&config.task, config.env.kind)?;
        Ok(((0..config.diayn.num_skills as u32).collect(), vec![task; config.diayn.num_skills]))
    }

    /// Whether skills are drawn in turn instead of at random (every skill its share of data).
    fn skills_in_turn(&self) -> bool {
        false
    }
}

/// The assigned skills of a fine-tuning run and the task each trains: its own (HERF) or the
/// config's `task`.
fn assigned_skills_and_tasks(config: &Config, own_tasks: bool) -> Result<(Vec<u32>, Vec<Task>), TaskError> {
    let assigned = &config.finetune.assignment;
    let task = |name: &str| Task::from_name(if own_tasks { name } else { &config.task }, config.env.kind);
    Ok((assigned.iter().map(|a| a.skill).collect(), assigned.iter().map(|a| task(&a.task)).collect::<Result<_, _>>()?))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn each_name_is_the_one_the_config_file_gives() {
        let all = [Mode::Sac, Mode::Diayn, Mode::Retrain, Mode::Curriculum, Mode::Distill, Mode::Finetune, Mode::Herf];
        let names = ["sac", "diayn", "retrain", "curriculum", "distill", "finetune", "herf"];
        for (mode, name) in all.into_iter().zip(names) {
            assert_eq!(mode.name(), name);
            assert_eq!(serde_json::to_value(mode).unwrap(), serde_json::json!(name));
        }
    }

    #[test]
    fn a_mode_reads_only_its_own_inputs_in_its_order() {
        let text = "mode = \"curriculum\"\n[env]\nkind = \"half_cheetah\"\n[train]\nepochs = 5\n\
            [curriculum]\ndiscriminators = [\"a\", \"b\"]\nswitch_epochs = [2]\n\
            [retrain]\ndiscriminator = \"o\"\n[distill]\nteacher = \"t\"\n";
        let mut c = Config::parse(text, "t", &[]).unwrap();
        let p = |names: &[&str]| names.iter().map(PathBuf::from).collect::<Vec<_>>();
        // distill.teacher is not an input of a curriculum run.
        assert_eq!(c.input_paths(), p(&["a", "b", "o"]));
        c.set_input_paths(&p(&["x", "y", "z"]));
        assert_eq!(
            (c.curriculum.discriminators.clone(), c.retrain.discriminator.clone()),
            (p(&["x", "y"]), Some("z".into()))
        );
        assert_eq!(c.distill.teacher, Some("t".into()));
        c.mode = Mode::Distill;
        assert_eq!(c.input_paths(), p(&["t"]));
        assert_eq!(Mode::Curriculum.rules().frozen_schedule(&c), Some((p(&["x", "y"]), vec![2])));
        assert_eq!(Mode::Diayn.rules().scoring(&c), Scoring::Own);
        assert_eq!(Mode::Curriculum.rules().scoring(&c), Scoring::Frozen("z".into()));
    }
}
