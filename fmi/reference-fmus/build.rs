//! Compiles each vendored Reference FMU for FMI 2.0 and 3.0 (as its CMake file does: the model,
//! the FMI wrapper and the co-simulation solver, `FMI_VERSION` and `DISABLE_PREFIX` defined) into a
//! shared library, and packs it with its model description into `OUT_DIR/fmus/MODEL-fmiV.fmu`.

use std::io::Write;
use std::path::{Path, PathBuf};

const MODELS: [(&str, &[u8]); 6] = include!("models.in");

fn main() {
    let vendor = Path::new("vendor/Reference-FMUs");
    println!("cargo:rerun-if-changed=vendor");
    println!("cargo:rerun-if-changed=models.in");
    let out = PathBuf::from(std::env::var("OUT_DIR").expect("cargo sets OUT_DIR"));
    let fmus = out.join("fmus");
    std::fs::create_dir_all(&fmus).expect("make OUT_DIR/fmus");
    for (model, versions) in MODELS {
        for &v in versions {
            let objects = cc::Build::new()
                .file(vendor.join(model).join("model.c"))
                .file(vendor.join(format!("src/fmi{v}Functions.c")))
                .file(vendor.join("src/cosimulation.c"))
                .include(vendor.join("include"))
                .include(vendor.join(model))
                .define("FMI_VERSION", v.to_string().as_str())
                .define("DISABLE_PREFIX", None)
                .flag("-fvisibility=hidden")
                .pic(true)
                .warnings(false)
                .out_dir(out.join(format!("obj/{model}-{v}")))
                .compile_intermediates();
            let library = out.join(format!("obj/{model}-{v}/{model}.so"));
            let compiler = cc::Build::new().get_compiler();
            let status = compiler
                .to_command()
                .arg("-shared")
                .args(&objects)
                .arg("-o")
                .arg(&library)
                .arg("-lm")
                .status()
                .expect("run the C compiler to link");
            assert!(status.success(), "linking {model} (FMI {v}) failed");
            let platform = if v == 2 { "linux64" } else { "x86_64-linux" };
            let fmu = fmus.join(format!("{model}-fmi{v}.fmu"));
            let mut zip = zip::ZipWriter::new(std::fs::File::create(&fmu).expect("create the FMU"));
            let options = zip::write::SimpleFileOptions::default()
                .compression_method(zip::CompressionMethod::Deflated);
            let description = std::fs::read(vendor.join(model).join(format!("FMI{v}.xml")))
                .expect("read the model description");
            zip.start_file("modelDescription.xml", options)
                .expect("zip");
            zip.write_all(&description).expect("zip");
            zip.start_file(format!("binaries/{platform}/{model}.so"), options)
                .expect("zip");
            zip.write_all(&std::fs::read(&library).expect("read the library"))
                .expect("zip");
            zip.finish().expect("zip");
        }
    }
}
