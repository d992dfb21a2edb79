//! Mode `distill` (thesis Algorithm 4): the frozen DIAYN policy generates data, student
//! discriminators of the configured widths learn its skills from the replay buffer — on the
//! executed skill (hard labels, the thesis) or on the teacher's probabilities (soft labels). The
//! first update waits for `distill.samples_per_skill` samples per skill; then one student step
//! per new transition, as every other mode.

use std::path::Path;

use anyhow::Result;
use common::checkpoint::Checkpoint;
use common::config::{Config, DistillConfig, Labels};
use common::nets::nn::Cache;
use common::sim::env::EnvSpec;
use rand::Rng;
use serde_json::{Map, Value, json};

use crate::discriminator::Discriminator;
use crate::eval::EvalResult;
use crate::objective::UpdateStats;
use crate::replay::Batch;
use crate::sac::{Sac, SacNets};
use crate::stored::Counters;
use crate::stored::{load_adam, push_adam};

use super::Objective;

pub struct Distillation {
    teacher: Discriminator,
    students: Vec<Discriminator>,
    labels: Labels,
    /// `distill.samples_per_skill`.
    samples_per_skill: usize,
    cache: Cache,
    teacher_probs: Vec<f32>,
}

impl Distillation {
    /// The teacher's discriminator, and its policy and critics into `nets` (the policy generates
    /// the data; its critic picks the deterministic validation actions); fresh students.
    pub fn new(config: &Config, d: &DistillConfig, nets: &mut SacNets, rng: &mut impl Rng) -> Result<Self> {
        let Some(path) = d.teacher.as_deref() else { anyhow::bail!("mode distill needs distill.teacher") };
        // Read once: the discriminator, the policy and its critics come from the same file.
        let c = common::checkpoint::Checkpoint::read(path)?;
        let teacher = crate::stored::checked_discriminator(&c, path, config)?;
        let (o, s) = (teacher.net.dense_in, teacher.num_skills());
        let students =
            d.widths.iter().map(|&w| Discriminator::new(o, s, &vec![w; d.depth], config.sac.lr, rng)).collect();
        nets.policy_params = crate::stored::policy_of(&c, path, config)?;
        crate::stored::critics_of(&c, path, config, nets)?;
        let (labels, samples_per_skill) = (d.labels, d.samples_per_skill);
        Ok(Distillation {
            teacher,
            students,
            labels,
            samples_per_skill,
            cache: Cache::default(),
            teacher_probs: Vec::new(),
        })
    }

    /// The students' widths, in config order (file names and metric names use them).
    pub fn widths(&self) -> Vec<usize> {
        self.students.iter().map(|s| s.net.hidden[0]).collect()
    }
}

impl Objective for Distillation {
    /// One step of every student on the batch's observations and executed skills; no SAC step.
    fn update(&mut self, _: &mut Sac, batch: &Batch, _: Option<&rayon::ThreadPool>) -> UpdateStats {
        self.teacher.log_probabilities(&batch.obs, &mut self.cache, &mut self.teacher_probs);
        self.teacher_probs.iter_mut().for_each(|p| *p = p.exp());
        let soft = self.labels == Labels::Soft;
        let mut stats = UpdateStats::default();
        for s in &mut self.students {
            let width = s.net.hidden[0];
            stats = stats.and(s.distill_step(&batch.obs, &batch.skills, &self.teacher_probs, soft).named(width));
        }
        stats
    }

    /// `distill.samples_per_skill` for every skill.
    fn warm_up(&self, config: &Config) -> usize {
        self.samples_per_skill * config.diayn.num_skills
    }

    fn save(&self, c: &mut Checkpoint, adam: &mut Map<String, Value>) {
        for (w, s) in self.widths().into_iter().zip(&self.students) {
            c.push(format!("student_w{w}"), &s.params);
            adam.insert(format!("student_w{w}"), push_adam(c, &format!("student_w{w}"), &s.adam));
        }
    }

    fn restore(&mut self, c: &Checkpoint, path: &Path, _: &Counters) -> Result<()> {
        for (w, s) in self.widths().into_iter().zip(&mut self.students) {
            s.params = c.tensor_of_len(path, &format!("student_w{w}"), s.net.num_params())?;
            s.adam = load_adam(c, path, &format!("student_w{w}"), s.net.num_params())?;
        }
        Ok(())
    }

    /// Each student on its own, for the later stages.
    fn save_files(&self, dir: &Path, env: &EnvSpec) -> Result<()> {
        for (w, s) in self.widths().into_iter().zip(&self.students) {
            crate::stored::save_discriminator(s, env, &dir.join(student_file(w)))?;
        }
        Ok(())
    }

    /// The teacher (the headline: the policy's own skills), then every student.
    fn discriminators(&self) -> Vec<&Discriminator> {
        std::iter::once(&self.teacher).chain(&self.students).collect()
    }

    fn validation_metrics(&self, r: &EvalResult, m: &mut Map<String, Value>) {
        use common::metrics::eval_student;
        for (k, w) in self.widths().into_iter().enumerate() {
            m.insert(eval_student(w, "return"), json!(EvalResult::mean(&r.disc_return[k + 1])));
            m.insert(eval_student(w, "accuracy"), json!(r.disc_accuracy[k + 1]));
            m.insert(eval_student(w, "agreement"), json!(r.disc_agreement[k + 1]));
        }
    }
}

/// The file a distill run writes for the student of width `w`.
pub fn student_file(w: usize) -> String {
    format!("student_w{w}.ckpt")
}
