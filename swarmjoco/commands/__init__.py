"""One module per `swarmjoco` sub-command: argument parsing only, the work is in the library."""
