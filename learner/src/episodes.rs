//! Episodes followed through their transitions: each (actor, env)'s return so far, the returns of
//! finished episodes, and gaps in step numbers (transitions that never arrived).

use common::ipc::wire::Transition;

/// Follows every (actor, env) episode through its transitions: returns of finished episodes, and
/// gaps in step numbers (a transition that never arrived).
#[derive(Clone, Default, serde::Serialize, serde::Deserialize)]
pub struct EpisodeTracker {
    /// (actor, env) → (episode, next step, return so far); a list in checkpoints (JSON keys are strings).
    #[serde(with = "open_episodes")]
    open: std::collections::BTreeMap<(u32, u32), (u64, u32, f64)>,
    pub(crate) dropped: u64,
    pub(crate) per_actor: std::collections::BTreeMap<u32, u64>,
}

impl EpisodeTracker {
    /// Returns the task return of the episode this transition ends, if it ends one.
    pub fn observe(&mut self, t: &Transition) -> Option<f64> {
        *self.per_actor.entry(t.actor_id).or_insert(0) += 1;
        let key = (t.actor_id, t.env_index);
        let entry = self.open.entry(key).or_insert((t.episode_id, 0, 0.0));
        if entry.0 != t.episode_id {
            *entry = (t.episode_id, 0, 0.0);
        }
        if t.step > entry.1 {
            self.dropped += (t.step - entry.1) as u64;
        }
        entry.1 = t.step + 1;
        entry.2 += t.task_reward as f64;
        let ret = entry.2;
        if t.terminated != 0 || t.truncated != 0 {
            self.open.remove(&key);
            return Some(ret);
        }
        None
    }
}

mod open_episodes {
    use std::collections::BTreeMap;

    type Entry = ((u32, u32), (u64, u32, f64));
    type Open = BTreeMap<(u32, u32), (u64, u32, f64)>;

    pub fn serialize<S: serde::Serializer>(open: &Open, s: S) -> Result<S::Ok, S::Error> {
        s.collect_seq(open.iter())
    }

    pub fn deserialize<'de, D: serde::Deserializer<'de>>(d: D) -> Result<Open, D::Error> {
        let list: Vec<Entry> = serde::Deserialize::deserialize(d)?;
        Ok(list.into_iter().collect())
    }
}
