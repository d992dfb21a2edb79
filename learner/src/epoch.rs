//! What an epoch's metrics are made of: the update statistics summed by name over the epoch
//! (`Sums`) and the returns of the episodes that ended in it (`EpochStats`).

use std::collections::BTreeMap;

use serde_json::{Map, Value, json};

use crate::objective::UpdateStats;

/// One statistic's sum over an epoch, and how many updates reported it.
#[derive(Clone, Copy, Debug, Default, PartialEq, serde::Serialize, serde::Deserialize)]
struct Sum {
    total: f64,
    updates: u64,
}

/// The update statistics of the epoch in progress, by metric name, and the returns of the
/// episodes that ended in it. Saved in checkpoints by name: a statistic added or dropped later
/// leaves older checkpoints readable (a name they lack starts at the next update, one they have
/// that nothing reports any more is still written for that epoch).
#[derive(Clone, Debug, Default, PartialEq, serde::Serialize, serde::Deserialize)]
#[serde(from = "Stored")]
pub(crate) struct EpochStats {
    sums: BTreeMap<String, Sum>,
    pub(crate) episode_returns: Vec<f64>,
}

impl EpochStats {
    pub(crate) fn add(&mut self, s: &UpdateStats) {
        for (name, value) in &s.0 {
            let sum = self.sums.entry(name.to_string()).or_default();
            sum.total += *value as f64;
            sum.updates += 1;
        }
    }

    /// Each statistic's mean over the updates that reported it, and the episodes' returns.
    pub(crate) fn write(&self, m: &mut Map<String, Value>) {
        for (name, sum) in &self.sums {
            m.insert(name.clone(), json!(sum.total / sum.updates as f64));
        }
        let ret = if self.episode_returns.is_empty() {
            Value::Null
        } else {
            json!(self.episode_returns.iter().sum::<f64>() / self.episode_returns.len() as f64)
        };
        m.insert(common::metrics::EPISODIC_RETURN.into(), ret);
        m.insert(common::metrics::EPISODES.into(), json!(self.episode_returns.len()));
        m.insert(common::metrics::EPISODE_RETURNS.into(), json!(self.episode_returns));
    }

    /// A checkpoint from before statistics were named (`Stored::Fields`) numbers its distilled
    /// students; `widths` (`distill.widths`, the students' order) names them.
    pub(crate) fn name_students(&mut self, widths: &[usize]) {
        let numbered: Vec<String> = self.sums.keys().filter(|k| k.starts_with(NUMBERED_STUDENT)).cloned().collect();
        for key in numbered {
            let rest = &key[NUMBERED_STUDENT.len()..];
            let Some((k, what)) = rest.split_once('/') else { continue };
            let (Ok(k), Some(sum)) = (k.parse::<usize>(), self.sums.remove(&key)) else { continue };
            if let Some(&w) = widths.get(k) {
                self.sums.insert(common::metrics::student(w, what), sum);
            }
        }
    }
}

/// Placeholder prefix of a numbered student's statistics until `name_students`.
const NUMBERED_STUDENT: &str = "students/#";

/// What checkpoints hold under `run.epoch`: named sums, or (written before statistics were named,
/// up to ec67858) one field per statistic with a single update count.
#[derive(serde::Deserialize)]
#[serde(untagged)]
enum Stored {
    Fields { updates: u64, sums: FieldSums, student_sums: Vec<StudentFieldSums>, episode_returns: Vec<f64> },
    Named { sums: BTreeMap<String, Sum>, episode_returns: Vec<f64> },
}

#[derive(serde::Deserialize)]
struct FieldSums {
    q_loss: f64,
    v_loss: f64,
    policy_loss: f64,
    entropy: f64,
    q_mean: f64,
    v_mean: f64,
    alpha: f64,
    disc_loss: f64,
    disc_accuracy: f64,
    pseudo_reward: f64,
}

#[derive(serde::Deserialize)]
struct StudentFieldSums {
    loss: f64,
    accuracy: f64,
    agreement: f64,
}

impl From<Stored> for EpochStats {
    fn from(stored: Stored) -> Self {
        let (updates, s, students, episode_returns) = match stored {
            Stored::Named { sums, episode_returns } => return EpochStats { sums, episode_returns },
            Stored::Fields { updates, sums, student_sums, episode_returns } => {
                (updates, sums, student_sums, episode_returns)
            }
        };
        let mut named: Vec<(String, f64)> = Vec::new();
        if updates > 0 {
            use common::metrics::*;
            // The old format kept every field whatever the mode: SAC's were reported by every mode
            // but distillation (the one with students), the discriminator's by the modes whose
            // loss is never exactly 0.
            if students.is_empty() {
                named.extend(
                    [
                        (QF_LOSS, s.q_loss),
                        (VF_LOSS, s.v_loss),
                        (POLICY_LOSS, s.policy_loss),
                        (ENTROPY, s.entropy),
                        (Q_MEAN, s.q_mean),
                        (V_MEAN, s.v_mean),
                        (ALPHA, s.alpha),
                    ]
                    .map(|(n, v)| (n.to_string(), v)),
                );
            }
            if s.disc_loss != 0.0 {
                named.extend(
                    [(DISC_LOSS, s.disc_loss), (DISC_ACCURACY, s.disc_accuracy), (PSEUDO_REWARD, s.pseudo_reward)]
                        .map(|(n, v)| (n.to_string(), v)),
                );
            }
            for (k, st) in students.iter().enumerate() {
                for (what, v) in [("loss", st.loss), ("accuracy", st.accuracy), ("agreement", st.agreement)] {
                    named.push((format!("{NUMBERED_STUDENT}{k}/{what}"), v));
                }
            }
        }
        let sums = named.into_iter().map(|(n, total)| (n, Sum { total, updates })).collect();
        EpochStats { sums, episode_returns }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn written(e: &EpochStats) -> Map<String, Value> {
        let mut m = Map::new();
        e.write(&mut m);
        m
    }

    #[test]
    fn statistics_are_summed_by_name_whatever_names_arrive() {
        let mut e = EpochStats::default();
        e.add(&UpdateStats::of([("a", 1.0), ("b", 4.0)]));
        e.add(&UpdateStats::of([("a", 2.0), ("c", 8.0)]));
        e.episode_returns = vec![3.0, 5.0];
        let m = written(&e);
        assert_eq!(m["a"], json!(1.5));
        assert_eq!(m["b"], json!(4.0));
        assert_eq!(m["c"], json!(8.0));
        assert_eq!(m[common::metrics::EPISODIC_RETURN], json!(4.0));
        assert_eq!(m.len(), 6);
    }

    #[test]
    fn a_checkpoint_with_a_statistic_more_or_less_resumes_its_epoch() {
        let mut e = EpochStats::default();
        e.add(&UpdateStats::of([("old", 2.0), ("kept", 1.0)]));
        let saved = serde_json::to_value(&e).unwrap();
        let mut back: EpochStats = serde_json::from_value(saved).unwrap();
        assert_eq!(back, e);
        // The new build reports "kept" and a statistic the checkpoint never had, not "old".
        back.add(&UpdateStats::of([("kept", 3.0), ("new", 5.0)]));
        let m = written(&back);
        assert_eq!((m["old"].clone(), m["kept"].clone(), m["new"].clone()), (json!(2.0), json!(2.0), json!(5.0)));
    }

    #[test]
    fn a_checkpoint_from_before_statistics_were_named_is_read() {
        // `run.epoch` as ec67858 wrote it: a DIAYN epoch cut after 2 updates.
        let diayn = json!({"updates": 2, "sums": {"q_loss": 3.0, "v_loss": 1.0, "policy_loss": -4.0,
            "entropy": 2.0, "q_mean": 10.0, "v_mean": 8.0, "alpha": 0.2, "disc_loss": 7.0,
            "disc_accuracy": 0.5, "pseudo_reward": 1.0}, "student_sums": [], "episode_returns": [12.5]});
        let e: EpochStats = serde_json::from_value(diayn).unwrap();
        let m = written(&e);
        use common::metrics::*;
        assert_eq!(m[QF_LOSS], json!(1.5));
        assert_eq!(m[ALPHA], json!(0.1));
        assert_eq!(m[DISC_LOSS], json!(3.5));
        assert_eq!(m[PSEUDO_REWARD], json!(0.5));
        assert_eq!(m[EPISODIC_RETURN], json!(12.5));
        assert_eq!(m.len(), 13);
        // Fine-tuning: no discriminator; distillation: students, no SAC.
        let finetune = json!({"updates": 1, "sums": {"q_loss": 3.0, "v_loss": 1.0, "policy_loss": -4.0,
            "entropy": 2.0, "q_mean": 10.0, "v_mean": 8.0, "alpha": 1.0, "disc_loss": 0.0,
            "disc_accuracy": 0.0, "pseudo_reward": 0.0}, "student_sums": [], "episode_returns": []});
        let m = written(&serde_json::from_value(finetune).unwrap());
        assert!(m.contains_key(QF_LOSS) && !m.contains_key(DISC_LOSS));
        let distill = json!({"updates": 4, "sums": {"q_loss": 0.0, "v_loss": 0.0, "policy_loss": 0.0,
            "entropy": 0.0, "q_mean": 0.0, "v_mean": 0.0, "alpha": 0.0, "disc_loss": 0.0,
            "disc_accuracy": 0.0, "pseudo_reward": 0.0}, "student_sums": [{"loss": 8.0, "accuracy": 2.0,
            "agreement": 3.0}, {"loss": 4.0, "accuracy": 1.0, "agreement": 2.0}], "episode_returns": []});
        let mut e: EpochStats = serde_json::from_value(distill).unwrap();
        e.name_students(&[20, 300]);
        let m = written(&e);
        assert_eq!(m[&student(20, "loss")], json!(2.0));
        assert_eq!(m[&student(300, "agreement")], json!(0.5));
        assert!(!m.contains_key(QF_LOSS));
        assert_eq!(m.len(), 6 + 3);
        // An epoch-end checkpoint (no update yet) is empty in either format.
        let empty = json!({"updates": 0, "sums": {"q_loss": 0.0, "v_loss": 0.0, "policy_loss": 0.0,
            "entropy": 0.0, "q_mean": 0.0, "v_mean": 0.0, "alpha": 0.0, "disc_loss": 0.0,
            "disc_accuracy": 0.0, "pseudo_reward": 0.0}, "student_sums": [], "episode_returns": []});
        assert_eq!(serde_json::from_value::<EpochStats>(empty).unwrap(), EpochStats::default());
    }
}
