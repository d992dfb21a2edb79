//! `actor`: for now, random-policy episodes on one env (the launcher's `rollout` does the same).
use actor::rollout::{RandomPolicy, run_episodes};
use common::env::{Env, EnvKind, EnvSpec};

fn main() {
    common::mujoco_log::install();
    let args: Vec<String> = std::env::args().skip(1).collect();
    let env_name = args.first().map(String::as_str).unwrap_or("half_cheetah");
    let result = EnvKind::from_name(env_name).and_then(|kind| {
        let mut env = Env::new(&EnvSpec::new(kind))?;
        run_episodes(&mut env, &mut RandomPolicy::new(0), 1)
    });
    match result {
        Ok(stats) => println!("env_steps={} return={:.3}", stats.env_steps, stats.episodes[0].ret),
        Err(e) => {
            eprintln!("error: {e}");
            std::process::exit(1);
        }
    }
}
