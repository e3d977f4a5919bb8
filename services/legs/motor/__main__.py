"""legs-motor: a process hosting the legs-motor node alone (services/legs/motor/node.py); ``--legs 0,3,4``
runs a subset of the legs, ``--set motor.backend=nengo`` runs the network in Nengo's reference simulator."""

import sys

from phasmid.shared.runtime.host import host_main

if __name__ == "__main__":
    sys.exit(host_main(["legs-motor"]))
