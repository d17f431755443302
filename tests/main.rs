//! End-to-end tests: the real `drape` binary on real scenes, recordings read back with Rerun's decoder.
//! One test binary (every extra one would link all of Rerun again).

mod e2e;
