//! Helpers shared by the unit tests.

/// The kernels crate's deterministic uniform generator on [0, 1): the same numbers on
/// every platform.
pub(crate) use solid_kernels::testing::lcg;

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
