"""A process hosting several nodes: ``python -m phasmid.services --nodes legs-local,legs-motor,patterns``
(shared/runtime/host.py). A deployment (shared/settings/deployment.py) says which nodes share a process."""

import sys

from phasmid.shared.runtime.host import host_main

if __name__ == "__main__":
    sys.exit(host_main())
