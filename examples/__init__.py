"""Examples that CI runs: a user's own solver (``my_solver``) and a study that uses it."""
