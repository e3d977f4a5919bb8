"""sim: a process hosting the sim node alone (services/sim/node.py)."""

import sys

from phasmid.shared.runtime.host import host_main

if __name__ == "__main__":
    sys.exit(host_main(["sim"]))
