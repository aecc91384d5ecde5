"""The world: field geometry, bodies, the air, GNSS injection and NMEA, ground-truth metrics."""
