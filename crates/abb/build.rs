//! Compiles the project's own proto2 EGM schema with protox (pure Rust, no system `protoc`) and
//! prost-build.

fn main() {
    println!("cargo:rerun-if-changed=proto/egm.proto");
    let descriptors = match protox::compile(["proto/egm.proto"], ["proto"]) {
        Ok(fds) => fds,
        Err(error) => panic!("proto/egm.proto does not compile: {error}"),
    };
    if let Err(error) = prost_build::Config::new().compile_fds(descriptors) {
        panic!("prost-build could not generate code for proto/egm.proto: {error}");
    }
}
