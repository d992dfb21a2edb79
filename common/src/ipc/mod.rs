//! Between processes: the iceoryx2 services (`transport`), their payload types (`wire`), an actor
//! loop's state as the learner keeps it (`actor_state`), and the fixed order of transitions and
//! the weights each is acted with (`policy_lag`).

pub mod actor_state;
pub mod policy_lag;
pub mod transport;
pub mod wire;
