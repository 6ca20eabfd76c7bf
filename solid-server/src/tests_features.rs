//! Model-level tests of the features not covered by `tests` and `tests3d` (filled in by
//! the feature-test work).
