//! The HTTP solving service (`hemibake serve`): an axum router over a job store, with
//! workers that solve on a dedicated rayon pool. Only this module depends on axum and tokio.

mod auth;
mod budget;
mod farm;
mod jobs;
mod problem;
mod routes;
mod serve;
mod store;
mod upload;
mod web;
mod worker;

pub use auth::Token;
#[doc(hidden)]
pub use farm::{drop_test_database, test_database};
pub use farm::{HEARTBEAT, LEASE};
pub use jobs::JobState;
pub use problem::ApiError;
pub use routes::{app, routes};
pub use serve::{
    default_memory_budget, serve, shutdown_signal, Config, Service, StoreConfig, ADMISSION_WAIT,
    SOLVER_VERSION,
};
pub use web::asset_names;
pub use worker::JobHook;
