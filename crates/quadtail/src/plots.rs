//! figures (stub)
