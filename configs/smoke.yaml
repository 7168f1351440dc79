# Tiny budgets for tests and CI: every stage runs in seconds.
base: default
