//! Dynamic Speed Harmonization (placeholder, being written).
