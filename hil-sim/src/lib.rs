//! threadcam simulated device (skeleton).
