//! Compiles the FMI 2.0 callbacks (a variadic logger, which Rust cannot define).

fn main() {
    println!("cargo:rerun-if-changed=c/callbacks.c");
    cc::Build::new()
        .file("c/callbacks.c")
        .warnings(true)
        .compile("emsus_fmi_callbacks");
}
