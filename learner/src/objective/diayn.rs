//! Mode `diayn` (thesis Algorithm 1): the discriminator scores each minibatch — the pseudo-reward
//! log q(z|s) − log p(z) SAC learns from — then takes its own cross-entropy step on it.

use std::path::Path;

use anyhow::Result;
use common::checkpoint::Checkpoint;
use common::config::Config;
use common::sim::env::obs_dim;
use rand::Rng;
use serde_json::{Map, Value};

use crate::discriminator::Discriminator;
use crate::objective::UpdateStats;
use crate::replay::Batch;
use crate::sac::Sac;
use crate::stored::Counters;
use crate::stored::{load_adam, push_adam};

use super::Objective;

pub struct Diayn {
    disc: Discriminator,
}

impl Diayn {
    pub fn new(config: &Config, rng: &mut impl Rng) -> Self {
        let d = &config.diayn;
        Diayn { disc: Discriminator::new(obs_dim(&config.env), d.num_skills, &d.disc_hidden, config.sac.lr, rng) }
    }
}

impl Objective for Diayn {
    fn update(&mut self, sac: &mut Sac, batch: &Batch, pool: Option<&rayon::ThreadPool>) -> UpdateStats {
        let (disc, mut stats) = (&mut self.disc, None);
        let out = &mut stats;
        let losses = sac.update(
            batch,
            move || {
                let (rewards, s) = disc.update(&batch.obs, &batch.skills);
                *out = Some(s);
                rewards
            },
            pool,
        );
        UpdateStats::of(losses.named()).and(stats.iter().flat_map(|s| s.named()))
    }

    fn save(&self, c: &mut Checkpoint, adam: &mut Map<String, Value>) {
        c.push("disc", &self.disc.params);
        adam.insert("disc".into(), push_adam(c, "disc", &self.disc.adam));
    }

    fn restore(&mut self, c: &Checkpoint, path: &Path, _: &Counters) -> Result<()> {
        let n = self.disc.net.num_params();
        self.disc.params = c.tensor_of_len(path, "disc", n)?;
        self.disc.adam = load_adam(c, path, "disc", n)?;
        Ok(())
    }

    fn discriminators(&self) -> Vec<&Discriminator> {
        vec![&self.disc]
    }
}
