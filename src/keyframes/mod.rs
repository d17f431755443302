//! What the scene's clock drives: keyframed values, looked up by time, never stepped.
//!
//! ```text
//! track.rs   rigid poses (centre, orientation) for fixers and colliders: linear centre, slerped rotation
//! wind.rs    the wind's velocity, friction and switch: each key holds from its time on (no ramps)
//! ```
//!
//! The laws these values feed live with the physics: the wind force in [`crate::forces::wind`], the fixers
//! and colliders in [`crate::corrections`].

pub mod track;
pub mod wind;
