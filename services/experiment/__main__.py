"""experiment: a process hosting the experiment node alone (services/experiment/node.py)."""

import sys

from phasmid.shared.runtime.host import host_main

if __name__ == "__main__":
    sys.exit(host_main(["experiment"]))
