//! Mode `distill` (thesis Algorithm 4): the frozen DIAYN policy generates data, student
//! discriminators of the configured widths learn its skills from the replay buffer — on the
//! executed skill (hard labels, the thesis) or on the teacher's probabilities (soft labels). The
//! first update waits for `distill.samples_per_skill` samples per skill; then one student step
//! per new transition, as every other mode.

use anyhow::Result;
use common::config::{Config, Labels};
use common::nn::Cache;
use rand::Rng;

use crate::diayn::{Discriminator, StudentStats};

pub struct Distillation {
    pub teacher: Discriminator,
    pub students: Vec<Discriminator>,
    labels: Labels,
    cache: Cache,
    teacher_probs: Vec<f32>,
}

impl Distillation {
    pub fn new(config: &Config, rng: &mut impl Rng) -> Result<Self> {
        let path = config.distill.teacher.as_deref().expect("validated config");
        let teacher = crate::stored::load_discriminator(path, config)?;
        let (o, s, d) = (teacher.net.dense_in, teacher.num_skills(), &config.distill);
        let students =
            d.widths.iter().map(|&w| Discriminator::new(o, s, &vec![w; d.depth], config.sac.lr, rng)).collect();
        Ok(Distillation { teacher, students, labels: d.labels, cache: Cache::default(), teacher_probs: Vec::new() })
    }

    /// The students' widths, in config order (file names and metric names use them).
    pub fn widths(&self) -> Vec<usize> {
        self.students.iter().map(|s| s.net.hidden[0]).collect()
    }

    /// One step of every student on a batch of observations and executed skills.
    pub fn update(&mut self, obs: &[f32], skills: &[u16]) -> Vec<StudentStats> {
        self.teacher.log_probabilities(obs, &mut self.cache, &mut self.teacher_probs);
        self.teacher_probs.iter_mut().for_each(|p| *p = p.exp());
        let soft = self.labels == Labels::Soft;
        self.students.iter_mut().map(|s| s.distill_step(obs, skills, &self.teacher_probs, soft)).collect()
    }
}

/// The file a distill run writes for the student of width `w`.
pub fn student_file(w: usize) -> String {
    format!("student_w{w}.ckpt")
}
