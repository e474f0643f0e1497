"""The paper's four steps, one module each, as pure functions on arrays."""
