//! Modes `finetune` and `herf` (thesis Algorithms 2 and 6): SAC on hand-made task rewards from a
//! pre-trained agent (its policy and, as the thesis's code does, its critics) or a random one.
//! Before the run, every skill of the pre-trained policy is scored on every task with
//! deterministic rollouts, each task gets its best skill, and a skill best for several tasks is
//! cloned (its first-layer weight column copied into an unused skill) so every task trains its
//! own skill input. HERF trains its 25 tasks together and validates each on its own skill. With
//! `finetune.critic_warmup_epochs` only Q and V learn at first (beyond the thesis).

use std::path::Path;

use anyhow::{Result, bail};
use common::checkpoint::Checkpoint;
use common::config::{Config, FinetuneConfig, SkillAssignment};
use common::files::write_atomic;
use common::mode::FineTuning;
use common::sim::tasks::Task;
use serde_json::{Map, Value, json};

use crate::eval::{EvalResult, EvalSpec, evaluate};
use crate::objective::UpdateStats;
use crate::replay::Batch;
use crate::sac::{Sac, SacNets};
use crate::stored::Counters;

use super::Objective;

pub struct FineTune {
    /// The tasks validated: mode `finetune` the config's task; mode `herf` the assignment's,
    /// each on its own skill.
    tasks: Vec<Task>,
    herf: bool,
    /// `finetune.critic_warmup_epochs`: the policy is held until this many epochs are done.
    critic_warmup_epochs: usize,
    epochs_done: usize,
}

impl FineTune {
    /// `finetune.policy` (and with `finetune.load_critics` its critics) into `nets`, then the
    /// assignment's clones; Adam and the replay start fresh, as in both references.
    pub fn new(config: &Config, settings: &FinetuneConfig, nets: &mut SacNets) -> Result<Self> {
        if let Some(path) = settings.policy.as_deref() {
            // Read once: the policy and its critics come from the same file.
            let c = common::checkpoint::Checkpoint::read(path)?;
            nets.policy_params = crate::stored::policy_of(&c, path, config)?;
            if settings.load_critics {
                crate::stored::critics_of(&c, path, config, nets)
                    .map_err(|e| anyhow::anyhow!("{e} (or set finetune.load_critics = false)"))?;
            }
        }
        if settings.assignment.is_empty() {
            bail!("mode {}: finetune.assignment is empty (the launcher fills it in)", config.mode.name());
        }
        clone_skills(nets, &settings.assignment);
        Ok(FineTune {
            tasks: validated_tasks(config)?,
            herf: config.mode.each_skill_its_task(),
            critic_warmup_epochs: settings.critic_warmup_epochs,
            epochs_done: 0,
        })
    }
}

/// The tasks a run without a discriminator validates (modes `sac`, `finetune`, `herf`): its
/// `task`; HERF the assignment's, task k on the k-th validated skill.
pub fn validated_tasks(config: &Config) -> Result<Vec<Task>> {
    let names: Vec<&str> = match config.mode.rules().fine_tuning() {
        Some((FineTuning::HerfTasks, settings)) => settings.assignment.iter().map(|a| a.task.as_str()).collect(),
        Some((FineTuning::OneTask, _)) | None => vec![config.task.as_str()],
    };
    Ok(names.iter().map(|n| Task::from_name(n, config.env.kind)).collect::<Result<_, _>>()?)
}

/// Per validated skill, the task return `eval/return` averages for `validated_tasks`: HERF task
/// k's on skill k, else the one task's.
pub fn task_headline(r: &EvalResult, herf: bool) -> Vec<f64> {
    match herf {
        true => (0..r.task_return.len()).map(|k| r.task_return[k][k]).collect(),
        false => r.task_return[0].clone(),
    }
}

impl Objective for FineTune {
    fn update(&mut self, sac: &mut Sac, batch: &Batch, pool: Option<&rayon::ThreadPool>) -> UpdateStats {
        let rewards = || &batch.rewards[..];
        let sac = match self.epochs_done < self.critic_warmup_epochs {
            true => sac.update_critics(batch, rewards, pool),
            false => sac.update(batch, rewards, pool),
        };
        UpdateStats::of(sac.named())
    }

    fn end_epoch(&mut self, epochs_done: usize) -> Option<usize> {
        self.epochs_done = epochs_done;
        None
    }

    fn restore(&mut self, _: &Checkpoint, _: &Path, counters: &Counters) -> Result<()> {
        self.epochs_done = counters.epochs as usize;
        Ok(())
    }

    fn validation_tasks(&self, _: &Config) -> Result<Vec<Task>> {
        Ok(self.tasks.clone())
    }

    /// HERF: task k's return on skill k (the k-th validated skill).
    fn headline(&self, r: &EvalResult) -> Vec<f64> {
        task_headline(r, self.herf)
    }

    fn validation_metrics(&self, r: &EvalResult, m: &mut Map<String, Value>) {
        if self.herf {
            for (task, v) in self.tasks.iter().zip(self.headline(r)) {
                m.insert(common::metrics::eval_herf(task.name()), json!(v));
            }
        }
    }
}

/// The best skill of each task (`scores[task][skill]`); ties go to the lower skill.
pub fn best_skills(scores: &[Vec<f64>]) -> Vec<u32> {
    scores
        .iter()
        .map(|row| {
            let mut best = 0;
            for (z, &v) in row.iter().enumerate() {
                if v > row[best] {
                    best = z;
                }
            }
            best as u32
        })
        .collect()
}

/// One skill input per task: the first task (in order) whose best skill is z trains z; a later
/// task with the same best skill gets the lowest skill nobody's best, cloned from z.
pub fn assign(tasks: &[String], scores: &[Vec<f64>], num_skills: usize) -> Result<Vec<SkillAssignment>> {
    let best = best_skills(scores);
    let mut taken = vec![false; num_skills];
    for &z in &best {
        taken[z as usize] = true;
    }
    let mut free = (0..num_skills as u32).filter(|&z| !taken[z as usize]);
    let mut used = vec![false; num_skills];
    let mut out = Vec::with_capacity(tasks.len());
    for (task, &source) in tasks.iter().zip(&best) {
        let skill = if used[source as usize] {
            match free.next() {
                Some(z) => z,
                None => {
                    bail!("{} tasks need {} distinct skills; the policy has {num_skills}", tasks.len(), tasks.len())
                }
            }
        } else {
            source
        };
        used[skill as usize] = true;
        out.push(SkillAssignment { task: task.clone(), skill, source });
    }
    Ok(out)
}

/// Applies the clones of an assignment to every network that takes the skill: the policy, the
/// Q's and their targets, V and its target (CLAD-pytorch `algos/diayn_herf.py` copies the
/// column in the policy, Q and V, not in the target V; leaving ours uncloned changed nothing
/// measurable, docs/evidence/herf_clad).
pub fn clone_skills(nets: &mut SacNets, assignment: &[SkillAssignment]) {
    for a in assignment.iter().filter(|a| a.skill != a.source) {
        let (from, to) = (a.source as usize, a.skill as usize);
        nets.policy.net.copy_skill_column(&mut nets.policy_params, from, to);
        for q in nets.q_params.iter_mut().chain(&mut nets.q_target_params) {
            nets.q.copy_skill_column(q, from, to);
        }
        for v in [&mut nets.v_params, &mut nets.v_target_params].into_iter().filter(|v| !v.is_empty()) {
            nets.v.copy_skill_column(v, from, to);
        }
    }
}

/// The config a run claimed in `dir` trains: a fine-tuning one without its assignment (a new
/// run, or one that died while scoring its skills) gets it (`resolve`), written to its
/// config.toml; any other is returned as it is.
pub fn assigned_in(dir: &Path, config: Config) -> Result<Config> {
    if config.mode.fine_tuning().is_none_or(|settings| !settings.assignment.is_empty()) {
        return Ok(config);
    }
    let resolved = resolve(&config, Some(dir))?;
    crate::run_dir::write_config(dir, &resolved)?;
    Ok(resolved)
}

/// A fine-tuning config with its assignment filled in: every skill of `finetune.policy` scored
/// on the mode's tasks (`finetune.paths_per_skill` deterministic episodes each). The scores go to
/// `DIR/skill_scores.json` when `dir` is given, with `fresh`: each task's selected skill
/// validated again before any update. A config with an assignment is returned as is;
/// without `finetune.policy` (a random initialisation) task k gets skill k.
pub fn resolve(config: &Config, dir: Option<&Path>) -> Result<Config> {
    let Some((fine_tuning, settings)) = config.mode.rules().fine_tuning() else { return Ok(config.clone()) };
    if !settings.assignment.is_empty() {
        return Ok(config.clone());
    }
    let names = match fine_tuning {
        FineTuning::HerfTasks => common::sim::tasks::HERF_TASKS.iter().map(|t| t.name.to_string()).collect(),
        FineTuning::OneTask => vec![config.task.clone()],
    };
    let Some(path) = settings.policy.as_deref() else {
        // A randomly initialised policy has no skills to score: task k trains skill k.
        if names.len() > config.num_skills() {
            bail!("{} tasks need {} distinct skills; the policy has {}", names.len(), names.len(), config.num_skills());
        }
        let assignment =
            (0..names.len() as u32).zip(names).map(|(z, task)| SkillAssignment { task, skill: z, source: z }).collect();
        return Ok(with_assignment(config, assignment));
    };
    // The loaded agent's own critic picks its deterministic actions.
    let agent = crate::stored::load_agent(path, config)?;
    let critic = Some(common::nets::policy::Critic { net: &agent.q, params: &agent.q_params });
    let tasks: Vec<Task> = names.iter().map(|n| Task::from_name(n, config.env.kind)).collect::<Result<_, _>>()?;
    let skills: Vec<u32> = (0..config.num_skills() as u32).collect();
    let episodes = settings.paths_per_skill;
    let spec = EvalSpec { skills: &skills, tasks: &tasks, discs: &[], episodes, record: false, critic };
    let seed = common::seeds::skill_scoring(config.seed);
    let r = evaluate(config, &agent.policy, &agent.policy_params, &spec, seed)?;
    let assignment = assign(&names, &r.task_return, config.num_skills())?;
    if let Some(dir) = dir {
        let sources: Vec<u32> = assignment.iter().map(|a| a.source).collect();
        let spec = EvalSpec { skills: &sources, episodes: config.train.eval_episodes, ..spec };
        let fresh =
            evaluate(config, &agent.policy, &agent.policy_params, &spec, common::seeds::validation(config.seed, 0))?;
        let doc = json!({
            "tasks": names,
            "scores": r.task_return,
            "assignment": assignment,
            "fresh": fresh_returns(&fresh.task_return),
        });
        write_atomic(&dir.join("skill_scores.json"), serde_json::to_string_pretty(&doc)?.as_bytes())?;
    }
    Ok(with_assignment(config, assignment))
}

/// A fine-tuning `config` with `assignment` filled in.
fn with_assignment(config: &Config, assignment: Vec<SkillAssignment>) -> Config {
    let mut resolved = config.clone();
    if let Some(settings) = resolved.mode.rules_mut().fine_tuning_mut() {
        settings.assignment = assignment;
    }
    resolved
}

/// Each task's return on its own selected skill, from an evaluation of the selected skills
/// (`[task][k]`, task k's skill k-th): the reference before any update. The scores a skill is
/// selected by are a maximum over skills of few episodes, so they read high where returns are
/// noisy; these are fresh episodes (validation's count and seed, epoch 0) of the same skills.
fn fresh_returns(task_return: &[Vec<f64>]) -> Vec<f64> {
    task_return.iter().enumerate().map(|(k, row)| row[k]).collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    /// `fresh` in skill_scores.json is what validating the HERF network (loaded, skills cloned)
    /// would give before its first update, number for number.
    #[test]
    fn fresh_returns_are_the_herf_networks_validation_before_any_update() {
        let diayn = "mode = \"diayn\"\n[env]\nkind = \"half_cheetah\"\n[sac]\nhidden = [8]\n[diayn]\nnum_skills = 26\n\
                     disc_hidden = [5]\n[train]\neval_max_steps = 30\neval_episodes = 2\n";
        let dir = std::env::temp_dir().join(format!("finetune-fresh-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let agent = crate::agent::Learner::new(&Config::parse(diayn, "t", &[]).unwrap()).unwrap();
        crate::checkpoint::save(&agent, &dir.join("a.ckpt")).unwrap();
        let herf = diayn.replace("mode = \"diayn\"", "mode = \"herf\"")
            + &format!("[finetune]\npolicy = {:?}\n", dir.join("a.ckpt").to_str().unwrap());
        let resolved = resolve(&Config::parse(&herf, "t", &[]).unwrap(), Some(&dir)).unwrap();
        let assignment = &resolved.mode.fine_tuning().unwrap().assignment;
        assert!(assignment.iter().any(|a| a.skill != a.source), "some skills are cloned");

        let doc: Value =
            serde_json::from_str(&std::fs::read_to_string(dir.join("skill_scores.json")).unwrap()).unwrap();
        let learner = crate::agent::Learner::new(&resolved).unwrap();
        let skills = common::plan::Plan::new(&resolved).unwrap().skills;
        let m = learner.validate(&skills, common::seeds::validation(resolved.seed, 0)).unwrap();
        let validated: Vec<Value> =
            common::sim::tasks::HERF_TASKS.iter().map(|t| m[&common::metrics::eval_herf(t.name)].clone()).collect();
        assert_eq!(doc["fresh"].as_array().unwrap(), &validated);
        std::fs::remove_dir_all(&dir).unwrap();
    }

    fn names(n: usize) -> Vec<String> {
        (0..n).map(|i| format!("t{i}")).collect()
    }

    #[test]
    fn best_skill_is_the_argmax_and_ties_take_the_lower_skill() {
        let scores = vec![vec![1.0, 5.0, 3.0], vec![-2.0, -3.0, -1.0], vec![4.0, 4.0, 0.0]];
        assert_eq!(best_skills(&scores), [1, 2, 0]);
    }

    #[test]
    fn shared_best_skills_are_cloned_into_unused_ones() {
        // Skill 2 is best for tasks 0, 1 and 3; skill 0 for task 2; skills 1, 3, 4 are free.
        let scores = vec![
            vec![0.0, 1.0, 9.0, 0.0, 0.0],
            vec![0.0, 1.0, 8.0, 0.0, 0.0],
            vec![7.0, 1.0, 2.0, 0.0, 0.0],
            vec![0.0, 1.0, 3.0, 0.0, 0.0],
        ];
        let a = assign(&names(4), &scores, 5).unwrap();
        let pairs: Vec<(u32, u32)> = a.iter().map(|a| (a.skill, a.source)).collect();
        assert_eq!(pairs, [(2, 2), (1, 2), (0, 0), (3, 2)]);
        assert_eq!(a[1].task, "t1");
        let err = assign(&names(4), &scores, 3).unwrap_err().to_string();
        assert_eq!(err, "4 tasks need 4 distinct skills; the policy has 3");
    }

    #[test]
    fn a_cloned_skill_acts_and_is_valued_exactly_like_its_source() {
        use common::config::{SacConfig, SacForm};
        use common::nets::nn::{Cache, Input};
        use rand::SeedableRng;
        for form in [SacForm::V1, SacForm::V2] {
            let cfg = SacConfig { hidden: vec![8], components: 2, q_nets: 2, form, ..SacConfig::default() };
            let mut nets = SacNets::new(&cfg, 3, 2, 4, &mut rand_chacha::ChaCha8Rng::seed_from_u64(1));
            let assignment = [SkillAssignment { task: "t".into(), skill: 3, source: 1 }];
            let obs = [0.2f32, -0.4, 0.9];
            let act = |nets: &SacNets, z: u16| {
                let mut out = vec![0.0; 2];
                let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(0);
                nets.policy.act(&nets.policy_params, &obs, &[z], true, &mut rng, &mut Default::default(), &mut out);
                out
            };
            let value = |net: &common::nets::nn::Mlp, params: &[f32], dense: &[f32], z: u16| {
                let mut c = Cache::default();
                let skills = [z];
                net.forward(
                    params,
                    Input { dense: faer::MatRef::from_column_major_slice(dense, dense.len(), 1), skills: &skills },
                    &mut c,
                );
                c.output()[0]
            };
            // Every net that takes the skill: (net, params, its dense input).
            let critics = |n: &SacNets| -> Vec<(common::nets::nn::Mlp, Vec<f32>, Vec<f32>)> {
                let sa = [0.2f32, -0.4, 0.9, 0.5, -0.1].to_vec();
                let qs = n.q_params.iter().chain(&n.q_target_params).map(|p| (n.q.clone(), p.clone(), sa.clone()));
                let vs = [&n.v_params, &n.v_target_params].into_iter().filter(|p| !p.is_empty());
                qs.chain(vs.map(|p| (n.v.clone(), p.clone(), obs.to_vec()))).collect()
            };
            assert_eq!(critics(&nets).len(), 4, "two Q's and their targets (v2), or two Q's, V and V target (v1)");
            assert_ne!(act(&nets, 3), act(&nets, 1));
            let before = nets.clone();
            clone_skills(&mut nets, &assignment);
            assert_eq!(act(&nets, 3), act(&nets, 1));
            assert_eq!(act(&nets, 0), act(&before, 0));
            for ((net, p, x), (_, p0, _)) in critics(&nets).iter().zip(critics(&before)) {
                assert_eq!(value(net, p, x, 3), value(net, p, x, 1));
                assert_eq!(value(net, p, x, 2), value(net, &p0, x, 2));
                let changed = p.iter().zip(&p0).filter(|(a, b)| a != b).count();
                assert!(changed > 0 && changed <= 8, "only skill 3's column of 8 weights changes: {changed}");
            }
        }
    }
}
