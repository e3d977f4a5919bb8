"""legs-local: a process hosting the legs-local node alone (services/legs/local/node.py); ``--legs 0,3,4``
runs a subset of the legs."""

import sys

from phasmid.shared.runtime.host import host_main

if __name__ == "__main__":
    sys.exit(host_main(["legs-local"]))
