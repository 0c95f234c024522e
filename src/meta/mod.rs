//! REPTILE meta-training (paper Alg. 1) for the plain MLP (RMPC) and the ENN (FMPC, MAC).

mod reptile;

pub use reptile::{Progress, ReptileConfig, reptile_train};
