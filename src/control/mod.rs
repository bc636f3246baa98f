//! Controllers beyond the carrot followers: the human at the joystick (thesis 5.2.3.1) and the
//! slip-control neural network learned from the human's runs (4.4, 6.5).

pub mod human;
pub mod neural;
