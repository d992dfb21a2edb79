//! Build script of `common`: the MuJoCo rpath every MuJoCo-linking crate records
//! (tools/mujoco_rpath.rs), and the MCAP log's protobuf messages: proto/ compiled by protox (no
//! protoc needed) into Rust types (prost-build) and into the FileDescriptorSet the log stores as
//! its schema; and TensorBoard's event records (proto/tensorboard).

#[path = "../tools/mujoco_rpath.rs"]
mod mujoco_rpath;

use prost::Message;

// Cargo reads a build script's instructions from its stdout (clippy.toml forbids println! elsewhere).
#[allow(clippy::disallowed_macros)]
fn main() {
    mujoco_rpath::main();
    println!("cargo::rerun-if-changed=proto");
    let files = protox::compile(["clad/transition.proto"], ["proto"]).unwrap_or_else(|e| panic!("proto/: {e}"));
    let out = std::path::PathBuf::from(std::env::var("OUT_DIR").expect("cargo sets OUT_DIR"));
    std::fs::write(out.join("clad_descriptor_set.bin"), files.encode_to_vec()).expect("cannot write to OUT_DIR");
    prost_build::Config::new().compile_fds(files).unwrap_or_else(|e| panic!("prost-build: {e}"));
    // TensorBoard's event records (common/src/logs/tensorboard.rs).
    let events = protox::compile(["tensorboard/event.proto"], ["proto"]).unwrap_or_else(|e| panic!("proto/: {e}"));
    prost_build::Config::new().compile_fds(events).unwrap_or_else(|e| panic!("prost-build: {e}"));
}
