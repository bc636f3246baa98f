//! Controllers: the carrot and adaptive carrot follower shared by the rollouts and the yard
//! (thesis 3.1.2.3, 4.2), the human at the joystick (5.2.3.1) and the slip-control neural
//! network learned from the human's runs (4.4, 6.5).

pub mod follower;
pub mod human;
pub mod neural;
