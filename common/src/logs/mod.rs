//! What a run writes for people and tools: the MCAP transition log (`mcap_log`), TensorBoard
//! event files (`tensorboard`), and the console's lines (`console`).

pub mod console;
pub mod mcap_log;
pub mod tensorboard;
