//! With the `kinect2` feature and a from-source libfreenect2 (`FREENECT2_DIR`), the
//! `activetouch` binary finds the library at run time through an rpath: the link arguments of
//! the driver crate's build script reach only that crate's own targets.

fn main() {
    println!("cargo:rerun-if-env-changed=FREENECT2_DIR");
    if std::env::var_os("CARGO_FEATURE_KINECT2").is_some() {
        if let Ok(dir) = std::env::var("FREENECT2_DIR") {
            println!("cargo:rustc-link-arg=-Wl,-rpath,{dir}/lib");
        }
    }
}
