"""The schema: messages, topics, key builders, the dataflow."""
