//! Builds the libfreenect2 C++ shim, only when the `kinect2` feature is on.

fn main() {
    println!("cargo:rerun-if-changed=build.rs");
    #[cfg(feature = "kinect2")]
    kinect2::build();
}

#[cfg(feature = "kinect2")]
mod kinect2 {
    pub fn build() {
        println!("cargo:rerun-if-changed=src/kinect2/shim.cpp");
        println!("cargo:rerun-if-env-changed=FREENECT2_DIR");
        let mut build = cc::Build::new();
        build
            .cpp(true)
            .file("src/kinect2/shim.cpp")
            .flag_if_supported("-std=c++11");
        // A from-source install goes to $FREENECT2_DIR (e.g. ~/freenect2); else the system paths.
        if let Ok(dir) = std::env::var("FREENECT2_DIR") {
            build.include(format!("{dir}/include"));
            println!("cargo:rustc-link-search=native={dir}/lib");
            println!("cargo:rustc-link-arg=-Wl,-rpath,{dir}/lib");
        }
        build.compile("activetouch_freenect2_shim");
        println!("cargo:rustc-link-lib=dylib=freenect2");
    }
}
