pub mod bake;
pub mod demo;
pub mod diff;
pub mod info;
pub mod preview;
pub mod render;
pub mod rig;
pub mod serve;
