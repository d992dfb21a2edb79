//! The learner's state for one run: SAC, what makes its reward (the objective of the mode), the
//! replay buffer and counters, and the one-update-per-env-step rule.

use common::config::{Config, Mode};
use common::env::{act_dim, obs_dim};
use common::wire::Transition;
use rand_chacha::ChaCha8Rng;

use crate::curriculum::Curriculum;
use crate::diayn::{DiscStats, Discriminator, StudentStats};
use crate::distill::Distillation;
use crate::replay::{Batch, ReplayBuffer};
use crate::sac::{Sac, SacLosses, SacNets, SacOptimizers};

pub use common::seeds::{stream_rng, streams};

#[derive(Clone, Debug, Default, PartialEq)]
pub struct UpdateStats {
    pub sac: SacLosses,
    pub disc: Option<DiscStats>,
    /// Mode `distill`: one entry per student.
    pub students: Vec<StudentStats>,
}

/// Where the reward of each minibatch comes from, per mode.
pub enum Objective {
    /// The transitions' task reward (modes `sac`, `finetune`, `herf`).
    Task,
    /// DIAYN: the discriminator scores the batch, then trains on it.
    Diayn(Discriminator),
    /// Frozen discriminators (modes `retrain` and `curriculum`), log q clamped.
    Frozen(Curriculum),
    /// No SAC step: the students learn the teacher (mode `distill`).
    Distill(Distillation),
}

impl Objective {
    /// The discriminator that scores skills now (DIAYN's, the current stage, the teacher).
    pub fn discriminator(&self) -> Option<&Discriminator> {
        match self {
            Objective::Task => None,
            Objective::Diayn(d) => Some(d),
            Objective::Frozen(c) => Some(&c.stages[c.current]),
            Objective::Distill(d) => Some(&d.teacher),
        }
    }
}

pub use crate::stored::Counters;

pub struct Learner {
    pub config: Config,
    pub sac: Sac,
    pub objective: Objective,
    pub replay: ReplayBuffer,
    pub counters: Counters,
    batch: Batch,
    replay_rng: ChaCha8Rng,
    pool: Option<rayon::ThreadPool>,
}

impl Learner {
    /// Fresh networks, seeded from the config; what the mode builds on is loaded from its
    /// checkpoints (frozen discriminators, a teacher, a pre-trained policy).
    pub fn new(config: &Config) -> anyhow::Result<Self> {
        let (o, a) = (obs_dim(&config.env), act_dim(config.env.kind));
        let mut rng = stream_rng(config.seed, streams::INIT);
        let mut nets = SacNets::new(&config.sac, o, a, config.num_skills(), &mut rng);
        let objective = match config.mode {
            Mode::Sac | Mode::Finetune | Mode::Herf => Objective::Task,
            Mode::Diayn => Objective::Diayn(Discriminator::new(
                o,
                config.diayn.num_skills,
                &config.diayn.disc_hidden,
                config.sac.lr,
                &mut rng,
            )),
            Mode::Retrain | Mode::Curriculum => Objective::Frozen(Curriculum::load(config)?),
            Mode::Distill => Objective::Distill(Distillation::new(config, &mut rng)?),
        };
        let pretrained = match config.mode {
            Mode::Distill => config.distill.teacher.as_deref(),
            Mode::Finetune | Mode::Herf => config.finetune.policy.as_deref(),
            _ => None,
        };
        if let Some(path) = pretrained {
            nets.policy_params = crate::stored::load_policy(path, config)?;
            // Distill: the teacher's critic picks its deterministic validation actions.
            if config.mode == Mode::Distill {
                crate::stored::load_critics(path, config, &mut nets)?;
            } else if config.mode.fine_tunes() && config.finetune.load_critics {
                crate::stored::load_critics(path, config, &mut nets)
                    .map_err(|e| anyhow::anyhow!("{e} (or set finetune.load_critics = false)"))?;
            }
        }
        if config.mode.fine_tunes() {
            if config.finetune.assignment.is_empty() {
                anyhow::bail!("mode {}: finetune.assignment is empty (the launcher fills it in)", config.mode.name());
            }
            crate::skills::clone_skills(&mut nets, &config.finetune.assignment);
        }
        let opt = SacOptimizers::new(&nets, &config.sac);
        Ok(Self::from_parts(config, nets, opt, objective, Counters::default()))
    }

    pub fn from_parts(
        config: &Config,
        nets: SacNets,
        opt: SacOptimizers,
        objective: Objective,
        counters: Counters,
    ) -> Self {
        let (o, a) = (obs_dim(&config.env), act_dim(config.env.kind));
        // Streams continue where a resumed run left off: reseed with the update count.
        let replay_rng = common::seeds::replay(config.seed, counters.updates);
        let mut sac = Sac::new(&config.sac, nets, opt, common::seeds::sac_update(config.seed, counters.updates));
        sac.updates = counters.updates;
        common::nn::flush_denormals();
        let pool = (config.train.threads > 1).then(|| {
            rayon::ThreadPoolBuilder::new()
                .num_threads(config.train.threads)
                .start_handler(|_| common::nn::flush_denormals())
                .build()
                .expect("thread pool")
        });
        Learner {
            config: config.clone(),
            sac,
            objective,
            replay: ReplayBuffer::new(o, a, config.sac.replay_capacity),
            counters,
            batch: Batch::default(),
            replay_rng,
            pool,
        }
    }

    /// Every random stream the updates draw from: replay sampling, SAC's two halves.
    pub fn rngs(&self) -> [ChaCha8Rng; 3] {
        let [critic, actor] = self.sac.rngs();
        [self.replay_rng.clone(), critic, actor]
    }

    pub fn set_rngs(&mut self, [replay, critic, actor]: [ChaCha8Rng; 3]) {
        self.replay_rng = replay;
        self.sac.set_rngs([critic, actor]);
    }

    pub fn insert(&mut self, t: &Transition) {
        self.replay.insert(t);
        self.counters.env_steps += 1;
    }

    /// Gradient steps start once the buffer holds `min_replay` transitions (mode `distill`:
    /// `distill.samples_per_skill` per skill).
    pub fn ready(&self) -> bool {
        let min = match self.config.mode {
            Mode::Distill => self.config.distill.samples_per_skill * self.config.diayn.num_skills,
            _ => self.config.sac.min_replay,
        };
        self.replay.len() >= min.max(self.config.sac.batch_size)
    }

    /// Called after each completed epoch: moves a curriculum to its next stage when due.
    pub fn end_epoch(&mut self) -> Option<usize> {
        match &mut self.objective {
            Objective::Frozen(c) => c.at_epoch(self.counters.epochs as usize),
            _ => None,
        }
    }

    /// One gradient step of every network on one minibatch.
    pub fn update(&mut self) -> UpdateStats {
        self.replay.sample(self.config.sac.batch_size, &mut self.replay_rng, &mut self.batch);
        let batch = &self.batch;
        let pool = self.pool.as_ref();
        let mut stats = UpdateStats::default();
        let disc_stats = &mut stats.disc;
        stats.sac = match &mut self.objective {
            Objective::Task => self.sac.update(batch, || &batch.rewards, pool),
            Objective::Diayn(disc) => self.sac.update(
                batch,
                move || {
                    let (rewards, s) = disc.update(&batch.obs, &batch.skills);
                    *disc_stats = Some(s);
                    rewards
                },
                pool,
            ),
            Objective::Frozen(c) => {
                let log_q_min = c.log_q_min;
                let disc = c.discriminator();
                self.sac.update(
                    batch,
                    move || {
                        let (rewards, s) = disc.score_frozen(&batch.obs, &batch.skills, log_q_min);
                        *disc_stats = Some(s);
                        rewards
                    },
                    pool,
                )
            }
            Objective::Distill(d) => {
                stats.students = d.update(&batch.obs, &batch.skills);
                SacLosses::default()
            }
        };
        self.counters.updates += 1;
        stats
    }
}
