//! State and disturbance estimators run by the flight software.

pub mod eskf;
pub mod eso;
pub mod virtual_link;
