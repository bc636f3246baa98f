//! The driver's compiled kernels kept between processes.

/// Environment variable naming the folder of the kept pipeline caches (default
/// `$XDG_CACHE_HOME/hfta`, else `~/.cache/hfta`; empty: no cache kept).
pub const CACHE_DIR_ENV: &str = "HFTA_CACHE_DIR";

/// Where the pipeline caches are kept: [`CACHE_DIR_ENV`], else the user's cache folder.
pub fn default_cache_dir() -> Option<std::path::PathBuf> {
    match std::env::var_os(CACHE_DIR_ENV) {
        Some(d) if d.is_empty() => None,
        Some(d) => Some(d.into()),
        None => std::env::var_os("XDG_CACHE_HOME")
            .filter(|d| !d.is_empty())
            .map(std::path::PathBuf::from)
            .or_else(|| std::env::var_os("HOME").map(|h| std::path::Path::new(&h).join(".cache")))
            .map(|d| d.join("hfta")),
    }
}

/// The driver's compiled kernels, kept between processes (wgpu's `PipelineCache`, where the
/// adapter offers one): loaded when the context is made, written back atomically after each
/// pipeline is compiled. A missing, stale or foreign file only costs the compile it would have
/// saved.
pub(super) struct KeptCache {
    cache: wgpu::PipelineCache,
    path: std::path::PathBuf,
}

impl KeptCache {
    /// The cache kept at `path` (or an empty one where there is none or it is not a cache).
    pub(super) fn open(device: &wgpu::Device, path: std::path::PathBuf) -> Self {
        let data = std::fs::read(&path).ok();
        // SAFETY: the data is what `PipelineCache::get_data` wrote for an adapter of this key
        // (the file is named by `pipeline_cache_key`); with `fallback` a file that is not
        // (truncated, another driver's) gives an empty cache instead.
        let cache = unsafe {
            device.create_pipeline_cache(&wgpu::PipelineCacheDescriptor {
                label: Some("rollout"),
                data: data.as_deref(),
                fallback: true,
            })
        };
        Self { cache, path }
    }

    /// The cache, for a pipeline's descriptor.
    pub(super) fn cache(&self) -> &wgpu::PipelineCache {
        &self.cache
    }

    /// The file it is kept in.
    pub(super) fn path(&self) -> &std::path::Path {
        &self.path
    }

    /// Write the cache back (after a compile). A cache that cannot be written costs the next
    /// process a compile, nothing else: no error for it.
    pub(super) fn save(&self) {
        if let Some(data) = self.cache.get_data() {
            let _ = self
                .path
                .parent()
                .map(std::fs::create_dir_all)
                .transpose()
                .and_then(|_| crate::io::write_atomic(&self.path, &data));
        }
    }
}
