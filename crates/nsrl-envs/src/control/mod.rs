//! Native versions of dm_control suite environments with pixel
//! observations and hidden visual parameters, for the thesis's Chapter 6
//! (LLCD and PlaNet on pixel control whose skybox darkens from RGB
//! (102, 153, 204) down to (26, 26, 26), Fig. 6.11), runnable without MuJoCo.
//!
//! * [`physics`]: dm_control's cartpole model and MuJoCo's RK4 step of it
//!   (slider limit included), checked against MuJoCo trajectories in
//!   `tests/dmc_cartpole.rs`;
//! * [`reward`]: dm_control's smooth cartpole reward (`rewards.tolerance`);
//! * [`render`]: a flat-colour rasteriser of the `fixed` camera's view;
//! * [`cartpole`]: the [`DmcCartpole`] environment (`balance`, `swingup`).
//!
//! The registry's `dmc-cartpole-*` ids wrap [`DmcCartpole`] in dm_control's
//! 1000-step time limit (and, for `-ns`, the darkening skybox schedule).

pub mod cartpole;
pub mod physics;
pub mod render;
pub mod reward;

pub use cartpole::{DmcCartpole, ObsKind, Task};
pub use physics::{CartpoleModel, Physics};
pub use render::{Pose, Renderer, SceneColors};
