//! The library face of the `skein` package, for embedders (the Python extension in `python/`)
//! that step a world tick by tick: the in-process runner and the scenario loader. The CLI is
//! `main.rs`.

pub mod inproc;
pub mod load;
