//! The learner's state for one run: SAC, what makes its reward (the objective of the mode), the
//! replay buffer and counters, and the one-update-per-env-step rule.

use anyhow::Result;
use common::config::Config;
use common::ipc::wire::Transition;
use common::sim::env::{act_dim, obs_dim};
use rand_chacha::ChaCha8Rng;
use serde_json::{Map, Value, json};

use crate::eval::{EvalResult, EvalSpec, evaluate};
use crate::objective::Objective;
use crate::replay::{Batch, ReplayBuffer};
use crate::sac::{Sac, SacNets, SacOptimizers};

pub use common::seeds::{stream_rng, streams};

pub use crate::objective::UpdateStats;
pub use crate::stored::Counters;

pub struct Learner {
    pub(crate) config: Config,
    pub sac: Sac,
    /// What the mode adds to SAC (`objective::build`).
    pub(crate) objective: Box<dyn Objective>,
    pub(crate) replay: ReplayBuffer,
    pub(crate) counters: Counters,
    batch: Batch,
    replay_rng: ChaCha8Rng,
    pool: Option<rayon::ThreadPool>,
}

impl Learner {
    /// Fresh networks, seeded from the config; what the mode builds on is loaded from its
    /// checkpoints (frozen discriminators, a teacher, a pre-trained policy: `objective::build`).
    pub fn new(config: &Config) -> anyhow::Result<Self> {
        let (o, a) = (obs_dim(&config.env), act_dim(config.env.kind));
        let mut rng = stream_rng(config.seed, streams::INIT);
        let mut nets = SacNets::new(&config.sac, o, a, config.num_skills(), &mut rng);
        let objective = crate::objective::build(config, &mut nets, &mut rng)?;
        let opt = SacOptimizers::new(&nets, &config.sac);
        Ok(Self::from_parts(config, nets, opt, objective, Counters::default()))
    }

    pub fn from_parts(
        config: &Config,
        nets: SacNets,
        opt: SacOptimizers,
        objective: Box<dyn Objective>,
        counters: Counters,
    ) -> Self {
        let (o, a) = (obs_dim(&config.env), act_dim(config.env.kind));
        // Streams continue where a resumed run left off: reseed with the update count.
        let replay_rng = common::seeds::replay(config.seed, counters.updates);
        let mut sac = Sac::new(&config.sac, nets, opt, common::seeds::sac_update(config.seed, counters.updates));
        sac.updates = counters.updates;
        common::nets::nn::flush_denormals();
        let pool = (config.train.threads > 1).then(|| {
            rayon::ThreadPoolBuilder::new()
                .num_threads(config.train.threads)
                .start_handler(|_| common::nets::nn::flush_denormals())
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

    /// Gradient steps start once the buffer holds the mode's warm-up (`sac.min_replay`; mode
    /// `distill`: `distill.samples_per_skill` per skill) and a batch.
    pub fn ready(&self) -> bool {
        self.replay.len() >= self.objective.warm_up(&self.config).max(self.config.sac.batch_size)
    }

    /// Called after each completed epoch: moves a curriculum to its next stage when due.
    pub fn end_epoch(&mut self) -> Option<usize> {
        self.objective.end_epoch(self.counters.epochs as usize)
    }

    /// One gradient step of every network on one minibatch.
    pub fn update(&mut self) -> UpdateStats {
        self.replay.sample(self.config.sac.batch_size, &mut self.replay_rng, &mut self.batch);
        let stats = self.objective.update(&mut self.sac, &self.batch, self.pool.as_ref());
        self.counters.updates += 1;
        stats
    }

    /// Deterministic validation of the current policy, with the mode's scores as `eval/*` fields;
    /// `eval/return` is the headline: the pseudo-reward on the discriminator that shapes the reward
    /// (diayn, retrain, curriculum; distill: the teacher's), else the task return.
    pub(crate) fn validate(&self, skills: &[u32], seed: u64) -> Result<Map<String, Value>> {
        let learner = self;
        let config = &learner.config;
        let objective = &learner.objective;
        let tasks = objective.validation_tasks(config)?;
        let discs = objective.discriminators();
        let nets = &learner.sac.nets;
        let critic = Some(common::nets::policy::Critic { net: &nets.q, params: &nets.q_params });
        let spec = EvalSpec {
            skills,
            tasks: &tasks,
            discs: &discs,
            episodes: config.train.eval_episodes,
            record: false,
            critic,
        };
        let r = evaluate(config, &nets.policy, &nets.policy_params, &spec, seed)?;
        let mut m = Map::new();
        let headline = objective.headline(&r);
        m.insert(common::metrics::EVAL_RETURN.into(), json!(EvalResult::mean(&headline)));
        m.insert(common::metrics::EVAL_ENV_RETURN_PER_SKILL.into(), json!(r.env_return));
        m.insert(common::metrics::EVAL_TASK_RETURN_PER_SKILL.into(), json!(r.task_return[0]));
        if let Some(acc) = r.disc_accuracy.first() {
            m.insert(common::metrics::EVAL_DISC_RETURN_PER_SKILL.into(), json!(r.disc_return[0]));
            m.insert(
                common::metrics::EVAL_DISC_RETURN_UNCLAMPED.into(),
                json!(EvalResult::mean(&r.disc_return_unclamped[0])),
            );
            m.insert(common::metrics::EVAL_DISC_ACCURACY.into(), json!(acc));
        }
        objective.validation_metrics(&r, &mut m);
        Ok(m)
    }
}
