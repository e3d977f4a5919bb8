"""braitenberg: a process hosting the braitenberg node alone (services/braitenberg/node.py)."""

import sys

from phasmid.shared.runtime.host import host_main

if __name__ == "__main__":
    sys.exit(host_main(["braitenberg"]))
