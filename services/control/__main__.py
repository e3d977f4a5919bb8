"""control: a process hosting the control node alone (services/control/node.py)."""

import sys

from phasmid.shared.runtime.host import host_main

if __name__ == "__main__":
    sys.exit(host_main(["control"]))
