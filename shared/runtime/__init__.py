"""The node runtime: bus, bundles, codec, inbox, lockstep, nodes and the processes that host them."""
