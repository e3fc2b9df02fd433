//! threadcam simulated device (skeleton).
pub mod render;
