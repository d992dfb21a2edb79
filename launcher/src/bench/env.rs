//! `launcher bench-env`: env steps/s of our wrapper with random actions, next to raw MuJoCo
//! (`mj_step` × frame skip on the same model, same actions) measured in the same run.

use std::time::Instant;

use anyhow::Result;
use common::sim::env::{Env, EnvKind, EnvSpec, frame_skip};
use rand::{RngExt, SeedableRng};
use rand_chacha::ChaCha8Rng;

pub struct BenchRow {
    env: &'static str,
    wrapper_steps_per_s: f64,
    raw_steps_per_s: f64,
}

impl BenchRow {
    /// How much slower the wrapper is than raw stepping, in percent.
    pub fn overhead_pct(&self) -> f64 {
        100.0 * (self.raw_steps_per_s / self.wrapper_steps_per_s - 1.0)
    }
}

/// Best of `rounds` alternating wrapper/raw measurements of `steps` env steps each. The raw loop
/// restarts from the same states at the same steps as the wrapper's resets, so both simulate exactly
/// the same trajectories (contact-rich states cost more, and the wrapper's resets avoid them).
pub fn bench(kind: EnvKind, steps: usize, rounds: usize) -> Result<BenchRow> {
    let mut env = Env::new(&EnvSpec::new(kind))?;
    let act_dim = env.act_dim();
    let mut rng = ChaCha8Rng::seed_from_u64(0);
    let actions: Vec<f64> = (0..steps * act_dim).map(|_| rng.random_range(-1.0..=1.0)).collect();
    let mut obs = vec![0.0; env.obs_dim()];
    let (mut wrapper, mut raw) = (0.0f64, 0.0f64);
    for _ in 0..rounds {
        // Episode starts: (index of the first action, qpos, qvel).
        let mut starts = Vec::new();
        env.seed(0);
        let t = Instant::now();
        env.reset(&mut obs);
        starts.push((0, env.qpos().to_vec(), env.qvel().to_vec()));
        for (i, action) in actions.chunks_exact(act_dim).enumerate() {
            let step = env.step(action, &mut obs)?;
            if step.terminated || step.truncated {
                env.reset(&mut obs);
                starts.push((i + 1, env.qpos().to_vec(), env.qvel().to_vec()));
            }
        }
        wrapper = wrapper.max(steps as f64 / t.elapsed().as_secs_f64());

        let data = env.mujoco_data_mut();
        let mut next = starts.iter().peekable();
        let t = Instant::now();
        for (i, action) in actions.chunks_exact(act_dim).enumerate() {
            if let Some((_, qpos, qvel)) = next.next_if(|s| s.0 == i) {
                data.reset();
                data.qpos_mut().copy_from_slice(qpos);
                data.qvel_mut().copy_from_slice(qvel);
                data.forward();
            }
            data.ctrl_mut().copy_from_slice(action);
            for _ in 0..frame_skip(kind) {
                data.step();
            }
        }
        raw = raw.max(steps as f64 / t.elapsed().as_secs_f64());
    }
    Ok(BenchRow { env: kind.name(), wrapper_steps_per_s: wrapper, raw_steps_per_s: raw })
}

/// `launcher bench-env`: env steps/s with random actions next to raw mj_step throughput (× the
/// frame skip) of the same model.
#[derive(clap::Args)]
pub struct BenchEnvArgs {
    /// Env steps per measurement.
    #[arg(long, default_value_t = 20_000, value_parser = crate::args::count::<1, 100_000_000>)]
    steps: usize,
    /// Alternating wrapper/raw measurements; the best of each is reported.
    #[arg(long, default_value_t = 3, value_parser = crate::args::count::<1, 1000>)]
    rounds: usize,
}

impl BenchEnvArgs {
    pub fn run(self) -> Result<()> {
        for kind in EnvKind::ALL {
            let row = bench(kind, self.steps, self.rounds)?;
            common::out!(
                "{}: env steps/s={:.0}  raw mj_step x{} steps/s={:.0}  wrapper overhead={:.1}%",
                row.env,
                frame_skip(kind),
                row.wrapper_steps_per_s,
                row.raw_steps_per_s,
                row.overhead_pct()
            )?;
        }
        Ok(())
    }
}
