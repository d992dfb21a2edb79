//! A run's config resolved once into what its actors and learner act on: the skills episodes are
//! drawn from, the task that rewards each of them, the policy network's shape, and how skills
//! are drawn. Actors and the learner's validation read this instead of recomputing it from the
//! mode; the mode-specific parts of learning itself are the learner's `objective` modules.

use crate::config::Config;
use crate::nets::policy::PolicyShape;
use crate::sim::tasks::{Task, TaskError};

#[derive(Clone, Debug, PartialEq)]
pub struct Plan {
    /// The skills actors start episodes with and validation scores: every skill, the fine-tuned
    /// ones (in assignment order), or skill 0 in mode `sac` (the policy takes no skill).
    pub skills: Vec<u32>,
    /// The task rewarding each entry of `skills` (HERF: each skill its own task; else `task`).
    pub tasks: Vec<Task>,
    pub policy: PolicyShape,
    /// Skills in turn instead of at random (mode `distill`: every skill gets its share of data).
    pub skills_in_turn: bool,
}

impl Plan {
    /// The plan of a validated config; a fine-tuning config needs its assignment filled in
    /// (an empty assignment plans no skills).
    pub fn new(config: &Config) -> Result<Plan, TaskError> {
        let rules = config.mode.rules();
        let (skills, tasks) = rules.skills_and_tasks(config.common())?;
        Ok(Plan { skills, tasks, policy: config.policy_shape(), skills_in_turn: rules.skills_in_turn() })
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::sim::tasks::HERF_TASKS;

    fn plan(text: &str) -> Plan {
        let base = "[env]\nkind = \"half_cheetah\"\n[sac]\nhidden = [8]\n[diayn]\nnum_skills = 4\n";
        Plan::new(&Config::parse(&format!("{text}\n{base}"), "t", &[]).unwrap()).unwrap()
    }

    #[test]
    fn each_mode_plans_its_skills_and_tasks() {
        let sac = plan("mode = \"sac\"");
        assert_eq!((sac.skills, sac.tasks, sac.skills_in_turn), (vec![0], vec![Task::Env], false));
        assert_eq!(sac.policy.net.skills, 0);

        let diayn = plan("mode = \"diayn\"");
        assert_eq!((diayn.skills, diayn.tasks, diayn.skills_in_turn), (vec![0, 1, 2, 3], vec![Task::Env; 4], false));
        assert_eq!(diayn.policy.net.skills, 4);

        let distill = plan("mode = \"distill\"\n[distill]\nteacher = \"t.ckpt\"");
        assert!(distill.skills_in_turn);
        assert_eq!(distill.skills, [0, 1, 2, 3]);

        // Fine-tuning: the assigned skills, in assignment order; finetune scores them all on
        // `task`, HERF each on its own task.
        let assigned = "[finetune]\nassignment = [{ task = \"run+8\", skill = 3, source = 1 }, { task = \"flip+4\", skill = 1, source = 1 }]";
        let herf = plan(&format!("mode = \"herf\"\n{assigned}"));
        let task = |name: &str| Task::Herf(*HERF_TASKS.iter().find(|t| t.name == name).unwrap());
        assert_eq!((herf.skills, herf.tasks), (vec![3, 1], vec![task("run+8"), task("flip+4")]));
        let finetune = plan(&format!("mode = \"finetune\"\ntask = \"run+2\"\n{assigned}"));
        assert_eq!((finetune.skills, finetune.tasks), (vec![3, 1], vec![task("run+2"); 2]));
    }
}
