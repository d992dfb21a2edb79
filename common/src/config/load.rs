//! Reading a config: TOML text or file, `--set` overrides, typed edits, and validation (the
//! common keys here, each mode's own in `crate::mode`); its input paths and the shapes it implies.

use std::path::Path;

use super::*;

impl Config {
    /// Reads a TOML file, applies `--set key=value` overrides and validates the result.
    pub fn load(path: &Path, overrides: &[String]) -> Result<Config, ConfigError> {
        let name = path.display().to_string();
        let text = crate::files::read_text(path).map_err(|reason| ConfigError::Read { path: name.clone(), reason })?;
        Self::parse(&text, &name, overrides)
    }

    /// Like `load`, from TOML text; `name` names the source in errors.
    pub fn parse(text: &str, name: &str, overrides: &[String]) -> Result<Config, ConfigError> {
        Ok(read(text, name, overrides)?.1)
    }

    /// The mode's own checks, then those of the keys that depend on the mode.
    fn validate(&self) -> Result<(), String> {
        self.mode.rules().validate(self.common())?;
        if self.mode.uses_skills() {
            if !(2..=MAX_SKILLS).contains(&self.diayn.num_skills) {
                return Err(format!("diayn.num_skills must be in 2..={MAX_SKILLS}, not {}", self.diayn.num_skills));
            }
            if self.diayn.disc_hidden.contains(&0) {
                return Err("diayn.disc_hidden must list positive widths".into());
            }
        }
        if let Some(m) = self.retrain.log_q_min.filter(|m| !m.is_finite() || *m > 0.0) {
            return Err(format!("retrain.log_q_min must be a finite number at most 0 (a log-probability), not {m}"));
        }
        crate::sim::tasks::Task::from_name(&self.task, self.env.kind).map_err(|e| format!("task: {e}"))?;
        Ok(())
    }

    /// The files a run of this config reads from earlier runs (a pipeline's stage inputs), in
    /// the order its mode lists them.
    pub fn input_paths(&self) -> Vec<std::path::PathBuf> {
        self.clone().inputs_mut().into_iter().map(|p| p.clone()).collect()
    }

    /// Replaces the input paths, given as `input_paths` lists them (the same number).
    pub fn set_input_paths(&mut self, paths: &[std::path::PathBuf]) {
        let mut it = paths.iter().cloned();
        for p in self.inputs_mut() {
            *p = it.next().expect("one path per input");
        }
    }

    fn inputs_mut(&mut self) -> Vec<&mut std::path::PathBuf> {
        let Config { mode, retrain, .. } = self;
        mode.rules_mut().inputs_mut(retrain)
    }

    /// This config with its input paths as the directory `dir` records them: relative to it
    /// (`paths::relative_to`), so that the directory names its inputs wherever it is copied.
    pub fn inputs_relative_to(&self, dir: &std::path::Path) -> Config {
        self.with_inputs(|p| crate::paths::relative_to(p, dir))
    }

    /// A config read from the directory `dir` (`inputs_relative_to`), its input paths named as
    /// from the working directory again.
    pub fn inputs_resolved_from(&self, dir: &std::path::Path) -> Config {
        self.with_inputs(|p| crate::paths::resolve_from(p, dir))
    }

    /// This config with each input path `p` replaced by `f(p)`.
    fn with_inputs(&self, f: impl Fn(&std::path::Path) -> std::path::PathBuf) -> Config {
        let mut c = self.clone();
        for p in c.inputs_mut() {
            *p = f(p);
        }
        c
    }

    /// Transitions the whole run takes.
    pub fn total_transitions(&self) -> u64 {
        (self.train.epochs * self.train.steps_per_epoch) as u64
    }

    /// Skills the policy is conditioned on (0 in mode `sac`: no skill input).
    pub fn num_skills(&self) -> usize {
        if self.mode.uses_skills() { self.diayn.num_skills } else { 0 }
    }

    /// The policy network this config's actors and learner share: the env's observation and
    /// action sizes, the skills, `sac.hidden` and `sac.components`.
    pub fn policy_shape(&self) -> crate::nets::policy::PolicyShape {
        let (o, a) = (crate::sim::env::obs_dim(&self.env), crate::sim::env::act_dim(self.env.kind));
        crate::nets::policy::PolicyShape::new(o, self.num_skills(), a, &self.sac.hidden, self.sac.components)
            .with_log_std(self.sac.log_std)
    }

    /// The config as TOML, for the run directory.
    pub fn to_toml(&self) -> String {
        toml::to_string(self).expect("a config always serialises")
    }
}

impl ConfigFile {
    /// Reads TOML text as a file of every section (a pipeline's base config), applies `--set`
    /// overrides and validates it as a run of its own mode; `name` names the source in errors.
    pub fn parse(text: &str, name: &str, overrides: &[String]) -> Result<ConfigFile, ConfigError> {
        Ok(read(text, name, overrides)?.0)
    }

    /// The run config of this file changed by `edit` (typed), then by `overrides` (`--set`
    /// strings, e.g. a pipeline's per-stage `set`), and validated; `name` names the source in errors.
    pub fn edited(
        &self,
        name: &str,
        edit: impl FnOnce(&mut ConfigFile),
        overrides: &[String],
    ) -> Result<Config, ConfigError> {
        let mut file = self.clone();
        edit(&mut file);
        let text = toml::to_string(&file)
            .map_err(|e| ConfigError::Invalid { path: name.to_string(), reason: e.to_string() })?;
        Config::parse(&text, name, overrides)
    }

    /// The checks of the keys every mode has, and of every section the file gives (a pipeline's
    /// later stages read them).
    fn validate(&self) -> Result<(), String> {
        let s = &self.sac;
        let (distill, finetune) = (self.distill.clone().unwrap_or_default(), self.finetune.clone().unwrap_or_default());

        let positive = [
            ("train.epochs", self.train.epochs),
            ("train.eval_episodes", self.train.eval_episodes),
            ("train.eval_max_steps", self.train.eval_max_steps as usize),
            ("sac.batch_size", s.batch_size),
            ("sac.components", s.components),
            ("sac.replay_capacity", s.replay_capacity),
            ("train.steps_per_epoch", self.train.steps_per_epoch),
            ("train.eval_every", self.train.eval_every),
            ("train.threads", self.train.threads),
            ("train.envs_per_actor", self.train.envs_per_actor),
            ("train.weights_every", self.train.weights_every),
            ("train.keep_checkpoints", self.train.keep_checkpoints),
            ("sac.policy_every", s.policy_every),
        ];
        if let Some((key, _)) = positive.iter().find(|(_, v)| *v == 0) {
            return Err(format!("{key} must be at least 1"));
        }
        // Sizes that allocate, bounded before anything is created: a mistyped one would otherwise
        // abort the run on its allocation after its directory (and config) were written.
        let at_most = [
            ("train.eval_episodes", self.train.eval_episodes, 1000),
            ("train.eval_max_steps", self.train.eval_max_steps as usize, 1_000_000),
            ("train.envs_per_actor", self.train.envs_per_actor, 4096),
            ("train.threads", self.train.threads, 1024),
            ("train.keep_checkpoints", self.train.keep_checkpoints, 1000),
            ("train.policy_lag", self.train.policy_lag, MAX_POLICY_LAG),
            ("train.weights_every", self.train.weights_every, MAX_POLICY_LAG),
            ("sac.replay_capacity", s.replay_capacity, MAX_REPLAY),
            ("distill.depth", distill.depth, 64),
            ("distill.samples_per_skill", distill.samples_per_skill, 1_000_000),
            ("finetune.paths_per_skill", finetune.paths_per_skill, 1000),
        ];
        if let Some((key, v, max)) = at_most.iter().find(|(_, v, max)| v > max) {
            return Err(format!("{key} must be at most {max}, not {v}"));
        }
        if s.components > 16 {
            return Err("sac.components must be at most 16".into());
        }
        if !(1..=2).contains(&s.q_nets) {
            return Err(format!("sac.q_nets must be 1 or 2, not {}", s.q_nets));
        }
        if s.hidden.is_empty() || s.hidden.contains(&0) {
            return Err("sac.hidden must list positive widths".into());
        }
        // Checked before anything is allocated: a mistyped width would otherwise abort the run
        // with an allocation failure after creating its directory.
        let widths = [
            ("sac.hidden", &s.hidden),
            ("diayn.disc_hidden", &self.diayn.disc_hidden),
            ("distill.widths", &distill.widths),
        ];
        for (key, list) in widths {
            if let Some(w) = list.iter().find(|&&w| w > MAX_WIDTH) {
                return Err(format!(
                    "{key}: width {w} is above {MAX_WIDTH} (one {MAX_WIDTH}-wide layer already holds 16 M weights)"
                ));
            }
        }
        if !(self.train.actor_stall_s.is_finite() && self.train.actor_stall_s > 0.0) {
            return Err(format!(
                "train.actor_stall_s must be a positive number of seconds, not {}",
                self.train.actor_stall_s
            ));
        }
        if s.batch_size > MAX_BATCH {
            return Err(format!("sac.batch_size must be at most {MAX_BATCH}, not {}", s.batch_size));
        }
        if s.min_replay < s.batch_size {
            return Err(format!(
                "sac.min_replay ({}) must be at least sac.batch_size ({})",
                s.min_replay, s.batch_size
            ));
        }
        if s.min_replay > s.replay_capacity {
            return Err("sac.min_replay must not exceed sac.replay_capacity".into());
        }
        for (key, v) in [("sac.gamma", s.gamma), ("sac.tau", s.tau)] {
            if !(0.0..=1.0).contains(&v) {
                return Err(format!("{key} must be in [0, 1], not {v}"));
            }
        }
        if s.form == SacForm::V2 && s.policy_loss != PolicyLoss::Reparameterized {
            return Err("sac.form = \"v2\" needs sac.policy_loss = \"reparameterized\" (it has no V baseline)".into());
        }
        if let Some(h) = s.target_entropy.filter(|h| !h.is_finite()) {
            return Err(format!("sac.target_entropy must be a finite number, not {h}"));
        }
        let alpha = match s.alpha {
            Alpha::Fixed(a) => a,
            Alpha::Auto => 0.0,
        };
        for (key, v) in [
            ("sac.lr", s.lr),
            ("sac.policy_lr", s.policy_lr()),
            ("sac.alpha", alpha),
            ("sac.reg", s.reg),
            ("sac.reward_scale", s.reward_scale),
            ("env.reward_scale", self.env.reward_scale as f32),
        ] {
            if !v.is_finite() || v < 0.0 {
                return Err(format!("{key} must be a finite non-negative number, not {v}"));
            }
        }
        Ok(())
    }
}

/// The file of `text` with `overrides` applied, validated, and the run config read from it.
fn read(text: &str, name: &str, overrides: &[String]) -> Result<(ConfigFile, Config), ConfigError> {
    let mut table: toml::Table = text
        .parse()
        .map_err(|e: toml::de::Error| ConfigError::Toml { path: name.to_string(), reason: e.message().to_string() })?;
    refuse_a_key_twice(overrides)?;
    for arg in overrides {
        apply_override(&mut table, arg)?;
    }
    let file: ConfigFile = serde_path_to_error::deserialize(toml::Value::Table(table)).map_err(|e| {
        let key = e.path().to_string();
        let reason = e.into_inner().message().to_string();
        ConfigError::Field { path: name.to_string(), key, reason }
    })?;
    let invalid = |reason| ConfigError::Invalid { path: name.to_string(), reason };
    file.validate().map_err(invalid)?;
    let config = Config::from(file.clone());
    config.validate().map_err(invalid)?;
    Ok((file, config))
}

/// `a.b.c=value`: value is parsed as TOML (number, bool, array, quoted string), else taken as a
/// bare string, so `--set env.kind=ant` works.
/// The key an override `KEY=VALUE` sets, as the config names it (spaces around it dropped).
pub fn override_key(arg: &str) -> Option<&str> {
    arg.split_once('=').map(|(k, _)| k.trim())
}

/// Overrides that set one key twice are refused: which one would win is not the user's to guess.
fn refuse_a_key_twice(overrides: &[String]) -> Result<(), ConfigError> {
    for (i, second) in overrides.iter().enumerate() {
        let Some(key) = override_key(second) else { continue };
        if let Some(first) = overrides[..i].iter().find(|a| override_key(a) == Some(key)) {
            return Err(ConfigError::SetTwice { first: first.clone(), second: second.clone(), key: key.to_string() });
        }
    }
    Ok(())
}

fn apply_override(table: &mut toml::Table, arg: &str) -> Result<(), ConfigError> {
    let (key, raw) = arg.split_once('=').ok_or_else(|| ConfigError::SetSyntax(arg.to_string()))?;
    let value = match format!("v = {raw}").parse::<toml::Table>() {
        Ok(mut t) => t.remove("v").expect("parsed key"),
        Err(_) => toml::Value::String(raw.to_string()),
    };
    let parts: Vec<&str> = key.trim().split('.').collect();
    let (last, sections) = parts.split_last().expect("split yields one part");
    let mut cur = table;
    for section in sections {
        let entry = cur.entry(section.to_string()).or_insert_with(|| toml::Value::Table(Default::default()));
        cur = entry.as_table_mut().ok_or_else(|| ConfigError::SetPath {
            arg: arg.to_string(),
            reason: format!("{section} is not a section"),
        })?;
    }
    cur.insert(last.to_string(), value);
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::mode::Scoring;
    use crate::sim::env::EnvKind;
    use std::path::PathBuf;

    const MINIMAL: &str = "mode = \"diayn\"\n[env]\nkind = \"half_cheetah\"\n";

    #[test]
    fn defaults_are_the_reference_values() {
        let c = Config::parse(MINIMAL, "t.toml", &[]).unwrap();
        assert_eq!(c.sac, SacConfig::default());
        assert_eq!((c.sac.gamma, c.sac.tau, c.sac.lr, c.sac.batch_size), (0.99, 0.01, 3e-4, 128));
        assert_eq!((c.sac.alpha, c.sac.components, c.sac.q_nets), (Alpha::Fixed(0.1), 4, 1));
        assert_eq!(c.diayn.num_skills, 50);
        assert_eq!(c.num_skills(), 50);
        assert_eq!(c.train.steps_per_epoch, 1000);
    }

    #[test]
    fn unknown_keys_are_named() {
        let err = Config::parse(&format!("{MINIMAL}[sac]\nlr_q = 1.0\n"), "t.toml", &[]).unwrap_err().to_string();
        assert!(err.starts_with("t.toml: sac.lr_q: unknown field `lr_q`"), "{err}");
        let err = Config::parse(MINIMAL, "t.toml", &["train.epoch=3".into()]).unwrap_err().to_string();
        assert!(err.starts_with("t.toml: train.epoch: unknown field `epoch`"), "{err}");
    }

    #[test]
    fn overrides_set_nested_values() {
        let sets = ["sac.alpha=0.2", "train.epochs=7", "env.kind=ant", "sac.hidden=[64, 32]", "task=\"env\""]
            .map(String::from);
        let c = Config::parse(MINIMAL, "t.toml", &sets).unwrap();
        assert_eq!(c.sac.alpha, Alpha::Fixed(0.2));
        assert_eq!(c.train.epochs, 7);
        assert_eq!(c.env.kind, EnvKind::Ant);
        assert_eq!(c.sac.hidden, vec![64, 32]);
    }

    #[test]
    fn bad_values_are_errors() {
        let err = Config::parse(MINIMAL, "t.toml", &["sac.q_nets=3".into()]).unwrap_err().to_string();
        assert_eq!(err, "t.toml: sac.q_nets must be 1 or 2, not 3");
        let err = Config::parse(MINIMAL, "t.toml", &["sac.alpha=fast".into()]).unwrap_err().to_string();
        assert!(
            err.starts_with("t.toml: sac.alpha: invalid value: string \"fast\", expected a number or \"auto\""),
            "{err}"
        );
        let err = Config::parse(MINIMAL, "t.toml", &["nonsense".into()]).unwrap_err().to_string();
        assert_eq!(err, "--set nonsense: expected key=value");
        let err = Config::parse("mode = \"diayn\"\n[env]\nkind = \"walker\"\n", "t.toml", &[]).unwrap_err().to_string();
        assert!(err.starts_with("t.toml: env.kind: unknown variant `walker`"), "{err}");
        let err = Config::parse("mode = ", "t.toml", &[]).unwrap_err().to_string();
        assert!(err.starts_with("t.toml: not valid TOML"), "{err}");
        let err =
            Config::parse(MINIMAL, "t.toml", &["task=run+8".into(), "env.kind=ant".into()]).unwrap_err().to_string();
        assert_eq!(err, "t.toml: task: task run+8 is defined for half_cheetah only, not ant");
        // Values whose structure is valid but that would crash, hang or poison a run.
        let cases = [
            (
                "sac.hidden=[100000,100000]",
                "sac.hidden: width 100000 is above 4096 (one 4096-wide layer already holds 16 M weights)",
            ),
            (
                "diayn.disc_hidden=[300,5000]",
                "diayn.disc_hidden: width 5000 is above 4096 (one 4096-wide layer already holds 16 M weights)",
            ),
            ("train.epochs=0", "train.epochs must be at least 1"),
            ("train.eval_max_steps=0", "train.eval_max_steps must be at least 1"),
            (
                "retrain.log_q_min=nan",
                "retrain.log_q_min must be a finite number at most 0 (a log-probability), not NaN",
            ),
            ("retrain.log_q_min=2.0", "retrain.log_q_min must be a finite number at most 0 (a log-probability), not 2"),
            ("diayn.num_skills=65535", "diayn.num_skills must be in 2..=1024, not 65535"),
            ("sac.batch_size=1000000", "sac.batch_size must be at most 65536, not 1000000"),
            ("train.eval_episodes=100000000", "train.eval_episodes must be at most 1000, not 100000000"),
            ("train.envs_per_actor=1000000", "train.envs_per_actor must be at most 4096, not 1000000"),
            ("sac.replay_capacity=1000000000000", "sac.replay_capacity must be at most 20000000, not 1000000000000"),
            ("train.keep_checkpoints=5000", "train.keep_checkpoints must be at most 1000, not 5000"),
            ("distill.depth=100000", "distill.depth must be at most 64, not 100000"),
        ];
        for (set, want) in cases {
            let err = Config::parse(MINIMAL, "t.toml", &[set.into()]).unwrap_err().to_string();
            assert_eq!(err, format!("t.toml: {want}"), "{set}");
        }
    }

    #[test]
    fn round_trips_through_toml() {
        let c = Config::parse(MINIMAL, "t.toml", &["sac.alpha=0.25".into()]).unwrap();
        assert_eq!(Config::parse(&c.to_toml(), "copy.toml", &[]).unwrap(), c);
        let sets = ["sac.alpha=auto", "sac.form=v2", "sac.policy_loss=reparameterized", "sac.policy_lr=3e-4"];
        let c = Config::parse(MINIMAL, "t.toml", &sets.map(String::from)).unwrap();
        assert_eq!((c.sac.alpha, c.sac.form, c.sac.policy_lr()), (Alpha::Auto, SacForm::V2, 3e-4));
        assert_eq!(Config::parse(&c.to_toml(), "copy.toml", &[]).unwrap(), c);
    }

    #[test]
    fn a_run_config_holds_its_own_mode_section_only() {
        let text = format!("{MINIMAL}[distill]\nwidths = [8]\ndepth = 1\n[finetune]\npaths_per_skill = 3\n");
        let diayn = Config::parse(&text, "t.toml", &[]).unwrap();
        let toml = diayn.to_toml();
        assert!(
            !toml.contains("[distill]") && !toml.contains("[finetune]") && !toml.contains("[curriculum]"),
            "{toml}"
        );
        assert_eq!(Config::parse(&toml, "copy.toml", &[]).unwrap(), diayn);
        // The file keeps every section: a pipeline's later stages read theirs from it.
        let file = ConfigFile::parse(&text, "t.toml", &[]).unwrap();
        assert_eq!(file.distill.as_ref().map(|d| (d.widths.clone(), d.depth)), Some((vec![8], 1)));
        let distill = file
            .edited(
                "t.toml",
                |f| {
                    f.mode = ModeName::Distill;
                    f.distill.get_or_insert_default().teacher = Some("t.ckpt".into());
                },
                &[],
            )
            .unwrap();
        let want = DistillConfig { teacher: Some("t.ckpt".into()), widths: vec![8], depth: 1, ..Default::default() };
        assert_eq!(distill.mode, Mode::Distill(want));
        let toml = distill.to_toml();
        assert!(toml.contains("[distill]") && !toml.contains("[finetune]"), "{toml}");
        // A section a run does not read is still checked: a pipeline's later stage would read it.
        let err = Config::parse(MINIMAL, "t.toml", &["finetune.paths_per_skill=5000".into()]).unwrap_err();
        assert_eq!(err.to_string(), "t.toml: finetune.paths_per_skill must be at most 1000, not 5000");
    }

    #[test]
    fn each_name_is_the_one_the_config_file_gives() {
        let all = [
            ModeName::Sac,
            ModeName::Diayn,
            ModeName::Retrain,
            ModeName::Curriculum,
            ModeName::Distill,
            ModeName::Finetune,
            ModeName::Herf,
        ];
        let names = ["sac", "diayn", "retrain", "curriculum", "distill", "finetune", "herf"];
        for (mode, name) in all.into_iter().zip(names) {
            assert_eq!(mode.name(), name);
            assert_eq!(serde_json::to_value(mode).unwrap(), serde_json::json!(name));
            let text = format!("mode = \"{name}\"\n[env]\nkind = \"half_cheetah\"\n");
            let file: ConfigFile = toml::from_str(&text).unwrap();
            assert_eq!(Config::from(file).mode.tag(), mode);
        }
    }

    #[test]
    fn a_mode_reads_only_its_own_inputs_in_its_order() {
        let text = "mode = \"curriculum\"\n[env]\nkind = \"half_cheetah\"\n[train]\nepochs = 5\n\
            [curriculum]\ndiscriminators = [\"a\", \"b\"]\nswitch_epochs = [2]\n\
            [retrain]\ndiscriminator = \"o\"\n[distill]\nteacher = \"t\"\n";
        let mut c = Config::parse(text, "t", &[]).unwrap();
        let p = |names: &[&str]| names.iter().map(PathBuf::from).collect::<Vec<_>>();
        // distill.teacher is not an input of a curriculum run, nor part of its config.
        assert_eq!(c.input_paths(), p(&["a", "b", "o"]));
        c.set_input_paths(&p(&["x", "y", "z"]));
        assert_eq!(
            c.mode,
            Mode::Curriculum(CurriculumConfig { discriminators: p(&["x", "y"]), switch_epochs: vec![2] })
        );
        assert_eq!(c.retrain.discriminator, Some("z".into()));
        assert!(!c.to_toml().contains("[distill]"), "{}", c.to_toml());
        assert_eq!(c.mode.rules().frozen_schedule(c.common()), Some((p(&["x", "y"]), vec![2])));
        assert_eq!(c.mode.rules().scoring(c.common()), Scoring::Frozen("z".into()));
        let d = Config::parse(&text.replace("\"curriculum\"", "\"distill\""), "t", &[]).unwrap();
        assert_eq!(d.input_paths(), p(&["t"]));
        let diayn = Config::parse(&text.replace("\"curriculum\"", "\"diayn\""), "t", &[]).unwrap();
        assert_eq!(diayn.mode.rules().scoring(diayn.common()), Scoring::Own);
        assert_eq!(diayn.input_paths(), p(&[]));
    }

    #[test]
    fn v2_needs_the_reparameterised_loss() {
        let err = Config::parse(MINIMAL, "t.toml", &["sac.form=v2".into()]).unwrap_err().to_string();
        assert_eq!(err, "t.toml: sac.form = \"v2\" needs sac.policy_loss = \"reparameterized\" (it has no V baseline)");
    }
}
