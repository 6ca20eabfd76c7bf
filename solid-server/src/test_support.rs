//! Helpers shared by the unit tests.

/// A deterministic uniform generator on [0, 1) (Knuth's 64-bit LCG, top 53 bits): the
/// same numbers on every platform, no dependency.
pub(crate) fn lcg(seed: u64) -> impl FnMut() -> f64 {
    let mut s = seed;
    move || {
        s = s
            .wrapping_mul(6364136223846793005)
            .wrapping_add(1442695040888963407);
        (s >> 11) as f64 / (1u64 << 53) as f64
    }
}

/// `f` run on a fresh rayon pool of `threads` threads.
pub(crate) fn on_threads<T: Send>(threads: usize, f: impl FnOnce() -> T + Send) -> T {
    rayon::ThreadPoolBuilder::new()
        .num_threads(threads)
        .build()
        .expect("thread pool")
        .install(f)
}

/// The model of `cfg`, its mesh (if any) generated here as a caller of the library would
/// load it.
pub(crate) fn model(cfg: &crate::SolidConfig) -> Result<crate::SolidModel, crate::SolidError> {
    let mesh = cfg
        .mesh
        .as_ref()
        .map(|spec| spec.generate().expect("a generator mesh builds"));
    crate::SolidModel::new(cfg, mesh)
}
