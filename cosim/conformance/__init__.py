"""`cosim check-lever`: a lever device checked against docs/lever-protocol.md: `rules` (pure:
a state log -> verdicts) and `driver` (the bus, the timing)."""
