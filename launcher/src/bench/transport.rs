//! `launcher bench-transport`: the run's own iceoryx2 services, measured in one process (publisher
//! and subscriber on two threads, as an actor and the learner would use them): transitions/s,
//! one-way latency, and the time to broadcast the policy weights and receive them.
//! `launcher bench-actor`: env steps/s of the actor loop with batched policy inference next to
//! the raw env with random actions.

use std::sync::Arc;
use std::sync::atomic::{AtomicBool, Ordering};
use std::time::{Duration, Instant};

use actor::worker::ActorLoop;
use anyhow::{Result, anyhow};
use common::config::Config;
use common::ipc::policy_lag::Schedule;
use common::ipc::transport::{ActorPorts, LearnerPorts};
use common::ipc::wire::{SentTransition, Transition};
use common::sim::env::Env;
use rand::SeedableRng;

pub struct TransportResult {
    transitions_per_s: f64,
    latency_p50_us: f64,
    latency_p99_us: f64,
    broadcast_ms: f64,
}

pub fn bench_transport(seconds: f64, num_weights: usize) -> Result<TransportResult> {
    common::ipc::transport::remove_stale_resources();
    let ns = format!("bench-{}", std::process::id());
    let schedule = Schedule { actors: 1, envs: 1, lag: 0, every: 1 };
    let learner = LearnerPorts::open(&ns, num_weights, &schedule)?;
    let base = Instant::now();
    let done = Arc::new(AtomicBool::new(false));
    let (ns2, done2) = (ns.clone(), done.clone());
    let sender = std::thread::spawn(move || -> Result<u64, common::ipc::transport::TransportError> {
        let ports = ActorPorts::open(&ns2, 0, &schedule)?;
        let mut t = SentTransition { local_batch: 0, index: 0, _pad: 0, t: Transition::default() };
        let mut sent = 0u64;
        while !done2.load(Ordering::Relaxed) {
            t.t.episode_id = base.elapsed().as_nanos() as u64; // send time, for the latency
            (t.t.step, t.local_batch) = (sent as u32, sent);
            ports.send(&t)?;
            sent += 1;
        }
        Ok(sent)
    });
    // Warm up, then count what arrives for `seconds`.
    let mut latencies = Vec::new();
    let mut received = 0u64;
    let warm = Instant::now() + Duration::from_millis(300);
    let mut start = None;
    let end_at = warm + Duration::from_secs_f64(seconds);
    while Instant::now() < end_at {
        match learner.receive(0)? {
            Some(SentTransition { t, .. }) => {
                if Instant::now() >= warm {
                    start.get_or_insert_with(Instant::now);
                    received += 1;
                    if received.is_multiple_of(64) {
                        latencies.push((base.elapsed().as_nanos() as u64).saturating_sub(t.episode_id));
                    }
                }
            }
            None => std::hint::spin_loop(),
        }
    }
    let elapsed = start.map_or(1.0, |s| s.elapsed().as_secs_f64());
    done.store(true, Ordering::Relaxed);
    // Drain so the sender's last send can complete.
    let drain_until = Instant::now() + Duration::from_millis(200);
    while Instant::now() < drain_until {
        let _ = learner.receive(0);
    }
    sender.join().map_err(|_| anyhow!("sender thread panicked"))??;

    // Weight broadcast: publish, and a subscriber copies the version into its buffer.
    let actor = ActorPorts::open(&ns, 0, &schedule)?;
    let params: Vec<f32> = (0..num_weights).map(|i| i as f32).collect();
    let mut copy = Vec::new();
    let rounds = 200;
    learner.publish_weights(&params, 0, 0)?;
    learner.update_connections();
    let t0 = Instant::now();
    for v in 1..=rounds {
        learner.publish_weights(&params, v, v)?;
        let mut got = None;
        while got != Some(v) {
            actor.weights(|h, p| {
                copy.clear();
                copy.extend_from_slice(p);
                got = Some(h.taken);
            })?;
        }
    }
    let broadcast_ms = t0.elapsed().as_secs_f64() * 1e3 / rounds as f64;
    assert_eq!(copy, params);
    latencies.sort_unstable();
    let pct = |p: f64| {
        latencies
            .get(((latencies.len() as f64 * p) as usize).min(latencies.len().saturating_sub(1)))
            .copied()
            .unwrap_or(0) as f64
            / 1e3
    };
    Ok(TransportResult {
        transitions_per_s: received as f64 / elapsed,
        latency_p50_us: pct(0.5),
        latency_p99_us: pct(0.99),
        broadcast_ms,
    })
}

/// (actor-loop env steps/s with inference, raw env steps/s), both over `envs` envs. The raw loop
/// replays the actor loop's own actions from the same initial states, so both simulate exactly the
/// same trajectories (MuJoCo's cost depends on the states: contacts) and differ only by the policy.
pub fn bench_actor(config: &Config, envs: usize, steps: usize) -> Result<(f64, f64)> {
    let mut config = config.clone();
    config.train.envs_per_actor = envs;
    let seed = 1;
    let mut actor = ActorLoop::new(&config, 0, seed)?;
    let mut params = vec![0.0; actor.policy().num_params()];
    actor.policy().net.init(&mut params, &mut rand_chacha::ChaCha8Rng::seed_from_u64(0));
    let a_dim = actor.policy().act_dim();
    let rounds = steps.div_ceil(envs);
    let mut actions = Vec::with_capacity(rounds * envs * a_dim);
    let t = Instant::now();
    for _ in 0..rounds {
        actor.step(&params, 0, |t| actions.extend(t.action[..a_dim].iter().map(|&v| v as f64)))?;
    }
    let with_inference = (rounds * envs) as f64 / t.elapsed().as_secs_f64();

    let mut raw = (0..envs).map(|_| Env::new(&config.env)).collect::<Result<Vec<_>, _>>()?;
    let mut obs = vec![0.0; raw[0].obs_dim()];
    for (i, env) in raw.iter_mut().enumerate() {
        env.seed(common::seeds::env_reset(seed, i));
        env.reset(&mut obs);
    }
    let t = Instant::now();
    for (k, action) in actions.chunks_exact(a_dim).enumerate() {
        let env = &mut raw[k % envs];
        let s = env.step(action, &mut obs)?;
        if s.terminated || s.truncated {
            env.reset(&mut obs);
        }
    }
    Ok((with_inference, (rounds * envs) as f64 / t.elapsed().as_secs_f64()))
}

/// `launcher bench-transport`: iceoryx2 transitions/s and latency, and the time to broadcast the
/// policy weights.
#[derive(clap::Args)]
pub struct BenchTransportArgs {
    #[arg(long, default_value_t = 3.0)]
    seconds: f64,
}

impl BenchTransportArgs {
    pub fn run(self) -> Result<()> {
        let policy = learner::bench::diayn_config(1, 1).policy_shape();
        let r = bench_transport(self.seconds, policy.num_params())?;
        common::out!(
            "transitions_per_s={:.0} latency_p50_us={:.1} latency_p99_us={:.1} broadcast_{}_floats_ms={:.3}",
            r.transitions_per_s,
            r.latency_p50_us,
            r.latency_p99_us,
            policy.num_params(),
            r.broadcast_ms
        )?;
        Ok(())
    }
}

/// `launcher bench-actor`: actor-loop env steps/s with batched policy inference vs the raw env,
/// half_cheetah DIAYN shapes.
#[derive(clap::Args)]
pub struct BenchActorArgs {
    #[arg(long, default_value_t = 20_000, value_parser = crate::args::count::<1, 100_000_000>)]
    steps: usize,
    /// Envs per actor to measure, e.g. --envs 64,256.
    #[arg(long, value_delimiter = ',', default_value = "1,4,16,64", value_parser = crate::args::count::<1, 4096>)]
    envs: Vec<usize>,
}

impl BenchActorArgs {
    pub fn run(self) -> Result<()> {
        crate::args::distinct("--envs", &self.envs)?;
        let config = learner::bench::diayn_config(1, 1);
        for envs in self.envs {
            // Best of 3 alternating measurements each: the machine is shared and noisy.
            let (mut with, mut raw) = (0.0f64, 0.0f64);
            for _ in 0..3 {
                let (w, r) = bench_actor(&config, envs, self.steps)?;
                (with, raw) = (with.max(w), raw.max(r));
            }
            common::out!(
                "envs_per_actor={envs} actor_steps_per_s={with:.0} raw_env_steps_per_s={raw:.0} ratio={:.2}",
                with / raw
            )?;
        }
        Ok(())
    }
}
