"""Every phasmid process: ``python -m phasmid.services --nodes sim`` hosts the sim alone,
``--nodes legs-local,legs-motor,patterns`` several nodes in one process (shared/runtime/host.py).
A deployment (shared/settings/deployment.py) says which nodes share a process; the launcher
starts every process this way."""

import sys

from phasmid.shared.runtime.host import host_main

if __name__ == "__main__":
    sys.exit(host_main())
