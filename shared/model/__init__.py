"""What the control layers share: the behaviour formalism, the pattern names, the stroke rate."""
