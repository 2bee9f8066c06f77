"""The monolithic reference solver (no FMUs) and its construction from a scenario."""
