"""The recording library: segments, recovery, the Foxglove channels derived from a run."""
