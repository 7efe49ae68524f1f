//! Integration tests of heliwind-shared, one binary.

// Test code: a failed unwrap is a failed test.
#![allow(clippy::unwrap_used)]

/// Every message schema passes the rules of Foxglove's and Lichtblick's JSON-Schema parser.
mod foxglove;
/// Property-based fuzzing of the decoders of outside data: captures, JSON, vehicle and TOML.
mod fuzz_decoders;
/// Every message type: JSON round trip, schema validation, errors naming topic and field.
mod messages;
/// The vehicle-file loader: every rejection of the contract, each with a bad file.
mod vehicle;
