"""What starts, watches and secures a run's processes: the launcher and its supervision, headless runs in
lockstep, the router, access by role, the shipped deployments; the commands in cli/commands/ use it."""
