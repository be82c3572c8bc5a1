"""Short mission variants for experiments (scenario TOML files, read by cosim.host.scenario)."""
