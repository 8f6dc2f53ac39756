//! Self-describing run directories: every run of `train`, `validate`, `follow`, `manipulate` (and
//! `collect`) writes its resolved configuration, the tool version, the seed and its outputs into
//! one directory, so a result can always be traced back to what produced it; the manifest
//! lists the run's figures.

use serde::Serialize;
use std::path::{Path, PathBuf};

/// A run directory being written.
#[derive(Debug, Clone)]
pub struct RunDir {
    root: PathBuf,
    started_unix_s: u64,
}

/// `manifest.json`: what ran, with which configuration, and what it wrote.
#[derive(Debug, Serialize)]
struct RunManifest<'a, C: Serialize, F: Serialize> {
    command: &'a str,
    version: &'a str,
    seed: Option<u64>,
    started_unix_s: u64,
    #[serde(skip_serializing_if = "Option::is_none")]
    finished_unix_s: Option<u64>,
    config: &'a C,
    /// Figures inside the run directory (paths relative to it).
    figures: &'a [F],
}

fn now_unix_s() -> u64 {
    std::time::SystemTime::now()
        .duration_since(std::time::UNIX_EPOCH)
        .map(|d| d.as_secs())
        .unwrap_or(0)
}

impl RunDir {
    /// Creates `root` (and parents) and writes `manifest.json` with the resolved configuration
    /// (and no figures yet).
    pub fn create<C: Serialize>(
        root: &Path,
        command: &str,
        seed: Option<u64>,
        config: &C,
    ) -> std::io::Result<Self> {
        std::fs::create_dir_all(root)?;
        let run = Self {
            root: root.to_path_buf(),
            started_unix_s: now_unix_s(),
        };
        run.write_manifest::<C, ()>(command, seed, config, &[], None)?;
        Ok(run)
    }

    /// Rewrites `manifest.json` at the end of the run: same start time, the finishing time, the
    /// final configuration (status, elapsed time, …) and the figures the run wrote.
    pub fn finish<C: Serialize, F: Serialize>(
        &self,
        command: &str,
        seed: Option<u64>,
        config: &C,
        figures: &[F],
    ) -> std::io::Result<()> {
        self.write_manifest(command, seed, config, figures, Some(now_unix_s()))
    }

    fn write_manifest<C: Serialize, F: Serialize>(
        &self,
        command: &str,
        seed: Option<u64>,
        config: &C,
        figures: &[F],
        finished_unix_s: Option<u64>,
    ) -> std::io::Result<()> {
        let manifest = RunManifest {
            command,
            version: env!("CARGO_PKG_VERSION"),
            seed,
            started_unix_s: self.started_unix_s,
            finished_unix_s,
            config,
            figures,
        };
        let json = serde_json::to_vec_pretty(&manifest).map_err(std::io::Error::other)?;
        activetouch_perception::atomic::write_bytes(&self.root.join("manifest.json"), &json)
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
        activetouch_perception::atomic::write_bytes(&path, &json)?;
        Ok(path)
    }
}

#[cfg(test)]
mod tests {
    use super::RunDir;

    #[test]
    fn finish_keeps_the_start_and_lists_the_figures() {
        let dir = tempfile::tempdir().unwrap();
        let root = dir.path().join("runs/a");
        let run = RunDir::create(
            &root,
            "follow",
            Some(3),
            &serde_json::json!({"status": "running"}),
        )
        .unwrap();
        let read = || -> serde_json::Value {
            serde_json::from_slice(&std::fs::read(root.join("manifest.json")).unwrap()).unwrap()
        };
        let first = read();
        assert_eq!(first["config"]["status"], "running");
        assert_eq!(first["figures"], serde_json::json!([]));
        assert!(first.get("finished_unix_s").is_none());
        run.finish(
            "follow",
            Some(3),
            &serde_json::json!({"status": "ok"}),
            &[serde_json::json!({"name": "trajectory"})],
        )
        .unwrap();
        let last = read();
        assert_eq!(last["started_unix_s"], first["started_unix_s"]);
        assert_eq!(last["seed"], 3);
        assert_eq!(last["config"]["status"], "ok");
        assert_eq!(last["figures"][0]["name"], "trajectory");
        assert!(
            last["finished_unix_s"].as_u64().unwrap() >= last["started_unix_s"].as_u64().unwrap()
        );
    }
}
