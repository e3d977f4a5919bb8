"""A run's parameters: configuration, the served run configuration, deployments, experiments."""
