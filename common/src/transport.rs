//! The iceoryx2 services of one run (names and payloads in `wire`), opened the same way by the
//! learner and the actors.
//!
//! - transitions (one service per actor): no safe overflow; publishers retry until delivered, so a full learner queue
//!   makes the actor wait (this is the rate limit: the learner takes a transition only when its
//!   updates have caught up) and nothing is ever overwritten. Each publisher pre-allocates
//!   subscribers × `TRANSITION_QUEUE` chunks.
//! - weights: one `[f32]` slice with a `WeightsHeader`, history 1 (a new subscriber gets the newest
//!   weights once the learner's publisher updates its connections), safe overflow (only the newest
//!   matters).

use std::time::Duration;

use iceoryx2::port::publisher::Publisher;
use iceoryx2::port::subscriber::Subscriber;
use iceoryx2::port::update_connections::UpdateConnections;
use iceoryx2::prelude::*;

use crate::wire::{MAX_ACTORS, Transition, WeightsHeader, service_name};

/// Transitions an actor may have in flight before it waits for the learner.
pub const TRANSITION_QUEUE: usize = 64;

pub type TransitionPublisher = Publisher<ipc::Service, Transition, ()>;
pub type TransitionSubscriber = Subscriber<ipc::Service, Transition, ()>;
pub type WeightsPublisher = Publisher<ipc::Service, [f32], WeightsHeader>;
pub type WeightsSubscriber = Subscriber<ipc::Service, [f32], WeightsHeader>;

/// An iceoryx2 call that failed: what it was for, and iceoryx2's error.
#[derive(Debug, thiserror::Error)]
#[error("iceoryx2: {what}: {reason}")]
pub struct TransportError {
    pub what: &'static str,
    pub reason: String,
}

fn err(what: &'static str, e: impl std::fmt::Debug) -> TransportError {
    TransportError { what, reason: format!("{e:?}") }
}

/// A node that reacts to SIGINT/SIGTERM through `Node::wait` (the process then shuts down cleanly).
pub fn node() -> Result<Node<ipc::Service>, TransportError> {
    quiet();
    NodeBuilder::new()
        .signal_handling_mode(SignalHandlingMode::HandleTerminationRequests)
        .create::<ipc::Service>()
        .map_err(|e| err("node", e))
}

/// iceoryx2 warns that it runs on its built-in defaults (no config file): that is intended.
fn quiet() {
    set_log_level(LogLevel::Error);
}

/// Removes what killed processes left in shared memory, so it never blocks a new run.
pub fn remove_stale_resources() {
    quiet();
    let _ = Node::<ipc::Service>::list(Config::global_config(), |state| {
        if let NodeState::<ipc::Service>::Dead(view) = state {
            let _ = view.try_remove_stale_resources();
        }
        CallbackProgression::Continue
    });
}

/// One transitions service per actor id, so the learner can take from each in turn (a single
/// subscriber drains its first publisher's queue first and starves the others).
fn transitions_service(
    node: &Node<ipc::Service>,
    ns: &str,
    actor_id: u32,
) -> Result<iceoryx2::service::port_factory::publish_subscribe::PortFactory<ipc::Service, Transition, ()>, TransportError>
{
    let name = service_name(ns, &format!("transitions/{actor_id}"));
    node.service_builder(&name.as_str().try_into().map_err(|e| err("service name", e))?)
        .publish_subscribe::<Transition>()
        .enable_safe_overflow(false)
        .history_size(0)
        .subscriber_max_buffer_size(TRANSITION_QUEUE)
        .max_subscribers(1)
        // A killed actor's publisher lingers until its stale resources are removed.
        .max_publishers(4)
        .max_nodes(6)
        .open_or_create()
        .map_err(|e| err("transitions service", e))
}

fn weights_service(
    node: &Node<ipc::Service>,
    ns: &str,
) -> Result<
    iceoryx2::service::port_factory::publish_subscribe::PortFactory<ipc::Service, [f32], WeightsHeader>,
    TransportError,
> {
    let name = service_name(ns, "weights");
    node.service_builder(&name.as_str().try_into().map_err(|e| err("service name", e))?)
        .publish_subscribe::<[f32]>()
        .user_header::<WeightsHeader>()
        .enable_safe_overflow(true)
        .history_size(1)
        .subscriber_max_buffer_size(1)
        .max_publishers(1)
        .max_subscribers(2 * MAX_ACTORS)
        .max_nodes(2 * MAX_ACTORS + 2)
        .open_or_create()
        .map_err(|e| err("weights service", e))
}

pub struct LearnerPorts {
    pub node: Node<ipc::Service>,
    transitions: Vec<TransitionSubscriber>,
    next: usize,
    pub weights: WeightsPublisher,
}

impl LearnerPorts {
    pub fn open(ns: &str, num_weights: usize, actors: u32) -> Result<Self, TransportError> {
        let node = node()?;
        let transitions = (0..actors)
            .map(|a| {
                transitions_service(&node, ns, a)?
                    .subscriber_builder()
                    .buffer_size(TRANSITION_QUEUE)
                    .create()
                    .map_err(|e| err("transitions subscriber", e))
            })
            .collect::<Result<Vec<_>, TransportError>>()?;
        let weights = weights_service(&node, ns)?
            .publisher_builder()
            .initial_max_slice_len(num_weights)
            .max_loaned_samples(1)
            .create()
            .map_err(|e| err("weights publisher", e))?;
        Ok(LearnerPorts { node, transitions, next: 0, weights })
    }

    /// The next waiting transition, taking from the actors in turn.
    pub fn receive(&mut self) -> Result<Option<Transition>, TransportError> {
        let n = self.transitions.len();
        for k in 0..n {
            let i = (self.next + k) % n;
            if let Some(sample) = self.transitions[i].receive().map_err(|e| err("receive transition", e))? {
                self.next = (i + 1) % n;
                return Ok(Some(*sample.payload()));
            }
        }
        Ok(None)
    }

    /// Publishes the policy parameters as version `version`.
    pub fn publish_weights(&self, params: &[f32], version: u64) -> Result<(), TransportError> {
        let mut sample = self.weights.loan_slice_uninit(params.len()).map_err(|e| err("loan weights", e))?;
        sample.user_header_mut().version = version;
        let sample = sample.write_from_slice(params);
        sample.send().map_err(|e| err("send weights", e))?;
        Ok(())
    }

    /// Delivers the weights history to subscribers that joined since the last call.
    pub fn update_connections(&self) {
        let _ = self.weights.update_connections();
    }

    /// False once SIGINT/SIGTERM arrived.
    pub fn wait(&self, d: Duration) -> bool {
        self.node.wait(d).is_ok()
    }
}

pub struct ActorPorts {
    pub node: Node<ipc::Service>,
    pub transitions: TransitionPublisher,
    pub weights: WeightsSubscriber,
}

impl ActorPorts {
    pub fn open(ns: &str, actor_id: u32) -> Result<Self, TransportError> {
        let node = node()?;
        let transitions = transitions_service(&node, ns, actor_id)?
            .publisher_builder()
            .backpressure_strategy(BackpressureStrategy::RetryUntilDelivered)
            .max_loaned_samples(2)
            .create()
            .map_err(|e| err("transitions publisher", e))?;
        let weights = weights_service(&node, ns)?
            .subscriber_builder()
            .buffer_size(1)
            .create()
            .map_err(|e| err("weights subscriber", e))?;
        Ok(ActorPorts { node, transitions, weights })
    }

    /// Sends one transition, waiting while the learner's queue for this actor is full.
    pub fn send(&self, t: &Transition) -> Result<(), TransportError> {
        let sample = self.transitions.loan_uninit().map_err(|e| err("loan transition", e))?;
        sample.write_payload(*t).send().map_err(|e| err("send transition", e))?;
        Ok(())
    }

    /// Copies the newest weights, if any arrived, into `params`; returns their version.
    pub fn newest_weights(&self, params: &mut Vec<f32>) -> Result<Option<u64>, TransportError> {
        let mut version = None;
        while let Some(sample) = self.weights.receive().map_err(|e| err("receive weights", e))? {
            params.clear();
            params.extend_from_slice(sample.payload());
            version = Some(sample.user_header().version);
        }
        Ok(version)
    }
}
