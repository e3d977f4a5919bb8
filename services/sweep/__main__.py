"""sweep: a process hosting the sweep node alone (services/sweep/node.py)."""

import sys

from phasmid.shared.runtime.host import host_main

if __name__ == "__main__":
    sys.exit(host_main(["sweep"]))
