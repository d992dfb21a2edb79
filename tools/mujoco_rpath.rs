//! Build script shared by every crate that links MuJoCo into a binary or test: it records the
//! library's folder as an rpath, so binaries run without LD_LIBRARY_PATH.
// Cargo reads a build script's instructions from its stdout (clippy.toml forbids println! elsewhere).
#[allow(clippy::disallowed_macros)]
pub fn main() {
    println!("cargo::rerun-if-env-changed=MUJOCO_DYNAMIC_LINK_DIR");
    if let Ok(dir) = std::env::var("MUJOCO_DYNAMIC_LINK_DIR") {
        println!("cargo::rustc-link-arg=-Wl,-rpath,{dir}");
    }
}
