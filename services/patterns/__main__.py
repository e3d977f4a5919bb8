"""patterns: a process hosting the patterns node alone (services/patterns/node.py)."""

import sys

from phasmid.shared.runtime.host import host_main

if __name__ == "__main__":
    sys.exit(host_main(["patterns"]))
