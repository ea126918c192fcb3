"""The search recipes shipped with the package (TOML data, read by swarmjoco.evolution.recipe;
`swarmjoco evolve --recipe NAME`)."""
