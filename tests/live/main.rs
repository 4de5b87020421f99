//! The live service on Zenoh: topics and payloads, their JSON Schemas, the state queryable, a fleet of processes, the secured fleet.

#[path = "../common/mod.rs"]
mod common;

mod demo;
mod fleet;
mod schemas;
mod security;
mod service;
mod view;
