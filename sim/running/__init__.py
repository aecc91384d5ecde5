"""Running a run: robot configurations, the engine, the transports, the launcher, the outputs."""
