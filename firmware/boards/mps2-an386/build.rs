//! Puts `memory.x` on the linker search path and links with cortex-m-rt's `link.x`.
//! The linker arguments live here rather than in `.cargo/config.toml` so that a build
//! from any directory (`cargo build --manifest-path ...`) links the same image.

use std::env;
use std::fs;
use std::path::PathBuf;

fn main() {
    let out = PathBuf::from(env::var_os("OUT_DIR").unwrap_or_default());
    if let Err(e) = fs::copy("memory.x", out.join("memory.x")) {
        println!("cargo::error=cannot copy memory.x to OUT_DIR: {e}");
        return;
    }
    println!("cargo::rustc-link-search={}", out.display());
    println!("cargo::rerun-if-changed=memory.x");
    println!("cargo::rerun-if-changed=build.rs");
    if env::var("TARGET").is_ok_and(|t| t.starts_with("thumb")) {
        println!("cargo::rustc-link-arg-bins=-Tlink.x");
        // Keep the symbol table readable for size reports.
        println!("cargo::rustc-link-arg-bins=--nmagic");
    }
}
