//! MAVLink: the project dialect, the GCS link (UDP + TCP), the parameter
//! server, the mission protocol, MAVLink FTP (read-only), message signing, the telemetry streams' table, command handling and the plant
//! link (HIL messages). See DESIGN.md §4.

pub mod dialect;
pub mod ftp;
pub mod gcs;
pub mod hil;
pub mod log;
pub mod mission;
pub mod param_server;
pub mod plant_link;
pub mod signing;
pub mod streams;
