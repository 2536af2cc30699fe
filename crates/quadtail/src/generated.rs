//! The generated engine (placeholder).
