//! `launcher rollout`: random-policy episodes on one env; prints env steps/s and episode returns.

use actor::rollout::{RandomPolicy, run_episodes};
use anyhow::Result;
use common::sim::env::{Env, EnvKind, EnvSpec};

#[derive(clap::Args)]
pub struct RolloutArgs {
    /// half_cheetah, ant or hopper.
    #[arg(long, default_value = "half_cheetah", value_parser = crate::args::parse_env)]
    env: EnvKind,
    #[arg(long, default_value_t = 3)]
    episodes: usize,
    #[arg(long, default_value_t = 0)]
    seed: u64,
    #[command(flatten)]
    variant: crate::args::VariantArgs,
}

impl RolloutArgs {
    pub fn run(self) -> Result<()> {
        let mut spec = EnvSpec::new(self.env);
        self.variant.apply(&mut spec);
        let mut env = Env::new(&spec)?;
        env.seed(self.seed);
        let stats = run_episodes(&mut env, &mut RandomPolicy::new(self.seed), self.episodes)?;
        for (i, e) in stats.episodes.iter().enumerate() {
            let end = if e.terminated { "terminated" } else { "time limit" };
            common::out!("episode {i}: return {:.2} over {} steps ({end})", e.ret, e.steps)?;
        }
        common::out!(
            "{}: {} env steps in {:.2} s = {:.0} env steps/s (random policy, seed {})",
            spec.kind.name(),
            stats.env_steps,
            stats.wall_s,
            stats.steps_per_s(),
            self.seed
        )?;
        Ok(())
    }
}
