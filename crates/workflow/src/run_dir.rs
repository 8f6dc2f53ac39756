//! Self-describing run directories: every run of `train`, `validate`, `follow`, `manipulate` (and
//! `collect`) writes its resolved configuration, the tool version, the seed and its outputs into
//! one directory, so a result can always be traced back to what produced it.

use serde::Serialize;
use std::path::{Path, PathBuf};

/// A run directory being written.
#[derive(Debug, Clone)]
pub struct RunDir {
    root: PathBuf,
}

/// `run.json`: what ran, with which configuration.
#[derive(Debug, Serialize)]
struct RunManifest<'a, C: Serialize> {
    command: &'a str,
    version: &'a str,
    seed: Option<u64>,
    started_unix_s: u64,
    config: &'a C,
}

impl RunDir {
    /// Creates `root` (and parents) and writes `run.json` with the resolved configuration.
    pub fn create<C: Serialize>(
        root: &Path,
        command: &str,
        seed: Option<u64>,
        config: &C,
    ) -> std::io::Result<Self> {
        std::fs::create_dir_all(root)?;
        let manifest = RunManifest {
            command,
            version: env!("CARGO_PKG_VERSION"),
            seed,
            started_unix_s: std::time::SystemTime::now()
                .duration_since(std::time::UNIX_EPOCH)
                .map(|d| d.as_secs())
                .unwrap_or(0),
            config,
        };
        let json = serde_json::to_vec_pretty(&manifest).map_err(std::io::Error::other)?;
        crate::collect::write_atomically(&root.join("manifest.json"), &json)?;
        Ok(Self {
            root: root.to_path_buf(),
        })
    }

    pub fn root(&self) -> &Path {
        &self.root
    }

    /// Path of an output file inside the run directory.
    pub fn file(&self, name: &str) -> PathBuf {
        self.root.join(name)
    }

    /// Writes a JSON document atomically.
    pub fn write_json<T: Serialize>(&self, name: &str, value: &T) -> std::io::Result<PathBuf> {
        let path = self.file(name);
        let json = serde_json::to_vec_pretty(value).map_err(std::io::Error::other)?;
        crate::collect::write_atomically(&path, &json)?;
        Ok(path)
    }
}
