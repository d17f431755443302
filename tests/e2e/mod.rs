mod ci_mode;
mod bad_input;
mod common;
mod compare;
mod divergence;
mod run;
mod colliders;
mod obj;
