"""The robot and its world."""
