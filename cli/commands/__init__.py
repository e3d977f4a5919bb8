"""The commands of ``phasmid``: one module per command (or per few small ones), each registering its own
options with ``register(sub)`` and running with the configuration cli/main.py built for it."""
