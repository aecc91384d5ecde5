"""Looking at a finished run: its MCAP recording, an HTML replay, an
animation and the timeline picture, all read from the run's folder."""
