//! The domain: what the service does, with no HTTP types (errors are domain errors; the HTTP
//! layer gives them statuses).
//!
//! - [`models`]: which models to serve, loading them, the registry and its [`models::ModelSource`]
//!   handle.
//! - [`lights`]: emission models (`--emission-model`) and their spectrum queries.
//! - [`uplift`]: reading, checking and answering an uplift query ([`uplift::answer`]).
//! - [`mismatch`]: the metamer mismatch region of one colour, in the wire form.
//! - [`compare`]: one colour by the model, the sigmoid baseline and a nearby constraint, under
//!   several lights.
//! - [`compute`]: the bounded rayon pool for large batches, with cancellation.
//! - [`jobs`]: durable texture jobs (store, data directory, dispatcher), given a
//!   [`models::ModelSource`], not the whole state.

pub mod compare;
pub mod compute;
pub mod jobs;
pub mod lights;
pub mod mismatch;
pub mod models;
pub mod uplift;
