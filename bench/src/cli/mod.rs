//! The `mac-bench` program's parts besides its arguments and main commands: progress bars,
//! provenance, and the commands over published results.

pub mod docs;
pub mod oracle;
pub mod progress;
pub mod provenance;
#[cfg(feature = "video")]
pub mod video;
