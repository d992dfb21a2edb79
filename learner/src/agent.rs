//! The learner's state for one run: SAC, the discriminator (mode `diayn`), the replay buffer and
//! counters, and the one-update-per-env-step rule.

use common::config::{Config, Mode};
use common::env::{act_dim, obs_dim};
use common::wire::Transition;
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;

use crate::diayn::{DiscStats, Discriminator};
use crate::replay::{Batch, ReplayBuffer};
use crate::sac::{Sac, SacLosses, SacNets, SacOptimizers};

/// Separate random streams, all derived from the config's seed.
pub mod streams {
    pub const INIT: u64 = 1;
    pub const REPLAY: u64 = 2;
    pub const POLICY_UPDATE: u64 = 3;
    pub const ACTOR: u64 = 4;
    pub const ENV: u64 = 5;
    pub const EVAL: u64 = 6;
}

pub fn stream_rng(seed: u64, stream: u64) -> ChaCha8Rng {
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    rng.set_stream(stream);
    rng
}

#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct UpdateStats {
    pub sac: SacLosses,
    pub disc: Option<DiscStats>,
}

#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
pub struct Counters {
    pub env_steps: u64,
    pub updates: u64,
    pub epochs: u64,
}

pub struct Learner {
    pub config: Config,
    pub sac: Sac,
    pub disc: Option<Discriminator>,
    pub replay: ReplayBuffer,
    pub counters: Counters,
    batch: Batch,
    replay_rng: ChaCha8Rng,
    pool: Option<rayon::ThreadPool>,
}

impl Learner {
    /// Fresh networks, seeded from the config (mode `retrain` loads its frozen discriminator).
    pub fn new(config: &Config) -> anyhow::Result<Self> {
        let (o, a) = (obs_dim(&config.env), act_dim(config.env.kind));
        let mut rng = stream_rng(config.seed, streams::INIT);
        let nets = SacNets::new(&config.sac, o, a, config.num_skills(), &mut rng);
        let opt = SacOptimizers::new(&nets, config.sac.lr);
        let disc = match config.mode {
            Mode::Sac => None,
            Mode::Diayn => {
                Some(Discriminator::new(o, config.diayn.num_skills, &config.diayn.disc_hidden, config.sac.lr, &mut rng))
            }
            Mode::Retrain => {
                let path = config.retrain.discriminator.as_deref().expect("validated config");
                Some(crate::checkpoint::load_discriminator(path, config)?)
            }
        };
        Ok(Self::from_parts(config, nets, opt, disc, Counters::default()))
    }

    pub fn from_parts(
        config: &Config,
        nets: SacNets,
        opt: SacOptimizers,
        disc: Option<Discriminator>,
        counters: Counters,
    ) -> Self {
        let (o, a) = (obs_dim(&config.env), act_dim(config.env.kind));
        // Streams continue where a resumed run left off: reseed with the update count.
        let replay_rng = stream_rng(config.seed ^ counters.updates, streams::REPLAY);
        let sac = Sac::new(&config.sac, nets, opt, config.seed ^ counters.updates ^ (streams::POLICY_UPDATE << 32));
        let pool = (config.train.threads > 1)
            .then(|| rayon::ThreadPoolBuilder::new().num_threads(config.train.threads).build().expect("thread pool"));
        Learner {
            config: config.clone(),
            sac,
            disc,
            replay: ReplayBuffer::new(o, a, config.sac.replay_capacity),
            counters,
            batch: Batch::default(),
            replay_rng,
            pool,
        }
    }

    pub fn insert(&mut self, t: &Transition) {
        self.replay.insert(t);
        self.counters.env_steps += 1;
    }

    /// Gradient steps start once the buffer holds `min_replay` transitions.
    pub fn ready(&self) -> bool {
        self.replay.len() >= self.config.sac.min_replay
    }

    /// One gradient step of every network on one minibatch.
    pub fn update(&mut self) -> UpdateStats {
        self.replay.sample(self.config.sac.batch_size, &mut self.replay_rng, &mut self.batch);
        let batch = &self.batch;
        let pool = self.pool.as_ref();
        let mut disc_stats = None;
        // Mode retrain scores with a frozen discriminator; DIAYN scores, then trains it.
        let frozen = (self.config.mode == Mode::Retrain).then(|| self.config.retrain.log_q_min());
        let sac = match self.disc.as_mut() {
            Some(disc) => {
                let stats = &mut disc_stats;
                self.sac.update(
                    batch,
                    move || {
                        let (rewards, s) = match frozen {
                            Some(log_q_min) => disc.score_frozen(&batch.obs, &batch.skills, log_q_min),
                            None => disc.update(&batch.obs, &batch.skills),
                        };
                        *stats = Some(s);
                        rewards
                    },
                    pool,
                )
            }
            None => self.sac.update(batch, || &batch.rewards, pool),
        };
        self.counters.updates += 1;
        UpdateStats { sac, disc: disc_stats }
    }
}
