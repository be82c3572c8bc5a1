"""`python -m cosim.bus`: a bare Zenoh router (cosim.bus.router)."""

from cosim.bus.router import main

raise SystemExit(main())
