//! The learner process of the distributed mode: takes transitions from every actor over
//! iceoryx2 (one at a time, only when its updates have caught up — the actors wait meanwhile),
//! runs the same `RunLoop` as the single-process mode and broadcasts the policy every
//! `train.weights_every` updates. Each epoch's metrics go to stdout as one JSON line.

use std::io::Write;
use std::path::Path;
use std::time::{Duration, Instant};

use anyhow::Result;
use common::config::Config;
use common::transport::LearnerPorts;

use crate::run::RunLoop;
use crate::run_dir::{CONFIG_FILE, Summary};

/// Runs until the configured number of transitions is in, or SIGINT/SIGTERM arrives.
pub fn run_learner(dir: &Path, namespace: &str, actors: u32) -> Result<Summary> {
    let config = Config::load(&dir.join(CONFIG_FILE), &[])?;
    let (mut run, _) = RunLoop::open(&config, dir)?;
    // The actors start new episodes; those in progress at the checkpoint are abandoned.
    run.abandon_open_episodes();
    let mut ports = LearnerPorts::open(namespace, run.learner.sac.nets.policy_params.len(), actors)?;
    ports.publish_weights(&run.learner.sac.nets.policy_params, 0)?;
    let mut published = 0;
    let mut last_connections = Instant::now();
    while !run.done() {
        if last_connections.elapsed() > Duration::from_millis(20) {
            ports.update_connections();
            last_connections = Instant::now();
            if !ports.wait(Duration::ZERO) {
                common::say!("learner: stop requested, finishing");
                break;
            }
        }
        let Some(t) = ports.receive()? else {
            std::thread::sleep(Duration::from_micros(100));
            continue;
        };
        let accepted = match run.accept(&t) {
            Ok(m) => m,
            Err(e) => return Err(run.fail(e)),
        };
        if run.checkpoint_due()
            && let Err(e) = run.save(None, &[])
        {
            return Err(run.fail(e));
        }
        if let Some(m) = accepted {
            // The launcher reads these lines; if it is gone (a broken pipe) the run goes on until
            // its parent-death SIGTERM stops it cleanly.
            let _ = writeln!(std::io::stdout(), "{}", serde_json::Value::Object(m));
        }
        if run.version() - published >= config.train.weights_every as u64 {
            published = run.version();
            ports.publish_weights(&run.learner.sac.nets.policy_params, published)?;
        }
    }
    run.finish(None, 0)
}
