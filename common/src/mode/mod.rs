//! The training modes. `Mode` is the config's `mode` with the settings only that mode reads:
//! each variant carries its mode's type, defined in the mode's own file, which implements
//! `ModeRules` (its validation, the files it reads from earlier runs, the skills and tasks its
//! actors act on, which discriminators it trains, is rewarded by and is scored on, and which
//! learning objective it has) and `ModeFile` (which section of the config file it is read from).
//! The learner's objectives are in `learner::objective`.

use std::path::PathBuf;

use serde::{Deserialize, Serialize};

use crate::config::sections::{Common, RetrainConfig};
use crate::sim::tasks::{Task, TaskError};

/// Declares the modes: `Mode` (a variant per mode, carrying the mode's type), `ModeName` (the
/// config file's `mode = "…"`), and the matches that take one to the other and to the rules.
/// A new mode is its own file and one line here.
macro_rules! modes {
    ($($(#[$doc:meta])* $variant:ident($module:ident::$ty:ident),)*) => {
        $(mod $module;)*
        $(pub use $module::$ty;)*

        /// What the learner optimises, with the settings only that mode reads.
        #[derive(Clone, Debug, PartialEq)]
        pub enum Mode {
            $($(#[$doc])* $variant($ty),)*
        }

        /// A mode's name, as the config file gives it (`mode = "diayn"`).
        #[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize, strum::IntoStaticStr)]
        #[serde(rename_all = "snake_case")]
        #[strum(serialize_all = "snake_case")]
        pub enum ModeName {
            $($variant,)*
        }

        impl Mode {
            /// The mode's rules (what it is, apart from its learning objective's code).
            pub fn rules(&self) -> &dyn ModeRules {
                match self {
                    $(Mode::$variant(m) => m,)*
                }
            }

            /// The mode's rules, to change its settings.
            pub fn rules_mut(&mut self) -> &mut dyn ModeRules {
                match self {
                    $(Mode::$variant(m) => m,)*
                }
            }

            /// The mode's name in the config file.
            pub fn tag(&self) -> ModeName {
                match self {
                    $(Mode::$variant(_) => ModeName::$variant,)*
                }
            }

            /// The mode `name`, its settings taken from their section of a config file.
            pub(crate) fn from_sections(name: ModeName, sections: &mut ModeSections) -> Mode {
                match name {
                    $(ModeName::$variant => Mode::$variant(<$ty as ModeFile>::from_sections(sections)),)*
                }
            }

            /// Writes the mode's settings into their section of a config file.
            pub(crate) fn to_sections(&self, sections: &mut ModeSections) {
                match self {
                    $(Mode::$variant(m) => m.to_sections(sections),)*
                }
            }
        }
    };
}

modes! {
    /// SAC on the task reward (`task`), no skills.
    Sac(sac::Sac),
    /// DIAYN: skills, a discriminator, and its pseudo-reward.
    Diayn(diayn::Diayn),
    /// A fresh agent on a frozen, pre-trained discriminator (`retrain.discriminator`),
    /// pseudo-reward with log q clamped below at `retrain.log_q_min` (the thesis's code: −8).
    Retrain(retrain::Retrain),
    /// A fresh agent on a schedule of frozen discriminators (`curriculum.discriminators`,
    /// switched after `curriculum.switch_epochs`), validated also on the original
    /// (`retrain.discriminator`).
    Curriculum(curriculum::CurriculumConfig),
    /// Student discriminators (`distill.widths`) learn the skills of a frozen DIAYN run
    /// (`distill.teacher`: its policy acts, its discriminator labels); no SAC update.
    Distill(distill::DistillConfig),
    /// A pre-trained policy (`finetune.policy`) fixed to its best skill on `task`, its critics
    /// loaded too (`finetune.load_critics`), SAC on the task reward. Without `finetune.policy`:
    /// a randomly initialised agent (the thesis's baseline), task k on skill k.
    Finetune(finetune::FinetuneConfig),
    /// Fine-tuning on all 25 HERF tasks at once, one (possibly cloned) skill per task.
    Herf(herf::Herf),
}

pub use distill::Labels;
pub use finetune::SkillAssignment;

impl ModeName {
    /// The name the config gives it (`mode = "diayn"`).
    pub fn name(self) -> &'static str {
        self.into()
    }
}

impl Mode {
    /// The name the config gives it (`mode = "diayn"`).
    pub fn name(&self) -> &'static str {
        self.tag().name()
    }

    /// Whether the policy is conditioned on a skill (every mode but `sac`).
    pub fn uses_skills(&self) -> bool {
        self.rules().uses_skills()
    }

    /// The fine-tuning settings of a mode that fine-tunes a policy on tasks (`finetune`, `herf`).
    pub fn fine_tuning(&self) -> Option<&FinetuneConfig> {
        self.rules().fine_tuning().map(|(_, f)| f)
    }

    /// Whether each validated skill has a task of its own (`herf`: task k on the k-th assigned
    /// skill) rather than the config's one `task`.
    pub fn each_skill_its_task(&self) -> bool {
        matches!(self.rules().fine_tuning(), Some((FineTuning::HerfTasks, _)))
    }
}

/// The sections of a config file that belong to one mode each (`config::ConfigFile` gives them).
#[derive(Clone, Debug, Default, PartialEq)]
pub struct ModeSections {
    pub curriculum: Option<CurriculumConfig>,
    pub distill: Option<DistillConfig>,
    pub finetune: Option<FinetuneConfig>,
}

/// How a mode is read from and written to the config file: the section its settings are in.
pub trait ModeFile {
    /// The mode's settings, taken from their section (its default where the file has none).
    fn from_sections(sections: &mut ModeSections) -> Self;

    /// Writes the settings into their section.
    fn to_sections(&self, sections: &mut ModeSections);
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

/// The learner's objective a mode trains with (built in `learner::objective`), with the settings
/// it needs.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum ObjectiveKind<'a> {
    /// SAC on the task reward.
    TaskReward,
    /// SAC on DIAYN's pseudo-reward, and the discriminator trained beside it.
    Diayn,
    /// SAC on the pseudo-reward of frozen discriminators (`ModeRules::frozen_schedule`).
    Frozen,
    /// Students learn a frozen discriminator; no SAC update.
    Distill(&'a DistillConfig),
    /// A pre-trained (or random) policy fine-tuned with SAC on task rewards.
    FineTune(&'a FinetuneConfig),
}

/// What a mode is: its checks, inputs, skills and tasks, discriminators and objective.
pub trait ModeRules {
    /// Whether the policy is conditioned on a skill.
    fn uses_skills(&self) -> bool {
        true
    }

    /// How the mode fine-tunes on tasks, with its settings; none for a mode that does not.
    fn fine_tuning(&self) -> Option<(FineTuning, &FinetuneConfig)> {
        None
    }

    /// The fine-tuning settings, to fill in the assignment; none for a mode that does not.
    fn fine_tuning_mut(&mut self) -> Option<&mut FinetuneConfig> {
        None
    }

    /// Whether the run's checkpoint holds a discriminator it trained (a teacher to distil, an
    /// original to retrain on).
    fn trains_discriminator(&self) -> bool {
        false
    }

    /// The learner's objective.
    fn objective(&self) -> ObjectiveKind<'_>;

    /// The mode's own checks of a config whose common keys are valid: one line naming the key.
    fn validate(&self, _config: Common<'_>) -> Result<(), String> {
        Ok(())
    }

    /// The paths of the files the run reads from earlier runs, in a fixed order: the mode's own,
    /// and `retrain.discriminator` (given here) if the mode reads it.
    fn inputs_mut<'a>(&'a mut self, _retrain: &'a mut RetrainConfig) -> Vec<&'a mut PathBuf> {
        Vec::new()
    }

    /// The frozen discriminators whose pseudo-reward trains the agent, with the epochs after
    /// which the next takes over (one fewer); none for a mode not rewarded by frozen ones.
    fn frozen_schedule(&self, _config: Common<'_>) -> Option<(Vec<PathBuf>, Vec<usize>)> {
        None
    }

    /// The discriminator the agent is scored on: by default the original named by
    /// `retrain.discriminator`, if any.
    fn scoring(&self, config: Common<'_>) -> Scoring {
        config.retrain.discriminator.clone().map_or(Scoring::None, Scoring::Frozen)
    }

    /// The skills actors start episodes with and validation scores, and the task rewarding each.
    fn skills_and_tasks(&self, config: Common<'_>) -> Result<(Vec<u32>, Vec<Task>), TaskError> {
        let task = Task::from_name(config.task, config.env.kind)?;
        Ok(((0..config.diayn.num_skills as u32).collect(), vec![task; config.diayn.num_skills]))
    }

    /// Whether skills are drawn in turn instead of at random (every skill its share of data).
    fn skills_in_turn(&self) -> bool {
        false
    }
}
