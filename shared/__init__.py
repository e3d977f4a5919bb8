"""The library every phasmid process imports: messages, keys, bus, lockstep, configuration,
behaviour formalism and the robot description. Services share nothing else."""
