//! What an epoch's metrics are made of: the update statistics summed over the epoch (`Sums`,
//! per student too) and the returns of the episodes that ended in it (`EpochStats`).

use serde_json::{Map, Value, json};

use crate::objective::EpochFields;
use crate::objective::UpdateStats;

/// Sums of the update statistics over an epoch, one field per metric.
#[derive(Clone, Copy, Default, serde::Serialize, serde::Deserialize)]
struct Sums {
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

impl Sums {
    pub(crate) fn add(&mut self, s: &UpdateStats) {
        let d = s.disc.unwrap_or_default();
        self.q_loss += s.sac.q_loss as f64;
        self.v_loss += s.sac.v_loss as f64;
        self.policy_loss += s.sac.policy_loss as f64;
        self.entropy += s.sac.entropy as f64;
        self.q_mean += s.sac.q_mean as f64;
        self.v_mean += s.sac.v_mean as f64;
        self.alpha += s.sac.alpha as f64;
        self.disc_loss += d.loss as f64;
        self.disc_accuracy += d.accuracy as f64;
        self.pseudo_reward += d.mean_reward as f64;
    }

    /// (metric, sum) of SAC's statistics, then (with `disc`) the discriminator's.
    fn named(&self, disc: bool) -> Vec<(&'static str, f64)> {
        use common::metrics::*;
        let mut out = vec![
            (QF_LOSS, self.q_loss),
            (VF_LOSS, self.v_loss),
            (POLICY_LOSS, self.policy_loss),
            (ENTROPY, self.entropy),
            (Q_MEAN, self.q_mean),
            (V_MEAN, self.v_mean),
            (ALPHA, self.alpha),
        ];
        if disc {
            out.extend([
                (DISC_LOSS, self.disc_loss),
                (DISC_ACCURACY, self.disc_accuracy),
                (PSEUDO_REWARD, self.pseudo_reward),
            ]);
        }
        out
    }
}

/// A distilled student's sums over an epoch.
#[derive(Clone, Copy, Default, serde::Serialize, serde::Deserialize)]
struct StudentSums {
    loss: f64,
    accuracy: f64,
    agreement: f64,
}

/// Means of the update statistics over an epoch.
#[derive(Clone, Default, serde::Serialize, serde::Deserialize)]
pub(crate) struct EpochStats {
    updates: u64,
    sums: Sums,
    /// Mode `distill`: one per student.
    student_sums: Vec<StudentSums>,
    pub(crate) episode_returns: Vec<f64>,
}

impl EpochStats {
    pub(crate) fn add(&mut self, s: &UpdateStats) {
        self.sums.add(s);
        self.student_sums.resize(s.students.len(), StudentSums::default());
        for (sum, st) in self.student_sums.iter_mut().zip(&s.students) {
            sum.loss += st.loss as f64;
            sum.accuracy += st.accuracy as f64;
            sum.agreement += st.agreement as f64;
        }
        self.updates += 1;
    }

    pub(crate) fn write(&self, m: &mut Map<String, Value>, fields: &EpochFields) {
        let mean = |sum: f64| if self.updates > 0 { json!(sum / self.updates as f64) } else { Value::Null };
        if fields.sac {
            for (name, sum) in self.sums.named(fields.discriminator) {
                m.insert(name.into(), mean(sum));
            }
        }
        for (k, w) in fields.students.iter().enumerate() {
            let sums = self.student_sums.get(k).copied().unwrap_or_default();
            for (name, sum) in [("loss", sums.loss), ("accuracy", sums.accuracy), ("agreement", sums.agreement)] {
                m.insert(common::metrics::student(w, name), mean(sum));
            }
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
}
