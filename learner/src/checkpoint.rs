//! Saving and restoring a learner: every network, every Adam state, the config, the env spec, the
//! counters and the random streams, in one `common::checkpoint` file; a run adds the state of its
//! loop (`run::RunState`) under `run`. The replay buffer is not saved: a resumed run rebuilds it
//! from its MCAP log. The header and the networks later stages load on their own are read by
//! `stored`.

use std::path::Path;

use anyhow::{Context, Result, bail};
use common::checkpoint::Checkpoint;
use common::config::{Alpha, Config, SacForm};
use serde_json::{Value, json};

use crate::agent::Learner;
use crate::stored::{KIND, header, load_adam, push_adam, same_env};

/// The learner as a checkpoint to be written into `dir`: its config's input paths are recorded
/// relative to `dir` (as `run_dir::config_text` records them), and `stored::header` reads them back.
pub fn to_checkpoint(learner: &Learner, dir: &Path) -> Checkpoint {
    let mut c = Checkpoint::new();
    let nets = &learner.sac.nets;
    let opt = &learner.sac.opt;
    let mut adam = serde_json::Map::new();
    c.push("policy", &nets.policy_params);
    adam.insert("policy".into(), push_adam(&mut c, "policy", &opt.policy));
    for (i, (q, a)) in nets.q_params.iter().zip(&opt.q).enumerate() {
        c.push(format!("q{i}"), q);
        adam.insert(format!("q{i}"), push_adam(&mut c, &format!("q{i}"), a));
    }
    match learner.config.sac.form {
        SacForm::V1 => {
            c.push("v", &nets.v_params);
            c.push("v_target", &nets.v_target_params);
            adam.insert("v".into(), push_adam(&mut c, "v", &opt.v));
        }
        SacForm::V2 => {
            for (i, t) in nets.q_target_params.iter().enumerate() {
                c.push(format!("q{i}_target"), t);
            }
        }
    }
    if learner.config.sac.alpha == Alpha::Auto {
        c.push("log_alpha", &[nets.log_alpha]);
        adam.insert("log_alpha".into(), push_adam(&mut c, "log_alpha", &opt.alpha));
    }
    learner.objective.save(&mut c, &mut adam);
    c.meta.insert("kind".into(), json!(KIND));
    let config = learner.config.inputs_relative_to(dir);
    c.meta.insert("config".into(), serde_json::to_value(&config).expect("serialisable"));
    c.meta.insert("env".into(), serde_json::to_value(&learner.config.env).expect("serialisable"));
    c.meta.insert("counters".into(), serde_json::to_value(learner.counters).expect("serialisable"));
    c.meta.insert("adam".into(), Value::Object(adam));
    c.meta.insert("rngs".into(), serde_json::to_value(learner.rngs()).expect("serialisable"));
    c
}

pub fn save(learner: &Learner, path: &Path) -> Result<()> {
    to_checkpoint(learner, path.parent().unwrap_or(Path::new(".")))
        .write(path)
        .with_context(|| format!("{}: cannot write checkpoint", path.display()))
}

/// Restores a learner of `config` from its checkpoint, refusing one whose env or network shapes
/// differ: every network and Adam state, the objective's trainable parts, the counters and the
/// random streams (the replay buffer is the caller's to refill). What the mode builds on —
/// frozen discriminators, a teacher — is loaded again from the config's paths.
pub fn load(path: &Path, config: &Config) -> Result<Learner> {
    restore(&Checkpoint::read(path)?, path, config)
}

pub fn restore(c: &Checkpoint, path: &Path, config: &Config) -> Result<Learner> {
    let h = header(c, path)?;
    let name = path.display();
    same_env(&h.env, config, path, "checkpoint")?;
    if h.config.num_skills() != config.num_skills() {
        bail!("{name}: checkpoint has {} skills, the config {}", h.config.num_skills(), config.num_skills());
    }
    let fresh = Learner::new(config)?;
    let (mut nets, mut opt, mut objective) = (fresh.sac.nets, fresh.sac.opt, fresh.objective);
    nets.policy_params = c.tensor_of_len(path, "policy", nets.policy.num_params())?;
    opt.policy = load_adam(c, path, "policy", nets.policy.num_params())?;
    for (i, (q, a)) in nets.q_params.iter_mut().zip(&mut opt.q).enumerate() {
        *q = c.tensor_of_len(path, &format!("q{i}"), nets.q.num_params())?;
        *a = load_adam(c, path, &format!("q{i}"), nets.q.num_params())?;
    }
    match config.sac.form {
        SacForm::V1 => {
            nets.v_params = c.tensor_of_len(path, "v", nets.v.num_params())?;
            nets.v_target_params = c.tensor_of_len(path, "v_target", nets.v.num_params())?;
            opt.v = load_adam(c, path, "v", nets.v.num_params())?;
        }
        SacForm::V2 => {
            for (i, t) in nets.q_target_params.iter_mut().enumerate() {
                *t = c.tensor_of_len(path, &format!("q{i}_target"), nets.q.num_params())?;
            }
        }
    }
    if config.sac.alpha == Alpha::Auto {
        nets.log_alpha = c.tensor_of_len(path, "log_alpha", 1)?[0];
        opt.alpha = load_adam(c, path, "log_alpha", 1)?;
    }
    objective.restore(c, path, &h.counters)?;
    let mut learner = Learner::from_parts(config, nets, opt, objective, h.counters);
    // Checkpoints from before the streams were saved continue on streams reseeded by update count.
    if let Some(rngs) = c.meta.get("rngs") {
        learner.set_rngs(serde_json::from_value(rngs.clone()).with_context(|| format!("{name}: rngs"))?);
    }
    Ok(learner)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn config(text: &str) -> Config {
        Config::parse(text, "t", &[]).unwrap()
    }

    const DIAYN: &str = "mode = \"diayn\"\n[env]\nkind = \"half_cheetah\"\n[sac]\nhidden = [8]\nmin_replay = 4\nbatch_size = 4\n[diayn]\nnum_skills = 3\ndisc_hidden = [5]\n";

    /// A learner of `cfg` after one update, saved as DIR/a.ckpt in a fresh DIR named after `name`.
    fn saved_after_one_update(cfg: &Config, name: &str) -> (Learner, std::path::PathBuf, std::path::PathBuf) {
        let mut learner = Learner::new(cfg).unwrap();
        for k in 0..6 {
            learner.insert(&common::ipc::wire::Transition { skill: k % 3, ..Default::default() });
        }
        learner.update();
        let dir = std::env::temp_dir().join(format!("learner-ckpt-{name}-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let path = dir.join("a.ckpt");
        save(&learner, &path).unwrap();
        (learner, dir, path)
    }

    #[test]
    fn save_load_round_trip_and_mismatches() {
        let cfg = config(DIAYN);
        let (learner, dir, path) = saved_after_one_update(&cfg, "round-trip");
        let back = load(&path, &cfg).unwrap();
        assert_eq!(back.sac.nets, learner.sac.nets);
        assert_eq!(back.sac.opt, learner.sac.opt);
        let disc = |l: &Learner| {
            let d = l.objective.discriminators()[0];
            (d.params.clone(), d.adam.clone())
        };
        assert_eq!(disc(&back), disc(&learner));
        assert_eq!(back.counters, learner.counters);
        // Same bytes when saved again: nothing is lost or reordered.
        let here = Path::new(".");
        assert_eq!(to_checkpoint(&back, here).to_bytes(), to_checkpoint(&learner, here).to_bytes());

        let ant = config(&DIAYN.replace("half_cheetah", "ant"));
        let err = load(&path, &ant).err().unwrap().to_string();
        assert!(
            err.ends_with("checkpoint is for env half_cheetah (V5 observations), the config says ant (V5)"),
            "{err}"
        );
        let wide = config(&DIAYN.replace("hidden = [8]", "hidden = [9]"));
        let err = load(&path, &wide).err().unwrap().to_string();
        assert!(err.ends_with("tensor \"policy\" has 636 values, this config needs 709"), "{err}");
        std::fs::remove_dir_all(&dir).unwrap();
    }

    #[test]
    fn v2_with_learned_alpha_round_trips() {
        let text = DIAYN.replace(
            "[sac]\n",
            "[sac]\nform = \"v2\"\nalpha = \"auto\"\npolicy_loss = \"reparameterized\"\nq_nets = 2\n",
        );
        let cfg = config(&text);
        let (learner, dir, path) = saved_after_one_update(&cfg, "v2");
        assert_ne!(learner.sac.nets.log_alpha, 0.0);
        let back = load(&path, &cfg).unwrap();
        assert_eq!(back.sac.nets, learner.sac.nets);
        assert_eq!(back.sac.opt, learner.sac.opt);
        assert_eq!(back.sac.updates, 1);
        std::fs::remove_dir_all(&dir).unwrap();
    }

    #[test]
    fn fine_tuning_loads_the_critics_with_cloned_skill_columns() {
        let (learner, dir, path) = saved_after_one_update(&config(DIAYN), "critics");
        let finetune = |extra: &str, finetune_extra: &str| {
            let text =
                DIAYN.replace("mode = \"diayn\"", "mode = \"finetune\"").replace("[sac]\n", &format!("[sac]\n{extra}"));
            let section = format!(
                "[finetune]\npolicy = {:?}\nassignment = [{{ task = \"env\", skill = 2, source = 0 }}]\n{finetune_extra}",
                path.to_str().unwrap()
            );
            Config::parse(&format!("{text}{section}"), "t", &[]).map(|c| Learner::new(&c))
        };
        let mut expected = learner.sac.nets.clone();
        crate::objective::finetune::clone_skills(
            &mut expected,
            &[common::config::SkillAssignment { task: "env".into(), skill: 2, source: 0 }],
        );
        let loaded = finetune("", "").unwrap().unwrap();
        assert_eq!(loaded.sac.nets, expected, "policy, Q, V and V target from the checkpoint, skill 0 cloned into 2");
        assert_eq!(loaded.sac.opt, crate::sac::SacOptimizers::new(&loaded.sac.nets, &loaded.config.sac), "fresh Adam");
        assert_eq!(loaded.replay.len(), 0);

        let fresh = finetune("", "load_critics = false\n").unwrap().unwrap();
        assert_eq!(fresh.sac.nets.policy_params, expected.policy_params);
        assert_ne!(fresh.sac.nets.q_params, expected.q_params, "fresh critics");
        assert_ne!(fresh.sac.nets.v_params, expected.v_params);
        let err = finetune("q_nets = 2\n", "").unwrap().err().unwrap().to_string();
        assert!(err.ends_with("critics are V1 with 1 Q net(s) [8] wide for 3 skills, the config wants V1 with 2 [8] for 3 (or set finetune.load_critics = false)"), "{err}");
        std::fs::remove_dir_all(&dir).unwrap();
    }
}
