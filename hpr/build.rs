//! Links the `hpr` binary as a position-dependent executable on Linux.
//!
//! Every agent process is this binary. As a position-independent executable (Rust's default)
//! each process relocates its own copy of the binary's tables of pointers at start (vtables,
//! string tables: about 900 KB of `.data.rel.ro`), and those pages become private memory of
//! every process: 450 MB summed at 512 agent processes. Linked without PIE, the linker
//! resolves them once and every process shares the file's pages (docs/scale.md). The cost:
//! the binary's own code and data sit at fixed addresses (no address randomisation for them;
//! libraries, heap and stacks are still randomised).

fn main() {
    if std::env::var("CARGO_CFG_TARGET_OS").as_deref() == Ok("linux") {
        println!("cargo:rustc-link-arg-bin=hpr=-no-pie");
    }
    println!("cargo:rerun-if-changed=build.rs");
}
