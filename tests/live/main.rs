//! The live service on Zenoh: topics and payloads, their JSON Schemas, the state queryable, a fleet of processes.

#[path = "../common/mod.rs"]
mod common;

mod demo;
mod fleet;
mod schemas;
mod service;
mod view;
