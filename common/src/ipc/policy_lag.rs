//! The fixed policy lag of the distributed mode: which transitions each actor produces, in which
//! order the learner takes them, and which weights each was acted with — all fixed by the config
//! and the number of actors, none by timing, so a distributed run is determined by its config and
//! seed.
//!
//! The run's transitions come in batches of `train.envs_per_actor` (one env step of one actor's
//! envs). Global batch `g` is actor `g % N`'s batch number `g / N` (its "local" batch); the learner
//! takes batch 0 of actor 0, batch 0 of actor 1, …, batch 1 of actor 0, …, so transition `t` of the
//! run is always the same transition. Batch `g` starts at transition `g·E` and is acted with the
//! weights the learner had after `version(g)` transitions: `g·E − lag` rounded down to a multiple
//! of `weights_every`, 0 while that is negative. At lag 0 with `weights_every = 1` that is the
//! weights after every transition before the batch: the single-process run's (lockstep).
//!
//! Sample Factory bounds the lag (a maximum, timing decides the rest), Acme/Reverb bound the
//! ratio of inserts to samples; here the lag is a constant, and actors wait for their version.

use crate::config::Config;

#[derive(Clone, Copy, Debug, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
pub struct Schedule {
    /// Actor processes.
    pub actors: u64,
    /// Envs per actor: the transitions of one batch.
    pub envs: u64,
    pub lag: u64,
    pub every: u64,
}

/// Most policy versions a run may keep in shared memory (`Schedule::versions_kept`).
pub const MAX_VERSIONS_KEPT: usize = 256;

impl Schedule {
    pub fn new(config: &Config, actors: u32) -> Self {
        Schedule {
            actors: actors.max(1) as u64,
            envs: config.train.envs_per_actor as u64,
            lag: config.train.policy_lag as u64,
            every: config.train.weights_every as u64,
        }
    }

    /// The single-process run's schedule: one actor acting with the newest weights.
    pub fn lockstep(config: &Config) -> Self {
        Schedule { actors: 1, envs: config.train.envs_per_actor as u64, lag: 0, every: 1 }
    }

    /// Whether this schedule gives the single-process run's transitions.
    pub fn is_lockstep(&self) -> bool {
        self.actors == 1 && self.lag == 0 && self.every == 1
    }

    /// The global index of `actor`'s batch `local`.
    pub fn global(&self, actor: u32, local: u64) -> u64 {
        local * self.actors + actor as u64
    }

    /// The actor and local batch of global batch `g`.
    pub fn actor_of(&self, g: u64) -> (u32, u64) {
        ((g % self.actors) as u32, g / self.actors)
    }

    /// The global batch that holds transition `t`, and `t`'s place in it.
    pub fn batch_of(&self, t: u64) -> (u64, u64) {
        (t / self.envs, t % self.envs)
    }

    /// The weights batch `g` is acted with: the learner's after this many transitions.
    pub fn version(&self, g: u64) -> u64 {
        let t = g * self.envs;
        if t < self.lag { 0 } else { (t - self.lag) / self.every * self.every }
    }

    /// Whether the learner broadcasts its weights after taking `taken` transitions.
    pub fn publishes_after(&self, taken: u64) -> bool {
        taken.is_multiple_of(self.every)
    }

    /// `actor`'s first local batch whose global index is `g` or later.
    pub fn first_local_from(&self, actor: u32, g: u64) -> u64 {
        let a = actor as u64;
        if g <= a { 0 } else { (g - a).div_ceil(self.actors) }
    }

    /// The first global batch acted with version `taken` or a later one: every batch before it
    /// needs weights older than `taken`, which a learner restarted from its checkpoint after
    /// `taken` transitions no longer has.
    pub fn first_batch_acting_with(&self, taken: u64) -> u64 {
        // version() is non-decreasing in g; version(g) >= taken first holds near (taken + lag) / E.
        let mut g = (taken + self.lag) / self.envs;
        while g > 0 && self.version(g - 1) >= taken {
            g -= 1;
        }
        while self.version(g) < taken {
            g += 1;
        }
        g
    }

    /// Policy versions an actor must be able to find after the learner published them: those
    /// between the oldest an actor may still need (its next batch, or the one before it when it
    /// was restarted) and the newest the learner can have published meanwhile, plus slack.
    pub fn versions_kept(&self) -> usize {
        ((self.lag + 2 * self.actors * self.envs) / self.every + 3) as usize
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn schedule(actors: u64, envs: u64, lag: u64, every: u64) -> Schedule {
        Schedule { actors, envs, lag, every }
    }

    #[test]
    fn lockstep_acts_with_the_weights_after_every_transition_before_the_batch() {
        let s = schedule(1, 3, 0, 1);
        assert!(s.is_lockstep());
        assert_eq!((0..4).map(|g| s.version(g)).collect::<Vec<_>>(), [0, 3, 6, 9]);
        assert_eq!(s.batch_of(7), (2, 1));
    }

    #[test]
    fn batches_alternate_between_actors_and_lag_behind_by_a_fixed_count() {
        let s = schedule(2, 1, 4, 1);
        assert_eq!(
            (0..8).map(|g| s.actor_of(g)).collect::<Vec<_>>(),
            [(0, 0), (1, 0), (0, 1), (1, 1), (0, 2), (1, 2), (0, 3), (1, 3)]
        );
        assert_eq!((0..8).map(|g| s.version(g)).collect::<Vec<_>>(), [0, 0, 0, 0, 0, 1, 2, 3]);
        assert_eq!(s.global(1, 3), 7);
        assert_eq!((s.first_local_from(0, 5), s.first_local_from(1, 5), s.first_local_from(1, 0)), (3, 2, 0));
    }

    #[test]
    fn weights_every_rounds_versions_down() {
        let s = schedule(1, 1, 2, 5);
        assert_eq!((0..14).map(|g| s.version(g)).collect::<Vec<_>>(), [0, 0, 0, 0, 0, 0, 0, 5, 5, 5, 5, 5, 10, 10]);
        assert!(s.publishes_after(10) && !s.publishes_after(11));
    }

    #[test]
    fn the_first_batch_a_restarted_learner_can_serve() {
        for s in [schedule(1, 1, 0, 1), schedule(2, 1, 4, 1), schedule(3, 4, 7, 5), schedule(2, 3, 100, 10)] {
            for taken in 0..300 {
                let g = s.first_batch_acting_with(taken);
                assert!(s.version(g) >= taken, "{s:?} {taken}");
                assert!(g == 0 || s.version(g - 1) < taken, "{s:?} {taken}");
            }
        }
    }
}
