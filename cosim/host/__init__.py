"""The host: a mission flown by the aircraft, the powertrain and the lever (`mission`), the lever
links in-process and over the bus (`links`), the fail-safe, pilots, scenarios, recording."""
